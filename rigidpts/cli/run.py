"""``rigidpts run``: the main job on a built-in default packing.

Generate a default packing (N = 300, dphi = 0.01, seed 1), print its summary, then sweep
every integer boundary size at the box centre and compare R0 with nominal counting.
"""

from __future__ import annotations

import argparse
import time

from rigidpts.cli.common import SUMMARY_COLUMNS, fraction, print_table, summary_row
from rigidpts.cli.nullity import RECORD_KEYS, default_sizes


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="the whole pipeline on a default packing",
                       description="Generate a packing, then the nullity sweep with R0 against"
                       " nominal counting.")
    p.add_argument("--n", type=int, default=300)
    p.add_argument("--dphi", type=float, default=0.01)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--large-fraction", type=fraction, default=1 / 3)
    p.add_argument("-o", "--output", help="also save the packing (.npz or .gsd)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigidpts.network import ContactNetwork
    from rigidpts.nullity import sweep_nullity
    from rigidpts.packing.generate import generate_trajectory

    t0 = time.perf_counter()
    print(f"== 1. generate: N={args.n}, dphi={args.dphi}, seed={args.seed},"
          f" large fraction={args.large_fraction:.4g}")
    traj = generate_trajectory(args.n, [args.dphi], args.seed, args.large_fraction)
    packing, result = traj.packings[0], traj.results[0]
    if args.output:
        from rigidpts.packing.io import save_packing

        save_packing(args.output, packing)
        print(f"saved to {args.output}")
    print_table([summary_row(packing, result.seconds + traj.jamming.seconds)], SUMMARY_COLUMNS)

    print("\n== 2. nullity sweep at the box centre (exact frontal pass)")
    network = ContactNetwork.from_packing(packing)
    sweep = sweep_nullity(network, default_sizes(packing.box), packing.box / 2, "auto")
    print(f"R0 = {sweep.R0:g} (saturated: {sweep.saturated}),"
          f" R0_nominal = {sweep.R0_nominal:g}; sweep {sweep.seconds:.3f} s")
    print_table([r.to_dict() for r in sweep.records], RECORD_KEYS)
    print(f"\ntotal {time.perf_counter() - t0:.1f} s")
    return 0
