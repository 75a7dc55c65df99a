"""rigidpts' minimiser against LAMMPS FIRE and CG: same start, same energy, same stopping rule.

For each N (default 900, 4096, 16384) one random start of the default 2D mixture (1/3 of
the disks 1.4 times larger, :func:`rigidpts.generate.starts.random_packing`, seed 1) is put
at ``phi = PHI_J_ESTIMATE + 0.01``, 0.01 above the measured jamming point of this mixture
(docs/generation.md), so every start is jammed and no phi_J bisection is needed. The same
start is minimised at fixed box by

- ``rigidpts``: :func:`rigidpts.generate.minimize` (FIRE 2.0 in numba plus the Newton
  polish), ``tol`` = 1e-10 and 1e-12;
- ``lammps-fire``: LAMMPS ``min_style fire`` (FIRE 2.0) with rigidpts' FIRE parameters
  (``dt`` 0.1 to 0.4, ``tmin`` so that ``dt_min = dt_max/50``, alpha0 0.25, delay 20,
  semi-implicit Euler, half step back);
- ``lammps-cg``: LAMMPS ``min_style cg`` (Polak-Ribiere, quadratic line search), its defaults.

The energy is identical: rigidpts' ``U = (k/2)(1 - r/s)^2`` for ``r < s = R_i + R_j`` is
LAMMPS' ``pair_style harmonic/cut``, ``E = K (r_c - r)^2`` for ``r < r_c``, with
``K = k / (2 s^2)`` and ``r_c = s`` per pair of types. The worker checks it on the start:
LAMMPS' energy and per-atom forces against :func:`rigidpts.generate.fire.energy_and_forces`
(relative difference recorded; the run stops if it exceeds 1e-10).

The stopping rule is rigidpts' residual, ``ContactNetwork(p).residual = max_i |F_i| / mean
contact force`` over the non-rattlers. LAMMPS stops on ``ftol`` with ``min_modify norm max``
(the largest per-atom force), so ``ftol = tol * <f>`` with ``<f>`` the mean contact force of
rigidpts' minimum from the same start (the pattern of bench_generate.py's jax-md run). After
each LAMMPS ``minimize`` the positions come back here and the real residual is computed; if
it is still above ``tol`` (LAMMPS' minimum has a slightly different mean force, or CG's line
search gave up) another ``minimize`` continues from there with ``ftol`` scaled by
``tol / residual``, while the residual keeps improving and time is left. Only the
``minimize`` commands are timed; steps and force evaluations are summed over the rounds.
A LAMMPS run is capped at ``--cap-factor`` (10) times rigidpts' time for the same target,
at least ``--min-cap`` seconds and at most ``--max-cap``; a capped run reports how far it got.
At 1e-12 the float64 round-off floor (``1.5 ulp(L/2) / <f>``, docs/generation.md) lies above
the tolerance from a few thousand disks on; rigidpts then stops at the floor
(``status == "floor"``), LAMMPS is timed to the residual rigidpts reached, and then goes on
towards ``tol`` in what is left of the cap (``"push"`` in the JSON: how far it got).

LAMMPS lives in its own virtual environment and is never a project dependency:

    python3 -m venv /tmp/lammpsvenv && /tmp/lammpsvenv/bin/pip install lammps mpich numpy
    python benchmarks/bench_minimize_lammps.py [--sizes 900 4096 16384 65536 131072]
        [--lammps-python /tmp/lammpsvenv/bin/python] [--seed 1] [--tols 1e-10 1e-12]

LAMMPS runs as one MPI rank without OpenMP; rigidpts with its defaults (the threads used
are recorded): the serial loop below 8192 disks, the threaded loop on
``numba.get_num_threads()`` blocks of grains from 8192 on. Wall and CPU seconds are both
reported; the cores are shared, so CPU seconds are the steadier measure. Writes
benchmarks/results/bench_minimize_lammps.json (partial results after each size).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).parent / "results" / "bench_minimize_lammps.json"
# phi_J of the default 2D mixture (1/3 large, size ratio 1.4): 0.8446 +- 0.0004 at N = 1024,
# 4 seeds (docs/generation.md, "phi_J by bisection"); the starts sit 0.01 above it.
PHI_J_ESTIMATE = 0.8446
DPHI = 0.01
TOLS = (1e-10, 1e-12)
ENERGY_MATCH = 1e-10  # relative agreement required of LAMMPS' start energy and forces
# rigidpts' FIRE (rigidpts.generate.fire.minimize defaults): dt starts at 0.1, dt_max = 0.4,
# dt_min = dt_max / 50, alpha0 = 0.25, n_delay = 20, f_inc 1.1, f_dec 0.5, f_alpha 0.99.
FIRE_MODIFY = ("integrator eulerimplicit tmax 4.0 tmin 0.08 delaystep 20 dtgrow 1.1"
               " dtshrink 0.5 alpha0 0.25 alphashrink 0.99 halfstepback yes initialdelay yes")
FIRE_TIMESTEP = 0.1

# The LAMMPS side: a line-oriented server run by the LAMMPS interpreter. Commands arrive as
# JSON lines on stdin and are answered with one JSON line on stdout. Nothing of LAMMPS is
# copied here; it is driven through its documented Python module and input commands.
LAMMPS_WORKER = r'''
import json, os, re, sys, time
import numpy as np
from lammps import lammps

lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
start = None


def local_ids():
    nlocal = lmp.extract_global("nlocal")  # the arrays also hold ghost atoms past nlocal
    return np.asarray(lmp.numpy.extract_atom("id"))[:nlocal].astype(np.int64) - 1


def by_id(name):
    ids = local_ids()
    arr = np.asarray(lmp.numpy.extract_atom(name))[: len(ids)]
    out = np.empty((len(ids), 2))
    out[ids] = arr[:, :2]
    return out


def set_positions(pos):
    ids = local_ids()
    x = lmp.numpy.extract_atom("x")
    v = lmp.numpy.extract_atom("v")
    x[: len(ids), :2] = pos[ids]
    x[: len(ids), 2] = 0.0
    v[: len(ids)] = 0.0


def setup(msg):
    global start
    d = np.load(msg["npz"])
    pos, radii, k = d["positions"], d["radii"], float(d["k"])
    box = [float(b) for b in d["box"]]  # repr of a float: all 17 digits, exact
    start = np.array(pos, dtype=np.float64)
    sizes = [float(r) for r in np.unique(radii)]
    types = np.searchsorted(sizes, radii) + 1
    n = len(radii)
    for line in [
        "units lj", "dimension 2", "boundary p p p", "atom_style atomic",
        "atom_modify map array",
        f"region box block 0 {box[0]!r} 0 {box[1]!r} -0.5 0.5",
        f"create_box {len(sizes)} box", "pair_style harmonic/cut",
    ]:
        lmp.command(line)
    for a in range(len(sizes)):
        lmp.command(f"mass {a + 1} 1.0")
        for b in range(a, len(sizes)):
            s = float(sizes[a] + sizes[b])
            # E = K (rc - r)^2 = (k / 2)(1 - r/s)^2 for K = k / (2 s^2), rc = s
            lmp.command(f"pair_coeff {a + 1} {b + 1} {k / (2.0 * s * s)!r} {s!r}")
    x = np.zeros((n, 3))
    lmp.create_atoms(n, list(range(1, n + 1)), [int(t) for t in types],
                     x.ravel().tolist())
    set_positions(start)
    for line in [
        f"neighbor {msg['skin']!r} bin", "neigh_modify every 1 delay 0 check yes",
        "fix twod all enforce2d", "thermo_style custom step pe fmax fnorm",
        "thermo_modify norm no", "thermo 0", "run 0",
    ]:
        lmp.command(line)
    np.save(msg["forces"], by_id("f"))
    return {"energy": lmp.get_thermo("pe"), "version": lmp.version(),
            "mpi_ranks": lmp.extract_setting("world_size"),
            "omp_threads": os.environ.get("OMP_NUM_THREADS")}


def run(msg):
    if msg["reset"]:
        set_positions(start)
    lmp.command("reset_timestep 0")
    lmp.command(f"min_style {msg['style']}")
    lmp.command("min_modify norm max " + msg["modify"])
    lmp.command(f"timestep {msg['timestep']!r}")
    lmp.command(f"timer timeout {max(1, int(msg['timeout']))} every 100")
    lmp.command(f"log {msg['log']}")
    wall, cpu = time.perf_counter(), time.process_time()
    lmp.command(f"minimize 0.0 {msg['ftol']!r} {msg['maxiter']} {10 * msg['maxiter']}")
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    lmp.command("log none")
    text = open(msg["log"]).read()
    it = re.findall(r"Iterations, force evaluations = (\d+) (\d+)", text)
    why = re.findall(r"Stopping criterion = (.*)", text)
    np.save(msg["out"], by_id("x"))
    return {"seconds": wall, "cpu_seconds": cpu, "iterations": int(it[-1][0]),
            "evaluations": int(it[-1][1]), "stop": why[-1].strip() if why else "?",
            "fmax": lmp.get_thermo("fmax"), "energy": lmp.get_thermo("pe")}


for line in sys.stdin:
    msg = json.loads(line)
    if msg["cmd"] == "quit":
        break
    try:
        reply = setup(msg) if msg["cmd"] == "setup" else run(msg)
    except Exception as err:  # report to the parent instead of dying silently
        reply = {"error": repr(err)}
    print(json.dumps(reply), flush=True)
'''


class LammpsWorker:
    """One LAMMPS process holding the start configuration; ``minimize`` rounds on demand."""

    def __init__(self, python: str, tmp: Path) -> None:
        self.tmp = tmp
        script = tmp / "lammps_worker.py"
        script.write_text(LAMMPS_WORKER)
        # the venv's lib/ holds mpich's libmpi.so.12 (not resolved: bin/python is a symlink)
        lib = str(Path(python).absolute().parent.parent / "lib")
        env = {**os.environ, "OMP_NUM_THREADS": "1",
               "LD_LIBRARY_PATH": lib + os.pathsep + os.environ.get("LD_LIBRARY_PATH", "")}
        self.proc = subprocess.Popen([python, str(script)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=env)

    def ask(self, **msg: object) -> dict:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(json.dumps(msg) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError("LAMMPS worker died")
        reply = json.loads(line)
        if "error" in reply:
            raise RuntimeError("LAMMPS: " + reply["error"])
        return reply

    def close(self) -> None:
        try:
            self.ask(cmd="quit")
        except (RuntimeError, BrokenPipeError, json.JSONDecodeError):
            pass
        self.proc.wait(timeout=60)


def lammps_min(worker: LammpsWorker, start, style: str, target: float, tol: float,
               mean_f: float, cap: float, max_rounds: int = 8) -> dict:
    """Minimise with LAMMPS ``style`` from ``start`` until rigidpts' residual <= ``target``;
    if that is above ``tol`` (rigidpts stopped at the round-off floor), go on towards
    ``tol`` in the time left and report under ``"push"`` how far LAMMPS got."""
    from rigidpts.network import ContactNetwork

    modify = FIRE_MODIFY if style == "fire" else "line quadratic"
    total = {"seconds": 0.0, "cpu_seconds": 0.0, "iterations": 0, "evaluations": 0}
    rounds: list[dict] = []
    match: dict | None = None
    residual = float("inf")
    for goal in (target, tol) if target > tol else (target,):
        ftol = goal * mean_f
        while len(rounds) < max_rounds and cap - total["seconds"] >= 1.0:
            out = worker.tmp / "x.npy"
            got = worker.ask(cmd="run", style=style, modify=modify, reset=not rounds,
                             ftol=ftol, timeout=cap - total["seconds"], maxiter=10_000_000,
                             timestep=FIRE_TIMESTEP, log=str(worker.tmp / "log.lammps"),
                             out=str(out))
            for key in total:
                total[key] += got[key]
            net = ContactNetwork.from_packing(start.with_positions(np.load(out)))
            previous, residual = residual, net.residual
            rounds.append({"goal": goal, "ftol": ftol, "stop": got["stop"],
                           "iterations": got["iterations"],
                           "evaluations": got["evaluations"], "seconds": got["seconds"],
                           "residual": residual, "mean_force": float(net.force.mean()),
                           "fmax": got["fmax"]})
            if residual <= goal or "walltime" in got["stop"] or residual > 0.9 * previous:
                break  # reached; or out of time, or a round brought nothing: this far
            # max |F| <= ftol held (or the line search stopped): tighten towards the goal.
            ftol = min(ftol, got["fmax"]) * min(0.9, 0.98 * goal / residual)
        if match is None:
            match = {**total, "residual": residual, "reached": bool(residual <= target)}
            if not match["reached"]:
                break
    assert match is not None
    push = {**total, "residual": min(r["residual"] for r in rounds)} if target > tol else None
    return {**match, "push": push, "rounds": rounds, "cap_seconds": cap}


def rigidpts_min(start, tol: float) -> dict:
    from rigidpts.generate.fire import _floor_force, minimize
    from rigidpts.network import ContactNetwork

    cpu = time.process_time()
    r = minimize(start, tol=tol)
    cpu = time.process_time() - cpu
    net = ContactNetwork.from_packing(r.packing)
    mean_f = float(net.force.mean())
    return {"seconds": r.seconds, "cpu_seconds": cpu, "steps": r.steps,
            "newton_steps": r.newton_steps, "residual": r.residual, "status": r.status,
            "mean_force": mean_f, "floor_estimate": _floor_force(r.packing) / mean_f,
            "rattler_fraction": float(net.rattler.mean()), "z": net.z,
            "pressure": net.pressure}


def run_size(n: int, seed: int, tols: list[float], args, tmp: Path) -> dict:
    import numba

    from rigidpts.generate.fire import energy_and_forces
    from rigidpts.generate.starts import random_packing

    start = random_packing(n, PHI_J_ESTIMATE + DPHI, seed)
    worker = LammpsWorker(args.lammps_python, tmp)
    try:
        src = tmp / "start.npz"
        np.savez(src, positions=start.positions, radii=start.radii, box=start.box,
                 k=start.k)
        info = worker.ask(cmd="setup", npz=str(src), forces=str(tmp / "f.npy"), skin=0.3)
        e_ours, f_ours = energy_and_forces(start)
        f_lmp = np.load(tmp / "f.npy")
        check = {"energy_rigidpts": e_ours, "energy_lammps": info["energy"],
                 "energy_rel_diff": abs(info["energy"] - e_ours) / e_ours,
                 "force_rel_diff": float(np.abs(f_lmp - f_ours).max()
                                         / np.abs(f_ours).max())}
        if max(check["energy_rel_diff"], check["force_rel_diff"]) > ENERGY_MATCH:
            raise RuntimeError(f"LAMMPS energy differs from rigidpts': {check}")
        out = {"n": n, "seed": seed, "phi": start.phi, "box": start.box.tolist(),
               "numba_threads": numba.get_num_threads(),
               "lammps_version": info["version"], "lammps_mpi_ranks": info["mpi_ranks"],
               "energy_check": check, "tols": {}}
        for tol in tols:
            ours = rigidpts_min(start, tol)
            target = max(tol, ours["residual"])  # rigidpts at the round-off floor
            cap = min(args.max_cap, max(args.min_cap, args.cap_factor * ours["seconds"]))
            case = {"tol": tol, "target": target, "rigidpts": ours}
            for style in ("fire", "cg"):
                got = lammps_min(worker, start, style, target, tol, ours["mean_force"], cap)
                got["ratio_wall"] = got["seconds"] / ours["seconds"]
                got["ratio_cpu"] = got["cpu_seconds"] / ours["cpu_seconds"]
                case[f"lammps_{style}"] = got
                print(f"  N={n} tol={tol:g} {style}: {got['seconds']:.1f} s,"
                      f" {got['iterations']} it, residual {got['residual']:.2e}",
                      file=sys.stderr, flush=True)
            out["tols"][f"{tol:g}"] = case
        return out
    finally:
        worker.close()


def print_table(results: list[dict]) -> None:
    """Per size and tolerance: CPU seconds, steps (CG: force evaluations), residual, and
    LAMMPS' CPU time over rigidpts' (wall-time ratios are in the JSON)."""
    print(f"{'N':>7} {'tol':>6} {'target':>8} | {'rigidpts s':>10} {'steps':>7} {'resid':>8}"
          f" | {'FIRE s':>8} {'steps':>7} {'resid':>8} {'x':>6} | {'CG s':>8} {'evals':>7}"
          f" {'resid':>8} {'x':>6} | {'push F':>7} {'push CG':>7}")

    def cell(x: dict, steps: str) -> str:
        mark = "" if x["reached"] else ">"
        return (f"{x['cpu_seconds']:>8.2f} {x[steps]:>7} {x['residual']:>8.1e}"
                f" {mark + format(x['ratio_cpu'], '.2f'):>6}")

    def push(x: dict) -> str:
        return f"{x['push']['residual']:.1e}" if x.get("push") else "-"

    for r in results:
        for key, c in r["tols"].items():
            o, f, g = c["rigidpts"], c["lammps_fire"], c["lammps_cg"]
            print(f"{r['n']:>7} {key:>6} {c['target']:>8.1e} | {o['cpu_seconds']:>10.2f}"
                  f" {o['steps']:>7} {o['residual']:>8.1e} | {cell(f, 'iterations')} |"
                  f" {cell(g, 'evaluations')} | {push(f):>7} {push(g):>7}")
    print("CPU seconds; x = LAMMPS CPU / rigidpts CPU ('>': LAMMPS stopped above the target,"
          " at the time cap); push = lowest residual LAMMPS reached towards tol within the cap"
          " when rigidpts stopped at the float64 floor above tol")


def machine(lammps_python: str) -> dict:
    import numba

    import rigidpts

    return {"platform": platform.platform(), "python": platform.python_version(),
            "cpu_count": os.cpu_count(), "numpy": np.__version__,
            "numba": numba.__version__, "rigidpts": getattr(rigidpts, "__version__", "?"),
            "lammps_python": lammps_python, "load_average_at_start": os.getloadavg(),
            "note": "2 cores shared with other jobs: wall time noisy, CPU time steadier"}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[900, 4096, 16384])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tols", type=float, nargs="+", default=list(TOLS))
    ap.add_argument("--lammps-python", default="/tmp/lammpsvenv/bin/python")
    ap.add_argument("--cap-factor", type=float, default=10.0)
    ap.add_argument("--min-cap", type=float, default=30.0)
    ap.add_argument("--max-cap", type=float, default=600.0)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--table", type=Path, help="only print the table of this JSON")
    ap.add_argument("--append", action="store_true",
                    help="keep the other sizes already in --out (a size measured again"
                         " replaces its entry)")
    args = ap.parse_args(argv)
    if args.table:
        print_table(json.loads(args.table.read_text())["results"])
        return 0
    if not Path(args.lammps_python).exists():
        print(f"{args.lammps_python} not found: python3 -m venv /tmp/lammpsvenv &&"
              " /tmp/lammpsvenv/bin/pip install lammps mpich numpy", file=sys.stderr)
        return 2
    from rigidpts.generate.fire import minimize
    from rigidpts.generate.starts import random_packing

    minimize(random_packing(16, 0.9, 0))  # load the numba cache before timing
    doc = {"machine": machine(args.lammps_python), "phi_J_estimate": PHI_J_ESTIMATE,
           "dphi": DPHI, "lammps_fire_modify": FIRE_MODIFY,
           "lammps_fire_timestep": FIRE_TIMESTEP, "results": []}  # tols, caps: per result
    kept, measured = [], []
    if args.append and args.out.exists():
        kept = [r for r in json.loads(args.out.read_text())["results"]
                if r["n"] not in args.sizes]
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            t, load = time.perf_counter(), os.getloadavg()
            result = run_size(n, args.seed, args.tols, args, Path(tmp))
            result["settings"] = {"tols": args.tols, "cap_factor": args.cap_factor,
                                  "min_cap": args.min_cap, "max_cap": args.max_cap,
                                  "load_average_before": load}
            measured.append(result)
            print(f"N={n}: {time.perf_counter() - t:.0f} s", file=sys.stderr, flush=True)
            doc["results"] = sorted(kept + measured, key=lambda r: r["n"])
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(json.dumps(doc, indent=1))
    print_table(doc["results"])
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
