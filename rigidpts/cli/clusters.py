"""``rigidpts clusters``: classify every contact and grain of one region and print the terms
of ``dn - dn_nom = local + isostatic + 3k + glue + special``."""

from __future__ import annotations

import argparse
import time

from rigidpts.cli.common import (
    add_region_args,
    check_region_args,
    friction_keys,
    load_frame,
    print_json,
    print_table,
    resolve_center,
)

__all__ = ["add_parser", "run"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "clusters", help="local determination, isostatic/underdetermined clusters, wheel moves",
        description="Classify the contacts and grains inside the square of side R at a centre"
        " (local, isostatic, undetermined), find the clusters and stressed blocks, and"
        " account for dn - dn_nom term by term.")
    add_region_args(p, size_required=True)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigidpts.analysis import RegionAnalysis
    from rigidpts.network import ContactNetwork

    check_region_args(args)
    t0 = time.perf_counter()
    packing = load_frame(args.file, args.frame)
    network = ContactNetwork.from_packing(packing)
    center = resolve_center(args.center, packing.box).tolist()
    analysis = RegionAnalysis(network, args.size, center)
    analysis.check()
    out = {"dim": packing.dim, "shape": packing.shape, **analysis.to_dict(),
           **friction_keys(network)}
    if args.json:
        print_json(out)
        return 0
    seconds = time.perf_counter() - t0
    region = analysis.region
    print(f"# {args.file}: R = {analysis.size:g} at ({center[0]:.4g}, {center[1]:.4g})"
          f"{'  (whole system)' if analysis.is_whole else ''}"
          f"{'  (wraps)' if region.wraps and not analysis.is_whole else ''}"
          f"   ({seconds:.3f} s)")
    unknowns = f" ({out['n_unknowns']} unknowns)" if "n_unknowns" in out else ""
    friction = (f", {out['n_sliding']} sliding, mu = {out['friction']}"
                if "friction" in out else "")
    print(f"# n = {out['n_contacts']} contacts{unknowns}, m = {region.n_grains} grains,"
          f" dn = {analysis.nullity}, dn_nom = {analysis.nominal_nullity}{friction}")
    rows = [{"term": k, "value": v} for k, v in out["terms"].items()]
    rows.append({"term": "sum", "value": sum(out["terms"].values())})
    rows.append({"term": "dn - dn_nom", "value": analysis.nullity - analysis.nominal_nullity})
    print_table(rows, ("term", "value"))
    counts = {c: sum(1 for x in out["contacts"] if x["class"] == c)
              for c in ("local", "isostatic", "undetermined")}
    print(f"# contacts: {counts['local']} local, {counts['isostatic']} isostatic,"
          f" {counts['undetermined']} undetermined;  grains: "
          + ", ".join(f"{sum(1 for g in out['grains'] if g['class'].endswith(c))} {c}"
                      for c in ("local", "isostatic", "undetermined")))
    if out["isostatic_clusters"]:
        print("# isostatic clusters")
        print_table([{"cluster": k, **c} for k, c in enumerate(out["isostatic_clusters"])],
                    ("cluster", "grains", "contacts", "count"))
    if out["green_clusters"]:
        print("# underdetermined clusters")
        cols = ["cluster", "grains", "contacts", "blocks"]
        if not analysis.is_whole:
            cols += ["wraps", "generic_rank", "rank"]
        print_table([{"cluster": k, **c} for k, c in enumerate(out["green_clusters"])], cols)
    if out["wheel_blocks"]:
        print("# wheel-move blocks")
        print_table(out["wheel_blocks"], ("cluster", "grains", "contacts"))
    return 0
