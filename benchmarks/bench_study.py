"""Study tasks: what one task costs (seconds, peak memory) and pool vs one-process throughput.

Per-task table, for N = 300, 900, 3600 (dphi = 0.01 and 0.001): the four task kinds of a
study, each run as the study runs it (``rigidpts.study.tasks.execute``) in a fresh spawned
process, so that the peak resident memory is the task's own (a bare worker with rigidpts
imported is reported as ``baseline``). A measurement task shorter than 20 s runs twice:
``seconds`` is the second (warm) run, ``cold`` the first, which also loads numba's cached
machine code (paid once per worker):

- ``packing``: one trajectory through the paper's 18 dphis (N = 3600: too slow to redo
  here; the cached ``benchmark_packings`` are used and the generation time is read from
  ``bench_generate.json`` when it has N = 3600, else left blank);
- ``nullity``: one sweep of every integer size at the box centre;
- ``terms``: the correction terms of the same sweep;
- ``correlation``: the sampler runs of one centre at the sizes ``R0 .. R0 + 4`` (regions that
  do not wrap), each to SE(C) = 0.002 or 5 s.

Throughput: a small study (N = 120 and 300, 4 seeds, 6 dphi, 2 centres; nullity and terms)
run end to end, store writes included, with ``--workers 1`` (in-process) and with the
process pool (``--workers 2``), in tasks per second.

    python benchmarks/bench_study.py [--sizes 300 900 3600] [--skip-throughput]

Writes benchmarks/results/bench_study.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _packings import benchmark_packings  # noqa: E402

OUT = Path(__file__).parent / "results" / "bench_study.json"
WARM_REPEAT = 20.0  # seconds: a task faster than this is timed again, warm
PAPER_DPHIS = [0.001, 0.002, 0.003, 0.004, 0.005, 0.006, 0.007, 0.008, 0.01, 0.02, 0.03,
               0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.1]
THROUGHPUT_STUDY = """\
name = "throughput"
[packings]
n = [120, 300]
seeds = 4
dphi = [0.002, 0.005, 0.01, 0.02, 0.05, 0.1]
[boundaries]
centers = 2
[measure.nullity]
[measure.terms]
"""


def _rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


def _baseline() -> dict:
    import rigidpts.study.tasks  # noqa: F401  (what a worker imports before its first task)

    return {"rss_mb": _rss_mb()}


def _child(kind: str, n: int, dphi: float, sizes, params: dict) -> dict:
    """One task in this (fresh) process: seconds and peak RSS."""
    import numpy as np

    from rigidpts.study.measurements import MEASUREMENTS
    from rigidpts.study.tasks import Task, execute, task_id

    if kind == "packing":
        inputs = {"kind": "packing", "schema": 1, "n": n, "seed": 1,
                  "large_fraction": 1 / 3, "size_ratio": 1.4, "dphis": PAPER_DPHIS,
                  "tol": 1e-12, "jamming_tol": 1e-7, "protocol": "compress", "format": "npz"}
        task = Task(task_id(inputs), "packing", inputs)
        t0 = time.perf_counter()
        res = execute(task)
        return {"seconds": time.perf_counter() - t0, "rss_mb": _rss_mb(),
                "rows": len(res.rows)}
    packing = benchmark_packings(n)[dphi]
    inputs = {"kind": "measure", "measurement": kind, "schema": MEASUREMENTS[kind].schema,
              "packing": "bench", "n": n, "seed": 1, "large_fraction": 1 / 3, "dphi": dphi,
              "frame": 0, "center_index": 0, "center": [0.5, 0.5], "sizes": sizes,
              "params": params}
    task = Task(task_id(inputs), kind, inputs, "bench")
    t0 = time.perf_counter()
    res = execute(task, packing)  # the first task of a worker also loads numba's cached code
    cold = warm = time.perf_counter() - t0
    if cold < WARM_REPEAT:
        t0 = time.perf_counter()
        res = execute(task, packing)
        warm = time.perf_counter() - t0
    out = {"seconds": warm, "cold_seconds": cold, "rss_mb": _rss_mb(), "rows": len(res.rows)}
    if kind == "correlation":
        out["regions"] = [{"size": r["size"], "nullity": r["nullity"], "C": r["C"],
                           "C_se": r["C_se"], "seconds": r["seconds"],
                           "converged": r["converged"]} for r in res.rows]
        out["max_region_seconds"] = float(np.nanmax([r["seconds"] for r in res.rows]))
    return out


def in_fresh_process(fn, *args) -> dict:
    with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:
        return pool.submit(fn, *args).result()


def r0_of(n: int, dphi: float) -> float:
    from rigidpts.network import ContactNetwork
    from rigidpts.nullity import sweep_nullity
    from rigidpts.study.tasks import resolve_sizes

    p = benchmark_packings(n)[dphi]
    net = ContactNetwork.from_packing(p)
    return sweep_nullity(net, resolve_sizes("all", p.box), p.box / 2).R0


def per_task(sizes: list[int]) -> list[dict]:
    gen_json = Path(__file__).parent / "results" / "bench_generate.json"
    gen = {}
    if gen_json.exists():
        gen = {r["n"]: r for r in json.loads(gen_json.read_text()).get("results", [])}
    rows = []
    for n in sizes:
        for dphi in (0.01, 0.001):
            benchmark_packings(n)  # generate and cache outside the timed children
            r0 = r0_of(n, dphi)
            box = benchmark_packings(n)[dphi].box
            corr_sizes = [float(s) for s in range(int(r0), int(r0) + 5) if s < box.min() - 2]
            cases = [("nullity", "all", {"method": "auto"}),
                     ("terms", "all", {"check": True}),
                     ("correlation", corr_sizes or [float(r0)],
                      {"method": "chr", "seconds": 5.0, "target_se": 0.002, "steps": None,
                       "chains": 4, "step": 0.05})]
            if dphi == 0.01:  # one trajectory covers both dphis
                if n <= 900:
                    cases.insert(0, ("packing", None, {}))
                else:
                    g = gen.get(n)
                    rows.append({"n": n, "dphi": None, "task": "packing",
                                 "seconds": g["total_wall_seconds"] if g else None,
                                 "rss_mb": g["peak_rss_mb"] if g else None,
                                 "note": "from bench_generate.json (7 dphis)" if g else
                                 "not timed (minutes); cached packings used"})
            for kind, sz, params in cases:
                res = in_fresh_process(_child, kind, n, dphi, sz, params)
                res |= {"n": n, "dphi": None if kind == "packing" else dphi, "task": kind,
                        "R0": r0}
                if kind == "packing":
                    res["note"] = "18 dphis (paper list)"
                rows.append(res)
                print(f"  N={n} dphi={dphi} {kind}: {res['seconds']:.2f} s, "
                      f"{res['rss_mb']:.0f} MB", flush=True)
    return rows


def throughput() -> dict:
    from rigidpts.study import run_study

    out = {}
    with tempfile.TemporaryDirectory() as d:
        study = Path(d) / "t.toml"
        study.write_text(THROUGHPUT_STUDY)
        # each run does the whole study (generation included): the same mix of tasks
        for label, workers in (("one process", 1), ("process pool (2)", 2)):
            store = Path(d) / f"s{workers}"
            t0 = time.perf_counter()
            s = run_study(study, store, workers=workers, progress=False)
            wall = time.perf_counter() - t0
            out[label] = {"tasks": s.tasks_run, "seconds": wall,
                          "tasks_per_second": s.tasks_run / wall,
                          "task_seconds": s.task_seconds}
            print(f"  {label}: {s.tasks_run} tasks in {wall:.1f} s "
                  f"({s.tasks_run / wall:.1f} tasks/s)", flush=True)
    one, pool = out["one process"], out["process pool (2)"]
    out["speedup"] = pool["tasks_per_second"] / one["tasks_per_second"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[300, 900, 3600])
    ap.add_argument("--skip-throughput", action="store_true")
    args = ap.parse_args()
    base = in_fresh_process(_baseline)
    print(f"baseline worker (rigidpts.study imported): {base['rss_mb']:.0f} MB")
    rows = per_task(args.sizes)
    thr = None if args.skip_throughput else throughput()
    print()
    print(f"{'N':>5} {'dphi':>6} {'task':>12} {'seconds':>9} {'cold':>7} {'peak MB':>8} "
          f"{'R0':>6}  note")
    for r in rows:
        sec = "-" if r["seconds"] is None else f"{r['seconds']:.2f}"
        cold = f"{r['cold_seconds']:.2f}" if r.get("cold_seconds") is not None else "-"
        mb = "-" if r.get("rss_mb") is None else f"{r['rss_mb']:.0f}"
        d = "-" if r["dphi"] is None else f"{r['dphi']:g}"
        r0 = f"{r['R0']:g}" if r.get("R0") is not None else "-"
        print(f"{r['n']:>5} {d:>6} {r['task']:>12} {sec:>9} {cold:>7} {mb:>8} {r0:>6}  "
              f"{r.get('note', '')}")
    if thr:
        print(f"\nthroughput: one process {thr['one process']['tasks_per_second']:.1f} "
              f"tasks/s, pool of 2 {thr['process pool (2)']['tasks_per_second']:.1f} tasks/s "
              f"(x{thr['speedup']:.2f})")
    import os

    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpu_count": os.cpu_count(),
                    "note": "2 cores shared with other jobs; wall times are noisy"},
        "baseline_rss_mb": base["rss_mb"], "tasks": rows, "throughput": thr}, indent=1))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
