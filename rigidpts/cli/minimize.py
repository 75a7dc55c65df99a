"""``rigidpts minimize``: relax the packings of a file into force balance at fixed box and
radii (FIRE 2.0 and the Newton polish of :func:`rigidpts.generate.minimize`), for packings
made by other programs or read from float32 data.

Disks, spheres and ellipses (positions and angles) alike. Every frame is relaxed (or the one
``--frame`` names) and written to ``-o`` in the same order; a frame whose residual is
already at or below ``--tol`` is copied unchanged. The text output is one row per frame;
``--json`` prints one object with the keys of :data:`JSON_KEYS` and, per frame,
:data:`FRAME_KEYS`.
"""

from __future__ import annotations

import argparse
import time
import warnings

from rigidpts.cli.common import (
    check_count,
    check_output,
    check_positive,
    print_json,
    print_table,
    warn,
)
from rigidpts.cli.generate import PACKING_SUFFIXES

__all__ = ["FRAME_KEYS", "JSON_KEYS", "add_parser", "run"]

FRAME_KEYS = ("frame", "n", "dim", "shape", "residual_before", "residual_after", "steps",
              "newton_steps", "converged", "status", "energy", "seconds")
"""Keys of each entry of ``frames`` in ``--json``: ``residual_before``/``residual_after``
are the force-balance residual (max net force per grain over the mean contact force, as
``rigidpts info`` prints) of the input and of the written packing; ``steps`` FIRE steps;
``converged`` whether ``residual_after <= tol`` (or nothing overlaps any more); ``status``
the minimiser's (``unchanged`` for a frame copied as it was, already at ``tol``)."""

JSON_KEYS = ("file", "output", "tol", "frames", "seconds")
"""Top-level keys of ``--json``: the input file, the written file, ``--tol``, one entry per
relaxed frame (:data:`FRAME_KEYS`), and the wall time."""

COLUMNS = ("frame", "n", "residual_before", "residual_after", "steps", "converged", "status",
           "seconds")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("minimize", help="relax a packing file into force balance (FIRE)",
                       description="Minimise the harmonic energy of every packing in FILE at"
                       " fixed box and radii (FIRE 2.0, then Newton steps) until its"
                       " force-balance residual is at most --tol, and write the relaxed"
                       " packings to -o. For packings from other programs: rigidpts warns"
                       " (ForceBalanceWarning) when it reads a packing above residual 1e-6.")
    p.add_argument("file", help="a .npz or .gsd packing file (disks, spheres or ellipses)")
    p.add_argument("-o", "--output", required=True, help="output file (.npz or .gsd)")
    p.add_argument("--frame", type=int,
                   help="relax only this frame (0-based; negative counts from the end); the"
                   " output then holds that one packing (default: every frame)")
    p.add_argument("--tol", type=float, default=1e-12,
                   help="force-balance residual target (default 1e-12, as generate)")
    p.add_argument("--max-steps", type=int, default=1_000_000,
                   help="FIRE step budget per packing (default 1000000)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_positive("--tol", args.tol)
    check_count("--max-steps", args.max_steps, what="a step count")
    check_output(args.output, "-o", suffixes=PACKING_SUFFIXES)

    from rigidpts.generate import energy_and_forces, minimize
    from rigidpts.network import ContactNetwork
    from rigidpts.packing.io import (
        ForceBalanceWarning,
        load_packing,
        load_packings,
        save_packings,
    )

    t0 = time.perf_counter()
    with warnings.catch_warnings():  # the residual is the point here: it is printed below
        warnings.simplefilter("ignore", ForceBalanceWarning)
        if args.frame is None:
            packings = load_packings(args.file)
            frames = list(range(len(packings)))
        else:
            packings = [load_packing(args.file, args.frame)]
            frames = [args.frame]
    rows, relaxed = [], []
    for k, p in zip(frames, packings, strict=True):
        before = ContactNetwork.from_packing(p).residual
        row = {"frame": k, "n": p.n, "dim": p.dim, "shape": p.shape, "residual_before": before}
        if before <= args.tol:
            relaxed.append(p)
            row |= {"residual_after": before, "steps": 0, "newton_steps": 0,
                    "converged": True, "status": "unchanged",
                    "energy": energy_and_forces(p)[0],
                    "seconds": 0.0}
        else:
            res = minimize(p, tol=args.tol, max_steps=args.max_steps)
            relaxed.append(res.packing.with_state(
                res.packing.positions, res.packing.angles, residual=res.residual,
                converged=res.converged, fire_steps=res.steps))
            row |= {"residual_after": res.residual, "steps": res.steps,
                    "newton_steps": res.newton_steps, "converged": res.converged,
                    "status": res.status, "energy": res.energy, "seconds": res.seconds}
        rows.append(row)
    save_packings(args.output, relaxed)
    seconds = time.perf_counter() - t0
    if args.json:
        print_json({"file": args.file, "output": args.output, "tol": args.tol,
                    "frames": [{key: r[key] for key in FRAME_KEYS} for r in rows],
                    "seconds": seconds})
    else:
        print(f"# {args.file} -> {args.output}: {len(rows)} packing(s) relaxed at fixed box"
              f" and radii to tol {args.tol:g}; total {seconds:.2f} s")
        print_table(rows, COLUMNS)
    for r in rows:
        if not r["converged"]:
            warn(f"frame {r['frame']} did not reach tol {args.tol:.2g}: residual"
                 f" {r['residual_after']:.2g} after {r['steps']} FIRE steps ({r['status']});"
                 " written as it stands")
    return 0
