"""The frictional force network ensemble against the frictionless one at the same dimension:
ESS per second of C, set-up included, in one run.

Frictional: the whole systems of LAMMPS packings with N = 1024 at P = 0.01 (seed 1) and
mu = 0.1, 1, 10 (the store of ``examples/frictional_statics.py``, ``--store``; generated with
the ``lammps`` extra when missing). Frictionless: for each, the square at the box centre of
the cached 2D N = 4096, dphi = 0.1 packing of ``bench_sampler_large.py`` whose exact nullity
is nearest the frictional system's (an exact sweep of the sizes), so both polytopes have the
same dimension. Every run is the billiard walk (4 chains, Dikin rounding) in a fresh
interpreter with one BLAS and one numba thread, for ``--seconds`` of wall time, set-up
included (numba's compiled kernels are loaded before the clock, as ``Sampler.run`` does).
Per run: unknowns ``n``, ``dn``, set-up and sampling seconds, C, SE, ESS, tau_int, R-hat,
ESS/s and the peak RSS; and the ratio frictional / frictionless ESS/s of each pair.

    python benchmarks/bench_sampler_friction.py [--seconds 30] [--store DIR]

Prints a table and writes benchmarks/results/bench_sampler_friction.json.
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

import numpy as np

RESULTS = Path(__file__).parent / "results"
OUT = RESULTS / "bench_sampler_friction.json"
FRICTIONAL = [(1024, 0.1, 0.01, 1), (1024, 1.0, 0.01, 1), (1024, 10.0, 0.01, 1)]

WORKER = r'''
import json, resource, sys, time
import numpy as np
from rigidpts.network import ContactNetwork
from rigidpts.packing import load_packing
from rigidpts.sampling import Sampler
from rigidpts.system import build_system

path, size, seconds = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
p = load_packing(path)
net = ContactNetwork(p)
box = p.box
t0 = time.perf_counter()
system = build_system(net, size if size > 0 else float(box.max()), box / 2)
s = Sampler.from_system(system, "billiard", seed=1)
t0 += s.load_kernels()
s.setup_seconds += time.perf_counter() - t0
r = s.run(seconds=seconds)
print(json.dumps({
    "frictional": not net.grains.nonnegative_unknowns, "n": int(system.n_unknowns),
    "dn": int(r.nullity), "setup_seconds": float(r.setup_seconds),
    "sampling_seconds": float(r.sampling_seconds), "seconds": float(r.seconds),
    "C": float(r.C.mean), "se": float(r.C.se), "ess": float(r.C.ess), "tau": float(r.C.tau),
    "rhat": float(r.C.rhat), "reliable": bool(r.reliable),
    "ess_per_second": float(r.C.ess / r.seconds), "steps": int(r.steps),
    "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
'''


def run(path: Path, size: float, seconds: float) -> dict:
    """One sampler run in a fresh interpreter (one BLAS thread, serial numba)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
               MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-c", WORKER, str(path), str(size), str(seconds)],
                          capture_output=True, text=True, env=env)
    if proc.returncode:
        return {"error": proc.stderr.strip().splitlines()[-1] if proc.stderr else "failed"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def matching_size(path: Path, dn: int) -> tuple[float, int]:
    """The side of the square at the box centre whose exact nullity is nearest ``dn``."""
    from rigidpts.network import ContactNetwork
    from rigidpts.nullity import sweep_nullity
    from rigidpts.packing import load_packing

    net = ContactNetwork(load_packing(path))
    box = net.packing.box
    sweep = sweep_nullity(net, np.arange(4.0, float(box.min()), 1.0), box / 2)
    best = min(sweep.records, key=lambda r: abs(int(r.nullity) - dn))
    return float(best.size), int(best.nullity)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--store", type=Path, default=Path("friction-store"))
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).parent))
    sys.path.insert(0, str(Path(__file__).parents[1] / "examples"))
    from bench_sampler_large import packing_path
    from frictional_statics import packing_for

    frictionless = packing_path(2, 4096, 0.1, 2)
    rows, t_start = [], time.perf_counter()
    for n, mu, pressure, seed in FRICTIONAL:
        packing_for(n, mu, pressure, seed, args.store)  # generated once, if missing
        path = args.store / f"n{n}_mu{mu:g}_P{pressure:g}_s{seed}.npz"
        fr = run(path, 0.0, args.seconds)
        if "error" in fr:
            rows.append({"mu": mu, "frictional": fr})
            continue
        size, dn = matching_size(frictionless, fr["dn"])
        fl = run(frictionless, size, args.seconds)
        fl["size"] = size
        ratio = fr["ess_per_second"] / fl["ess_per_second"] if "error" not in fl else None
        rows.append({"N": n, "mu": mu, "P": pressure, "seed": seed, "frictional": fr,
                     "frictionless": fl, "ratio": ratio})
        print(f"mu = {mu:g}: frictional n = {fr['n']}, dn = {fr['dn']}:"
              f" {fr['ess_per_second']:.3g} ESS/s (set-up {fr['setup_seconds']:.2f} s);"
              f" frictionless n = {fl.get('n')}, dn = {fl.get('dn')} (R = {size:g}):"
              f" {fl.get('ess_per_second', float('nan')):.3g} ESS/s"
              f" (set-up {fl.get('setup_seconds', float('nan')):.2f} s); ratio {ratio:.3g}",
              flush=True)
    out = {"benchmark": "bench_sampler_friction", "seconds_per_run": args.seconds,
           "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                       "load_average": list(os.getloadavg())},
           "wall_seconds": time.perf_counter() - t_start, "rows": rows}
    OUT.write_text(json.dumps(out, indent=1))
    print("\n| mu | n (fr.) | dn | set-up s | ESS/s | n (frictionless) | dn | set-up s |"
          " ESS/s | ratio |\n|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        fr, fl = r["frictional"], r.get("frictionless", {})
        if "error" in fr or "error" in fl:
            print(f"| {r['mu']:g} | error: {fr.get('error') or fl.get('error')} |")
            continue
        print(f"| {r['mu']:g} | {fr['n']} | {fr['dn']} | {fr['setup_seconds']:.2f} |"
              f" {fr['ess_per_second']:.3g} | {fl['n']} | {fl['dn']} |"
              f" {fl['setup_seconds']:.2f} | {fl['ess_per_second']:.3g} | {r['ratio']:.3g} |")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
