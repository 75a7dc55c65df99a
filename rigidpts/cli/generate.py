"""``rigidpts generate``: jammed packings at several dphi from one quench."""

from __future__ import annotations

import argparse
import sys
import time

from rigidpts.cli.common import SUMMARY_COLUMNS, fraction, print_table, summary_row


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("generate", help="generate jammed packings (phi_J bisection + FIRE)",
                       description="Find phi_J for one random initial state, then minimise at"
                       " phi_J + dphi for each dphi (decompressing from the largest).")
    p.add_argument("--n", type=int, default=900, help="number of grains (default 900)")
    p.add_argument("--dphi", type=float, nargs="+", default=[0.01],
                   help="distances to jamming, each in (0, 0.3] (default 0.01)")
    p.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    p.add_argument("--large-fraction", type=fraction, default=1 / 3,
                   help="fraction of large grains, e.g. 1/3 (default) or 0.5")
    p.add_argument("--tol", type=float, default=1e-12, help="force-balance residual target")
    p.add_argument("-o", "--output", required=True, help="output file (.npz or .gsd)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from rigidpts.generate.jamming import generate_trajectory
    from rigidpts.packing.io import file_format, save_packings

    file_format(args.output)  # fail on a bad extension before minutes of work
    bar = tqdm(total=len(set(args.dphi)) + 1, desc="generate", unit="state", file=sys.stderr,
               disable=args.quiet)

    def progress(i: int, total: int, info: dict) -> None:
        bar.update(1)
        bar.set_postfix(stage=info.get("stage"), residual=f"{info.get('residual', 0):.1e}")

    t0 = time.perf_counter()
    traj = generate_trajectory(args.n, args.dphi, args.seed, args.large_fraction, tol=args.tol,
                               progress=progress)
    bar.close()
    save_packings(args.output, traj.packings)
    rows = [summary_row(p, r.seconds) for p, r in zip(traj.packings, traj.results, strict=True)]
    print(f"# {args.output}: N={args.n} seed={args.seed} phi_J={traj.phi_J:.8f}"
          f" (bisection {traj.jamming.seconds:.2f} s, {traj.jamming.steps} FIRE steps);"
          f" total {time.perf_counter() - t0:.2f} s")
    print_table(rows, SUMMARY_COLUMNS)
    return 0
