"""Child processes of ``bench_sampler.py``: one sampler per process, its peak RSS measured.

Two kinds of child, each started as ``python _sampler_peers.py KIND ...``:

- ``hopsy DATA OUT SECONDS SEED CHAINS MIN_SAMPLING`` runs in the *peers* venv (hopsy, numpy,
  scipy; no rigidpts): it reads ``A, b, f0`` from the npz ``DATA``, does hopsy's PolyRound
  rounding and uniform coordinate hit-and-run (CHRR) on ``K`` chains, and writes the series
  of ``C = f0^ . f^`` (one state per sweep of ``dn`` steps) with the clock at every chunk
  to the npz ``OUT``. The parent computes the estimates with the same estimator as ours.
- ``ours SPEC OUT`` runs in the project's venv: it loads a cached packing, builds the region
  and runs ``Sampler.from_system(...).run(...)`` with the options of the JSON ``SPEC``,
  after loading the compiled kernels (serial and parallel) outside the clock.

The parent (:func:`run_child`) starts the child with ``Popen`` and reaps it with
``os.wait4``: ``peak_rss_mb`` is that child's own ``ru_maxrss`` (interpreter, imports and the
packing included; ``rss_before_mb`` in the result is the child's high-water mark just
before the sampler was made, so the sampler's own share is about the difference).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()


def _maxrss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


# -- children ------------------------------------------------------------------------------
def hopsy_main(data: str, out: str, seconds: float, seed: int, chains: int,
               min_sampling: float) -> None:
    """Sample until ``set-up + sampling >= seconds``, but at least ``min_sampling`` seconds
    after the set-up (so that a set-up longer than the budget still gives an ESS)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import hopsy
    d = np.load(data)
    A, b, f0 = d["A"], d["b"], d["f0"]
    n = A.shape[1]
    nf0 = np.linalg.norm(f0)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob = hopsy.Problem(-np.eye(n), np.zeros(n))
        prob = hopsy.add_equality_constraints(prob, A, b)
        prob = hopsy.round(prob)
        start = hopsy.compute_chebyshev_center(prob)
        mcs = [hopsy.MarkovChain(prob, hopsy.UniformCoordinateHitAndRunProposal,
                                 starting_point=start) for _ in range(chains)]
        rngs = [hopsy.RandomNumberGenerator(seed=seed + k) for k in range(chains)]
    setup = time.perf_counter() - t0
    dn = int(prob.A.shape[1])
    thin = max(1, dn)  # one state per sweep, as our chr's records
    series, times, counts = [], [], []
    n_samples, sampling = 8, 0.0
    while sampling < max(seconds - setup, min_sampling):
        t1 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _, states = hopsy.sample(mcs, rngs, n_samples=n_samples, thinning=thin)
        sampling += time.perf_counter() - t1
        series.append(states @ f0 / (nf0 * np.linalg.norm(states, axis=2)))
        have = sum(s.shape[1] for s in series)
        times.append(setup + sampling)
        counts.append(have)
        left = max(seconds - setup, min_sampling) - sampling
        n_samples = int(min(max(have // 2, 8), max(left * have / sampling, 8), 4000))
    np.savez(out, C=np.concatenate(series, axis=1), times=np.array(times),
             counts=np.array(counts), setup=setup, sampling=sampling, dn=dn, thin=thin,
             facets=int(prob.A.shape[0]), rss_before_mb=0.0)


def ours_main(spec_path: str, out: str) -> None:
    """One of our samplers on one region (see the module docstring)."""
    spec = json.loads(Path(spec_path).read_text())
    from rigidpts.network import ContactNetwork
    from rigidpts.packing import load_packings
    from rigidpts.sampling import Sampler
    from rigidpts.sampling.sampler import load_kernels
    from rigidpts.system import build_system

    p = load_packings(spec["packing"])[0]
    net = ContactNetwork.from_packing(p)
    size = float(p.box.max()) if spec.get("size") is None else float(spec["size"])
    system = build_system(net, size, p.box / 2)
    method, parallel = spec["method"], bool(spec.get("parallel", False))
    load_kernels(method)
    Sampler.from_arrays(np.ones((1, 4)), [1.0], method=method, seed=0, chains=2,
                        parallel=parallel).run(steps=200)  # the parallel kernel too
    rss_before = _maxrss_mb()
    t0 = time.perf_counter()
    s = Sampler.from_system(system, method, seed=spec.get("seed", 1),
                            chains=spec.get("chains", 4), parallel=parallel)
    kw = {"steps": spec["steps"]} if spec.get("steps") else {"seconds": spec["seconds"]}
    r = s.run(**kw)
    wall = time.perf_counter() - t0
    poly = r.polytope
    sampling = max(r.seconds - r.setup_seconds, 1e-9)
    res = {"n": int(system.n_contacts), "dn": int(r.nullity), "method": method,
           "setup_seconds": r.setup_seconds, "polytope_seconds": poly.get("seconds"),
           "null_method": poly.get("null_method"), "null_residual": poly.get("null_residual"),
           "seconds": r.seconds, "wall": wall, "C": r.C.mean, "se": r.C.se,
           "se_batch": r.C.se_batch, "ess": r.C.ess, "tau_steps": r.C.tau, "rhat": r.C.rhat,
           "reliable": bool(r.reliable), "samples": int(r.samples), "chains": r.chains,
           "ess_per_second": r.C.ess / r.seconds if r.seconds > 0 else 0.0,
           "ess_per_sampling_second": r.C.ess / sampling,
           "steps_per_second": r.samples / sampling, "acceptance": r.acceptance,
           "trace": [list(t) for t in r.trace], "parallel": parallel,
           "numba_threads": os.environ.get("NUMBA_NUM_THREADS"),
           "rss_before_mb": rss_before, "child_maxrss_mb": _maxrss_mb()}
    Path(out).write_text(json.dumps(res))


# -- parent side ---------------------------------------------------------------------------
def run_child(cmd: list[str], timeout: float, env: dict | None = None) -> dict:
    """Run ``cmd``; kill it after ``timeout`` s. Returns its status, wall time, peak RSS
    (``ru_maxrss`` from ``wait4``, MB) and the tail of its stderr."""
    with tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, env=env)
        killed = False
        while True:
            pid, status, ru = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() - t0 > timeout:
                proc.kill()
                killed = True
                pid, status, ru = os.wait4(proc.pid, 0)
                break
            time.sleep(0.05)
        proc.returncode = os.waitstatus_to_exitcode(status)  # reaped: keep Popen quiet
        err.seek(0)
        tail = err.read().strip().splitlines()[-3:]
    return {"rc": proc.returncode, "killed": killed, "wall": time.perf_counter() - t0,
            "peak_rss_mb": ru.ru_maxrss / 1024.0, "stderr": tail}


def run_ours_child(packing_path: Path, size: float | None, method: str, *, seconds: float | None,
             steps: int | None = None, seed: int = 1, chains: int = 4, parallel: bool = False,
             threads: int | None = None, timeout: float = 600.0) -> dict:
    """One of our samplers in a child process of this interpreter."""
    env = dict(os.environ)
    if threads is not None:
        env["NUMBA_NUM_THREADS"] = str(threads)
    with tempfile.TemporaryDirectory() as tmp:
        spec, out = Path(tmp) / "spec.json", Path(tmp) / "out.json"
        spec.write_text(json.dumps({"packing": str(packing_path), "size": size,
                                    "method": method, "seconds": seconds, "steps": steps,
                                    "seed": seed, "chains": chains, "parallel": parallel}))
        st = run_child([sys.executable, str(HERE), "ours", str(spec), str(out)], timeout, env)
        if st["rc"] != 0 or not out.exists():
            why = "killed after timeout" if st["killed"] else (st["stderr"][-1:] or ["?"])[0]
            return {"skipped": f"{method} failed: {why}", "method": method, **st}
        res = json.loads(out.read_text())
    res["peak_rss_mb"] = st["peak_rss_mb"]
    res["child_wall"] = st["wall"]
    return res


def run_hopsy(system, seconds: float, seed: int, peer_python: str | None, timeout: float,
              *, chains: int = 4, min_sampling: float = 0.0) -> dict:
    """hopsy's CHRR on ``system`` in the peers venv; estimates by our :func:`summarize`."""
    from rigidpts.sampling.diagnostics import summarize

    if not peer_python:
        return {"skipped": "no peer interpreter (create /work/peers-venv with hopsy, or pass"
                           " --peer-python)"}
    with tempfile.TemporaryDirectory() as tmp:
        data, out = Path(tmp) / "poly.npz", Path(tmp) / "out.npz"
        np.savez(data, A=system.A.toarray(), b=system.b, f0=system.f0)
        cmd = [peer_python, str(HERE), "hopsy", str(data), str(out), str(seconds), str(seed),
               str(chains), str(min_sampling)]
        env = dict(os.environ, PYTHONWARNINGS="ignore")
        st = run_child(cmd, timeout, env)
        if st["killed"]:
            return {"skipped": f"hopsy did not finish within {timeout:g} s (set-up +"
                               " sampling)", "timeout": timeout, **st}
        if st["rc"] != 0 or not out.exists():
            return {"skipped": f"hopsy failed: {(st['stderr'][-1:] or ['?'])[0]}", **st}
        with np.load(out) as z:
            d = {k: z[k] for k in z.files}
        c, setup, thin = d["C"], float(d["setup"]), int(d["thin"])
    trace = []
    for t, k in zip(d["times"], d["counts"], strict=True):
        e = summarize(c[:, k // 10:k])
        trace.append([float(t), e.mean, e.se])
    e = summarize(c[:, c.shape[1] // 10:])  # 10 % burn-in, as ours
    total = setup + float(d["sampling"])
    return {"n": int(system.n_contacts), "dn": int(d["dn"]), "method": "hopsy",
            "setup_seconds": setup, "polytope_seconds": None, "seconds": total,
            "C": e.mean, "se": e.se, "se_batch": e.se_batch, "ess": e.ess,
            "tau_steps": e.tau * thin, "rhat": e.rhat, "reliable": bool(e.reliable),
            "samples": int(c.size * thin), "chains": chains, "ess_per_second": e.ess / total,
            "ess_per_sampling_second": e.ess / max(float(d["sampling"]), 1e-9),
            "steps_per_second": c.size * thin / max(float(d["sampling"]), 1e-9),
            "trace": trace, "facets": int(d["facets"]), "over_budget": total > seconds * 1.05,
            "peak_rss_mb": st["peak_rss_mb"], "child_wall": st["wall"]}


def fmt_row(reg: dict, m: str, r: dict) -> str:
    """One line of the ESS table."""
    size = "whole" if reg["size"] is None else f"{reg['size']:g}"
    head = f"{reg['n_grains']:>4} {reg['dphi']:<5g} {size:>6} {reg.get('n', 0):>5} {reg['dn']:>4}"
    if "skipped" in r:
        return f"{head}  {m:<12} {r['skipped']}"
    poly = sum((r.get("polytope_seconds") or {}).values())
    return (f"{head}  {m:<12} {r['setup_seconds']:7.3f} {poly:7.3f} {r['seconds']:7.1f}"
            f"  {r['C']:.6f} {r['se']:8.1e} {r['ess']:9.0f} {r['ess_per_second']:9.3g}"
            f"{'' if r['reliable'] else '*'}{' ' if r['reliable'] else ''} {r['rhat']:6.3f}"
            f" {r['peak_rss_mb']:7.0f}" + ("  (over budget)" if r.get("over_budget") else ""))


def headline_ratios(regions: list[dict], methods, headline) -> dict | None:
    """ESS/s of the best of ours over chr and over hopsy on the headline region."""
    reg = next((r for r in regions if (r["n_grains"], r["dphi"], r["size"]) == headline), None)
    if reg is None:
        return None
    s = reg["samplers"]
    ok = {m: s[m]["ess_per_second"] for m in methods if "ess_per_second" in s.get(m, {})}
    best = max(ok, key=ok.get)
    out = {"region": "N = 900, dphi = 0.01, whole system", "dn": reg["dn"], "best": best,
           "best_ess_per_second": ok[best], "best_reliable": s[best]["reliable"],
           "best_over_chr": ok[best] / ok["chr"] if ok.get("chr") else None,
           "best_over_hopsy": None, "chr_over_hopsy": None}
    h = s.get("hopsy", {})
    if h.get("ess_per_second"):
        out["best_over_hopsy"] = ok[best] / h["ess_per_second"]
        out["chr_over_hopsy"] = ok.get("chr", 0) / h["ess_per_second"]
        out["hopsy_over_budget"] = h.get("over_budget")
    else:
        out["hopsy"] = h.get("skipped")
    print(f"headline (dn = {reg['dn']}): best = {best}, ESS/s {best}/chr ="
          f" {out['best_over_chr']:.3g}, {best}/hopsy = {out['best_over_hopsy']},"
          f" chr/hopsy = {out['chr_over_hopsy']}", flush=True)
    return out



def speedups(rows: list[dict]) -> dict:
    """Per method: 2 threads over 1 (parallel kernel), and over the serial kernel."""
    speed = {}
    for m in {r["method"] for r in rows}:
        g = {(r["parallel"], r["threads"]): r for r in rows if r["method"] == m}
        if all("steps_per_second" in r for r in g.values()):
            p1, p2, s1 = g[True, 1], g[True, 2], g[False, 1]
            speed[m] = {"steps_2_over_1": p2["steps_per_second"] / p1["steps_per_second"],
                        "ess_2_over_1": p2["ess_per_second"] / p1["ess_per_second"],
                        "steps_2threads_over_serial": p2["steps_per_second"]
                        / s1["steps_per_second"]}
            print(f"  {m}: 2 threads / 1 thread: steps/s x{speed[m]['steps_2_over_1']:.2f},"
                  f" ESS/s x{speed[m]['ess_2_over_1']:.2f}", flush=True)
    return speed


def prep(seed: int, packing_path, box_of) -> dict:
    """Set-up only (chr, ``steps=1``) on the N = 4096 whole system and N = 900 regions:
    ``packing_path(n, dphi)`` gives the cached packing, ``box_of(n, dphi)`` its max(L)."""
    jobs = [(4096, 0.01, None, 10.0, 1500.0, 1)]
    jobs += [(900, 0.01, f, 0.5, None, 3) for f in (0.3, 0.5, 0.7, 0.9, None)]
    rows = []
    for n, dphi, frac, t_max, mb_max, reps in jobs:
        path = packing_path(n, dphi)
        box = box_of(n, dphi)
        size = None if frac is None else frac * box
        runs = [run_ours_child(path, size, "chr", seconds=None, steps=1, seed=seed,
                               timeout=600) for _ in range(reps)]
        good = [r for r in runs if "setup_seconds" in r]
        if not good:
            rows.append({"n_grains": n, "fraction": frac, **runs[0]})
            print(f"  N={n} {frac or 'whole'}: {runs[0]['skipped']}")
            continue
        r = min(good, key=lambda r: r["setup_seconds"])
        setups = [g["setup_seconds"] for g in good]
        row = {"n_grains": n, "dphi": dphi, "fraction": frac, "size": size, "n": r["n"],
               "dn": r["dn"], "setup_seconds": float(np.median(setups)), "setup_all": setups,
               "polytope_seconds": r["polytope_seconds"], "null_method": r["null_method"],
               "null_residual": r["null_residual"],
               "peak_rss_mb": max(g["peak_rss_mb"] for g in good),
               "rss_before_mb": r["rss_before_mb"], "target_seconds": t_max,
               "target_mb": mb_max}
        row["meets"] = bool(row["setup_seconds"] < t_max) and (mb_max is None
                                                         or bool(row["peak_rss_mb"] < mb_max))
        rows.append(row)
        poly = ", ".join(f"{k} {v:.3f}" for k, v in (r["polytope_seconds"] or {}).items())
        print(f"  N={n} dphi={dphi} {'whole' if frac is None else f'{frac:g} L'}: n={r['n']}"
              f" dn={r['dn']} set-up {row['setup_seconds']:.3f} s (target < {t_max:g} s;"
              f" polytope: {poly}) {r['null_method']} residual {r['null_residual']:.1e};"
              f" peak RSS {row['peak_rss_mb']:.0f} MB (before set-up {r['rss_before_mb']:.0f})"
              + (f" (target < {mb_max:g} MB)" if mb_max else "")
              + f" -> {'meets' if row['meets'] else 'MISSES'}", flush=True)
    return {"rows": rows, "rss": "ru_maxrss of the child process (wait4)"}


def headline_hopsy(system, args, ratios: dict) -> dict:
    """hopsy alone on the headline region (its set-up outlasts the table's timeout), against
    the best of ours and chr from the ESS table (``ratios``)."""
    r = run_hopsy(system, args.seconds, args.seed, args.peer_python, args.hopsy_timeout,
                  min_sampling=args.hopsy_min_sampling)
    r.pop("trace", None)
    if r.get("ess_per_second"):
        r["best_over_hopsy"] = ratios["best_ess_per_second"] / r["ess_per_second"]
        chr_ess = ratios["best_ess_per_second"] / ratios["best_over_chr"]
        r["chr_over_hopsy"] = chr_ess / r["ess_per_second"]
    print(f"hopsy alone on the headline region: {r}", flush=True)
    return r


def plot_ess(regions: list[dict], out_dir: Path, quick: bool, headline) -> list[str]:
    """ESS/s against dn (log-log, one line per sampler; open markers: tau not reliable) and
    the SE against time on the headline region (the whole N = 900, dphi = 0.01 system)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    tag = "_quick" if quick else ""
    names = list(dict.fromkeys(m for r in regions for m in r["samplers"]))
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for i, m in enumerate(names):
        pts = sorted((r["dn"], r["samplers"][m]["ess_per_second"], r["samplers"][m]["reliable"])
                     for r in regions if r["samplers"].get(m, {}).get("ess_per_second"))
        if not pts:
            continue
        dn, ess, rel = (np.array(v) for v in zip(*pts, strict=True))
        line, = ax.loglog(dn, ess, "-", color=f"C{i}", label=m)
        ax.scatter(dn[rel], ess[rel], color=line.get_color(), zorder=3)
        ax.scatter(dn[~rel], ess[~rel], facecolors="none", edgecolors=line.get_color(),
                   zorder=3)
    ticks = sorted({r["dn"] for r in regions})
    ax.set_xticks(ticks, [str(d) for d in ticks])
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("dn (dimension of the force network ensemble)")
    ax.set_ylabel("ESS of C per second (set-up included)")
    secs = regions[0]["samplers"].get("chr", {}).get("seconds")
    ax.set_title(f"fixed wall budget ~{secs:.0f} s per sampler, 4 chains; open: tau not"
                 " reliable" if secs else "ESS/s against dn", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    files = [out_dir / f"bench_sampler_ess_vs_dn{tag}.png"]
    fig.savefig(files[0], dpi=110)
    plt.close(fig)
    reg = next((r for r in regions if (r["n_grains"], r["dphi"], r["size"]) == headline), None)
    if reg is not None:
        fig, ax = plt.subplots(figsize=(6, 4.2))
        for i, m in enumerate(names):
            tr = reg["samplers"].get(m, {}).get("trace")
            if tr:
                t = np.array(tr)
                ok = t[:, 2] > 0
                ax.loglog(t[ok, 0], t[ok, 2], "-", color=f"C{i}", label=m)
        ax.set_xlabel("seconds (set-up included)")
        ax.set_ylabel("standard error of C")
        ax.set_title(f"whole N = 900, dphi = 0.01 system, dn = {reg['dn']}", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        files.append(out_dir / f"bench_sampler_error_vs_time_dn150{tag}.png")
        fig.savefig(files[-1], dpi=110)
        plt.close(fig)
    return [str(f) for f in files]


def default_peer_python() -> str | None:
    p = Path("/work/peers-venv/bin/python")
    return str(p) if p.exists() else None


if __name__ == "__main__":
    kind, *rest = sys.argv[1:]
    if kind == "hopsy":
        data, out, secs, seed, chains, min_s = rest
        hopsy_main(data, out, float(secs), int(seed), int(chains), float(min_s))
    elif kind == "ours":
        ours_main(*rest)
    else:
        raise SystemExit(f"unknown child kind {kind!r}")
