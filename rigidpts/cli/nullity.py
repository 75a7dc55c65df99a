"""``rigidpts nullity``: true and nominal nullity over a sweep of sizes, and R0."""

from __future__ import annotations

import argparse
import time

import numpy as np

from rigidpts.cli.common import load_frame, print_json, print_table
from rigidpts.nullity import METHODS, NullitySweep, sweep_nullity

RECORD_KEYS = ("size", "n_contacts", "n_grains", "n_interior", "nominal_nullity", "nullity",
               "gap", "ambiguous", "wraps", "seconds")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("nullity", help="nullity dn(R) against nominal counting, and R0",
                       description="Build A(R) for squares of side R at a centre and report"
                       " n(R), m(R), n - 2m, the true nullity and R0.")
    p.add_argument("file", help="a .npz or .gsd packing file")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--center", type=float, nargs=2, metavar=("X", "Y"),
                       help="centre of the squares (default: the box centre)")
    p.add_argument("--sizes", type=float, nargs="+",
                   help="sizes R (default: every integer from 1 below min(L), then max(L))")
    p.add_argument("--method", choices=METHODS, default="auto")
    where.add_argument("--centers-random", type=int, metavar="K",
                       help="average over K >= 1 uniformly random centres instead of --center")
    p.add_argument("--seed", type=int, default=0, help="seed for --centers-random")
    p.add_argument("--frame", type=int, help="frame of a multi-packing file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def default_sizes(box: np.ndarray) -> list[float]:
    """Every integer size below ``min(L)``, then the whole system ``max(L)``."""
    return [float(s) for s in range(1, int(np.ceil(box.min())))] + [float(box.max())]


def _sweep_json(sweep: NullitySweep) -> dict:
    return {"center": list(sweep.center), "R0": sweep.R0, "R0_nominal": sweep.R0_nominal,
            "saturated": sweep.saturated, "saturated_nominal": sweep.saturated_nominal,
            "records": [r.to_dict() for r in sweep.records]}


def _warm_up(method: str) -> None:
    """Import the back-end and load its compiled kernels before the clock starts: the
    contract's "seconds" excludes interpreter start-up and imports."""
    import rigidpts.rank.incremental  # noqa: F401  (auto, generic)

    if method in ("numeric",):
        import rigidpts.rank.numeric  # noqa: F401
    if method == "exact":
        import rigidpts.rank.exact  # noqa: F401
    if method == "generic":
        from rigidpts.rank.pebble import pebble_game

        pebble_game(3, np.array([0, 1, 0]), np.array([1, 2, 2]))
    from rigidpts.rank.frontal import DEFAULT_PRIME, run_frontal

    one = np.array([0, 1], np.int64)
    run_frontal(one, np.zeros(1, np.int64), np.ones(1, np.int64), 1, np.ones(1, np.int64),
                np.zeros(1, np.int64), np.int64(DEFAULT_PRIME), 2)


def _average(sweeps: list[NullitySweep]) -> list[dict]:
    out = []
    for k in range(len(sweeps[0].records)):
        recs = [s.records[k] for s in sweeps]
        gaps = [r.gap for r in recs if r.gap is not None]
        row = {key: float(np.mean([getattr(r, key) for r in recs])) for key in RECORD_KEYS
               if key not in ("gap", "ambiguous", "wraps")}
        row["gap"] = min(gaps) if gaps else None
        row["ambiguous"] = any(r.ambiguous for r in recs)
        row["wraps"] = any(r.wraps for r in recs)
        out.append({key: row[key] for key in RECORD_KEYS})
    return out


def run(args: argparse.Namespace) -> int:
    from rigidpts.network import ContactNetwork

    if args.centers_random is not None and args.centers_random < 1:
        raise ValueError(f"--centers-random needs K >= 1, got {args.centers_random}")
    _warm_up(args.method)
    t0 = time.perf_counter()
    packing = load_frame(args.file, args.frame)
    network = ContactNetwork.from_packing(packing)
    sizes = args.sizes if args.sizes else default_sizes(packing.box)
    if args.centers_random:
        rng = np.random.default_rng(args.seed)
        centers = rng.uniform(0, 1, (args.centers_random, 2)) * packing.box
    else:
        centers = np.array([args.center if args.center else packing.box / 2])
    sweeps = [sweep_nullity(network, sizes, c, args.method) for c in centers]
    seconds = time.perf_counter() - t0
    if len(sweeps) == 1:
        out = {"file": args.file, "method": args.method, **_sweep_json(sweeps[0]),
               "seconds": seconds}
    else:
        r0 = np.array([s.R0 for s in sweeps])
        r0n = np.array([s.R0_nominal for s in sweeps])
        out = {"file": args.file, "method": args.method,
               "center": [list(s.center) for s in sweeps],
               "R0": float(r0.mean()), "R0_nominal": float(r0n.mean()),
               "saturated": all(s.saturated for s in sweeps), "seconds": seconds,
               "n_saturated": sum(s.saturated for s in sweeps),
               "saturated_nominal": all(s.saturated_nominal for s in sweeps),
               "R0_se": float(r0.std(ddof=1) / np.sqrt(len(r0))),
               "R0_nominal_se": float(r0n.std(ddof=1) / np.sqrt(len(r0n))),
               "records": _average(sweeps),
               "per_center": [_sweep_json(s) for s in sweeps]}
    key_order = ["file", "method", "center", "R0", "R0_nominal", "saturated", "seconds",
                 "records"]
    out = {k: out[k] for k in key_order} | {k: v for k, v in out.items() if k not in key_order}
    if args.json:
        print_json(out)
        return 0
    where = (f"{len(sweeps)} random centres (seed {args.seed})" if len(sweeps) > 1
             else f"centre ({sweeps[0].center[0]:.4g}, {sweeps[0].center[1]:.4g})")
    print(f"# {args.file}: method {args.method}, {where}")
    print(f"# R0 = {out['R0']:.4g}   R0_nominal = {out['R0_nominal']:.4g}"
          f"   saturated = {out['saturated']}   ({seconds:.3f} s)")
    print_table(out["records"], RECORD_KEYS)
    return 0
