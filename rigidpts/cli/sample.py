"""``rigidpts sample``: sample the force network ensemble of one region; C, eta with errors."""

from __future__ import annotations

import argparse
import time

from rigidpts.cli.common import load_frame, print_json

DEFAULT_SECONDS = 10.0


def add_parser(sub: argparse._SubParsersAction) -> None:
    from rigidpts.sampling.sampler import METHODS

    p = sub.add_parser("sample", help="sample the force network ensemble of one region",
                       description="Sample {f >= 0 : A(R) f = b(R)} uniformly and report"
                       " C(R) = f0^.f^ and eta(R) = |f - f0| with standard errors, ESS,"
                       " split R-hat, run time and a trace of (seconds, C, se).")
    p.add_argument("file", help="a .npz or .gsd packing file")
    p.add_argument("--center", type=float, nargs=2, metavar=("X", "Y"),
                   help="centre of the square (default: the box centre)")
    p.add_argument("--size", type=float, required=True, metavar="R",
                   help="side R of the square; R >= max(L) is the whole system")
    p.add_argument("--method", choices=METHODS, default="chr")
    p.add_argument("--chains", type=int, default=4, metavar="K")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--seconds", type=float, metavar="T",
                        help=f"time budget including set-up (default {DEFAULT_SECONDS:g})")
    budget.add_argument("--target-se", type=float, metavar="E",
                        help="stop once the SE of C is at most E (and reliable); one-hour cap")
    p.add_argument("--steps", type=int, help="at most this many steps per chain")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--step", type=float, default=0.05,
                   help="random-walk increment half-width in mean contact forces (0.05)")
    p.add_argument("--frame", type=int, help="frame of a multi-packing file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigidpts.network import ContactNetwork
    from rigidpts.sampling.sampler import Sampler
    from rigidpts.system import build_system

    t0 = time.perf_counter()
    if args.chains < 1:
        raise ValueError("--chains needs K >= 1")
    for name in ("seconds", "target_se"):
        value = getattr(args, name)
        if value is not None and not value > 0:
            raise ValueError(f"--{name.replace('_', '-')} must be positive")
    packing = load_frame(args.file, args.frame)
    network = ContactNetwork.from_packing(packing)
    center = args.center if args.center else packing.box / 2
    system = build_system(network, args.size, center)
    seconds = args.seconds
    if seconds is None and args.target_se is None and args.steps is None:
        seconds = DEFAULT_SECONDS
    sampler = Sampler.from_system(system, args.method, chains=args.chains, seed=args.seed,
                                  step=args.step)
    result = sampler.run(seconds=seconds, target_se=args.target_se, steps=args.steps)
    out = {"size": float(system.region.boundary.size), **result.to_dict(),
           "file": args.file, "center": list(system.region.boundary.center),
           "n_grains": system.n_grains, "wall_seconds": time.perf_counter() - t0}
    if args.json:
        print_json(out)
        return 0
    C, eta = result.C, result.eta
    print(f"# {args.file}: R = {out['size']:g} at ({out['center'][0]:.4g},"
          f" {out['center'][1]:.4g}), n = {system.n_contacts}, m = {system.n_grains},"
          f" dn = {result.nullity}, method {args.method}, {args.chains} chains")
    if result.exact:
        print("dn = 0: the region has one force network; C = 1 and eta = 0 exactly")
        return 0
    print(f"C    = {C.mean:.8f} +- {C.se:.2e}  (batch means {C.se_batch:.2e}, ESS {C.ess:.0f},"
          f" tau {C.tau:.3g} steps, split R-hat {C.rhat:.4f})")
    print(f"eta  = {eta.mean:.6g} +- {eta.se:.2e}  (ESS {eta.ess:.0f})")
    print(f"{result.samples} states in {result.seconds:.2f} s (set-up {result.setup_seconds:.2f}"
          f" s): {result.ess_per_second:.3g} ESS/s; reliable = {result.reliable},"
          f" converged = {result.converged}")
    return 0
