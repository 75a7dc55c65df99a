"""Packing generation: phi_J bisection plus a 7-state trajectory, per system size.

For each N (default 100, 300, 900, 3600) one quench (seed 1) is bisected to phi_J within
1e-7 and then compressed through dphi = 0.001 ... 0.1; the table gives wall and CPU
seconds, FIRE steps, the peak resident memory of the run and the residual of every state.
Each N runs in a fresh subprocess, so numba compile time (cached) and peak memory are
per size. Optionally the FIRE of jax-md (in a separate virtualenv, never a project
dependency) is timed on the same start packing and tolerance.

    python benchmarks/bench_generate.py [--sizes 100 300 900] [--seed 1]
                                        [--jax-python /tmp/jaxvenv/bin/python]

Writes benchmarks/results/bench_generate.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).parent / "results" / "bench_generate.json"
DPHIS = [0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001]
JAX_TOL = 1e-10  # residual both minimisers must reach in the jax-md comparison
JAX_N = 900

JAX_WORKER = r'''
import json, sys, time
import numpy as np
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
from jax_md import energy, minimize, partition, space

d = np.load(sys.argv[1])
pos, radii, box, f_tol = d["positions"], d["radii"], d["box"], float(d["f_tol"])
species = (radii > 0.5).astype(np.int32)  # 0 small, 1 large
sig = np.array([[1.0, 0.5 + radii.max()], [0.5 + radii.max(), 2 * radii.max()]])
disp, shift = space.periodic(jnp.asarray(box))
nbr_fn, energy_fn = energy.soft_sphere_neighbor_list(
    disp, jnp.asarray(box), species=jnp.asarray(species), sigma=jnp.asarray(sig),
    epsilon=1.0, alpha=2.0, dr_threshold=0.3, fractional_coordinates=False,
    format=partition.NeighborListFormat.Sparse)
# jax-md's defaults, with dt_max = 0.4 as in rigidpts.
init, apply = minimize.fire_descent(energy_fn, shift, dt_start=0.1, dt_max=0.4)
nbrs = nbr_fn.allocate(jnp.asarray(pos))

def cond(c):
    state, nbrs, i = c
    return (jnp.max(jnp.linalg.norm(state.force, axis=1)) > f_tol) & (i < 400000)

@jax.jit
def body(c):
    state, nbrs, i = c
    state = apply(state, neighbor=nbrs)
    nbrs = nbrs.update(state.position)
    return state, nbrs, i + 1

@jax.jit
def run(position, nbrs):
    state = init(position, neighbor=nbrs)
    return jax.lax.while_loop(cond, body, (state, nbrs, 0))

t = time.perf_counter()
out = run(jnp.asarray(pos), nbrs)
jax.block_until_ready(out)
first = time.perf_counter() - t
t = time.perf_counter()
state, nbrs, steps = run(jnp.asarray(pos), nbrs)
jax.block_until_ready(state.position)
sec = time.perf_counter() - t
np.savez(sys.argv[2], positions=np.asarray(state.position), steps=int(steps), seconds=sec,
         first_call=first, overflow=bool(nbrs.did_buffer_overflow),
         version=__import__("importlib.metadata").metadata.version("jax-md"))
'''


def run_size(n: int, seed: int) -> dict:
    """Generate one trajectory at size n (in this process) and measure it."""
    from rigidpts.generate.fire import _floor_force
    from rigidpts.generate.jamming import generate_trajectory
    from rigidpts.network import ContactNetwork

    wall, cpu = time.perf_counter(), time.process_time()
    traj = generate_trajectory(n, DPHIS, seed)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    jam = traj.jamming
    states = []
    for p, r in zip(traj.packings, traj.results, strict=True):
        net = ContactNetwork.from_packing(p)
        d = p.metadata["dphi"]
        states.append({
            "dphi": d, "seconds": r.seconds, "steps": r.steps, "newton_steps": r.newton_steps,
            "residual": r.residual, "status": r.status,
            "floor_estimate": _floor_force(p) / float(net.force.mean()),
            "pressure": net.pressure, "P_over_dphi": net.pressure / d,
            "dz_over_sqrt_dphi": (net.z - net.z_iso) / np.sqrt(d),
            "rattler_fraction": float(net.rattler.mean()),
            "excess_contacts": net.n_contacts - net.n_contacts_isostatic,
        })
    return {
        "n": n, "seed": seed, "phi_J": traj.phi_J, "box": traj.packings[0].box.tolist(),
        "jamming": {"seconds": jam.seconds, "steps": jam.steps, "bisections": jam.bisections,
                    "phi_lo": jam.phi_lo, "phi_hi": jam.phi_hi,
                    "residual": jam.packing.metadata["residual"]},
        "trajectory": {"seconds": sum(s["seconds"] for s in states),
                       "steps": sum(s["steps"] for s in states)},
        "total_wall_seconds": wall, "total_cpu_seconds": cpu,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "states": states,
    }


def _jax_case(jax_python: str, start, tol: float) -> dict:
    """One start packing: rigidpts FIRE alone, rigidpts default, jax-md FIRE, all to tol."""
    from rigidpts.generate.fire import minimize
    from rigidpts.network import ContactNetwork

    ours_fire = minimize(start, tol=tol, newton=False)
    ours = minimize(start, tol=tol)
    # jax-md stops on max |F|; use our final mean contact force to turn tol into a force.
    mean_f = float(ContactNetwork.from_packing(ours.packing).force.mean())
    with tempfile.TemporaryDirectory() as tmp:
        src, dst, worker = (Path(tmp) / "in.npz", Path(tmp) / "out.npz", Path(tmp) / "w.py")
        np.savez(src, positions=start.positions, radii=start.radii, box=start.box,
                 f_tol=tol * mean_f)
        worker.write_text(JAX_WORKER)
        env = {**os.environ, "JAX_PLATFORMS": "cpu"}
        try:
            done = subprocess.run([jax_python, str(worker), str(src), str(dst)], env=env,
                                  capture_output=True, text=True, timeout=1200)
        except subprocess.TimeoutExpired:
            return {"why": "jax-md run exceeded 20 min"}
        if done.returncode != 0:
            return {"why": "jax-md run failed: " + done.stderr[-600:]}
        out = np.load(dst)
        res = ContactNetwork.from_packing(start.with_positions(out["positions"])).residual
        return {
            "tol": tol, "version": str(out["version"]),
            "jax_steps": int(out["steps"]), "jax_seconds": float(out["seconds"]),
            "jax_first_call_seconds": float(out["first_call"]), "jax_residual": res,
            "jax_reached_tol": bool(res <= tol),
            "jax_neighbor_overflow": bool(out["overflow"]),
            "rigidpts_fire_only_steps": ours_fire.steps,
            "rigidpts_fire_only_seconds": ours_fire.seconds,
            "rigidpts_fire_only_residual": ours_fire.residual,
            "rigidpts_steps": ours.steps, "rigidpts_seconds": ours.seconds,
            "rigidpts_residual": ours.residual,
            "ratio_jax_over_rigidpts_fire_only": float(out["seconds"]) / ours_fire.seconds,
            "ratio_jax_over_rigidpts": float(out["seconds"]) / ours.seconds,
        }


def jax_compare(jax_python: str, seed: int) -> dict:
    """jax-md FIRE vs rigidpts on two N = 900 starts: a random quench at phi = 0.9, and the
    jammed state of find_jamming compressed affinely to phi_J + 1e-3 (near jamming)."""
    if not Path(jax_python).exists():
        return {"available": False, "why": f"{jax_python} not found (pip install jax-md into"
                                           " a separate venv to enable)"}
    from rigidpts.generate.fire import minimize
    from rigidpts.generate.jamming import find_jamming, random_packing

    minimize(random_packing(16, 0.9, 0))  # load the numba cache before timing
    jam = find_jamming(JAX_N, seed)
    cases = {
        "quench_phi0.9": (random_packing(JAX_N, 0.9, seed), JAX_TOL),
        "phiJ+1e-3": (jam.packing.scaled_to_phi(jam.phi_J + 1e-3), JAX_TOL),
    }
    out = {"available": True, "n": JAX_N, "fire": "jax_md.minimize.fire_descent defaults,"
           " dt_max=0.4; soft_sphere_neighbor_list alpha=2 (the same harmonic energy)"}
    for name, (start, tol) in cases.items():
        out[name] = _jax_case(jax_python, start, tol)
        if "why" in out[name]:
            return {"available": False, "why": out[name]["why"]}
    return out


def print_table(results: list[dict]) -> None:
    print(f"{'N':>6} {'phi_J':>10} {'jam s':>7} {'jam steps':>9} {'traj s':>7} {'traj steps':>10}"
          f" {'wall s':>7} {'cpu s':>7} {'peak MB':>8}")
    for r in results:
        print(f"{r['n']:>6} {r['phi_J']:>10.7f} {r['jamming']['seconds']:>7.2f}"
              f" {r['jamming']['steps']:>9} {r['trajectory']['seconds']:>7.2f}"
              f" {r['trajectory']['steps']:>10} {r['total_wall_seconds']:>7.2f}"
              f" {r['total_cpu_seconds']:>7.2f} {r['peak_rss_mb']:>8.0f}")
    print("\nresidual per state (status: c = converged to 1e-12, f = float64 floor)")
    print(f"{'N':>6} " + " ".join(f"{d:>10g}" for d in DPHIS))
    for r in results:
        cells = [f"{s['residual']:.1e}{s['status'][0]}" for s in r["states"]]
        print(f"{r['n']:>6} " + " ".join(f"{c:>10}" for c in cells))
    print("\nP/dphi, (z - z_iso)/sqrt(dphi), rattler fraction per state")
    for key in ("P_over_dphi", "dz_over_sqrt_dphi", "rattler_fraction"):
        for r in results:
            print(f"{key[:8]:>8} {r['n']:>6} "
                  + " ".join(f"{s[key]:>7.3f}" for s in r["states"]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 300, 900, 3600])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jax-python", default="/tmp/jaxvenv/bin/python")
    ap.add_argument("--no-jax", action="store_true")
    ap.add_argument("--worker", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker is not None:  # child process: one size, JSON on stdout
        print(json.dumps(run_size(args.worker, args.seed)))
        return 0
    results = []
    for n in args.sizes:
        done = subprocess.run([sys.executable, __file__, "--worker", str(n), "--seed",
                               str(args.seed)], capture_output=True, text=True, check=True)
        results.append(json.loads(done.stdout.strip().splitlines()[-1]))
        print(f"N={n}: {results[-1]['total_wall_seconds']:.1f} s", file=sys.stderr)
    print_table(results)
    jax = {"available": False, "why": "skipped (--no-jax)"} if args.no_jax else \
        jax_compare(args.jax_python, args.seed)
    print("\njax-md:", json.dumps(jax, indent=1))
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpu_count": os.cpu_count(), "note": "2 shared cores; wall time noisy"},
        "dphis": DPHIS, "results": results, "jax_md": jax}, indent=1))
    print(f"\nwrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
