"""Force network ensemble samplers: ESS per second of C(R), error against run time, the
random walk's bias from f0, and HOPS (hopsy) on the same polytopes.

For regions of a 300- and a 900-grain packing (phi_J + 0.1, cached) with dn near 20, 100 and
300, every sampler runs on the same polytope in the same process with the same budget; ESS
per second counts everything from the null space on (set-up, rounding, burn-in). hopsy (the
C++ HOPS toolbox, ``pip install hopsy``, not a rigidpts dependency) runs its uniform
coordinate hit-and-run after its own PolyRound rounding; it is skipped when not importable.
On the dn = 35 region of the 900-grain packing at phi_J + 0.01 the paper's walk is run from
f0 for 10^6 steps per chain and its estimate and SE are compared with a precise CHRR value.

Run:  .venv/bin/python benchmarks/bench_sampler.py [--seconds 15] [--quick]
Writes benchmarks/results/bench_sampler.json and two PNGs next to it.

``--setup-cost`` instead times every stage of the set-up (null space by the Gram matrix and
by the SVD, analytic centre and rounding) on whole systems and sub-regions of packings with
N = 300 to 1600 and fits the constants of the set-up cost model of
``rigidpts.sampling.budget`` (writes benchmarks/results/bench_setup_cost.json; ~3 min).
"""

from __future__ import annotations

import os

# one BLAS thread: on a shared 2-core machine oversubscribed BLAS slows set-ups 10-50x
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from _packings import CACHE, benchmark_packings  # noqa: E402

from rigidpts.network import ContactNetwork  # noqa: E402
from rigidpts.nullity import sweep_nullity  # noqa: E402
from rigidpts.packing import Packing, load_packings, save_packings  # noqa: E402
from rigidpts.sampling import Sampler  # noqa: E402
from rigidpts.sampling.diagnostics import summarize  # noqa: E402
from rigidpts.system import build_system  # noqa: E402

RESULTS = Path(__file__).parent / "results"
TARGETS = (20, 100, 300)
OURS = ("chr", "hit-and-run", "random-walk")


def dense_packing(n: int, dphi: float = 0.1, seed: int = 1) -> Packing:
    """A packing at phi_J + dphi (cached like :func:`benchmark_packings`)."""
    path = CACHE / f"n{n}_dphi{dphi}_seed{seed}.npz"
    if path.exists():
        return load_packings(path)[0]
    from rigidpts.generate.jamming import generate_trajectory

    p = generate_trajectory(n, [dphi], seed).packings[0]
    CACHE.mkdir(parents=True, exist_ok=True)
    save_packings(path, [p])
    return p


def pick_regions(net: ContactNetwork, targets=TARGETS) -> list[tuple[float, int]]:
    """Sizes at the box centre whose dn is nearest each target (within a factor 1.5)."""
    box = net.packing.box
    sizes = list(np.arange(2.0, box.min(), 0.25)) + [float(box.max())]
    sweep = sweep_nullity(net, sizes, box / 2)
    out = []
    for t in targets:
        best = min(sweep.records, key=lambda r: abs(r.nullity - t))
        if t / 1.5 <= best.nullity <= 1.5 * t and best.size not in [s for s, _ in out]:
            out.append((float(best.size), int(best.nullity)))
    return out


def run_ours(system, method: str, seconds: float, seed: int) -> dict:
    t0 = time.perf_counter()
    r = Sampler.from_system(system, method, seed=seed).run(seconds=seconds)
    return {"C": r.C.mean, "se": r.C.se, "se_batch": r.C.se_batch, "ess": r.C.ess,
            "tau_steps": r.C.tau, "rhat": r.C.rhat, "reliable": r.reliable,
            "samples": r.samples, "seconds": r.seconds, "setup_seconds": r.setup_seconds,
            "ess_per_second": r.ess_per_second, "acceptance": r.acceptance,
            "trace": [list(t) for t in r.trace], "wall": time.perf_counter() - t0,
            "ess_per_sampling_second": r.C.ess / max(r.seconds - r.setup_seconds, 1e-9)}


def run_hopsy(system, seconds: float, seed: int, timeout: float) -> dict:
    """hopsy in a child process (its set-up cannot be interrupted in-process), killed after
    ``timeout`` seconds; a kill is reported as a lower bound on its set-up time."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        data, out = Path(tmp) / "poly.npz", Path(tmp) / "out.json"
        np.savez(data, A=system.A.toarray(), b=system.b, f0=system.f0)
        cmd = [sys.executable, __file__, "--hopsy-child", str(data), str(out),
               str(seconds), str(seed)]
        try:
            subprocess.run(cmd, timeout=timeout, check=True, capture_output=True, text=True)
        except subprocess.TimeoutExpired:
            return {"skipped": f"hopsy did not finish within {timeout:g} s (set-up + sampling)",
                    "timeout": timeout}
        except subprocess.CalledProcessError as exc:
            tail = (exc.stderr or "").strip().splitlines()[-1:] or ["?"]
            return {"skipped": f"hopsy failed: {tail[0]}"}
        return json.loads(out.read_text())


def hopsy_child(data: str, out: str, seconds: float, seed: int, chains: int = 4) -> None:
    """Body of :func:`run_hopsy`: uniform CHRR after PolyRound rounding, C of every sample."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import hopsy
    except Exception as exc:  # not installed, or broken: the benchmark goes on without it
        Path(out).write_text(json.dumps({"skipped": f"hopsy not importable: {exc}"}))
        return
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
    dn = prob.A.shape[1]
    thin = max(1, dn)
    series: list[np.ndarray] = []
    trace = []
    n_samples, sampling = 8, 0.0
    while sampling < seconds:
        t1 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _, states = hopsy.sample(mcs, rngs, n_samples=n_samples, thinning=thin)
        sampling += time.perf_counter() - t1
        series.append(states @ f0 / (nf0 * np.linalg.norm(states, axis=2)))
        c = np.concatenate(series, axis=1)
        e = summarize(c[:, c.shape[1] // 10:])
        trace.append([setup + sampling, e.mean, e.se])
        rate = c.shape[1] / sampling
        n_samples = int(min(max(c.shape[1] // 2, 8), max((seconds - sampling) * rate, 8), 4000))
    c = np.concatenate(series, axis=1)
    e = summarize(c[:, c.shape[1] // 10:])  # thinned states: ESS in states as for ours
    total = setup + sampling
    Path(out).write_text(json.dumps({
        "C": e.mean, "se": e.se, "se_batch": e.se_batch, "ess": e.ess,
        "tau_steps": e.tau * thin, "rhat": e.rhat, "reliable": e.reliable,
        "samples": int(c.size * thin), "seconds": total, "setup_seconds": setup,
        "ess_per_second": e.ess / total, "trace": trace, "dn": int(dn),
        "ess_per_sampling_second": e.ess / max(sampling, 1e-9),
        "facets": int(prob.A.shape[0])}))


def warm_up() -> None:
    """Load the compiled kernels once so that no region pays for it."""
    for m in OURS:
        Sampler.from_arrays(np.ones((1, 4)), [1.0], method=m, seed=0).run(steps=200)


def random_walk_bias(seconds_ref: float, steps_max: int, seed: int) -> dict:
    p = benchmark_packings(900)[0.01]
    net = ContactNetwork.from_packing(p)
    system = build_system(net, 24.0, p.box / 2)
    ref = Sampler.from_system(system, "chr", seed=seed).run(seconds=seconds_ref)
    rw = Sampler.from_system(system, "random-walk", seed=seed + 1)
    rows = []
    checkpoints = [s for s in (10**4, 3 * 10**4, 10**5, 3 * 10**5, 10**6, 3 * 10**6)
                   if s <= steps_max]
    for target in checkpoints:
        r = rw.run(steps=target - rw.steps)
        per_chain = rw.chain_estimates("C")
        paper = rw.estimate("C", burn_fraction=0.0)  # the paper: every step from f0 counts
        paper_chains = rw.chain_estimates("C", burn_fraction=0.0)
        rows.append({
            "steps": rw.steps, "seconds": r.seconds, "C": r.C.mean, "se": r.C.se,
            "tau_steps": r.C.tau, "reliable": r.reliable, "rhat": r.C.rhat,
            "z_pooled": (r.C.mean - ref.C.mean) / r.C.se,
            "chains": [{"C": e.mean, "se": e.se, "tau_steps": e.tau,
                        "z": (e.mean - ref.C.mean) / e.se} for e in per_chain],
            "no_burn_in": {"C": paper.mean, "se": paper.se,
                           "z_pooled": (paper.mean - ref.C.mean) / paper.se,
                           "chains_z": [(e.mean - ref.C.mean) / e.se for e in paper_chains]}})
        nb = rows[-1]["no_burn_in"]
        print(f"  walk {rw.steps:>8d} steps/chain: C = {r.C.mean:.6f} +- {r.C.se:.1e}"
              f" (ref {ref.C.mean:.6f} +- {ref.C.se:.1e}); z = {rows[-1]['z_pooled']:+.1f},"
              f" single walks {[round(c['z'], 1) for c in rows[-1]['chains']]};"
              f" no burn-in: z = {nb['z_pooled']:+.1f}, single"
              f" {[round(z, 1) for z in nb['chains_z']]}; tau = {r.C.tau:.3g}", flush=True)
    return {"region": {"n_grains": 900, "dphi": 0.01, "size": 24.0, "nullity": ref.nullity,
                       "n_contacts": system.n_contacts},
            "reference": {"method": "chr", "C": ref.C.mean, "se": ref.C.se, "ess": ref.C.ess,
                          "seconds": ref.seconds},
            "walk": rows, "step": 0.05, "acceptance": r.acceptance}


SETUP_POINTS = ((300, 0.01), (300, 0.001), (900, 0.01), (900, 0.001), (1600, 0.01),
                (1600, 0.001))
SETUP_FRACTIONS = (0.6, 1.0)  # region sides as fractions of max(L); 1.0 = whole system


def setup_cost() -> dict:
    """Time each stage of a sampler's set-up on packing regions; fit the cost model's
    constants (:mod:`rigidpts.sampling.budget`): ``eigh ~ n^3`` (the Gram null space),
    ``svd ~ m n^2`` (its fallback), ``start ~ n dn^2`` (analytic centre, rounding, chr
    engine) and ``prep ~ n`` (face check, start point). One BLAS thread."""
    import scipy.linalg as sla
    import scipy.sparse as sp

    from rigidpts.rank.numeric import null_space
    from rigidpts.sampling.polytope import prepare_polytope

    warm_up()
    points = []
    for n_grains, dphi in SETUP_POINTS:
        p = dense_packing(n_grains, dphi)
        net = ContactNetwork.from_packing(p)
        for frac in SETUP_FRACTIONS:
            system = build_system(net, float(p.box.max()) * frac, p.box / 2)
            a = sp.csr_matrix(system.A)
            t0 = time.perf_counter()
            gram = (a.T @ a).tocsr()
            bound = float(np.max(np.abs(gram).sum(axis=1)))
            sla.eigh(gram.toarray(), subset_by_value=(-np.inf, 1e-6 * bound), driver="evr",
                     check_finite=False)
            t_eigh = time.perf_counter() - t0
            t0 = time.perf_counter()
            null_space(a)
            t_svd = time.perf_counter() - t0
            poly = prepare_polytope(system.A, system.b, system.f0)
            t_prep = poly.seconds["face"] + poly.seconds["interior"]
            t0 = time.perf_counter()
            if poly.dn:
                Sampler(poly, "chr", seed=0)._start()
            t_start = time.perf_counter() - t0
            m, n = a.shape
            row = {"n_grains": n_grains, "dphi": dphi, "size": float(p.box.max()) * frac,
                   "m": int(m), "n": int(n), "dn": poly.dn,
                   "null_space_method": poly.rank.method if poly.rank else None,
                   "eigh": t_eigh, "svd": t_svd, "start": t_start, "prep": t_prep}
            points.append(row)
            print(f"  N={n_grains} dphi={dphi} R={row['size']:.1f}: m={m} n={n} dn={poly.dn}"
                  f" eigh {t_eigh:.3f} s, svd {t_svd:.3f} s, start {t_start:.3f} s,"
                  f" prep {t_prep:.3f} s ({row['null_space_method']})", flush=True)

    def ratio(key, scale, keep):
        vals = [r[key] / scale(r) for r in points if keep(r)]
        return float(np.median(vals)), float(np.min(vals)), float(np.max(vals))

    big = lambda r: r["n"] >= 1000  # noqa: E731 - the cubic terms dominate only there
    fit = {"eigh_per_n3": ratio("eigh", lambda r: r["n"] ** 3, big),
           "svd_per_mn2": ratio("svd", lambda r: r["m"] * r["n"] ** 2, big),
           "start_per_ndn2": ratio("start", lambda r: r["n"] * r["dn"] ** 2,
                                   lambda r: r["dn"] >= 50),
           "prep_per_n": ratio("prep", lambda r: r["n"], big)}
    for k, (med, lo, hi) in fit.items():
        print(f"  {k}: median {med:.3g} (min {lo:.3g}, max {hi:.3g})")
    return {"points": points, "fit_median_min_max": fit,
            "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS")}


def plot(regions: list[dict], bias: dict | None, out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    k = len(regions)
    fig, axes = plt.subplots(1, k, figsize=(3.6 * k, 3.4), squeeze=False)
    for ax, reg in zip(axes[0], regions, strict=True):
        for name, res in reg["samplers"].items():
            if "trace" not in res:
                continue
            t = np.array(res["trace"])
            ok = t[:, 2] > 0
            ax.loglog(t[ok, 0], t[ok, 2], "-", label=name)
        ax.set_title(f"N={reg['n_grains']}, R={reg['size']:g}, dn={reg['nullity']}", fontsize=9)
        ax.set_xlabel("seconds (set-up included)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].set_ylabel("standard error of C(R)")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    path = out_dir / "bench_sampler_error_vs_time.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    files.append(str(path))
    if bias:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        w = bias["walk"]
        steps = np.array([r["steps"] for r in w])
        ax.errorbar(steps, [r["C"] for r in w], yerr=[r["se"] for r in w], fmt="o-",
                    label="random walk from f0, 4 chains, 10 % burn-in", capsize=3)
        if all("no_burn_in" in r for r in w):
            ax.errorbar(steps * 1.08, [r["no_burn_in"]["C"] for r in w],
                        yerr=[r["no_burn_in"]["se"] for r in w], fmt="s--", capsize=3,
                        label="the same, every step from f0 counted (paper)")
        ref = bias["reference"]
        ax.axhspan(ref["C"] - 2 * ref["se"], ref["C"] + 2 * ref["se"], color="C1", alpha=0.4,
                   label="chr reference (2 SE)")
        ax.set_xscale("log")
        ax.set_xlabel("steps per chain")
        ax.set_ylabel("C(R)")
        ax.set_title(f"dn = {bias['region']['nullity']}: the walk's estimate and SE", fontsize=9)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = out_dir / "bench_sampler_random_walk_bias.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(str(path))
    return files


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=12.0, help="budget per sampler and region")
    ap.add_argument("--quick", action="store_true", help="300 grains, one region, 3 s")
    ap.add_argument("--no-hopsy", action="store_true")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--hopsy-timeout", type=float, default=150.0,
                    help="kill hopsy (set-up + sampling) after this many seconds")
    ap.add_argument("--hopsy-child", nargs=4, help=argparse.SUPPRESS)
    ap.add_argument("--replot", action="store_true", help="redraw the PNGs from the JSON")
    ap.add_argument("--setup-cost", action="store_true",
                    help="calibrate the set-up cost model only (bench_setup_cost.json)")
    args = ap.parse_args(argv)
    if args.setup_cost:
        RESULTS.mkdir(parents=True, exist_ok=True)
        out = setup_cost()
        (RESULTS / "bench_setup_cost.json").write_text(json.dumps(out, indent=1))
        print(f"wrote {RESULTS / 'bench_setup_cost.json'}")
        return 0
    if args.replot:
        out = json.loads((RESULTS / "bench_sampler.json").read_text())
        print(plot(out["regions"], out["random_walk_bias"], RESULTS))
        return 0
    if args.hopsy_child:
        data, out, secs, seed = args.hopsy_child
        hopsy_child(data, out, float(secs), int(seed))
        return 0
    seconds = 3.0 if args.quick else args.seconds
    t_start = time.perf_counter()
    warm_up()
    packs = [(300, 0.1, dense_packing(300))] + ([] if args.quick else
                                               [(900, 0.1, dense_packing(900))])
    regions = []
    for n, dphi, packing in packs:
        net = ContactNetwork.from_packing(packing)
        picks = pick_regions(net, TARGETS[:1] if args.quick else TARGETS)
        for size, dn in picks:
            system = build_system(net, size, packing.box / 2)
            print(f"N={n} dphi={dphi} R={size:g}: n={system.n_contacts}, dn={dn}", flush=True)
            reg = {"n_grains": n, "dphi": dphi, "size": size, "nullity": dn,
                   "n_contacts": system.n_contacts, "samplers": {}}
            budget = seconds * max(1.0, dn / 100.0)  # tau grows ~ dn^2: longer for dn ~ 300
            reg["seconds_per_sampler"] = budget
            for m in OURS:
                reg["samplers"][m] = res = run_ours(system, m, budget, args.seed)
                print(f"  {m:12s} C = {res['C']:.6f} +- {res['se']:.1e}  ESS {res['ess']:8.0f}"
                      f"  tau {res['tau_steps']:9.3g}  ESS/s {res['ess_per_second']:9.3g}"
                      f"  reliable {res['reliable']}  set-up {res['setup_seconds']:.2f} s",
                      flush=True)
            if not args.no_hopsy:
                res = run_hopsy(system, budget, args.seed, args.hopsy_timeout)
                reg["samplers"]["hopsy"] = res
                if "skipped" in res:
                    print(f"  hopsy: {res['skipped']}")
                else:
                    print(f"  {'hopsy':12s} C = {res['C']:.6f} +- {res['se']:.1e}  ESS"
                          f" {res['ess']:8.0f}  tau {res['tau_steps']:9.3g}  ESS/s"
                          f" {res['ess_per_second']:9.3g}  reliable {res['reliable']}"
                          f"  set-up {res['setup_seconds']:.2f} s ({res['facets']} facets)",
                          flush=True)
            s = reg["samplers"]
            reg["ratio_chr_over_random_walk"] = (s["chr"]["ess_per_second"]
                                                 / s["random-walk"]["ess_per_second"])
            if "hopsy" in s and "skipped" not in s["hopsy"]:
                reg["ratio_chr_over_hopsy"] = (s["chr"]["ess_per_second"]
                                               / s["hopsy"]["ess_per_second"])
            regions.append(reg)
    bias = None
    if not args.quick:
        print("random walk from f0 on the dn = 35 region (N = 900, dphi = 0.01, R = 24):")
        bias = random_walk_bias(20.0, 10**6, args.seed)

    print()
    header = (f"{'N':>4} {'R':>6} {'dn':>4} {'n':>5} | " + " | ".join(
        f"{m:>11}" for m in (*OURS, "hopsy")) + " | chr/rw   chr/hopsy")
    print("ESS per second of C(R), set-up included (* = tau not reliable: ESS is an upper"
          " bound)")
    print(header)
    for reg in regions:
        cells = []
        for m in (*OURS, "hopsy"):
            res = reg["samplers"].get(m, {})
            if "ess_per_second" not in res:
                cells.append(f"{'-':>11}")
            else:
                star = "" if res["reliable"] else "*"
                cells.append(f"{res['ess_per_second']:>10.3g}{star or ' '}")
        ratio_h = reg.get("ratio_chr_over_hopsy")
        print(f"{reg['n_grains']:>4} {reg['size']:>6g} {reg['nullity']:>4} {reg['n_contacts']:>5}"
              f" | " + " | ".join(cells) + f" | {reg['ratio_chr_over_random_walk']:>7.3g}"
              f"   {ratio_h if ratio_h is None else f'{ratio_h:.3g}'}")
    RESULTS.mkdir(parents=True, exist_ok=True)
    files = plot(regions, bias, RESULTS)
    out = {"seconds_per_sampler": seconds, "regions": regions, "random_walk_bias": bias,
           "total_seconds": time.perf_counter() - t_start, "figures": files}
    (RESULTS / "bench_sampler.json").write_text(json.dumps(out, indent=1))
    print(f"wrote {RESULTS / 'bench_sampler.json'} and {', '.join(files)}"
          f" ({out['total_seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
