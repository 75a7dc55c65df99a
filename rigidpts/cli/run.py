"""``rigidpts run``: the whole pipeline on a built-in default packing.

1. generate a packing (N = 300, dphi = 0.01, seed 1) and print its summary;
2. sweep every integer boundary size at the box centre: true nullity (exact) against the
   nominal count, R0 against R0_nominal;
3. the cluster picture: every term of ``dn - dn_nom`` per size, and a figure of the
   classified packing at R0 + 2 (written to ``--figure``);
4. C(R) and eta(R) with error bars from the FNE sampler, q0 = C(whole system) with its
   error and reliability.

Every argument, and both output paths, are checked before the packing is generated.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

import numpy as np

from rigidpts.cli.common import (
    INFO_COLUMNS,
    check_budget_flags,
    check_count,
    check_dphi,
    check_output,
    check_seed,
    fraction,
    print_table,
    summary_row,
)
from rigidpts.cli.correlate import print_reliability_warnings, q0_text
from rigidpts.cli.draw import FIGURE_SUFFIXES
from rigidpts.cli.generate import PACKING_SUFFIXES, warn_unconverged
from rigidpts.cli.nullity import RECORD_KEYS, default_sizes, r0_text, whole_note

__all__ = ["FIGURE_OFFSET", "add_parser", "run"]

FIGURE_OFFSET = 2.0
"""The cluster picture is drawn at ``R0 + FIGURE_OFFSET`` (capped below the box)."""

TOL = 1e-12
"""Force-balance residual target of the generated packing (as ``generate --tol``)."""

TERMS = ("local", "isostatic", "clusters", "glue", "special")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="the whole pipeline on a default packing",
                       description="Generate a packing, then the nullity sweep with R0 against"
                       " nominal counting, the cluster picture at R0 + 2 and C(R). The"
                       " README explains every column.")
    p.add_argument("--n", type=int, default=300, help="number of grains (default 300)")
    p.add_argument("--dphi", type=float, default=0.01,
                   help="distance to jamming phi - phi_J, in (0, 0.3] (default 0.01)")
    p.add_argument("--seed", type=int, default=1,
                   help="random seed of the packing and the sampler, >= 0 (default 1)")
    p.add_argument("--large-fraction", type=fraction, default=1 / 3,
                   help="fraction of large grains, e.g. 1/3 (default) or 0.5")
    p.add_argument("-o", "--output", help="also save the packing (.npz or .gsd)")
    p.add_argument("--figure", default="rigidpts_run_clusters.png",
                   help="where to write the cluster picture, .png, .svg or .pdf"
                   " (default: %(default)s)")
    p.add_argument("--sampler-seconds", type=float, default=2.0,
                   help="time budget of the FNE sampler per size (default: %(default)s)")
    p.set_defaults(func=run)


def _stage(title: str) -> None:
    print(f"\n== {title}")


def _check(args: argparse.Namespace) -> None:
    check_count("--n", args.n, minimum=2, what="N")
    check_seed("--seed", args.seed)
    check_budget_flags(seconds=args.sampler_seconds, flags={"seconds": "--sampler-seconds"})
    check_dphi("--dphi", args.dphi)
    if args.output:
        check_output(args.output, "-o", suffixes=PACKING_SUFFIXES)
    check_output(args.figure, "--figure", suffixes=FIGURE_SUFFIXES)


def run(args: argparse.Namespace) -> int:
    _check(args)

    from rigidpts.generate.jamming import generate_trajectory
    from rigidpts.network import ContactNetwork
    from rigidpts.nullity import sweep_nullity

    t0 = time.perf_counter()
    _stage(f"1. generate: N={args.n}, dphi={args.dphi}, seed={args.seed},"
           f" large fraction={args.large_fraction:.4g}")
    traj = generate_trajectory(args.n, [args.dphi], args.seed, args.large_fraction, tol=TOL)
    packing, result = traj.packings[0], traj.results[0]
    if args.output:
        from rigidpts.packing.io import save_packing

        save_packing(args.output, packing)
        print(f"saved to {args.output}")
    print_table([summary_row(packing, result.seconds + traj.jamming.seconds)], INFO_COLUMNS)
    warn_unconverged([packing], [result], TOL)

    _stage("2. nullity sweep at the box centre (exact frontal pass)")
    network = ContactNetwork.from_packing(packing)
    center = packing.box / 2
    sizes = default_sizes(packing.box)
    sweep = sweep_nullity(network, sizes, center, "auto")
    L = float(sweep.system_size)
    print(f"{r0_text('R0', sweep.R0, sweep.saturated, L)},"
          f" {r0_text('R0_nominal', sweep.R0_nominal, sweep.saturated_nominal, L, 'n - 2m')};"
          f" sweep {sweep.seconds:.3f} s")
    whole = [r.whole for r in sweep.records]
    print(whole_note(L, whole) or f"# box max(L) = {L:.4g}")
    print_table([r.to_dict() | {"whole": r.whole} for r in sweep.records], (*RECORD_KEYS, "whole"))

    _stage("3. why dn differs from n - 2m: dn - dn_nom = local + isostatic + clusters + glue"
           " + special")
    _clusters(network, sizes, center, sweep, args.figure)

    _stage("4. point-to-set correlation C(R) and eta(R) (FNE sampler)")
    _correlation(network, sizes, center, sweep, args.sampler_seconds, args.seed)
    print(f"\ntotal {time.perf_counter() - t0:.1f} s")
    return 0


def _clusters(network, sizes, center, sweep, figure: str) -> None:
    from rigidpts.analysis import RegionAnalysis, sweep_terms

    terms = sweep_terms(network, sizes, center)
    cols = ("size", "nominal_nullity", "nullity", *TERMS, "n_isostatic", "n_wheel_blocks")
    print_table(terms.records, cols)
    identity = terms.correction - sum(terms.column(k) for k in TERMS)
    print(f"identity residual over all sizes: max |.| = {int(np.abs(identity).max())}"
          f"; {terms.seconds:.2f} s")
    wanted = float(sweep.R0) + FIGURE_OFFSET
    size = min(wanted, sizes[-2]) if len(sizes) > 1 else sizes[0]
    how = (f"R0 + {FIGURE_OFFSET:g}" if size == wanted
           else f"the largest size below the box (R0 + {FIGURE_OFFSET:g} = {wanted:g} is not)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rigidpts.plotting import draw_packing

    analysis = RegionAnalysis(network, size, center)
    terms_text = ", ".join(f"{k} {v:+d}" for k, v in analysis.terms.items())
    title = (f"R = {size:g} ({how}) at the box centre: dn = {analysis.nullity},"
             f" n - 2m = {analysis.nominal_nullity}\ndn - (n - 2m) = {terms_text}")
    fig, ax = plt.subplots(figsize=(7, 7))
    try:
        draw_packing(network, size=size, center=center, analysis=analysis, ax=ax,
                     layers=("grains", "classes", "forces", "boundary", "wheels"),
                     title=title)
        fig.savefig(figure, dpi=120, bbox_inches="tight")
    finally:
        plt.close(fig)
    print(f"cluster picture at R = {size:g} = {how} written to {os.path.abspath(figure)}")


def _correlation(network, sizes, center, sweep, seconds: float, seed: int) -> None:
    from rigidpts.sampling import ReliabilityWarning, correlate

    # planar regions around R0 (a wrapped region's force polytope can be unbounded; the
    # whole system is bounded by its stress rows), every other size, and the whole system
    planar = [r.size for r in sweep.records[:-1] if not r.wraps]
    chosen = [s for s in planar if sweep.R0 - 3 <= s <= sweep.R0 + 8][::2] + [sizes[-1]]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ReliabilityWarning)
        res = correlate(network, chosen, centers=[center], seconds=seconds, seed=seed)
    print_reliability_warnings(caught, "rigidpts run", "--sampler-seconds")
    cols = ("size", "nullity", "C", "C_se_sampling", "connected", "eta_bar2",
            "eta_bar2_se_sampling", "C_model", "samples", "seconds", "all_reliable",
            "connected_reliable")
    print_table(res.summary, cols)
    print(f"q0 = C(whole system) = {q0_text(res.q0)}")
    print(f"C = 1 exactly where dn = 0; connected = C - q0; {res.seconds:.1f} s sampling")
