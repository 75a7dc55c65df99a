"""Ellipse packing generation against the disk generator at equal N and seed.

Each case is one quench (seed 1, N = 900 by default): phi_J bisected to 1e-7, then the
states at ``phi_J + dphi`` (default dphi = 0.01), for ellipses of aspect ratio 1.0, 1.5 and
2.0 (``grain_aspect``: FIRE over positions and angles, PW contacts) and for the disk
generator (``grain_aspect=None``, the reference; the result rows keep their key
``ellipse_aspect``). Each case runs in a fresh subprocess
after a small warm-up (numba compile time excluded). The table gives phi_J, the bisection's
FIRE steps and wall seconds, the states' seconds, final residual and status, the
contact number z of the non-rattlers and the rattler fraction, and the CPU time relative to
the disks.

    OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python benchmarks/bench_generate_ellipse.py \\
        [--n 900] [--aspects 1.0 1.5 2.0] [--dphis 0.01] [--seed 1] [--timeout 900]

Writes benchmarks/results/generate_ellipse.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

OUT = Path(__file__).parent / "results" / "generate_ellipse.json"


def run_case(n: int, aspect: float | None, dphis: list[float], seed: int) -> dict:
    """One trajectory (in this process) and its measurements."""
    import warnings

    from rigidpts.generate.jamming import generate_trajectory
    from rigidpts.network import ContactNetwork

    warnings.simplefilter("ignore", RuntimeWarning)
    generate_trajectory(32, [0.01], 0, jamming_tol=1e-3, grain_aspect=aspect)  # numba cache
    wall, cpu = time.perf_counter(), time.process_time()
    traj = generate_trajectory(n, dphis, seed, grain_aspect=aspect)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    jam = traj.jamming
    states = []
    for p, r in zip(traj.packings, traj.results, strict=True):
        net = ContactNetwork.from_packing(p)  # disks and ellipses alike
        z, rattlers, residual = net.z, float(net.rattler.mean()), net.residual
        states.append({"dphi": p.metadata["dphi"], "seconds": r.seconds, "steps": r.steps,
                       "newton_steps": r.newton_steps, "residual": residual,
                       "status": r.status, "z": z, "rattler_fraction": rattlers,
                       "pressure": p.metadata.get("pressure")})
    return {"n": n, "ellipse_aspect": aspect, "seed": seed, "phi_J": traj.phi_J,
            "jamming": {"seconds": jam.seconds, "steps": jam.steps,
                        "bisections": jam.bisections, "width": jam.phi_hi - jam.phi_lo,
                        "residual": jam.packing.metadata["residual"]},
            "states": states, "total_wall_seconds": wall, "total_cpu_seconds": cpu}


def print_table(results: list[dict]) -> None:
    ref = next((r for r in results if r.get("ellipse_aspect") is None and "error" not in r),
               None)
    print(f"{'shape':>12} {'N':>5} {'phi_J':>10} {'bis.steps':>10} {'bis.wall':>8}"
          f" {'states s':>8} {'cpu s':>7} {'x disk':>6} {'dphi':>6} {'residual':>9}"
          f" {'status':>10} {'z':>6} {'ratt':>5}")
    for r in results:
        label = "disk" if r["ellipse_aspect"] is None else f"ellipse {r['ellipse_aspect']:g}"
        if "error" in r:
            print(f"{label:>12} {r['n']:>5}  {r['error']}")
            continue
        ratio = r["total_cpu_seconds"] / ref["total_cpu_seconds"] if ref else float("nan")
        for k, s in enumerate(r["states"]):
            head = (f"{label:>12} {r['n']:>5} {r['phi_J']:>10.6f} {r['jamming']['steps']:>10}"
                    f" {r['jamming']['seconds']:>8.1f}"
                    f" {sum(x['seconds'] for x in r['states']):>8.1f}"
                    f" {r['total_cpu_seconds']:>7.1f} {ratio:>6.2f}") if k == 0 else " " * 75
            print(f"{head} {s['dphi']:>6g} {s['residual']:>9.1e} {s['status']:>10}"
                  f" {s['z']:>6.3f} {s['rattler_fraction']:>5.3f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=900)
    ap.add_argument("--aspects", type=float, nargs="*", default=[1.0, 1.5, 2.0])
    ap.add_argument("--dphis", type=float, nargs="*", default=[0.01])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per case")
    ap.add_argument("--worker", help=argparse.SUPPRESS)  # aspect or "disk"
    args = ap.parse_args(argv)
    if args.worker is not None:  # child process: one case, JSON on stdout
        aspect = None if args.worker == "disk" else float(args.worker)
        print(json.dumps(run_case(args.n, aspect, args.dphis, args.seed)))
        return 0
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    results = []
    for label in ["disk", *map(str, args.aspects)]:
        aspect = None if label == "disk" else float(label)
        cmd = [sys.executable, __file__, "--worker", label, "--n", str(args.n), "--seed",
               str(args.seed), "--dphis", *map(str, args.dphis)]
        try:
            done = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env,
                                  timeout=args.timeout)
            results.append(json.loads(done.stdout.strip().splitlines()[-1]))
            print(f"{label}: {results[-1]['total_cpu_seconds']:.1f} cpu s", file=sys.stderr)
        except subprocess.TimeoutExpired:
            results.append({"n": args.n, "ellipse_aspect": aspect,
                            "error": f"timed out after {args.timeout:g} s"})
            print(f"{label}: timed out", file=sys.stderr)
        except subprocess.CalledProcessError as err:
            results.append({"n": args.n, "ellipse_aspect": aspect,
                            "error": err.stderr.strip().splitlines()[-1]})
            print(f"{label}: failed", file=sys.stderr)
    print_table(results)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpu_count": os.cpu_count(),
                    "note": "2 cores shared with a running job; CPU seconds are the"
                            " measure; the generator is single-threaded"},
        "dphis": args.dphis, "seed": args.seed, "results": results}, indent=1))
    print(f"\nwrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
