"""Nullity sweeps in 3D against 2D at equal N: every method over every integer size.

For disks (2D) and spheres (3D) at equal N (default 256, 512, 1024, 2048), one packing per
(N, dim, dphi) from ``generate_packing(n, dphi, seed=1, dim=d)`` (dphi = 0.01 and 0.1,
generated first and cached in benchmarks/results/packings/, so generation is never timed),
this times ``sweep_nullity(net, "all", method=m)`` at the box centre for m in auto,
generic, numeric and exact, and the events sweep (``sizes="events"``, method auto: every
entry size, exact R0). Per method it reports seconds per sweep, the number of sizes, the
cost per size, R0, and whether dn agrees with auto at every size (disagreements are
printed); then the ratio 3D / 2D at equal N.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_nullity_3d.py \\
        [--n 256 512 1024 2048] [--dphi 0.01 0.1] [--dims 2 3] [--budget 30] \\
        [--repeat 1] [--timeout 900]

Timing. ``auto`` and ``events`` are one call each (best of ``--repeat``). The per-size
methods (generic, numeric, exact) rank every size on its own, so their sweep costs the sum
of its sizes: they are timed one size per call, ``sweep_nullity(net, [R], centre, m)``,
smallest first, until ``--budget`` seconds are spent. If every size fits, that sum is the
sweep's time, and when the sum is below ``--full-call-max`` the full
``sweep_nullity(net, "all", method=m)`` is also timed (best of ``--repeat``) and reported
instead. Otherwise the sizes left are extrapolated at ``a n_contacts^3`` (a fitted to the
largest sizes measured) and the table marks the value ``*``; dn is then checked on the
measured sizes only. Every (N, dim, dphi) runs in its own subprocess, killed after
``--timeout`` seconds, so the benchmark cannot hang.

Errors of the methods that trade certainty for time: ``numeric`` reports the smallest
singular-value gap sigma_r / sigma_(r+1) over the sizes and how many were ambiguous;
``auto``/``events`` (one 50-bit prime) and ``exact`` (two 63-bit primes) report the
probability bound that the prime(s) divide the Hadamard-bounded maximal minor of the
whole-system integer matrix (which bounds every region's); ``generic`` reports the
Schwartz-Zippel bound ``(n + d + 1) / p`` of its random positions (0 where the 2D pebble
game is used: exact).

Events in 3D (issue 13). An earlier 3D script did not finish N = 512 in 15 minutes. With
``method="auto"`` the events sweep is one frontal pass, as cheap as the integer sweep
(0.12 s CPU at N = 512 in 3D, 72 % of it in the numba kernel ``run_frontal``; 1.5-2.7 s at
N = 2048, the same as the integer sweep). What does not finish is an events sweep with a
per-size method: it builds and ranks one system per entry size, about N of them (511 at
N = 512), and ``exact`` costs 0.3-2.9 s per 3D region there (99 % in python-flint's dense
``nmod_mat.rank``). Measured: 37 s for ``exact`` at N = 256 (252 events); estimated from
per-size timings at N = 512: 480-710 s per call for ``exact``, 270-430 s for ``numeric``,
so 3 repeats take 25-35 minutes. That is cost, not a defect, so this benchmark runs the
events sweep with ``auto`` only. The committed run used ``--budget 20`` (about 8 CPU
minutes for the 16 cases).

Writes benchmarks/results/bench_nullity_3d.json (with machine info).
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

# one BLAS thread: the comparisons are per core, and threaded SVD on 2 loaded cores is erratic
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from _packings import CACHE  # noqa: E402
from bench_nullity import timed_subset  # noqa: E402

OUT = Path(__file__).parent / "results" / "bench_nullity_3d.json"
PER_SIZE = ("generic", "numeric", "exact")
COLUMNS = ("auto", "events", *PER_SIZE)


def packing_path(n: int, dim: int, dphi: float, seed: int = 1) -> Path:
    """Cache file of ``generate_packing(n, dphi, seed, dim=dim)`` (dim in the name: 3D files
    never collide with the 2D ones of the other benchmarks)."""
    return CACHE / f"n{n}_d{dim}_dphi{dphi}_seed{seed}.npz"


def cached_packing(n: int, dim: int, dphi: float, seed: int = 1):
    """``generate_packing(n, dphi, seed, dim=dim)``, generated once and cached as npz;
    returns (packing, generation CPU seconds, 0 when loaded)."""
    from rigidpts.packing import load_packings, save_packings

    path = packing_path(n, dim, dphi, seed)
    if path.exists():
        return load_packings(path)[0], 0.0
    from rigidpts.generate import generate_packing

    cpu = time.process_time()
    p = generate_packing(n, dphi, seed=seed, dim=dim)
    cpu = time.process_time() - cpu
    CACHE.mkdir(parents=True, exist_ok=True)
    save_packings(path, [p])
    return p, cpu


def log2_hadamard_whole(net) -> float:
    """Upper bound on log2 |minor| of the whole-system integer matrix (stress rows
    included): the sum over columns of log2 of their norms. Every region's matrix is a
    submatrix of it (columns of norm >= 1), so the bound holds for every size."""
    from rigidpts.rank.integer import exact_separations

    D, _ = exact_separations(net)
    d = net.dim
    total = 0
    for row in D.tolist():
        sq = 2 * sum(v * v for v in row)  # force rows: -D at i, +D at j
        sq += sum((row[a] * row[b]) ** 2 for a in range(d) for b in range(a, d))
        total += sq.bit_length()  # log2 sq < bit_length(sq)
    return total / 2


def best_call(fn, repeat: int):
    """(result of the last call, best wall seconds, CPU seconds of that call)."""
    best, best_cpu, out = float("inf"), float("inf"), None
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        dt, dc = time.perf_counter() - t, time.process_time() - c
        if dt < best:
            best, best_cpu = dt, dc
    return out, best, best_cpu


def disagreements(sizes, ref, got: dict[int, int]) -> list[dict]:
    return [{"size": float(sizes[k]), "dn_auto": int(ref[k]), "dn": int(v)}
            for k, v in sorted(got.items()) if int(v) != int(ref[k])]


def run_case(n: int, dim: int, dphi: float, methods: list[str], budget: float, repeat: int,
             full_call_max: float) -> dict:
    """Every method on one packing (in this process); the JSON row of the case."""
    from rigidpts.network import ContactNetwork
    from rigidpts.nullity import sweep_nullity
    from rigidpts.rank.exact import failure_bound
    from rigidpts.rank.primes import FLINT_BITS, KERNEL_BITS, kernel_primes

    packing, _ = cached_packing(n, dim, dphi)
    net = ContactNetwork.from_packing(packing)
    center = packing.box / 2
    L = float(packing.box.max())
    for m in ("auto", *PER_SIZE):  # numba kernels, exact separations: outside every timing
        sweep_nullity(net, [2.0, 3.0], center, m)
    sweep_nullity(net, "events", center)
    log2_h = log2_hadamard_whole(net)
    row = {"n": n, "dim": dim, "dphi": dphi, "L": L, "n_contacts": int(net.n_contacts),
           "n_nonrattlers": int(net.n_nonrattlers), "pressure": float(net.pressure),
           "z": float(net.z), "log2_hadamard_whole": log2_h, "methods": {}}

    auto, t_auto, c_auto = best_call(lambda: sweep_nullity(net, "all", center, "auto"), repeat)
    sizes, ref = auto.sizes, auto.nullities
    n_cols = np.array([r.n_contacts for r in auto.records])
    filled = [r.size for r in auto.records if r.n_interior > 0]
    empty_below = min(filled)
    p_auto = failure_bound(log2_h, 1, KERNEL_BITS)
    row.update(n_sizes=len(sizes), sizes=sizes.tolist(), nullities=ref.tolist(),
               n_contacts_per_size=n_cols.tolist(), R0=auto.R0, R0_nominal=auto.R0_nominal,
               saturated=auto.saturated)
    row["methods"]["auto"] = {
        "seconds": t_auto, "cpu_seconds": c_auto, "n_sizes": len(sizes), "measured": True,
        "full_call": True, "R0": auto.R0, "agree": True, "disagreements": [],
        "error": {"failure_probability_bound": p_auto}}

    if "events" in methods:
        ev, t_ev, c_ev = best_call(lambda: sweep_nullity(net, "events", center, "auto"),
                                   repeat)
        # the events record at e_k holds on (e_k, e_(k+1)]: integer R sees the last e_k < R
        ev_sizes, ev_dn = ev.sizes, ev.nullities
        bad = []
        for k, R in enumerate(sizes):
            if auto.records[k].whole:
                got = int(ev_dn[-1])
            else:
                pos = int(np.searchsorted(ev_sizes[:-1], R, side="left")) - 1
                got = int(ev_dn[pos]) if pos >= 0 else 0
            if got != int(ref[k]):
                bad.append({"size": float(R), "dn_auto": int(ref[k]), "dn": got})
        bracket = ev.R0 < auto.R0 <= ev.R0 + 1 or ev.R0 == auto.R0 == L  # L: saturated
        row["methods"]["events"] = {
            "seconds": t_ev, "cpu_seconds": c_ev, "n_sizes": len(ev_sizes), "measured": True,
            "full_call": True, "R0": ev.R0, "R0_nominal": ev.R0_nominal,
            "agree": not bad and bracket, "disagreements": bad,
            "grid_R0_in_(R0, R0+1]": bracket,
            "error": {"failure_probability_bound": p_auto}}

    for m in PER_SIZE:
        if m not in methods:
            continue

        def one(R: float, m: str = m):
            if R < empty_below:  # no grain inside: sweep_nullity's empty record, no call
                return 0, None, False
            rec = sweep_nullity(net, [R], center, m).records[0]
            return rec.nullity, rec.gap, rec.ambiguous

        res, spent, est, complete = timed_subset(one, list(sizes), n_cols, budget)
        got = {k: v[0] for k, v in res.items()}
        entry = {"seconds": est, "cpu_seconds": None, "per_size_sum_seconds": spent,
                 "sizes_measured": len(res), "n_sizes": len(sizes), "measured": complete,
                 "full_call": False}
        if complete and spent <= full_call_max:
            full, t_full, c_full = best_call(
                lambda m=m: sweep_nullity(net, "all", center, m), repeat)
            got = dict(enumerate(full.nullities.tolist()))
            res = {k: (r.nullity, r.gap, r.ambiguous) for k, r in enumerate(full.records)}
            entry.update(seconds=t_full, cpu_seconds=c_full, full_call=True)
        bad = disagreements(sizes, ref, got)
        hits = [sizes[k] for k in sorted(got) if got[k] > 0]
        entry.update(R0=(min(float(min(hits)), L) if hits else (L if complete else None)),
                     agree=not bad, disagreements=bad)
        if m == "numeric":
            gaps = [g for _, g, _ in res.values() if g is not None and np.isfinite(g)]
            entry["error"] = {"min_gap": min(gaps) if gaps else None,
                              "n_ambiguous": int(sum(a for _, _, a in res.values()))}
        elif m == "exact":
            entry["error"] = {"failure_probability_bound": failure_bound(log2_h, 2, FLINT_BITS)}
        else:
            pebble = dim == 2  # 2D non-wrapped regions: pebble game, exact
            bound = (int(n_cols.max()) + dim + 1) / kernel_primes()[1]
            entry["error"] = {"schwartz_zippel_bound": bound,
                              "note": "0 for the 2D regions that do not wrap (pebble game)"
                              if pebble else "random positions mod p at every size"}
        row["methods"][m] = entry
    return row


def machine() -> dict:
    import flint
    import numba

    return {"platform": platform.platform(), "processor": platform.processor(),
            "python": platform.python_version(), "numpy": np.__version__,
            "numba": numba.__version__, "python-flint": flint.__version__,
            "cpu_count": os.cpu_count(), "loadavg_start": os.getloadavg(),
            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS")}


def fmt_s(entry: dict | None) -> str:
    if entry is None or entry.get("seconds") is None:
        return "-"
    return f"{entry['seconds']:.3g}" + ("" if entry["measured"] else "*")


def fmt_err(m: str, e: dict) -> str:
    err = e.get("error", {})
    if m == "numeric":
        g = err.get("min_gap")
        return f"min gap {g:.2g}, {err['n_ambiguous']} ambiguous" if g else \
            f"full rank, {err['n_ambiguous']} ambiguous"
    for key in ("failure_probability_bound", "schwartz_zippel_bound"):
        if key in err:
            where = " (wrapped/whole; else pebble game, exact)" \
                if err.get("note", "").startswith("0 for") else ""
            return f"P(wrong) <= {err[key]:.1g}{where}"
    return "-"


def print_tables(rows: list[dict], methods: list[str]) -> None:
    print("\n| dim | N | dphi | L | method | sizes | s / sweep | ms / size | R0 | dn agrees"
          " with auto | error |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "error" in r:
            print(f"| {r['dim']} | {r['n']} | {r['dphi']} | - | - | - | {r['error']} | - | - |"
                  " - | - |")
            continue
        for m in ("auto", "events", *PER_SIZE):
            if m not in r["methods"]:
                continue
            e = r["methods"][m]
            agree = "yes" if e["agree"] else f"NO ({len(e['disagreements'])} sizes)"
            if not e["measured"]:
                agree += f" (on {e['sizes_measured']} of {e['n_sizes']})"
            r0 = "-" if e["R0"] is None else f"{e['R0']:.6g}"
            print(f"| {r['dim']} | {r['n']} | {r['dphi']} | {r['L']:.2f} | {m} |"
                  f" {e['n_sizes']} | {fmt_s(e)} | {1e3 * e['seconds'] / e['n_sizes']:.3g} |"
                  f" {r0} | {agree} | {fmt_err(m, e)} |")
    print("\n`*` extrapolated past the budget (n_contacts^3 for the sizes not measured);"
          " s / sweep is wall time (best of --repeat); the JSON has CPU seconds too.")
    for r in rows:
        for m, e in r.get("methods", {}).items():
            for d in e.get("disagreements", []):
                print(f"DISAGREEMENT dim={r['dim']} N={r['n']} dphi={r['dphi']} {m}: {d}")
            if m == "events" and not e.get("grid_R0_in_(R0, R0+1]", True):
                print(f"DISAGREEMENT dim={r['dim']} N={r['n']} dphi={r['dphi']}: grid R0"
                      f" {r['R0']} not in (events R0, events R0 + 1] = ({e['R0']}, ...]")
    print("\nratio 3D / 2D at equal N (seconds per sweep; per size in brackets)\n")
    print("| N | dphi | " + " | ".join(methods) + " |")
    print("|---|---|" + "---|" * len(methods))
    by = {(r["n"], r["dim"], r["dphi"]): r for r in rows if "methods" in r}
    for (n, dim, dphi), r3 in sorted(by.items()):
        r2 = by.get((n, 2, dphi))
        if dim != 3 or r2 is None:
            continue
        cells = []
        for m in methods:
            a, b = r3["methods"].get(m), r2["methods"].get(m)
            if a is None or b is None:
                cells.append("-")
                continue
            star = "" if a["measured"] and b["measured"] else "*"
            per = (a["seconds"] / a["n_sizes"]) / (b["seconds"] / b["n_sizes"])
            cells.append(f"{a['seconds'] / b['seconds']:.3g}{star} ({per:.3g})")
        print(f"| {n} | {dphi} | " + " | ".join(cells) + " |")


def ratios(rows: list[dict]) -> list[dict]:
    by = {(r["n"], r["dim"], r["dphi"]): r for r in rows if "methods" in r}
    out = []
    for (n, dim, dphi), r3 in sorted(by.items()):
        r2 = by.get((n, 2, dphi))
        if dim != 3 or r2 is None:
            continue
        for m, a in r3["methods"].items():
            b = r2["methods"].get(m)
            if b is None:
                continue
            out.append({"n": n, "dphi": dphi, "method": m,
                        "seconds_3d": a["seconds"], "seconds_2d": b["seconds"],
                        "ratio": a["seconds"] / b["seconds"],
                        "ratio_per_size": (a["seconds"] / a["n_sizes"])
                        / (b["seconds"] / b["n_sizes"]),
                        "extrapolated": not (a["measured"] and b["measured"])})
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[256, 512, 1024, 2048])
    ap.add_argument("--dphi", type=float, nargs="+", default=[0.01, 0.1])
    ap.add_argument("--dims", type=int, nargs="+", default=[2, 3], choices=[2, 3])
    ap.add_argument("--methods", nargs="+", default=list(COLUMNS), choices=list(COLUMNS),
                    help="auto always runs: it is the reference dn")
    ap.add_argument("--budget", type=float, default=30.0,
                    help="seconds per per-size method and packing before extrapolating")
    ap.add_argument("--full-call-max", type=float, default=5.0,
                    help="also time the full sweep call of a per-size method whose sizes"
                         " summed to at most this many seconds")
    ap.add_argument("--repeat", type=int, default=1, help="best of this many full calls")
    ap.add_argument("--timeout", type=float, default=900.0,
                    help="seconds before a case's subprocess is killed")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--worker", nargs=3, metavar=("N", "DIM", "DPHI"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    methods = ["auto", *[m for m in COLUMNS if m in args.methods and m != "auto"]]
    if args.worker:
        n, dim, dphi = int(args.worker[0]), int(args.worker[1]), float(args.worker[2])
        row = run_case(n, dim, dphi, methods, args.budget, args.repeat, args.full_call_max)
        print(json.dumps(row))
        return

    t_start, cpu_children = time.perf_counter(), 0.0
    info = machine()
    generation = []
    for n in args.n:  # generate (or load) every packing first: never inside a timing
        for dim in args.dims:
            for dphi in args.dphi:
                _, cpu = cached_packing(n, dim, dphi)
                generation.append({"n": n, "dim": dim, "dphi": dphi, "cpu_seconds": cpu,
                                   "file": str(packing_path(n, dim, dphi).name)})
                what = f"generated in {cpu:.1f} s CPU" if cpu else "cached"
                print(f"packing dim={dim} N={n} dphi={dphi}: {what}", flush=True)
    rows = []
    for n in args.n:
        for dim in args.dims:
            for dphi in args.dphi:
                cmd = [sys.executable, __file__, "--worker", str(n), str(dim), str(dphi),
                       "--budget", str(args.budget), "--repeat", str(args.repeat),
                       "--full-call-max", str(args.full_call_max), "--methods", *methods]
                t = time.perf_counter()
                before = os.times()
                try:
                    proc = subprocess.run(cmd, capture_output=True, text=True,
                                          timeout=args.timeout)
                    if proc.returncode != 0:
                        last = (proc.stderr.strip().splitlines() or ["?"])[-1]
                        row = {"n": n, "dim": dim, "dphi": dphi,
                               "error": f"exit {proc.returncode}: {last}",
                               "stderr": proc.stderr[-3000:]}
                    else:
                        row = json.loads(proc.stdout.strip().splitlines()[-1])
                except subprocess.TimeoutExpired:
                    row = {"n": n, "dim": dim, "dphi": dphi,
                           "error": f"timed out after {args.timeout:g} s"}
                after = os.times()
                cpu = (after.children_user + after.children_system
                       - before.children_user - before.children_system)
                cpu_children += cpu
                row["case_wall_seconds"] = time.perf_counter() - t
                row["case_cpu_seconds"] = cpu
                rows.append(row)
                status = row.get("error", "ok")
                print(f"case dim={dim} N={n} dphi={dphi}: {status},"
                      f" {row['case_wall_seconds']:.1f} s wall, {cpu:.1f} s CPU", flush=True)
    print_tables(rows, methods)
    total = time.perf_counter() - t_start
    print(f"\ntotal {total:.0f} s wall, {cpu_children:.0f} s CPU in the case subprocesses")
    info["loadavg_end"] = os.getloadavg()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({
        "machine": info, "command": " ".join(sys.argv), "budget": args.budget,
        "full_call_max": args.full_call_max, "repeat": args.repeat, "timeout": args.timeout,
        "generation": generation, "rows": rows, "ratios_3d_over_2d": ratios(rows),
        "total_wall_seconds": total, "total_case_cpu_seconds": cpu_children}, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
