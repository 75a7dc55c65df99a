"""Budgets against wall time: ``rigidpts sample --seconds T`` from N = 100 to 4096 (2D).

For 2D packings at ``phi_J + 0.01`` (generated once and cached, ``_packings.py``) this runs
``rigidpts sample FILE --size S --center L/2 L/2 --seconds T --json`` in this process (so
that the one-time loading of the compiled kernels, which no budget pays, happens once) on
the whole system (``--size 1000``, the command of issue 26) and on a centred square of
side ``0.6 max(L)``, for T = 5, 15, 30 s, and records the wall time of the command (file,
network, region, set-up and sampling: everything ``--seconds`` covers; the kernel loading
it reports is subtracted), the set-up estimate, the set-up and sampling seconds, and
wall / T. A run whose set-up is estimated above T is refused before any work (exit 2, the
estimate in the message): its row says so, with the time the refusal took.

``--blas`` measures the BLAS policy instead: the set-up of the N = 4096 whole system
(sparse null space, analytic centre, rounding) on 1 and on 2 BLAS threads
(``RIGIDPTS_BLAS_THREADS``), each in a fresh process, on the machine as it is ("idle") and
with the other core loaded by a busy loop ("loaded").

    python benchmarks/bench_budget.py [--n 100 400 1600 4096] [--budgets 5 15 30]
    python benchmarks/bench_budget.py --blas [--n 4096]
    python benchmarks/bench_budget.py --n 4096 --budgets 60 --append   # add rows

Writes benchmarks/results/bench_budget.json (the ``--blas`` rows under ``"blas"``; a run
of one mode keeps the other's rows).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _packings import benchmark_packings  # noqa: E402

from rigidpts.packing import save_packing  # noqa: E402

OUT = Path(__file__).parent / "results" / "bench_budget.json"
DPHI = 0.01
REGION_FRACTION = 0.6
SETUP_SCRIPT = """
import sys, time
sys.path.insert(0, {bench!r})
from _packings import benchmark_packings
from rigidpts.network import ContactNetwork
from rigidpts.sampling import Sampler
from rigidpts.system import build_system
p = benchmark_packings({n})[{dphi}]
net = ContactNetwork.from_packing(p)
system = build_system(net, 1000.0, p.box / 2)
s = Sampler.from_system(system, seed=0)
s.load_kernels()
t0 = time.perf_counter()
s._setup(None, True)
print(time.perf_counter() - t0, s.poly.n_free, s.poly.dn)
"""


def sample_row(path: Path, n: int, box, size: float, budget: float, seed: int) -> dict:
    """One ``rigidpts sample --seconds budget`` in this process: wall time and its parts."""
    from rigidpts.cli.main import main

    argv = ["sample", str(path), "--size", f"{size:.6g}", "--center", f"{box[0] / 2:.6g}",
            f"{box[1] / 2:.6g}", "--seconds", f"{budget:g}", "--seed", str(seed), "--json"]
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    wall = time.perf_counter() - t0
    row = {"N": n, "region": "whole" if size >= max(box) else f"{REGION_FRACTION} L",
           "size": size, "budget": budget, "code": code}
    if code != 0:
        row.update(refused=True, wall=wall, ratio=wall / budget,
                   message=err.getvalue().strip().splitlines()[-1])
        return row
    res = json.loads(out.getvalue())
    wall -= res["kernel_load_seconds"]  # one-time machine code: outside every budget
    row.update(refused=False, wall=wall, ratio=wall / budget, n_contacts=res["n_contacts"],
               cli_wall=res["wall_seconds"] - res["kernel_load_seconds"],
               nullity=res["nullity"], method=res["method"], seconds=res["seconds"],
               setup_seconds=res["setup_seconds"], region_seconds=res["region_seconds"],
               setup_estimate=res["setup_estimate_seconds"],
               sampling_seconds=res["sampling_seconds"], steps=res["steps"],
               samples=res["samples"], C=res["C"]["mean"], C_se=res["C"]["se"],
               reliable=res["reliable"])
    return row


def budget_rows(ns: list[int], budgets: list[float], seed: int) -> list[dict]:
    rows = []
    tmp = Path(tempfile.mkdtemp(prefix="bench_budget_"))
    # warm up: the imports of the first command and every walk's kernels, paid once per
    # process before any clock of the contract starts
    p = benchmark_packings(100)[DPHI]
    save_packing(tmp / "warm.npz", p)
    for size in ("1000", "4"):
        for method in ("auto", "chr", "billiard"):
            with contextlib.redirect_stdout(io.StringIO()), \
                    contextlib.redirect_stderr(io.StringIO()):
                from rigidpts.cli.main import main

                main(["sample", str(tmp / "warm.npz"), "--size", size, "--steps", "20",
                      "--method", method, "--json"])
    for n in ns:
        p = benchmark_packings(n)[DPHI]
        path = tmp / f"n{n}.npz"
        save_packing(path, p)
        box = [float(x) for x in p.box]
        for size in (1000.0, REGION_FRACTION * max(box)):
            for budget in budgets:
                row = sample_row(path, n, box, size, budget, seed)
                rows.append(row)
                print(_line(row), flush=True)
    return rows


def _line(r: dict) -> str:
    head = f"{r['N']:6d} {r['region']:>7s} {r['budget']:5g}"
    if r["refused"]:
        return f"{head}  refused in {r['wall']:.2f} s: {r['message'][:90]}"
    return (f"{head} {r['n_contacts']:6d} {r['nullity']:5d} {r['method']:>8s}"
            f" {r['setup_estimate']:8.2f} {r['setup_seconds']:7.2f} {r['sampling_seconds']:7.2f}"
            f" {r['seconds']:7.2f} {r['wall']:7.2f} {r['ratio']:6.3f}")


HEADER = ("     N  region     T      n    dn   method  est.set  set-up  sample"
          " seconds    wall wall/T")


def _setup_seconds(n: int, threads: int, timeout: float) -> dict:
    env = dict(os.environ, RIGIDPTS_BLAS_THREADS=str(threads))
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.pop(var, None)  # the policy alone decides
    script = SETUP_SCRIPT.format(bench=str(Path(__file__).parent), n=n, dphi=DPHI)
    try:
        done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                              text=True, timeout=timeout, check=True)
    except subprocess.TimeoutExpired:
        return {"seconds": None, "timed_out": timeout}
    sec, n_free, dn = done.stdout.split()
    return {"seconds": float(sec), "n_free": int(n_free), "dn": int(dn)}


def blas_rows(n: int, timeout: float) -> list[dict]:
    benchmark_packings(n)  # generate outside the timings
    rows = []
    for load in ("idle", "loaded"):
        busy = None
        if load == "loaded":
            busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        try:
            for threads in (1, 2):
                r = {"N": n, "machine": load, "blas_threads": threads,
                     **_setup_seconds(n, threads, timeout)}
                rows.append(r)
                sec = f"> {timeout:g}" if r["seconds"] is None else f"{r['seconds']:.2f}"
                print(f"{n:6d} {load:>7s} {threads:3d} threads: set-up {sec} s", flush=True)
        finally:
            if busy is not None:
                busy.terminate()
                busy.wait()
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[100, 400, 1600, 4096])
    ap.add_argument("--budgets", type=float, nargs="+", default=[5.0, 15.0, 30.0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--blas", action="store_true", help="measure the BLAS policy instead")
    ap.add_argument("--timeout", type=float, default=600.0, help="per --blas set-up")
    ap.add_argument("--append", action="store_true",
                    help="add the rows to those of the JSON instead of replacing them")
    args = ap.parse_args(argv)
    old = json.loads(OUT.read_text()) if OUT.exists() else {}
    result = {"machine": {"platform": platform.platform(), "python": platform.python_version(),
                          "cpu_count": os.cpu_count(),
                          "load_average": list(os.getloadavg()),
                          "note": "2 cores shared with other jobs; wall time noisy"},
              "dphi": DPHI, "rows": old.get("rows", []), "blas": old.get("blas", [])}
    if args.blas:
        new = [r for n in args.n for r in blas_rows(n, args.timeout)]
        result["blas"] = (result["blas"] if args.append else []) + new
    else:
        print(HEADER)
        new = budget_rows(args.n, args.budgets, args.seed)
        result["rows"] = (result["rows"] if args.append else []) + new
        measured = [r["ratio"] for r in result["rows"]]
        print(f"largest wall/T: {max(measured):.3f} over {len(measured)} runs"
              f" ({sum(r['refused'] for r in result['rows'])} refused up front)")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=1))
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
