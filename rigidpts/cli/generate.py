"""``rigidpts generate``: jammed packings at several dphi from one quench.

``--dim 3`` makes sphere packings (the 3D mixture: half large, diameter ratio 1.4) through
the same generator; the file then holds (N, 3) positions and a 3-vector box.
``--shape ellipse --grain-aspect A`` makes 2D ellipse packings (semi-major over semi-minor
axis ``A >= 1``, semi-minor axes of the disk mixture), minimised over positions and angles.
``--box-aspect X`` makes the box ``X`` times as long in x as in y (default 1). ``--aspect``
is the older name of ``--grain-aspect`` and works the same; both with different values is a
``ParameterError``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from rigidpts.cli.common import (
    INFO_COLUMNS,
    check_dphi,
    check_output,
    check_positive,
    check_seed,
    fraction,
    print_table,
    summary_row,
    warn,
)
from rigidpts.errors import ParameterError, renamed

__all__ = ["PACKING_SUFFIXES", "add_parser", "run", "trial_text", "warn_unconverged"]

PACKING_SUFFIXES = (".npz", ".gsd")
"""The packing file formats (:func:`rigidpts.packing.io.file_format`)."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("generate", help="generate jammed packings (phi_J bisection + FIRE)",
                       description="Find phi_J for one random initial state, then minimise at"
                       " phi_J + dphi for each dphi (decompressing from the largest). A state"
                       " whose force-balance residual stays above --tol is kept and reported"
                       " with a warning (converged = no).")
    p.add_argument("--n", type=int, default=900,
                   help="number of grains (default 900); at least the smallest number whose"
                   " periodic box fits the mixture at the densest state (quench density +"
                   " max dphi): 8 disks, 19 spheres, 12 ellipses of aspect 1.5 for the"
                   " default mixtures and dphi <= 0.1 (a smaller N is refused with the"
                   " minimum)")
    p.add_argument("--dim", type=int, choices=(2, 3), default=2,
                   help="space dimension: 2 (disks, default) or 3 (spheres in a periodic box)")
    p.add_argument("--shape", choices=("disk", "sphere", "ellipse"), default=None,
                   help="grain shape: disk (the --dim 2 default), sphere (--dim 3) or ellipse"
                   " (2D, with --grain-aspect)")
    p.add_argument("--grain-aspect", type=float, default=None, metavar="A",
                   help="ellipse aspect ratio, semi-major over semi-minor axis, >= 1 (needs"
                   " --shape ellipse)")
    p.add_argument("--aspect", type=float, default=None, metavar="A",
                   help="alias of --grain-aspect (its earlier name)")
    p.add_argument("--box-aspect", type=float, default=None, metavar="X",
                   help="the box's Lx / Ly, > 0 (default 1; in 3D Lz = Ly)")
    p.add_argument("--dphi", type=float, nargs="+", default=None,
                   help="distances to jamming, each in (0, 0.3], for ellipses (0, 1]"
                   " (default 0.01)")
    p.add_argument("--friction", type=float, default=None, metavar="MU",
                   help="frictional disks with Coulomb friction MU >= 0, from LAMMPS (needs"
                   " pip install 'rigidpts[lammps]' and --pressure; docs/friction.md)")
    p.add_argument("--pressure", type=float, nargs="+", default=None, metavar="P",
                   help="with --friction: target pressures P > 0 in units of the normal"
                   " stiffness, one packing each from the same start")
    p.add_argument("--seed", type=int, default=1,
                   help="random seed of the initial state, >= 0 (default 1)")
    p.add_argument("--large-fraction", type=fraction, default=None,
                   help="fraction of large grains, e.g. 1/3 or 0.5 (default 1/3 in 2D, 1/2 in"
                   " 3D)")
    p.add_argument("--tol", type=float, default=1e-12,
                   help="force-balance residual target (default 1e-12)")
    p.add_argument("--search", choices=("auto", "bisection", "secant"), default="auto",
                   help="phi_J search: bisection (halves the bracket), secant (aims at the"
                   " phi_J estimated from the pressure of the jammed trials; its bracket is"
                   " 1e-3 x the smallest dphi, at least 1e-7) or auto (default: bisection up"
                   " to N = 4096, secant above); the header names the one that ran")
    p.add_argument("-o", "--output", required=True, help="output file (.npz or .gsd)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar (it shows the states done and, during the phi_J"
                   " search, each trial's bracket [phi_lo, phi_hi] and the FIRE steps so far)")
    p.set_defaults(func=run)


def trial_text(info: dict) -> str:
    """The progress postfix of one phi_J search trial: stage, bracket, trials, FIRE steps.

    Examples
    --------
    >>> trial_text({"stage": "bisection", "phi": 0.8425, "jammed": False, "phi_lo": 0.8425,
    ...             "phi_hi": 0.845, "width": 0.0025, "trials": 7, "steps": 41230,
    ...             "seconds": 12.3})
    'bisection phi in [0.842500, 0.845000] (width 2.5e-03), 7 trials, 41230 FIRE steps, 12 s'
    >>> trial_text({"stage": "quench", "phi": 0.9, "jammed": True, "phi_lo": None,
    ...             "phi_hi": 0.9, "width": None, "trials": 0, "steps": 9000, "seconds": 3.0})
    'quench at phi 0.900000: jammed, 0 trials, 9000 FIRE steps, 3 s'
    """
    if info["phi_lo"] is None:
        where = f"at phi {info['phi']:.6f}: {'jammed' if info['jammed'] else 'unjammed'}"
    else:
        where = (f"phi in [{info['phi_lo']:.6f}, {info['phi_hi']:.6f}]"
                 f" (width {info['width']:.1e})")
    return (f"{info['stage']} {where}, {info['trials']} trials, {info['steps']} FIRE steps,"
            f" {info['seconds']:.0f} s")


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


def _grain_aspect(args: argparse.Namespace) -> float | None:
    """The ellipse aspect ratio asked for (None for round grains), or ParameterError.

    Messages name the flag as typed: ``--grain-aspect`` or its alias ``--aspect``."""
    flag = "--aspect" if args.grain_aspect is None and args.aspect is not None \
        else "--grain-aspect"
    aspect = renamed("--grain-aspect", args.grain_aspect, "--aspect", args.aspect)
    shape = args.shape or ("disk" if args.dim == 2 else "sphere")
    if shape == "ellipse":
        if args.dim != 2:
            raise ParameterError("--shape ellipse is two-dimensional: use it with --dim 2")
        if aspect is None:
            raise ParameterError("--shape ellipse needs --grain-aspect A (or its alias --aspect"
                                 " A; semi-major over semi-minor axis, >= 1)")
        if not (math.isfinite(aspect) and aspect >= 1.0):
            raise ParameterError(f"{flag} must be a finite number >= 1, got {aspect!r}")
        return float(aspect)
    if (shape == "disk") != (args.dim == 2):
        raise ParameterError(f"--shape {shape} does not go with --dim {args.dim}: disks are"
                             " 2D, spheres 3D")
    if aspect is not None:
        raise ParameterError(f"{flag} is the ellipse aspect ratio: it needs --shape ellipse")
    return None


def _box_aspect(args: argparse.Namespace) -> float:
    """``--box-aspect`` (default 1), or ParameterError unless it is finite and > 0."""
    if args.box_aspect is None:
        return 1.0
    check_positive("--box-aspect", args.box_aspect)
    return float(args.box_aspect)


def _check_n(args: argparse.Namespace, grain_aspect: float | None, box_aspect: float) -> None:
    """``--n`` at least the generator's minimum for this mixture and dphi, else a
    ParameterError naming ``--n`` and the minimum (before any work)."""
    from rigidpts.errors import InvalidPackingError
    from rigidpts.generate.jamming import check_grain_count

    lf = args.large_fraction
    if lf is not None and not (math.isfinite(lf) and 0.0 <= lf <= 1.0):
        raise ParameterError(f"--large-fraction must lie in [0, 1], got {lf:g}")
    try:
        check_grain_count(args.n, max(args.dphi), lf, box_aspect=box_aspect, dim=args.dim,
                          grain_aspect=grain_aspect)
    except InvalidPackingError as exc:
        raise ParameterError(f"--n {args.n}: {exc}") from None


def run_frictional(args: argparse.Namespace) -> int:
    """``--friction MU --pressure P...``: frictional disks from LAMMPS, one per pressure."""
    from rigidpts.generate.lammps import generate_frictional
    from rigidpts.packing.io import save_packings

    if args.pressure is None:
        raise ParameterError("--friction needs --pressure P (target pressures, > 0)")
    for flag, value in (("--dphi", args.dphi), ("--grain-aspect", args.grain_aspect),
                        ("--aspect", args.aspect), ("--box-aspect", args.box_aspect)):
        if value is not None:
            raise ParameterError(f"{flag} does not go with --friction (frictional disks are"
                                 " compressed to a pressure, in a square box)")
    if args.dim != 2 or args.shape not in (None, "disk"):
        raise ParameterError("--friction makes 2D disks: use it with --dim 2")
    if not (math.isfinite(args.friction) and args.friction >= 0):
        raise ParameterError(f"--friction must be a finite number >= 0, got {args.friction!r}")
    for P in args.pressure:
        check_positive("--pressure", P)
    check_seed("--seed", args.seed)
    if args.n < 8:
        raise ParameterError(f"--n {args.n}: frictional packings need at least 8 disks")
    check_output(args.output, "-o", suffixes=PACKING_SUFFIXES)
    packings = []
    t0 = time.perf_counter()
    for P in args.pressure:
        packings.append(generate_frictional(args.n, args.friction, P, seed=args.seed,
                                            large_fraction=args.large_fraction))
    save_packings(args.output, packings)
    print(f"# {args.output}: N={args.n} frictional disks mu={args.friction:g} seed={args.seed}"
          f" from LAMMPS; total {time.perf_counter() - t0:.2f} s")
    rows = [summary_row(p) for p in packings]
    for row, p in zip(rows, packings, strict=True):
        row["P_target"] = p.metadata["pressure_target"]
        row["polish"] = p.metadata["polish"]
    print_table(rows, (*INFO_COLUMNS, "n_sliding", "P_target", "polish"))
    return 0


def run(args: argparse.Namespace) -> int:
    if args.friction is not None:
        return run_frictional(args)
    if args.pressure is not None:
        raise ParameterError("--pressure sets the target of frictional packings: it needs"
                             " --friction MU")
    if args.dphi is None:
        args.dphi = [0.01]
    grain_aspect = _grain_aspect(args)
    box_aspect = _box_aspect(args)
    check_seed("--seed", args.seed)
    check_dphi("--dphi", args.dphi, grain_aspect)
    _check_n(args, grain_aspect, box_aspect)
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

    def on_trial(info: dict) -> None:  # inside the phi_J search: one postfix per trial
        bar.set_postfix_str(trial_text(info))

    from rigidpts.generate.jamming import default_jamming_tol, resolve_search

    search = resolve_search(args.search, args.n)
    bar.set_postfix_str(f"quench: minimising the random start of N={args.n} (then the phi_J"
                        f" {search} search)")
    t0 = time.perf_counter()
    try:
        traj = generate_trajectory(args.n, args.dphi, args.seed, args.large_fraction,
                                   tol=args.tol, progress=progress, on_trial=on_trial,
                                   dim=args.dim, grain_aspect=grain_aspect,
                                   box_aspect=box_aspect, search=search)
    finally:
        bar.close()
    save_packings(args.output, traj.packings)
    rows = [summary_row(p, r.seconds) for p, r in zip(traj.packings, traj.results, strict=True)]
    shape = "" if grain_aspect is None else f" ellipses grain_aspect={grain_aspect:g}"
    if box_aspect != 1.0:
        shape += f" box_aspect={box_aspect:g}"
    print(f"# {args.output}: N={args.n} dim={args.dim}{shape} seed={args.seed}"
          f" phi_J={traj.phi_J:.8f}"
          f" (search={search}, bracket {default_jamming_tol(search, args.n, args.dphi):.0e},"
          f" {traj.jamming.bisections} trials, {traj.jamming.seconds:.2f} s,"
          f" {traj.jamming.steps} FIRE steps);"
          f" total {time.perf_counter() - t0:.2f} s")
    print_table(rows, INFO_COLUMNS)
    warn_unconverged(traj.packings, traj.results, args.tol)
    return 0
