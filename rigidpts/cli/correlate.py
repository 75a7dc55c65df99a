"""``rigidpts correlate``: <<C(R)>>, C - q0, eta_bar^2 and the counting model over sizes."""

from __future__ import annotations

import argparse
import time

import numpy as np

from rigidpts.cli.common import print_json, print_table

COLUMNS = ("size", "regions", "n_contacts", "nullity", "C", "C_se_sampling", "C_se_total",
           "connected", "connected_se_sampling", "eta_bar2", "eta_bar2_se_sampling",
           "C_model", "C_model_nominal", "samples", "seconds")


def add_parser(sub: argparse._SubParsersAction) -> None:
    from rigidpts.sampling.sampler import METHODS

    p = sub.add_parser("correlate", help="the PTS correlation function C(R) over a sweep",
                       description="Sample C(R) and eta(R) for every size at one or more"
                       " centres of every packing in the file; average over centres and"
                       " packings (<<C(R)>>_g) with propagated errors; the connected function"
                       " C(R) - q0, eta_bar^2 and the counting model (1 + rank/n)/2.")
    p.add_argument("file", help="a .npz or .gsd packing file (every frame is a packing)")
    p.add_argument("--sizes", type=float, nargs="+",
                   help="sizes R (default: every integer from 2 below min(L), then max(L))")
    p.add_argument("--center", type=float, nargs=2, metavar=("X", "Y"),
                   help="one centre (default: the box centre)")
    p.add_argument("--centers-random", type=int, metavar="K",
                   help="K uniformly random centres per packing instead of --center")
    p.add_argument("--method", choices=METHODS, default="chr")
    p.add_argument("--chains", type=int, default=4, metavar="K")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--seconds", type=float, metavar="T",
                        help="time budget per region (default 2)")
    budget.add_argument("--target-se", type=float, metavar="E",
                        help="per region: stop once the SE of C is at most E")
    p.add_argument("--steps", type=int, help="per region: at most this many steps per chain")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--frame", type=int, help="only this frame of a multi-packing file")
    p.add_argument("--no-q0", action="store_true", help="skip the whole-system run for q0")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigidpts.network import ContactNetwork
    from rigidpts.packing.io import load_packing, load_packings
    from rigidpts.sampling.correlation import correlate

    t0 = time.perf_counter()
    if args.chains < 1:
        raise ValueError("--chains needs K >= 1")
    if args.centers_random is not None and args.centers_random < 1:
        raise ValueError("--centers-random needs K >= 1")
    packings = ([load_packing(args.file, args.frame)] if args.frame is not None
                else load_packings(args.file))
    networks = [ContactNetwork.from_packing(p) for p in packings]
    box = packings[0].box
    sizes = args.sizes or ([float(s) for s in range(2, int(np.ceil(box.min())))]
                           + [float(box.max())])
    seconds = args.seconds
    if seconds is None and args.target_se is None and args.steps is None:
        seconds = 2.0
    sweep = correlate(networks, sizes, args.center, centers_random=args.centers_random,
                      method=args.method, chains=args.chains, seconds=seconds,
                      target_se=args.target_se, steps=args.steps, seed=args.seed,
                      progress=True, q0=not args.no_q0)
    out = {"file": args.file, "packings": len(networks), **sweep.to_dict(),
           "wall_seconds": time.perf_counter() - t0}
    if args.json:
        print_json(out)
        return 0
    q0 = ", ".join(f"{q['C']:.6f} +- {q['C_se']:.1e}" for q in sweep.q0)
    print(f"# {args.file}: {len(networks)} packing(s), method {args.method},"
          f" {out['wall_seconds']:.1f} s; q0 = {q0}")
    print_table(sweep.summary, COLUMNS)
    return 0
