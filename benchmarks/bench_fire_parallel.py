"""Threaded 3D FIRE forces: the 7-state sphere trajectory with the parallel kernel and without.

One quench (seed 1) of N spheres (default 4096): phi_J bisected to 1e-7, then the 7 states
of :data:`bench_generate_3d.DPHIS` (``protocol="compress"``), exactly as
benchmarks/bench_generate_3d.py does, once per case, each case in a fresh subprocess
(numba compile time is cached and excluded by a warm-up):

- ``serial``: the parallel path disabled (``fire._PARALLEL_MIN_N`` set above N), i.e. the
  serial force kernel, the reference;
- ``parallel``: the library's choice, the threaded kernel on ``numba.get_num_threads()``
  threads from ``N >= _PARALLEL_MIN_N`` spheres (``--min-n`` overrides the threshold);
- ``parallel-passive`` (with ``--omp-passive``): the same with ``OMP_WAIT_POLICY=PASSIVE``,
  which matters when numba's OpenMP layer shares its cores with other busy processes.

The table gives wall and CPU seconds (CPU summed over threads), FIRE steps (bisection and
states), phi_J, the largest state residual, the wall time per FIRE step of the whole run
(Newton, bisection bookkeeping included) and the cost of one bare FIRE step
(``_fire`` for ``--kernel-steps`` steps from the random start, min of 3). The speed-up is
serial over parallel. Threaded forces change round-off, so phi_J, steps and residuals
may differ slightly between the cases; the states must still converge.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_fire_parallel.py \\
        [--n 4096] [--seed 1] [--min-n 512] [--omp-passive] [--quick]

``--kernel-only [--dim 2] [--sizes 16384 65536] [--kernel-steps 2000] [--omp-passive]``
times only the bare FIRE step, serial against threaded on ``NUMBA_NUM_THREADS`` threads
(:func:`kernel_case`: wall and CPU per step, ns per grain and step, the load average), and
appends to benchmarks/results/fire_parallel_kernel.json. With ``--interleaved R`` each N runs
in one process that alternates the serial and the threaded loop R times from the same
relaxed state (:func:`kernel_interleaved`: medians, and their ratio measured at the same
moments: the cores of a virtual machine change speed between runs).

Needs idle cores: with the cores busy every parallel region waits for a time slice. Writes
benchmarks/results/fire_parallel.json (not with ``--quick``: a smoke run at N = 256 with
two states, a looser jamming tolerance and the threaded path forced, ``--min-n 0``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_generate_3d import DPHIS  # noqa: E402  (same states as the 3D benchmark)

OUT = Path(__file__).parent / "results" / "fire_parallel.json"
QUICK_DPHIS = [0.01, 0.1]


def kernel_us_per_step(n: int, seed: int, steps: int) -> float:
    """Bare FIRE loop: microseconds per step from the random start, best of three."""
    from rigidpts.generate import fire
    from rigidpts.generate._fire_kernels import _fire, box_tuple
    from rigidpts.generate.starts import random_packing

    p = random_packing(n, 0.72, seed, dim=3)
    chunks = fire._fire_chunks(p)
    best_t = float("inf")
    for _ in range(3):
        pos = np.array(p.positions, order="C")
        best = np.empty_like(pos)
        t = time.perf_counter()
        _, taken, _ = _fire(pos, p.radii, box_tuple(p.box), p.k, np.ones(p.n, np.bool_), 0.0,
                            steps, 0.4, 0.25, 20, fire._safe_skin(p, 0.3), 10**9, 0.0,
                            fire._floor_force(p), best, chunks)
        best_t = min(best_t, (time.perf_counter() - t) / max(taken, 1))
    return best_t * 1e6


KERNEL_OUT = Path(__file__).parent / "results" / "fire_parallel_kernel.json"
KERNEL_PHI = {2: 0.86, 3: 0.66}  # a little above phi_J (0.845 disks, 0.648 spheres)


def _kernel_start(n: int, dim: int, seed: int, warmup: int, chunks: int):
    """The relaxed start of the bare-step timings and the FIRE call ``run(pos, steps,
    chunks) -> steps taken``: the random start at :data:`KERNEL_PHI` relaxed for ``warmup``
    serial steps, so the Verlet list is rebuilt about as rarely as in a near-jamming trial;
    from ``fire.SPATIAL_SORT_MIN_N`` grains numbered along the cell rows, as
    :func:`minimize` does. The threaded loop is compiled (loaded) before it returns."""
    from rigidpts.generate import fire
    from rigidpts.generate._fire_kernels import _fire, box_tuple
    from rigidpts.generate.starts import random_packing

    p = random_packing(n, KERNEL_PHI[dim], seed, dim=dim)
    if n >= fire.SPATIAL_SORT_MIN_N:  # as minimize numbers them: pair loops read in order
        p = fire.permuted(p, fire.spatial_order(p))
    box, skin, floor = box_tuple(p.box), fire._safe_skin(p, 0.3), fire._floor_force(p)
    everyone = np.ones(p.n, np.bool_)

    def run(pos: np.ndarray, count: int, k: int) -> int:
        best = np.empty_like(pos)
        return _fire(pos, p.radii, box, p.k, everyone, 0.0, count, 0.4, 0.25, 20, skin,
                     10**9, 0.0, floor, best, k)[1]

    start = np.array(p.positions, order="C")
    run(start, warmup, 0)  # relaxes ``start`` in place
    run(start.copy(), 5, chunks)  # load the compiled kernel
    return start, run


def kernel_case(n: int, dim: int, seed: int, steps: int, warmup: int, chunks: int) -> dict:
    """Bare FIRE loop of ``n`` grains in ``dim`` D with ``chunks`` force chunks (0: serial):
    wall and CPU seconds per step (best of three, CPU summed over threads) from a state
    relaxed for ``warmup`` serial steps from the random start at :data:`KERNEL_PHI`, so the
    Verlet list is rebuilt about as rarely as in a near-jamming trial; from
    ``fire.SPATIAL_SORT_MIN_N`` grains numbered along the cell rows, as :func:`minimize`
    does."""
    import numba

    start, run = _kernel_start(n, dim, seed, warmup, chunks)
    rows = []
    for _ in range(3):
        pos = start.copy()
        wall, cpu = time.perf_counter(), time.process_time()
        taken = run(pos, steps, chunks)
        rows.append(((time.perf_counter() - wall) / taken, (time.process_time() - cpu) / taken))
    wall_s, cpu_s = min(rows)
    try:
        layer = numba.threading_layer()
    except ValueError:  # no parallel region ran
        layer = None
    return {"n": n, "dim": dim, "chunks": chunks, "threads": numba.get_num_threads(),
            "threading_layer": layer, "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
            "steps": steps, "warmup": warmup, "wall_us_per_step": 1e6 * wall_s,
            "cpu_us_per_step": 1e6 * cpu_s, "wall_ns_per_grain_step": 1e9 * wall_s / n,
            "cpu_ns_per_grain_step": 1e9 * cpu_s / n, "all_reps_wall_cpu_s": rows,
            "load_average": os.getloadavg()}


def kernel_interleaved(n: int, dim: int, seed: int, steps: int, warmup: int, chunks: int,
                       reps: int) -> dict:
    """The bare FIRE step of :func:`kernel_case`, serial (0) and threaded (``chunks``)
    alternately ``reps`` times in one process from the same relaxed state: medians of the
    wall and CPU ns per grain and step, and the serial/threaded ratio of the wall medians.
    The cores of this virtual machine change speed by 20-30 % between runs; alternating
    the two in one run measures their ratio at the same moments."""
    import numba

    start, run = _kernel_start(n, dim, seed, warmup, chunks)
    times: dict[int, list] = {0: [], chunks: []}
    for _ in range(reps):
        for k in (0, chunks):
            pos = start.copy()
            wall, cpu = time.perf_counter(), time.process_time()
            taken = run(pos, steps, k)
            times[k].append((1e9 * (time.perf_counter() - wall) / taken / n,
                             1e9 * (time.process_time() - cpu) / taken / n))
    med = {k: np.median(np.array(v), axis=0).tolist() for k, v in times.items()}
    return {"n": n, "dim": dim, "chunks": chunks, "threads": numba.get_num_threads(),
            "steps": steps, "warmup": warmup, "reps": reps,
            "serial_wall_ns": med[0][0], "serial_cpu_ns": med[0][1],
            "threaded_wall_ns": med[chunks][0], "threaded_cpu_ns": med[chunks][1],
            "speedup_wall": med[0][0] / med[chunks][0], "all_reps": times[0] + times[chunks],
            "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
            "gomp_spincount": os.environ.get("GOMP_SPINCOUNT"),
            "load_average": os.getloadavg()}


def kernel_only_interleaved(sizes: list[int], dim: int, seed: int, steps: int,
                            reps: int) -> int:
    """``--kernel-only --interleaved R``: :func:`kernel_interleaved` per N (each N in its
    own process); appends to benchmarks/results/fire_parallel_kernel.json."""
    import numba

    threads = numba.config.NUMBA_NUM_THREADS
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    rows = []
    print(f"{'N':>7} {'T':>2} {'serial wall':>11} {'threaded wall':>13} {'threaded CPU':>12}"
          f" {'speed-up':>8} {'load':>5}   (ns per grain and step, medians of {reps})")
    for n in sizes:
        spec = {"interleaved": {"n": n, "dim": dim, "seed": seed, "steps": steps,
                                "warmup": steps, "chunks": threads, "reps": reps}}
        done = subprocess.run([sys.executable, __file__, "--worker", json.dumps(spec)],
                              capture_output=True, text=True, check=True, env=env)
        r = json.loads(done.stdout.strip().splitlines()[-1])
        rows.append(r)
        print(f"{n:>7} {threads:>2} {r['serial_wall_ns']:>11.1f} {r['threaded_wall_ns']:>13.1f}"
              f" {r['threaded_cpu_ns']:>12.1f} {r['speedup_wall']:>8.2f}"
              f" {r['load_average'][0]:>5.2f}", flush=True)
    old = json.loads(KERNEL_OUT.read_text())["runs"] if KERNEL_OUT.exists() else []
    KERNEL_OUT.write_text(json.dumps({
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpu_count": os.cpu_count()},
        "runs": [*old, {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                        "numba_num_threads": threads, "interleaved": True, "rows": rows}]},
        indent=1))
    print(f"\nappended to {KERNEL_OUT}")
    return 0


def kernel_only(sizes: list[int], dim: int, seed: int, steps: int, omp_passive: bool) -> int:
    """``--kernel-only``: the bare FIRE step, serial against threaded, per N (each case in
    its own process); appends to benchmarks/results/fire_parallel_kernel.json."""
    import numba

    threads = numba.config.NUMBA_NUM_THREADS
    cases = [("serial", 0, {}), ("threaded", threads, {})]
    if omp_passive:  # import rigidpts already defaults to it: this checks that it does
        cases.append(("threaded-passive", threads, {"OMP_WAIT_POLICY": "PASSIVE"}))
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    env.pop("OMP_WAIT_POLICY", None)
    rows = []
    print(f"{'N':>7} {'case':>17} {'T':>2} {'wall us':>9} {'cpu us':>9} {'wall ns/gs':>10}"
          f" {'cpu ns/gs':>10} {'load':>5}")
    for n in sizes:
        for name, chunks, extra in cases:
            spec = {"kernel": {"n": n, "dim": dim, "seed": seed, "steps": steps,
                               "warmup": steps, "chunks": chunks}}
            done = subprocess.run([sys.executable, __file__, "--worker", json.dumps(spec)],
                                  capture_output=True, text=True, check=True,
                                  env={**env, **extra})
            r = {"case": name, **json.loads(done.stdout.strip().splitlines()[-1])}
            rows.append(r)
            print(f"{n:>7} {name:>17} {chunks or 1:>2} {r['wall_us_per_step']:>9.0f}"
                  f" {r['cpu_us_per_step']:>9.0f} {r['wall_ns_per_grain_step']:>10.1f}"
                  f" {r['cpu_ns_per_grain_step']:>10.1f} {r['load_average'][0]:>5.2f}",
                  flush=True)
    old = json.loads(KERNEL_OUT.read_text())["runs"] if KERNEL_OUT.exists() else []
    KERNEL_OUT.parent.mkdir(parents=True, exist_ok=True)
    KERNEL_OUT.write_text(json.dumps({
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpu_count": os.cpu_count()},
        "runs": [*old, {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                        "numba_num_threads": threads, "rows": rows}]}, indent=1))
    print(f"\nappended to {KERNEL_OUT}")
    return 0


def run_case(n: int, seed: int, min_n: int, dphis: list[float], jamming_tol: float,
             kernel_steps: int) -> dict:
    """One trajectory (in this process) with the FIRE threshold ``min_n``."""
    import numba

    from rigidpts.generate import fire, generate_packing
    from rigidpts.generate.jamming import generate_trajectory

    fire._PARALLEL_MIN_N = min_n
    generate_packing(64, 0.01, seed=0, jamming_tol=1e-3, dim=3)  # load the numba cache
    kernel = kernel_us_per_step(n, seed, kernel_steps)
    wall, cpu = time.perf_counter(), time.process_time()
    traj = generate_trajectory(n, dphis, seed, dim=3, jamming_tol=jamming_tol)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    try:
        layer = numba.threading_layer()
    except ValueError:  # no parallel region ran: the serial case
        layer = None
    states = [{"dphi": p.metadata["dphi"], "seconds": r.seconds, "steps": r.steps,
               "newton_steps": r.newton_steps, "residual": r.residual, "status": r.status,
               "energy": r.energy}
              for p, r in zip(traj.packings, traj.results, strict=True)]
    jam = traj.jamming
    steps = jam.steps + sum(s["steps"] for s in states)
    return {
        "n": n, "seed": seed, "min_n": min_n, "threads": numba.get_num_threads(),
        "chunks": fire._fire_chunks(traj.packings[0]),
        "threading_layer": layer, "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
        "phi_J": traj.phi_J,
        "jamming": {"seconds": jam.seconds, "steps": jam.steps, "bisections": jam.bisections,
                    "width": jam.phi_hi - jam.phi_lo},
        "states_seconds": sum(s["seconds"] for s in states),
        "fire_steps": steps, "total_wall_seconds": wall, "total_cpu_seconds": cpu,
        "wall_us_per_step": 1e6 * wall / max(steps, 1), "kernel_us_per_step": kernel,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "states": states,
    }


def print_table(results: dict[str, dict]) -> None:
    print(f"{'case':>17} {'T':>2} {'wall s':>8} {'cpu s':>8} {'steps':>9} {'phi_J':>11}"
          f" {'max res':>8} {'us/step':>8} {'kern us':>8} {'speed-up':>8}")
    ref = results.get("serial")
    for name, r in results.items():
        worst = max(s["residual"] for s in r["states"])
        gain = ref["total_wall_seconds"] / r["total_wall_seconds"] if ref else float("nan")
        print(f"{name:>17} {r['chunks'] or 1:>2} {r['total_wall_seconds']:>8.1f}"
              f" {r['total_cpu_seconds']:>8.1f} {r['fire_steps']:>9} {r['phi_J']:>11.8f}"
              f" {worst:>8.1e} {r['wall_us_per_step']:>8.1f} {r['kernel_us_per_step']:>8.1f}"
              f" {gain:>8.2f}")
    print("\nper state (dphi increasing): residual + status initial, FIRE steps")
    dphis = sorted(s["dphi"] for s in next(iter(results.values()))["states"])
    print(f"{'':>17} " + " ".join(f"{d:>11g}" for d in dphis))
    for name, r in results.items():
        by = {s["dphi"]: s for s in r["states"]}
        print(f"{name:>17} " + " ".join(
            f"{by[d]['residual']:>10.0e}{by[d]['status'][0]}" for d in dphis))
        print(f"{'steps':>17} " + " ".join(f"{by[d]['steps']:>11}" for d in dphis))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=None, help="spheres (default 4096; 256 quick)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--min-n", type=int, default=None,
                    help="threshold of the parallel case (default: the library's; 0 quick)")
    ap.add_argument("--omp-passive", action="store_true",
                    help="add a parallel case with OMP_WAIT_POLICY=PASSIVE")
    ap.add_argument("--kernel-steps", type=int, default=None,
                    help="steps of the bare FIRE timing (default 2000; 100 quick)")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: N = 256, 2 states, jamming_tol 1e-3, nothing written")
    ap.add_argument("--kernel-only", action="store_true",
                    help="time the bare FIRE step only, serial against threaded, per N")
    ap.add_argument("--dim", type=int, default=2, choices=(2, 3),
                    help="dimension of --kernel-only (default 2: disks)")
    ap.add_argument("--sizes", type=int, nargs="+", default=None,
                    help="grain counts of --kernel-only (default 16384)")
    ap.add_argument("--interleaved", type=int, default=0, metavar="R",
                    help="with --kernel-only: serial and threaded alternately R times in one"
                         " process per N, medians and their ratio (default steps 600)")
    ap.add_argument("--worker", type=str, help=argparse.SUPPRESS)  # JSON case spec
    args = ap.parse_args(argv)
    if args.worker is not None:  # child process: one case, JSON on stdout
        spec = json.loads(args.worker)
        if "interleaved" in spec:
            result = kernel_interleaved(**spec["interleaved"])
        else:
            result = kernel_case(**spec["kernel"]) if "kernel" in spec else run_case(**spec)
        print(json.dumps(result))
        return 0
    if args.kernel_only and args.interleaved:
        return kernel_only_interleaved(args.sizes or [16384], args.dim, args.seed,
                                       args.kernel_steps or 600, args.interleaved)
    if args.kernel_only:
        return kernel_only(args.sizes or [16384], args.dim, args.seed,
                           args.kernel_steps or 2000, args.omp_passive)
    from rigidpts.generate import fire

    n = args.n or (256 if args.quick else 4096)
    min_n = args.min_n if args.min_n is not None else (0 if args.quick else
                                                       fire._PARALLEL_MIN_N)
    spec = {"n": n, "seed": args.seed, "dphis": QUICK_DPHIS if args.quick else DPHIS,
            "jamming_tol": 1e-3 if args.quick else 1e-7,
            "kernel_steps": args.kernel_steps or (100 if args.quick else 2000)}
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    env.pop("OMP_WAIT_POLICY", None)
    cases = [("serial", 10**12, {}), ("parallel", min_n, {})]
    if args.omp_passive:
        cases.append(("parallel-passive", min_n, {"OMP_WAIT_POLICY": "PASSIVE"}))
    results = {}
    for name, threshold, extra in cases:
        done = subprocess.run([sys.executable, __file__, "--worker",
                               json.dumps({**spec, "min_n": threshold})],
                              capture_output=True, text=True, check=True,
                              env={**env, **extra})
        results[name] = json.loads(done.stdout.strip().splitlines()[-1])
        r = results[name]
        print(f"{name}: {r['total_wall_seconds']:.1f} s wall, {r['total_cpu_seconds']:.1f} s"
              f" CPU, chunks {r['chunks']}, layer {r['threading_layer']}", file=sys.stderr)
    print_table(results)
    if args.quick:
        print("\nquick run: nothing written")
        return 0
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpu_count": os.cpu_count()},
        "spec": spec, "parallel_min_n": min_n, "results": results,
        "speedup_wall": {k: results["serial"]["total_wall_seconds"]
                         / r["total_wall_seconds"] for k, r in results.items()}},
        indent=1))
    print(f"\nwrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
