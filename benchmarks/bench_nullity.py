"""Nullity sweeps: every integer size from 2 to L at one centre, each method vs naive SVD.

For generated packings (N = 300, 900, 3600 at dphi = 0.01 and 0.001) this times a full sweep
with each method (auto, numeric, exact, generic). It also times the naive baseline, a dense
``numpy.linalg.svd`` of every A(R) built from scratch, and checks that all nullities agree.
Where a method or the baseline would take too long (large N), it is timed on a spread of
sizes and extrapolated by the sizes' column counts cubed; the table says which.

    python benchmarks/bench_nullity.py [--sizes 300 900 3600] [--budget 120]

Writes benchmarks/results/bench_nullity.json. ``--events`` instead times the events sweep
(every entry size, exact R0) against the integer sweep, best of ``--repeat`` calls at
``--centers`` random centres, and writes benchmarks/results/bench_nullity_events.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

# one BLAS thread: the comparisons are per core, and threaded SVD on 2 loaded cores is erratic
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from _packings import benchmark_packings  # noqa: E402

from rigidpts.network import ContactNetwork  # noqa: E402
from rigidpts.nullity import METHODS, nullity, sweep_nullity  # noqa: E402
from rigidpts.system import build_system  # noqa: E402

OUT = Path(__file__).parent / "results" / "bench_nullity.json"


def naive_nullity(net: ContactNetwork, size: float, center) -> int:
    """Dense SVD from scratch with numpy's default matrix_rank tolerance."""
    A = build_system(net, size, center, check=False).A.toarray()
    if A.size == 0:
        return A.shape[1]
    s = np.linalg.svd(A, compute_uv=False)
    tol = s.max() * max(A.shape) * np.finfo(float).eps
    return A.shape[1] - int(np.sum(s > tol))


def timed_subset(fn, sizes: list[float], n_cols: np.ndarray, budget: float):
    """Run fn(size) on every size if it fits the budget, else on a spread and extrapolate.

    Cost model for extrapolation: seconds ~ a * n^3 (dense factorisation), fitted to the
    timed sizes. Returns (results per size or None, measured seconds, estimated total,
    measured-all flag).
    """
    order = np.argsort(n_cols)
    results: dict[int, int] = {}
    measured, spent = [], 0.0
    # time from small to large; stop when the next one would overrun the budget
    for k in order:
        t = time.perf_counter()
        results[k] = fn(sizes[k])
        dt = time.perf_counter() - t
        spent += dt
        measured.append((n_cols[k], dt))
        if spent > budget:
            break
    if len(results) == len(sizes):
        return results, spent, spent, True
    big = [(n, dt) for n, dt in measured if n > 0.3 * max(n_cols)] or measured[-3:]
    a = np.median([dt / max(n, 1) ** 3 for n, dt in big])
    missing = [k for k in range(len(sizes)) if k not in results]
    estimate = spent + float(sum(a * max(n_cols[k], 1) ** 3 for k in missing))
    return results, spent, estimate, False


def bench_one(n: int, dphi: float, packing, budget: float) -> dict:
    net = ContactNetwork.from_packing(packing)
    L = float(packing.box.max())
    sizes = [float(s) for s in range(2, int(np.floor(L)) + 1)]
    if sizes[-1] < L:
        sizes.append(L)
    center = packing.box / 2
    sweep_nullity(net, [2.0, 3.0], center, "auto")  # compile numba kernels outside timing
    t = time.perf_counter()
    auto = sweep_nullity(net, sizes, center, "auto")
    t_auto = time.perf_counter() - t
    ref = auto.nullities
    n_cols = np.array([r.n_contacts for r in auto.records])
    row = {"n": n, "dphi": dphi, "L": L, "n_sizes": len(sizes), "R0": auto.R0,
           "R0_nominal": auto.R0_nominal, "auto_seconds": t_auto, "methods": {}}
    for method in METHODS:
        if method == "auto":
            continue

        def one(size, method=method):
            return nullity(build_system(net, size, center, check=False), method).nullity

        res, spent, est, complete = timed_subset(one, sizes, n_cols, budget)
        agree = all(res[k] == ref[k] for k in res)
        row["methods"][method] = {"seconds": est, "measured_seconds": spent,
                                  "sizes_measured": len(res), "extrapolated": not complete,
                                  "agree_with_auto": agree}
    res, spent, est, complete = timed_subset(lambda s: naive_nullity(net, s, center), sizes,
                                             n_cols, budget)
    row["naive_svd"] = {"seconds": est, "measured_seconds": spent, "sizes_measured": len(res),
                        "extrapolated": not complete,
                        "agree_with_auto": all(res[k] == ref[k] for k in res)}
    row["speedup_auto_vs_naive"] = est / t_auto
    return row


def bench_events(n: int, dphi: float, packing, repeat: int, centers: int) -> dict:
    """The events sweep (every entry size: exact R0) against the integer sweep, both with
    ``method="auto"``, best of ``repeat`` calls, at ``centers`` seeded random centres."""
    net = ContactNetwork.from_packing(packing)
    sweep_nullity(net, "events"), sweep_nullity(net)  # warm-up: kernels, exact separations
    rows = []
    for center in np.random.default_rng(0).uniform(0, 1, (centers, 2)) * packing.box:
        best = {}
        for sizes in ("all", "events"):
            best[sizes] = float("inf")
            for _ in range(repeat):
                t = time.perf_counter()
                sweep = sweep_nullity(net, sizes, center)
                best[sizes] = min(best[sizes], time.perf_counter() - t)
            best[sizes + "_records"] = len(sweep.records)
            best[sizes + "_R0"] = sweep.R0
        best["ratio"] = best["events"] / best["all"]
        rows.append(best)
    return {"n": n, "dphi": dphi, "centers": rows,
            "max_ratio": max(r["ratio"] for r in rows),
            "median_ratio": float(np.median([r["ratio"] for r in rows]))}


def main_events(args) -> None:
    out = []
    print(f"{'N':>5} {'dphi':>6} {'records all/events':>19} {'all s':>8} {'events s':>8}"
          f" {'ratio':>6} {'R0 grid':>8} {'R0 exact':>9}")
    for n in args.sizes:
        packings = benchmark_packings(n)
        for dphi in args.dphi:
            row = bench_events(n, dphi, packings[dphi], args.repeat, args.centers)
            out.append(row)
            for c in row["centers"]:
                print(f"{n:>5} {dphi:>6} {c['all_records']:>8} / {c['events_records']:<8}"
                      f" {c['all']:8.4f} {c['events']:8.4f} {c['ratio']:6.2f}"
                      f" {c['all_R0']:8.4g} {c['events_R0']:9.6g}")
    print(f"events / integer sweep: max {max(r['max_ratio'] for r in out):.2f} (target <= 3)")
    path = OUT.with_name("bench_nullity_events.json")
    path.write_text(json.dumps({"machine": platform.platform(), "repeat": args.repeat,
                                "rows": out}, indent=1))
    print(f"wrote {path}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[300, 900, 3600])
    ap.add_argument("--dphi", type=float, nargs="+", default=[0.01, 0.001])
    ap.add_argument("--budget", type=float, default=120.0,
                    help="seconds per method and packing before extrapolating")
    ap.add_argument("--events", action="store_true",
                    help="only: events sweep against integer sweep (bench_nullity_events.json)")
    ap.add_argument("--repeat", type=int, default=5, help="--events: best of this many")
    ap.add_argument("--centers", type=int, default=3, help="--events: random centres")
    args = ap.parse_args(argv)
    if args.events:
        main_events(args)
        return
    rows = []
    for n in args.sizes:
        packings = benchmark_packings(n)
        for dphi in args.dphi:
            rows.append(bench_one(n, dphi, packings[dphi], args.budget))
            print(json.dumps(rows[-1]), file=sys.stderr)
    head = f"{'N':>5} {'dphi':>6} {'sizes':>5} {'R0':>6} {'R0nom':>6} {'auto s':>8}" + "".join(
        f" {m + ' s':>12}" for m in ("numeric", "exact", "generic", "naive_svd")) + \
        f" {'naive/auto':>10} {'agree':>5}"
    print(head)
    for r in rows:
        cells = []
        for m in ("numeric", "exact", "generic"):
            d = r["methods"][m]
            cells.append(f"{d['seconds']:11.3g}{'*' if d['extrapolated'] else ' '}")
        nv = r["naive_svd"]
        cells.append(f"{nv['seconds']:11.3g}{'*' if nv['extrapolated'] else ' '}")
        agree = all(d["agree_with_auto"] for d in r["methods"].values()) and nv["agree_with_auto"]
        print(f"{r['n']:>5} {r['dphi']:>6} {r['n_sizes']:>5} {r['R0']:>6.4g}"
              f" {r['R0_nominal']:>6.4g} {r['auto_seconds']:>8.3f} " + " ".join(cells) +
              f" {r['speedup_auto_vs_naive']:>10.0f} {str(agree):>5}")
    print("* extrapolated from the sizes measured within the budget (cost ~ n_contacts^3)")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"machine": platform.platform(), "processor": platform.processor(),
                               "python": platform.python_version(), "rows": rows}, indent=1))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
