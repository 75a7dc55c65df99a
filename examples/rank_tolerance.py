"""How the numeric rank tolerance moves R0 and nu, on the packings of a study store.

For every packing of one N (box centre only), R0 on the integer grid is found by bisection
over the sizes (dn(R) never decreases below the whole system), once with the exact rank
and once per numeric tolerance (a singular value below ``tol * sigma_1`` counts as zero;
``default`` is LAPACK's ``max(m, n) eps``; one SVD per size serves every tolerance, so the
``seconds`` of the first tolerance include the SVDs). It prints, per tolerance, how many sweeps have
an R0 different from the exact one, and nu fitted under the baseline choices with
``r0 = "grid"`` and the box centre only (compare the "box centre only" and "R0 the first
integer size" rows of the systematics table).

    python examples/rank_tolerance.py out/paper --n 900 --tols default 1e-9 1e-6 \\
        --json docs/reproduction/rank_tolerance.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

from rigidpts.network import ContactNetwork
from rigidpts.nullity import nullity
from rigidpts.region import grid_sizes
from rigidpts.scaling.choices import Choices, r0_exponent
from rigidpts.study.runner import load_study
from rigidpts.study.store import load_trajectory, read_frame
from rigidpts.study.tasks import packing_tasks
from rigidpts.system import build_system


def grid_r0(net: ContactNetwork, method: str, tol: float | None,
            cache: dict | None = None) -> tuple[float, bool, int]:
    """(R0 on the integer grid, set by the system size, rank evaluations).

    ``method`` is ``"exact"`` or ``"numeric"`` (singular values below ``tol * sigma_1``
    count as zero; ``tol = None``: ``max(m, n) eps``). The numeric singular values of each
    size are kept in ``cache`` so that several tolerances share one SVD per size.
    """
    from scipy.linalg import svdvals

    box = net.packing.box
    sizes = grid_sizes(box)[:-1]  # below the whole system
    center = box / 2
    cache = {} if cache is None else cache
    calls = 0

    def dn(k: int) -> tuple[int, bool]:
        nonlocal calls
        calls += 1
        key = (method, k)
        if key not in cache:
            system = build_system(net, float(sizes[k]), center)
            if method == "exact":
                rec = nullity(system, "exact")
                cache[key] = (rec.nullity, None, rec.wraps)
            else:
                a = system.A.toarray() if hasattr(system.A, "toarray") else system.A
                sv = svdvals(a) if a.size else np.zeros(0)
                cache[key] = (a.shape, sv, system.wraps)
        entry = cache[key]
        if method == "exact":
            return entry[0], entry[2]
        (m, n), sv, wraps = entry
        if not len(sv) or sv[0] == 0:
            return n, wraps
        cut = sv[0] * (max(m, n) * np.finfo(float).eps if tol is None else tol)
        return n - int(np.sum(sv > cut)), wraps

    lo, hi = -1, len(sizes)  # dn(sizes[lo]) = 0 (or none), dn(sizes[hi]) > 0 (or none)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if dn(mid)[0] > 0:
            hi = mid
        else:
            lo = mid
    if hi == len(sizes):
        return float(box.max()), True, calls
    return float(sizes[hi]), bool(dn(hi)[1]), calls


def _trajectory_rows(store: str, fmt: str, dphis: tuple, n: int, tols: dict,
                     task: tuple[str, int]) -> tuple[list[dict], dict[str, float]]:
    """R0 of every state of one trajectory under the exact rank and each tolerance."""
    task_id, seed = task
    rows, seconds = [], {"exact": 0.0} | dict.fromkeys(tols, 0.0)
    for frame, packing in enumerate(load_trajectory(store, task_id, fmt)):
        net = ContactNetwork.from_packing(packing)
        if not net.n_contacts:
            continue
        row = {"n": n, "seed": seed, "dphi": dphis[frame], "pressure": net.pressure}
        cache: dict = {}
        for name, method, tol in [("exact", "exact", None)] + \
                [(k, "numeric", v) for k, v in tols.items()]:
            t0 = time.perf_counter()
            r0, at, _ = grid_r0(net, method, tol, cache)
            seconds[name] += time.perf_counter() - t0
            row[f"R0_{name}"], row[f"at_{name}"] = r0, float(at)
        rows.append(row)
    return rows, seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("store", type=Path)
    ap.add_argument("--n", type=int, default=900)
    ap.add_argument("--protocol", default=None, help="default: the study's first")
    ap.add_argument("--tols", nargs="+", default=["default", "1e-9", "1e-6"])
    ap.add_argument("--seeds", type=int, default=None, help="the first K seeds only")
    ap.add_argument("--boot", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2, help="processes (one trajectory each)")
    ap.add_argument("--json", type=Path, help="write the result here")
    args = ap.parse_args()

    spec = load_study(args.store)
    protocol = args.protocol or spec.protocol
    tasks = [t for t in packing_tasks(spec) if t.inputs["n"] == args.n
             and t.inputs["protocol"] == protocol]
    tasks = tasks[:args.seeds] if args.seeds else tasks
    done = set(read_frame(args.store, "packing")["packing_id"])
    tasks = [t for t in tasks if t.id in done]
    tols = {t: (None if t == "default" else float(t)) for t in args.tols}
    from concurrent.futures import ProcessPoolExecutor
    from functools import partial

    job = partial(_trajectory_rows, str(args.store), spec.format, spec.dphi, args.n, tols)
    rows, seconds = [], {"exact": 0.0} | dict.fromkeys(tols, 0.0)
    with ProcessPoolExecutor(args.workers) as pool:
        for part, secs in pool.map(job, [(t.id, t.inputs["seed"]) for t in tasks]):
            rows += part
            for k, v in secs.items():
                seconds[k] += v
    df = pd.DataFrame(rows)
    # cross-check: the exact bisection against the store's own full sweeps at the centre
    from rigidpts.scaling.data import load_tables, sweep_lengths

    _, tables = load_tables(args.store, protocol)
    null = tables["nullity"]
    lengths = sweep_lengths(null[(null["n"] == args.n) & (null["center_index"] == 0)])
    both = df.merge(lengths[["seed", "dphi", "R0_grid"]], on=["seed", "dphi"])
    agree = int(np.sum(both["R0_exact"] == both["R0_grid"]))
    out = {"store": str(args.store), "n": args.n, "protocol": protocol,
           "packings": len(tasks), "states": len(df), "seconds": seconds,
           "exact_agrees_with_store": [agree, len(both)], "rows": []}
    for name in ["exact", *tols]:
        avg = df.rename(columns={f"R0_{name}": "R0_grid", f"at_{name}": "at_system_grid"})
        fit, _ = r0_exponent(avg, args.n, Choices(r0="grid"), n_boot=args.boot)
        differ = int(np.sum(df[f"R0_{name}"] != df["R0_exact"]))
        lower = int(np.sum(df[f"R0_{name}"] < df["R0_exact"]))
        out["rows"].append({"rank": name, "nu": fit.value, "ci_low": fit.ci[0],
                            "ci_high": fit.ci[1], "n_points": fit.n_points,
                            "states_differing": differ, "states_lower": lower,
                            "seconds": seconds[name]})
    print(f"N = {args.n}, {protocol}, {len(tasks)} packings, {len(df)} states, box centre;"
          f" exact bisection = the store's sweeps in {agree}/{len(both)} states")
    print(f"{'rank':<9} {'nu':>6}  95% CI          R0 differs (lower)  seconds")
    for r in out["rows"]:
        print(f"{r['rank']:<9} {r['nu']:6.3f}  [{r['ci_low']:.3f}, {r['ci_high']:.3f}]  "
              f"{r['states_differing']:>6} ({r['states_lower']})  {r['seconds']:9.1f}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
