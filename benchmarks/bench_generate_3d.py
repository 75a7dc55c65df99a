"""Packing generation in 3D: a 7-state sphere trajectory, and 3D against 2D at equal N.

Each case is one quench (seed 1): phi_J bisected to 1e-7, then the 7 states
dphi = 0.001 ... 0.1 of the chosen protocol, in a fresh subprocess (numba compile time is
cached and excluded by a warm-up; peak memory is per case). The issue's target is a
N = 4096 trajectory of 7 states in under 10 minutes on 2 cores. The table gives wall and
CPU seconds for the bisection and the states, FIRE steps, phi_J, and per state the
residual, P/dphi and (z - z_iso)/sqrt(dphi).

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_generate_3d.py \\
        [--target 4096] [--compare 1024] [--protocol compress] [--seed 1]

Writes benchmarks/results/generate_3d.json.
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

OUT = Path(__file__).parent / "results" / "generate_3d.json"
DPHIS = [0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001]


def run_case(n: int, dim: int, seed: int, protocol: str) -> dict:
    """One trajectory (in this process) and its measurements."""
    from rigidpts.generate import generate_packing
    from rigidpts.generate.jamming import generate_trajectory
    from rigidpts.network import ContactNetwork

    generate_packing(64, 0.01, seed=0, jamming_tol=1e-3, dim=dim)  # load the numba cache
    wall, cpu = time.perf_counter(), time.process_time()
    traj = generate_trajectory(n, DPHIS, seed, dim=dim, protocol=protocol)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    states = []
    for p, r in zip(traj.packings, traj.results, strict=True):
        net = ContactNetwork.from_packing(p)
        d = p.metadata["dphi"]
        states.append({
            "dphi": d, "seconds": r.seconds, "steps": r.steps, "newton_steps": r.newton_steps,
            "residual": r.residual, "status": r.status, "pressure": net.pressure,
            "P_over_dphi": net.pressure / d, "z_iso": net.z_iso,
            "dz_over_sqrt_dphi": (net.z - net.z_iso) / np.sqrt(d),
            "rattler_fraction": float(net.rattler.mean()),
        })
    jam = traj.jamming
    return {
        "n": n, "dim": dim, "seed": seed, "protocol": protocol, "phi_J": traj.phi_J,
        "phi_J_first_quench": traj.first_quench.phi_J,
        "jamming": {"seconds": jam.seconds, "steps": jam.steps, "bisections": jam.bisections,
                    "width": jam.phi_hi - jam.phi_lo},
        "states_seconds": sum(s["seconds"] for s in states),
        "states_steps": sum(s["steps"] for s in states),
        "total_wall_seconds": wall, "total_cpu_seconds": cpu,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "states": states,
    }


def print_table(results: list[dict]) -> None:
    print(f"{'dim':>3} {'N':>6} {'protocol':>10} {'phi_J':>10} {'jam s':>8} {'states s':>9}"
          f" {'wall s':>8} {'cpu s':>8} {'steps':>9} {'peak MB':>8}")
    for r in results:
        steps = r["jamming"]["steps"] + r["states_steps"]
        print(f"{r['dim']:>3} {r['n']:>6} {r['protocol']:>10} {r['phi_J']:>10.7f}"
              f" {r['jamming']['seconds']:>8.1f} {r['states_seconds']:>9.1f}"
              f" {r['total_wall_seconds']:>8.1f} {r['total_cpu_seconds']:>8.1f} {steps:>9}"
              f" {r['peak_rss_mb']:>8.0f}")
    dphis = sorted(DPHIS)
    print("\nper state (dphi increasing): residual+status, P/dphi, (z - z_iso)/sqrt(dphi)")
    print(f"{'':>12} " + " ".join(f"{d:>9g}" for d in dphis))
    for r in results:
        by = {s["dphi"]: s for s in r["states"]}
        label = f"{r['dim']}D {r['n']}"
        print(f"{label:>12} " + " ".join(
            f"{by[d]['residual']:>8.0e}{by[d]['status'][0]}" for d in dphis))
        print(f"{'P/dphi':>12} " + " ".join(f"{by[d]['P_over_dphi']:>9.3f}" for d in dphis))
        print(f"{'dz/sqrt':>12} " + " ".join(
            f"{by[d]['dz_over_sqrt_dphi']:>9.3f}" for d in dphis))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--target", type=int, nargs="*", default=[4096],
                    help="3D sizes of the target measurement (default 4096)")
    ap.add_argument("--compare", type=int, nargs="*", default=[1024],
                    help="sizes generated in 2D and in 3D (default 1024)")
    ap.add_argument("--protocol", choices=("compress", "decompress"), default="compress")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--worker", nargs=2, type=int, help=argparse.SUPPRESS)  # n, dim
    args = ap.parse_args(argv)
    if args.worker is not None:  # child process: one case, JSON on stdout
        print(json.dumps(run_case(args.worker[0], args.worker[1], args.seed, args.protocol)))
        return 0
    cases = [(n, d) for n in args.compare for d in (2, 3)] + [(n, 3) for n in args.target]
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    results = []
    for n, dim in cases:
        done = subprocess.run([sys.executable, __file__, "--worker", str(n), str(dim),
                               "--seed", str(args.seed), "--protocol", args.protocol],
                              capture_output=True, text=True, check=True, env=env)
        results.append(json.loads(done.stdout.strip().splitlines()[-1]))
        print(f"{dim}D N={n}: {results[-1]['total_wall_seconds']:.1f} s", file=sys.stderr)
    print_table(results)
    ratios = {}
    for n in args.compare:
        two, three = (next(r for r in results if r["n"] == n and r["dim"] == d) for d in (2, 3))
        ratios[str(n)] = three["total_wall_seconds"] / two["total_wall_seconds"]
        print(f"\n3D / 2D wall time at N = {n}: {ratios[str(n)]:.2f}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpu_count": os.cpu_count(),
                    "note": "2 cores shared with a running study job; wall time noisy;"
                            " the generator is single-threaded"},
        "dphis": DPHIS, "protocol": args.protocol, "results": results,
        "ratio_3d_over_2d_wall": ratios}, indent=1))
    print(f"\nwrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
