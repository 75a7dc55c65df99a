"""``rigidpts nullity``: true and nominal nullity over a sweep of sizes, and R0."""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from rigidpts.cli.common import (
    add_region_args,
    check_region_args,
    check_seed,
    friction_keys,
    load_frame,
    print_json,
    print_table,
    resolve_center,
)
from rigidpts.errors import ParameterError, show
from rigidpts.nullity import METHODS, RECORD_KEYS, NullitySweep, sweep_nullity
from rigidpts.region import integer_sizes

__all__ = ["RECORD_KEYS", "METHOD_HELP", "GENERIC_NOTE", "add_parser", "default_sizes",
           "r0_text", "whole_note", "run"]


METHOD_HELP = ("how to compute rank A(R): auto (default; the exact frontal pass over F_p,"
               " every size in one elimination), exact (integer rank of the stored"
               " configuration), numeric (SVD, reports the singular-value gap), generic (the"
               " nullity of generic positions with the same contacts: pebble game or random"
               " positions mod p; a lower bound of the true nullity for special geometry such"
               " as a crystal)")
GENERIC_NOTE = ("generic: the nullity of generic positions with these contacts, a lower"
                " bound of the true nullity for special geometry (e.g. a crystal);"
                " use auto or exact for this configuration's nullity")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("nullity", help="nullity dn(R) against nominal counting, and R0",
                       description="Build A(R) for squares of side R at a centre and report"
                       " n(R), m(R), n - 2m, the true nullity and R0. A size at or above"
                       " max(L) is the whole periodic system (column 'whole').")
    add_region_args(p, sizes=True, size_words=("events",), centers_random=True,
                    size_help="sizes R (default: every integer from 1 below min(L), then"
                    " max(L)); R >= max(L) is the whole periodic system; or 'events':"
                    " one record per entry size (a grain centre entering the square, where"
                    " A(R) changes), so that R0 is exact, then the whole system")
    p.add_argument("--method", choices=METHODS, default="auto", help=METHOD_HELP)
    p.add_argument("--tol", type=float, metavar="RTOL",
                   help="--method numeric only: relative tolerance of the rank, a singular"
                   " value below RTOL * sigma_1 counts as zero (default max(m, n) * eps,"
                   " LAPACK's); 0 < RTOL < 1")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the --centers-random centres (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def default_sizes(box: np.ndarray) -> list[float]:
    """Every integer size below ``min(L)``, then the whole system ``max(L)``."""
    return integer_sizes(box).tolist()


def _record(r: Any) -> dict[str, Any]:
    """The contract record (exactly :data:`RECORD_KEYS`)."""
    d = r.to_dict()
    return {k: d[k] for k in RECORD_KEYS}


def _whole(sweep: NullitySweep) -> list[bool]:
    """Per record: the size is at or above ``max(L)``, so the region is the whole system."""
    return [r.whole for r in sweep.records]


def _sweep_json(sweep: NullitySweep) -> dict:
    return {"center": list(sweep.center), "R0": sweep.R0, "R0_nominal": sweep.R0_nominal,
            "saturated": sweep.saturated, "saturated_nominal": sweep.saturated_nominal,
            "records": [_record(r) for r in sweep.records],
            "system_size": float(sweep.system_size), "whole": _whole(sweep)}


def r0_text(name: str, value: float, saturated: bool, system_size: float,
            count: str = "dn") -> str:
    """``R0 = 11``, or with the reason when it is not a length scale of a sub-region:
    ``R0 = 33.05 (saturated: no size has dn > 0; the box side)``."""
    text = f"{name} = {value:.4g}"
    if saturated:
        return f"{text} (saturated: no size has {count} > 0; the box side)"
    if value >= system_size:
        return f"{text} (the whole system: no smaller size has {count} > 0)"
    return text


def whole_note(system_size: float, whole: list[bool]) -> str | None:
    """The header line that says which sizes are the whole system, if any is."""
    if not any(whole):
        return None
    return (f"# sizes R >= max(L) = {system_size:.4g} are the whole periodic system"
            " (whole = yes): a larger R measures the same system")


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

    check_region_args(args)
    check_seed("--seed", args.seed)
    if args.tol is not None and (args.method != "numeric" or not 0 < args.tol < 1):
        raise ParameterError(f"--tol is a relative tolerance in (0, 1) for --method numeric"
                             f" only (got --tol {show(args.tol)} with --method {args.method})")
    _warm_up(args.method)
    t0 = time.perf_counter()
    packing = load_frame(args.file, args.frame)
    network = ContactNetwork.from_packing(packing)
    sizes = args.sizes if args.sizes else default_sizes(packing.box)
    if sizes == ["events"]:
        sizes = "events"
        if args.centers_random:
            raise ParameterError("--sizes events gives every centre its own sizes, so the"
                                 " records of random centres cannot be averaged; use"
                                 " --center, or a grid of --sizes with --centers-random")
    if args.centers_random:
        sweeps = sweep_nullity(network, sizes, method=args.method, centers=args.centers_random,
                               seed=args.seed, tol=args.tol)
    else:
        sweeps = [sweep_nullity(network, sizes, resolve_center(args.center, packing.box),
                                args.method, tol=args.tol)]
    seconds = time.perf_counter() - t0
    if not args.centers_random:
        out = {"file": args.file, "dim": packing.dim, "shape": packing.shape,
               "method": args.method, **_sweep_json(sweeps[0]), "seconds": seconds}
    else:
        out = {"file": args.file, "dim": packing.dim, "shape": packing.shape,
               "method": args.method, "center": [list(s.center) for s in sweeps],
               "R0": sweeps.R0, "R0_nominal": sweeps.R0_nominal,
               "saturated": all(s.saturated for s in sweeps), "seconds": seconds,
               "n_saturated": sweeps.n_saturated,
               "saturated_nominal": all(s.saturated_nominal for s in sweeps),
               "R0_se": sweeps.R0_se, "R0_nominal_se": sweeps.R0_nominal_se,
               "records": _average(list(sweeps)),
               "per_center": [_sweep_json(s) for s in sweeps],
               "system_size": float(sweeps[0].system_size), "whole": _whole(sweeps[0])}
    if args.method == "generic":
        out["method_note"] = GENERIC_NOTE
    if args.tol is not None:
        out["tol"] = args.tol
    key_order = ["file", "method", "center", "R0", "R0_nominal", "saturated", "seconds",
                 "records"]
    out = {k: out[k] for k in key_order} | {k: v for k, v in out.items() if k not in key_order}
    out.update(friction_keys(network))
    if args.json:
        print_json(out)
        return 0
    where = (f"{len(sweeps)} random centres (seed {args.seed})" if len(sweeps) > 1
             else f"centre ({sweeps[0].center[0]:.4g}, {sweeps[0].center[1]:.4g})")
    L = out["system_size"]
    print(f"# {args.file}: method {args.method}, {where}, box max(L) = {L:.4g}"
          f"   ({seconds:.3f} s)")
    if args.method == "generic":
        print(f"# {GENERIC_NOTE}")
    note = whole_note(L, out["whole"])
    if note:
        print(note)
    if len(sweeps) == 1:
        print(f"# {r0_text('R0', out['R0'], out['saturated'], L)}")
        nominal = r0_text("R0_nominal", out["R0_nominal"], out["saturated_nominal"], L,
                          f"n - {packing.rows_per_grain}m")
        print(f"# {nominal}")
    else:
        k = len(sweeps)
        n_nom = sum(s.saturated_nominal for s in sweeps)
        print(f"# R0 = {out['R0']:.4g} +- {out['R0_se']:.2g} (mean over {k} centres;"
              f" {out['n_saturated']} saturated at the box side)")
        print(f"# R0_nominal = {out['R0_nominal']:.4g} +- {out['R0_nominal_se']:.2g}"
              f" ({n_nom} of {k} saturated at the box side)")
    rows = [r | {"whole": w} for r, w in zip(out["records"], out["whole"], strict=True)]
    print_table(rows, (*RECORD_KEYS, "whole"))
    return 0
