"""Force network ensemble samplers: ESS per second of C(R), error against run time, the
random walk's bias from f0, and HOPS (hopsy) on the same polytopes.

For regions of a 300- and a 900-grain packing (phi_J + 0.1, cached) with dn near 20, 100 and
300, every sampler runs on the same polytope in the same process with the same budget; ESS
per second counts everything from the null space on (set-up, rounding, burn-in). hopsy (the
C++ HOPS toolbox, not a rigidpts dependency) runs its uniform coordinate hit-and-run after
its own PolyRound rounding, in a child process of a separate interpreter (``--peer-python``,
default ``/work/peers-venv/bin/python``: ``python3 -m venv /work/peers-venv &&
/work/peers-venv/bin/pip install hopsy numpy scipy``) that gets ``A, b, f0`` in an npz and
imports no rigidpts; without it hopsy is skipped with the reason recorded.
On the dn = 35 region of the 900-grain packing at phi_J + 0.01 the paper's walk is run from
f0 for 10^6 steps per chain and its estimate and SE are compared with a precise CHRR value.

Run:  .venv/bin/python benchmarks/bench_sampler.py [--seconds 15] [--quick]
Writes benchmarks/results/bench_sampler.json and two PNGs next to it.

``--setup-cost`` instead times every stage of the set-up (the sparse null space of a
region, the analytic centre and rounding, the billiard's ``W W^T``, and the dense Gram eigh
and SVD of bare arrays up to 3500 contacts) on whole systems and sub-regions of 2D packings
with N = 300 to 4096 and 3D ones with N = 2048, and fits the constants of the set-up cost
model of ``rigidpts.sampling.budget`` per spatial dimension
(``benchmarks/_setup_cost.py``; writes benchmarks/results/bench_setup_cost.json; ~6 min).

``--ess-table --cores --prep`` (any of them; ~40 min in all, ``--quick`` for a smoke run
that writes ``*_quick`` files) write benchmarks/results/bench_sampler_ess.json: ESS/s of C
against dn (regions picked by exact nullity near dn = 20 .. 500) for every method of
``rigidpts.sampling.budget.METHODS`` and hopsy, each in its own child process for a fixed
wall budget (``--seconds``, set-up included; peak RSS = the child's ``ru_maxrss``), with
the headline ratios on the whole N = 900, dphi = 0.01 system (dn = 153); the parallel-chain
speed-up on 1 and 2 numba threads; and set-up time and peak RSS against their targets.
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
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from _packings import CACHE, benchmark_packings  # noqa: E402
from _sampler_peers import (  # noqa: E402
    default_peer_python,
    fmt_row,
    headline_hopsy,
    headline_ratios,
    plot_ess,
    prep,
    run_hopsy,
    run_ours_child,
    speedups,
)

from rigidpts.network import ContactNetwork  # noqa: E402
from rigidpts.nullity import sweep_nullity  # noqa: E402
from rigidpts.packing import Packing, load_packings, save_packings  # noqa: E402
from rigidpts.sampling import Sampler  # noqa: E402
from rigidpts.sampling.budget import METHODS  # noqa: E402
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


ESS_TARGETS = (20, 40, 80, 150, 300, 500)
ESS_PACKINGS = ((300, 0.01), (300, 0.1), (900, 0.01), (900, 0.1))
HEADLINE = (900, 0.01, None)  # the whole N = 900, dphi = 0.01 system, dn ~ 150


def ess_regions(targets) -> list[dict]:
    """Per target dn: a whole system within 15 % of it if any (the closest), else the
    centred sub-square with the nearest exact nullity (sweep_nullity, sizes every 0.25)."""
    cands = []
    for n, dphi in ESS_PACKINGS:
        p = dense_packing(n, dphi)
        sizes = list(np.arange(2.0, p.box.min(), 0.25)) + [float(p.box.max())]
        sw = sweep_nullity(ContactNetwork.from_packing(p), sizes, p.box / 2)
        for r in sw.records:
            whole = bool(r.size >= p.box.max())
            cands.append({"n_grains": n, "dphi": dphi, "size": None if whole else float(r.size),
                          "dn": int(r.nullity), "whole": whole})
    out = []
    for t in targets:
        wholes = [c for c in cands if c["whole"] and abs(c["dn"] - t) <= 0.15 * t]
        pool = wholes or [c for c in cands if c not in out and c["dn"] > 0]
        out.append(dict(min(pool, key=lambda c: (abs(c["dn"] - t), -c["n_grains"])), target=t))
    return out


def packing_path(n: int, dphi: float) -> Path:
    dense_packing(n, dphi)  # generated and cached if missing
    return CACHE / f"n{n}_dphi{dphi}_seed1.npz"


def ess_table(args, seconds: float, quick: bool) -> dict:
    regions = ess_regions((20, 150) if quick else ESS_TARGETS)
    methods = tuple(METHODS)
    print(f"methods: {', '.join(methods)} + hopsy; budget {seconds:g} s per sampler (set-up"
          " included); peak RSS = the child's ru_maxrss (wait4)", flush=True)
    print(f"{'N':>4} {'dphi':<5} {'R':>6} {'n':>5} {'dn':>4}  {'method':<12} {'setup':>7}"
          f" {'poly':>7} {'total':>7}  {'C':>8} {'SE':>8} {'ESS':>9} {'ESS/s':>10} {'R-hat':>6}"
          f" {'MB':>7}", flush=True)
    hopsy_off = None if args.peer_python and not args.no_hopsy else (
        "hopsy disabled (--no-hopsy)" if args.no_hopsy else "no peer interpreter")
    for reg in regions:
        path = packing_path(reg["n_grains"], reg["dphi"])
        reg["samplers"] = {}
        for m in methods:
            r = run_ours_child(path, reg["size"], m, seconds=seconds, seed=args.seed,
                               timeout=3 * seconds + 180)
            reg["samplers"][m] = r
            reg.setdefault("n", r.get("n", 0))
            print(fmt_row(reg, m, r), flush=True)
        if hopsy_off:
            r = {"skipped": hopsy_off}
        else:
            p = dense_packing(reg["n_grains"], reg["dphi"])
            size = float(p.box.max()) if reg["size"] is None else reg["size"]
            system = build_system(ContactNetwork.from_packing(p), size, p.box / 2)
            r = run_hopsy(system, seconds, args.seed, args.peer_python,
                          30.0 if quick else args.hopsy_timeout,
                          min_sampling=min(args.hopsy_min_sampling, seconds))
            if r.get("killed"):  # its set-up grows with dn: do not wait again on larger ones
                hopsy_off = f"skipped: hopsy timed out at dn = {reg['dn']}"
        reg["samplers"]["hopsy"] = r
        print(fmt_row(reg, "hopsy", r), flush=True)
    print("(* = tau not reliable: the ESS is an upper bound)")
    return {"regions": regions, "seconds_per_sampler": seconds, "methods": list(methods),
            "ratios": headline_ratios(regions, methods, HEADLINE)}


def cores(args, seconds: float) -> dict:
    path = packing_path(900, 0.01)
    rows = []
    for m in [m for m in ("chr", "billiard") if m in METHODS]:
        for parallel, threads in ((False, 1), (True, 1), (True, 2)):
            r = run_ours_child(path, None, m, seconds=seconds, seed=args.seed,
                               parallel=parallel, threads=threads, timeout=3 * seconds + 180)
            r = {k: v for k, v in r.items() if k != "trace"}
            r.update(parallel=parallel, threads=threads, load=os.getloadavg()[0])
            rows.append(r)
            print(f"  {m:9s} parallel={parallel!s:5} NUMBA_NUM_THREADS={threads}: " + (
                r["skipped"] if "skipped" in r else
                f"{r['steps_per_second']:10.4g} steps/s (4 chains), ESS/s"
                f" {r['ess_per_second']:8.3g}, R-hat {r['rhat']:.3f} (load {r['load']:.1f})"),
                flush=True)
    speed = speedups(rows)
    return {"region": "N = 900, dphi = 0.01, whole", "seconds": seconds, "rows": rows,
            "speedup": speed}


def ess_main(args) -> int:
    quick = args.quick
    seconds = 2.0 if quick else args.seconds
    path = RESULTS / "bench_sampler_ess.json"
    out = json.loads(path.read_text()) if path.exists() and not quick else {}
    if quick:
        path = RESULTS / "bench_sampler_ess_quick.json"
    t0 = time.perf_counter()
    if args.ess_table:
        out["ess_table"] = ess_table(args, seconds, quick)
        out["ratios"] = out["ess_table"].pop("ratios")
        out["figures"] = plot_ess(out["ess_table"]["regions"], RESULTS, quick, HEADLINE)
    if args.headline_hopsy and "ratios" in out:
        p = dense_packing(*HEADLINE[:2])
        system = build_system(ContactNetwork.from_packing(p), float(p.box.max()), p.box / 2)
        out["ratios"]["hopsy_separate_run"] = headline_hopsy(system, args, out["ratios"])
    if args.cores:
        print("parallel chains (numba prange), the whole N = 900, dphi = 0.01 system:")
        out["cores"] = cores(args, seconds)
    if args.prep:
        print("set-up only (chr, steps = 1), peak RSS of the child:")
        out["prep"] = prep(args.seed, packing_path,
                           lambda n, d: float(dense_packing(n, d).box.max()))
    meta = {"argv": sys.argv, "peer_python": args.peer_python, "seconds": seconds,
                   "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
                   "wall_seconds": time.perf_counter() - t0, "cpus": os.cpu_count()}
    if args.ess_table or args.cores or args.prep:
        out["meta"] = meta
    elif "hopsy_separate_run" in out.get("ratios", {}):
        out["ratios"]["hopsy_separate_run"]["meta"] = meta
    RESULTS.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1, default=lambda o: getattr(o, "item", str)()))
    print(f"wrote {path} ({meta['wall_seconds']:.0f} s)")
    return 0



def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=12.0, help="budget per sampler and region")
    ap.add_argument("--quick", action="store_true", help="300 grains, one region, 3 s")
    ap.add_argument("--no-hopsy", action="store_true")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--hopsy-timeout", type=float, default=300.0,
                    help="kill hopsy (set-up + sampling) after this many seconds")
    ap.add_argument("--hopsy-min-sampling", type=float, default=5.0,
                    help="--ess-table: hopsy samples at least this long after its set-up")
    ap.add_argument("--peer-python", default=default_peer_python(),
                    help="interpreter with hopsy (default /work/peers-venv/bin/python)")
    ap.add_argument("--ess-table", action="store_true",
                    help="ESS/s against dn, every method and hopsy (bench_sampler_ess.json)")
    ap.add_argument("--cores", action="store_true", help="parallel chains on 1 and 2 threads")
    ap.add_argument("--prep", action="store_true", help="set-up time and peak RSS targets")
    ap.add_argument("--headline-hopsy", action="store_true",
                    help="hopsy alone on the dn = 153 region (give a long --hopsy-timeout)")
    ap.add_argument("--replot", action="store_true", help="redraw the PNGs from the JSON")
    ap.add_argument("--setup-cost", action="store_true",
                    help="calibrate the set-up cost model only (bench_setup_cost.json)")
    args = ap.parse_args(argv)
    if args.setup_cost:
        RESULTS.mkdir(parents=True, exist_ok=True)
        from _setup_cost import setup_cost

        out = setup_cost(dense_packing)
        (RESULTS / "bench_setup_cost.json").write_text(json.dumps(out, indent=1))
        print(f"wrote {RESULTS / 'bench_setup_cost.json'}")
        return 0
    if args.replot:
        out = json.loads((RESULTS / "bench_sampler.json").read_text())
        print(plot(out["regions"], out["random_walk_bias"], RESULTS))
        if (RESULTS / "bench_sampler_ess.json").exists():  # and the --ess-table figures
            ess = json.loads((RESULTS / "bench_sampler_ess.json").read_text())
            print(plot_ess(ess["ess_table"]["regions"], RESULTS, False, HEADLINE))
        return 0
    if args.ess_table or args.cores or args.prep or args.headline_hopsy:
        return ess_main(args)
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
                res = run_hopsy(system, budget, args.seed, args.peer_python,
                                args.hopsy_timeout, min_sampling=budget)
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
