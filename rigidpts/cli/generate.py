"""``rigidpts generate``: jammed packings at several dphi from one quench.

``--dim 3`` makes sphere packings (the 3D mixture: half large, diameter ratio 1.4) through
the same generator; the file then holds (N, 3) positions and a 3-vector box.
``--shape ellipse --aspect A`` makes 2D ellipse packings (semi-major over semi-minor axis
``A >= 1``, semi-minor axes of the disk mixture), minimised over positions and angles.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from rigidpts.cli.common import (
    INFO_COLUMNS,
    check_count,
    check_dphi,
    check_output,
    check_positive,
    check_seed,
    fraction,
    print_table,
    summary_row,
    warn,
)
from rigidpts.errors import ParameterError

__all__ = ["PACKING_SUFFIXES", "add_parser", "run", "warn_unconverged"]

PACKING_SUFFIXES = (".npz", ".gsd")
"""The packing file formats (:func:`rigidpts.packing.io.file_format`)."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("generate", help="generate jammed packings (phi_J bisection + FIRE)",
                       description="Find phi_J for one random initial state, then minimise at"
                       " phi_J + dphi for each dphi (decompressing from the largest). A state"
                       " whose force-balance residual stays above --tol is kept and reported"
                       " with a warning (converged = no).")
    p.add_argument("--n", type=int, default=900, help="number of grains (default 900)")
    p.add_argument("--dim", type=int, choices=(2, 3), default=2,
                   help="space dimension: 2 (disks, default) or 3 (spheres in a periodic box)")
    p.add_argument("--shape", choices=("disk", "sphere", "ellipse"), default=None,
                   help="grain shape: disk (the --dim 2 default), sphere (--dim 3) or ellipse"
                   " (2D, with --aspect)")
    p.add_argument("--aspect", type=float, default=None,
                   help="ellipse aspect ratio, semi-major over semi-minor axis, >= 1 (needs"
                   " --shape ellipse)")
    p.add_argument("--dphi", type=float, nargs="+", default=[0.01],
                   help="distances to jamming, each in (0, 0.3] (default 0.01)")
    p.add_argument("--seed", type=int, default=1,
                   help="random seed of the initial state, >= 0 (default 1)")
    p.add_argument("--large-fraction", type=fraction, default=None,
                   help="fraction of large grains, e.g. 1/3 or 0.5 (default 1/3 in 2D, 1/2 in"
                   " 3D)")
    p.add_argument("--tol", type=float, default=1e-12,
                   help="force-balance residual target (default 1e-12)")
    p.add_argument("-o", "--output", required=True, help="output file (.npz or .gsd)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def warn_unconverged(packings: list, results: list, tol: float) -> None:
    """A ``rigidpts: warning:`` line per state whose minimisation ended ``converged=False``
    (its residual against ``tol``, and why it stopped)."""
    for p, r in zip(packings, results, strict=True):
        if r.converged:
            continue
        why = {"floor": "at the float64 round-off floor of this packing, the best"
                        " representable state",
               "stagnated": "FIRE stalled and Newton could not finish",
               "max_steps": "out of FIRE steps"}.get(r.status, r.status)
        warn(f"the state at dphi={p.metadata.get('dphi'):g} did not converge: force-balance"
             f" residual {r.residual:.2g} > tol {tol:.2g} after {r.steps} FIRE steps ({why});"
             " kept, with converged = no")


def _ellipse_aspect(args: argparse.Namespace) -> float | None:
    """The ellipse aspect ratio asked for (None for round grains), or ParameterError."""
    shape = args.shape or ("disk" if args.dim == 2 else "sphere")
    if shape == "ellipse":
        if args.dim != 2:
            raise ParameterError("--shape ellipse is two-dimensional: use it with --dim 2")
        if args.aspect is None:
            raise ParameterError("--shape ellipse needs --aspect A (semi-major over semi-minor"
                                 " axis, >= 1)")
        if not (math.isfinite(args.aspect) and args.aspect >= 1.0):
            raise ParameterError(f"--aspect must be a finite number >= 1, got {args.aspect!r}")
        return float(args.aspect)
    if (shape == "disk") != (args.dim == 2):
        raise ParameterError(f"--shape {shape} does not go with --dim {args.dim}: disks are"
                             " 2D, spheres 3D")
    if args.aspect is not None:
        raise ParameterError("--aspect is the ellipse aspect ratio: it needs --shape ellipse")
    return None


def run(args: argparse.Namespace) -> int:
    ellipse_aspect = _ellipse_aspect(args)
    check_count("--n", args.n, minimum=2, what="N")
    check_seed("--seed", args.seed)
    check_dphi("--dphi", args.dphi)
    check_positive("--tol", args.tol)
    check_output(args.output, "-o", suffixes=PACKING_SUFFIXES)

    from tqdm import tqdm

    from rigidpts.generate.jamming import generate_trajectory
    from rigidpts.packing.io import save_packings

    bar = tqdm(total=len(set(args.dphi)) + 1, desc="generate", unit="state", file=sys.stderr,
               disable=args.quiet)

    def progress(i: int, total: int, info: dict) -> None:
        bar.update(1)
        bar.set_postfix(stage=info.get("stage"), residual=f"{info.get('residual', 0):.1e}")

    t0 = time.perf_counter()
    try:
        traj = generate_trajectory(args.n, args.dphi, args.seed, args.large_fraction,
                                   tol=args.tol, progress=progress, dim=args.dim,
                                   **({} if ellipse_aspect is None
                                      else {"ellipse_aspect": ellipse_aspect}))
    finally:
        bar.close()
    save_packings(args.output, traj.packings)
    rows = [summary_row(p, r.seconds) for p, r in zip(traj.packings, traj.results, strict=True)]
    shape = "" if ellipse_aspect is None else f" ellipses aspect={ellipse_aspect:g}"
    print(f"# {args.output}: N={args.n} dim={args.dim}{shape} seed={args.seed}"
          f" phi_J={traj.phi_J:.8f}"
          f" (bisection {traj.jamming.seconds:.2f} s, {traj.jamming.steps} FIRE steps);"
          f" total {time.perf_counter() - t0:.2f} s")
    print_table(rows, INFO_COLUMNS)
    warn_unconverged(traj.packings, traj.results, args.tol)
    return 0
