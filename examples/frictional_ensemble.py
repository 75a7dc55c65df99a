"""The frictional force network ensemble of LAMMPS packings: C(R), q0, C - q0 against R/R0,
and the distribution of contact forces P(f) against the packings' own.

For every ``(N, mu, P, seed)`` of the grid, one packing from the store of
``examples/frictional_statics.py`` (:func:`rigidpts.generate.lammps.generate_frictional`, the
``lammps`` extra; generated and stored when missing). ``mu = 0`` is the frictionless limit:
every loaded contact slides with ``ft = 0``, the polytope is the frictionless one and ``C``
is the paper's. LAMMPS's damped relaxation of frictionless disks does not reach its
kinetic-energy floor at ``P = 0.001`` (2e6 steps, N = 256), so the ``mu = 0`` packings are
this library's own (``generate_trajectory``, FIRE, compressed from phi_J to ``dphi = P /
P_PER_DPHI``), written as frictional packings with ``mu = 0`` and ``ft = 0``: the same
frictional code path, whose ensemble equals the frictionless sampler's
(``tests/sampling/test_lift.py``). Per packing, at ``--centers`` random centres (drawn from
the seed):

- ``R0`` and ``R0_nominal``, the first sizes with true and nominal ``dn > 0`` (an exact
  events sweep, :func:`rigidpts.nullity.sweep_nullity`);
- :func:`rigidpts.sampling.correlate` on squares of side ``SIZES`` mean diameters (those
  below the box): ``C(R)``, ``q0``, ``C - q0``, ``eta_bar2`` and the counting model, with
  ``--seconds`` per region (the whole system, ``q0``, gets up to 10 times more until it
  is reliable). ``C`` and ``eta`` are those of the contact forces ``(fn, ft / mu)``
  (:func:`rigidpts.sampling.lift.coulomb_lift`);
- the whole system sampled once more with its networks kept (``--pf-seconds``): the normal
  forces ``fn / <fn>`` and the tangential ``|ft| / <|ft|>`` of the sticking contacts, in the
  ensemble and in the packing, as histograms and as tail fits
  (:func:`rigidpts.scaling.force_tails.fit_force_tail`, pooled over seeds).

Then per ``(N, mu, P)``: the mean over packings and centres of ``C``, ``C - q0`` and
``(C - q0) / (1 - q0)`` against ``R`` and ``R / R0`` (the collapse), ``q0``, ``R0`` and
``nu`` of ``<R0> ~ P^-nu`` per ``(N, mu)`` (bootstrap over seeds, as in the statics
example; none with fewer than 5 seeds). Errors: each packing's value is its mean over the
centres (its connected values with its own ``q0``, counted once), and the error is the
standard error of the mean over the packings (seeds), which holds the sampling error and
the geometric spread together.

Writes ``records.jsonl`` (one record per packing), ``summary.json``, ``summary.md`` and
``collapse.png`` (C - q0 against R / R0, and P(fn)) to ``--out`` (default
docs/reproduction/friction/ensemble/).

    python examples/frictional_ensemble.py [--n 256 1024] [--mu 0 0.1 1 10]
        [--pressure 0.1 0.01 0.001] [--seeds 3] [--centers 2] [--seconds 1.5]
        [--pf-seconds 4] [--workers 2] [--store DIR] [--out DIR] [--summary-only]
        [--append]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from rigidpts.errors import ConvergenceError, ParameterError
from rigidpts.network import ContactNetwork
from rigidpts.nullity import sweep_nullity
from rigidpts.sampling import Sampler, correlate
from rigidpts.scaling.fits import exponent_fit
from rigidpts.scaling.force_tails import fit_force_tail
from rigidpts.system import build_system

sys.path.insert(0, str(Path(__file__).parent))
from frictional_statics import packing_for  # noqa: E402  (the same store and names)

SIZES = (2.0, 3.0, 4.0, 6.0, 8.0, 11.0, 16.0, 22.0)
"""Square sides in mean grain diameters."""
BINS = np.linspace(0.0, 8.0, 81)
"""Histogram bins of ``f / <f>``."""
X_MIN = 1.0
"""Start of the fitted tails, in units of the mean force."""
TAIL_KEEP = 800
"""Tail values kept per packing and force (drawn at random from the kept networks: they are
block ends, a few autocorrelation times apart, and count as independent in the AIC)."""


P_PER_DPHI = 0.35
"""``P / dphi`` of harmonic disks near jamming (0.29-0.43 from dphi = 1e-6 to 0.1): the mu = 0
packings are made at ``dphi = P / P_PER_DPHI`` and keep their measured pressure."""


def frictionless_limit(n: int, pressure: float, seed: int, store: Path):
    """A frictionless jammed packing (this library's FIRE) as a frictional packing with
    ``mu = 0``: every loaded contact slides with ``ft = 0``."""
    from rigidpts.grains import FrictionalDisks
    from rigidpts.packing import ContactForces, Packing, load_packing, save_packing

    path = store / f"fire_n{n}_P{pressure:g}_s{seed}.npz"
    if path.exists():
        return load_packing(path)
    from rigidpts.generate.jamming import generate_trajectory

    p = generate_trajectory(n, [min(pressure / P_PER_DPHI, 0.3)], seed).packings[0]
    net = ContactNetwork(p)
    table = ContactForces(net.i, net.j, net.force, np.zeros(net.n_contacts), 0.0)
    out = Packing(p.positions, p.radii, p.box, p.k, {**p.metadata, "pressure_target": pressure},
                  grain_model=FrictionalDisks(), contact_forces=table)
    store.mkdir(parents=True, exist_ok=True)
    save_packing(path, out)
    return out


def forces_of(net: ContactNetwork, unknowns: np.ndarray, contacts: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """``fn`` of every contact and ``ft`` of the sticking ones, from networks of unknowns
    (last axis: the columns of ``contacts``, contact-major)."""
    counts = net.unknown_counts[contacts]
    first = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    stick = first[counts == 2]
    return unknowns[..., first], unknowns[..., stick + 1]


def measure(task: tuple) -> dict:
    """One packing's record."""
    n, mu, pressure, seed, n_centers, seconds, pf_seconds, store = task
    try:
        p = (frictionless_limit(n, pressure, seed, Path(store)) if mu == 0
             else packing_for(n, mu, pressure, seed, Path(store)))
    except ConvergenceError as exc:  # recorded and counted, not dropped
        return {"n": n, "mu": mu, "P_target": pressure, "seed": seed, "failed": str(exc)}
    t0 = time.perf_counter()
    net = ContactNetwork(p)
    box = p.box
    centers = np.random.default_rng(seed).random((n_centers, 2)) * box
    sweep = sweep_nullity(net, "events", method="auto", centers=centers)
    diameter = 2.0 * float(np.mean(p.radii))
    sizes = [s * diameter for s in SIZES if s * diameter < float(box.min())]
    # force: a region whose set-up outlasts its budget (a loaded machine) runs past it, as
    # in a study; its set-up seconds are in the record
    corr = correlate(net, sizes, centers=centers, seconds=seconds, seed=seed, force=True)
    regions = [{"center": list(r.center), "size": r.size, "n_unknowns": r.n_contacts,
                "nullity": r.nullity, "C": r.C, "C_se": r.C_se, "eta_bar2": r.eta_bar2,
                "C_model": r.C_model, "C_model_nominal": r.C_model_nominal,
                "reliable": r.reliable, "exact": r.exact, "bounded": r.bounded,
                "seconds": r.seconds, "setup_seconds": r.setup_seconds}
               for r in corr.records]
    q0 = corr.q0[0]
    # P(f): the whole system's networks, kept
    whole = build_system(net, float(box.max()), box / 2)
    s = Sampler.from_system(whole, "auto", seed=seed + 17, keep_forces=True)
    res = s.run(seconds=pf_seconds, force=True)
    kept = s.networks()
    kept = kept[:, kept.shape[1] // 10:].reshape(-1, whole.n_unknowns)
    fn_e, ft_e = forces_of(net, kept, whole.contacts)
    fn_0, ft_0 = forces_of(net, whole.f0, whole.contacts)
    mean_fn = float(fn_0.mean())
    mean_ft = float(np.abs(ft_0).mean()) if ft_0.size else 0.0
    rng = np.random.default_rng(seed)

    def compact(x: np.ndarray) -> dict:
        """A histogram of ``x`` and up to TAIL_KEEP of its tail values (for pooled fits)."""
        x = x.ravel()
        tail = x[x >= X_MIN]
        if len(tail) > TAIL_KEEP:
            tail = rng.choice(tail, TAIL_KEEP, replace=False)
        return {"n": int(x.size), "tail_fraction": float(np.mean(x >= X_MIN)) if x.size else 0.0,
                "hist": np.histogram(x, BINS)[0].tolist(),
                "tail": [float(f"{v:.5g}") for v in np.sort(tail)]}
    return {
        "n": n, "mu": mu, "P_target": pressure, "seed": seed, "P": net.pressure,
        "z": net.z, "box": float(box.max()), "diameter": diameter,
        "n_unknowns_whole": whole.n_unknowns,
        "sliding": float(np.mean(net.unknown_counts == 1)),
        "R0": sweep.R0_per_center.tolist(), "R0_nominal": sweep.R0_nominal_per_center.tolist(),
        "q0": q0["C"], "q0_se": q0["C_se"], "q0_reliable": q0["reliable"],
        "dn_whole": q0["nullity"], "regions": regions,
        "tied_whole": res.tied,
        "pf": {"C": res.C.mean, "C_se": res.C.se, "ess": res.C.ess, "snapshots": len(kept),
               "seconds": res.seconds, "method": res.method,
               "mean_fn": mean_fn, "mean_ft": mean_ft,
               "fn_ensemble": compact(fn_e / mean_fn),
               "ft_ensemble": compact(np.abs(ft_e) / mean_ft) if mean_ft else None,
               "fn_packing": compact(fn_0 / mean_fn),
               "ft_packing": compact(np.abs(ft_0) / mean_ft) if mean_ft else None},
        "seconds": time.perf_counter() - t0,
    }


def _mean_se(values: list[float]) -> tuple[float, float]:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else \
        float("nan")


def _tail(parts: list[dict | None]) -> dict | None:
    """The tail fits of the pooled tail values of several packings (the forces are already
    in units of each packing's mean)."""
    parts = [p for p in parts if p]
    x = np.concatenate([np.asarray(p["tail"], dtype=float) for p in parts]) if parts else []
    if len(x) < 50:
        return None
    try:
        t = fit_force_tail(x, X_MIN, mean=1.0)
    except ParameterError as exc:  # too few forces in the tail: say so
        return {"error": str(exc)}
    out = t.to_dict()
    out["tail_fraction"] = float(np.mean([p["tail_fraction"] for p in parts]))
    return out


def summarize_grid(records: list[dict]) -> dict:
    """Per (N, mu, P): C(R), C - q0, q0, R0; per (N, mu): nu; the P(f) tails."""
    ok = [r for r in records if "failed" not in r]
    groups: dict[tuple, list[dict]] = {}
    for r in ok:
        groups.setdefault((r["n"], r["mu"], r["P_target"]), []).append(r)
    rows = []
    for (n, mu, pt), recs in sorted(groups.items()):
        # per packing: its mean over centres at each size (a packing's q0 counted once)
        by_size: dict[float, list[tuple[float, float, float]]] = {}
        for r in recs:
            r0 = float(np.mean(r["R0"]))
            for size_d in SIZES:
                at = [g for g in r["regions"] if abs(g["size"] - size_d * r["diameter"]) < 1e-9
                      and g["bounded"] and np.isfinite(g["C"])]
                if at:
                    c = float(np.mean([g["C"] for g in at]))
                    by_size.setdefault(size_d, []).append((
                        c, c - r["q0"], size_d * r["diameter"] / r0,
                        (c - r["q0"]) / (1.0 - r["q0"])))
        curve = []
        for size_d, vals in sorted(by_size.items()):
            c, c_se = _mean_se([v[0] for v in vals])
            y, y_se = _mean_se([v[1] for v in vals])
            z, z_se = _mean_se([v[3] for v in vals])
            curve.append({"size_d": size_d, "R_over_R0": float(np.mean([v[2] for v in vals])),
                          "C": c, "C_se": c_se, "connected": y, "connected_se": y_se,
                          "scaled": z, "scaled_se": z_se, "packings": len(vals)})
        q0, q0_se = _mean_se([r["q0"] for r in recs])
        r0, r0_se = _mean_se([float(np.mean(r["R0"])) for r in recs])
        r0n, r0n_se = _mean_se([float(np.mean(r["R0_nominal"])) for r in recs])
        kinds = ("fn_ensemble", "ft_ensemble", "fn_packing", "ft_packing")
        parts = {k: [r["pf"][k] for r in recs] for k in kinds}
        hist = {}
        for k, ps in parts.items():
            ps = [p for p in ps if p]
            counts = np.sum([p["hist"] for p in ps], axis=0) if ps else np.zeros(len(BINS) - 1)
            total = sum(p["n"] for p in ps)
            hist[k] = (counts / max(total, 1) / np.diff(BINS)).tolist()
        rows.append({
            "n": n, "mu": mu, "P_target": pt, "packings": len(recs),
            "P": float(np.mean([r["P"] for r in recs])),
            "z": float(np.mean([r["z"] for r in recs])),
            "sliding": float(np.mean([r["sliding"] for r in recs])),
            "dn_whole": float(np.mean([r["dn_whole"] for r in recs])),
            "q0": q0, "q0_se": q0_se, "R0": r0, "R0_se": r0_se, "R0_nominal": r0n,
            "R0_nominal_se": r0n_se, "curve": curve,
            "hist": hist, "bins": BINS.tolist(),
            "tails": {k: _tail(ps) for k, ps in parts.items()},
        })
    nus = []
    for n in sorted({r["n"] for r in rows}):
        for mu in sorted({r["mu"] for r in rows if r["n"] == n}):
            per_seed: dict[int, dict[float, tuple[float, float]]] = {}
            for r in ok:
                if r["n"] == n and r["mu"] == mu:
                    per_seed.setdefault(r["seed"], {})[r["P_target"]] = (
                        r["P"], float(np.mean(r["R0"])))
            pts = sorted({pt for d in per_seed.values() for pt in d})
            if len(pts) < 2:
                continue
            groups_ = [[d[pt] for pt in pts if pt in d] for d in per_seed.values()]
            P = np.array([[g[0] for g in grp] for grp in groups_ if len(grp) == len(pts)])
            R = np.array([[g[1] for g in grp] for grp in groups_ if len(grp) == len(pts)])
            if len(P) == 0:
                continue
            fit = exponent_fit(P, R, n_boot=1000, seed=1)
            ci = [float(c) for c in fit.ci]
            nus.append({"n": n, "mu": mu, "seeds": len(P), "nu": float(fit.value),
                        "interval": ci if np.all(np.isfinite(ci)) else None,
                        "why_no_interval": fit.ci_reason})
    return {"rows": rows, "nu": nus}


def markdown(summary: dict) -> str:
    lines = ["# The frictional force network ensemble of LAMMPS packings", "",
             "Written by `examples/frictional_ensemble.py`. C and eta are those of the contact"
             " forces (fn, ft / mu); mu = 0: every contact slides, the frictionless"
             " ensemble, and C is the paper's. Errors: the spread over packings.", "",
             "## q0, R0 and the whole-system nullity", "",
             "| N | mu | P | packings | z | sliding | dn whole | q0 | R0 | R0 nominal |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in summary["rows"]:
        lines.append(f"| {r['n']} | {r['mu']:g} | {r['P_target']:g} | {r['packings']} |"
                     f" {r['z']:.3f} | {r['sliding']:.3f} | {r['dn_whole']:.0f} |"
                     f" {r['q0']:.4f} ± {r['q0_se']:.4f} | {r['R0']:.2f} ± {r['R0_se']:.2f} |"
                     f" {r['R0_nominal']:.2f} ± {r['R0_nominal_se']:.2f} |")
    lines += ["", "## nu of <R0> ~ P^-nu", "", "| N | mu | seeds | nu | 95 % interval |",
              "|---|---|---|---|---|"]
    for v in summary["nu"]:
        iv = "–" if v["interval"] is None else f"[{v['interval'][0]:.3f}, {v['interval'][1]:.3f}]"
        lines.append(f"| {v['n']} | {v['mu']:g} | {v['seeds']} | {v['nu']:.3f} | {iv} |")
    lines += ["", "## C(R) and C - q0 against R / R0", "",
              "| N | mu | P | R / d | R / R0 | C | C - q0 | (C - q0) / (1 - q0) |",
              "|---|---|---|---|---|---|---|---|"]
    for r in summary["rows"]:
        for c in r["curve"]:
            lines.append(f"| {r['n']} | {r['mu']:g} | {r['P_target']:g} | {c['size_d']:g} |"
                         f" {c['R_over_R0']:.2f} | {c['C']:.4f} ± {c['C_se']:.4f} |"
                         f" {c['connected']:.4f} ± {c['connected_se']:.4f} |"
                         f" {c['scaled']:.3f} ± {c['scaled_se']:.3f} |")
    lines += ["", "## Tails of P(f) (x = f / <f> >= 1): the model of least AIC", "",
              "| N | mu | P | force | ensemble: best (stretched beta) | dAIC exp / gauss |"
              " packing: best (stretched beta) | dAIC exp / gauss |",
              "|---|---|---|---|---|---|---|---|"]
    for r in summary["rows"]:
        for part in ("fn", "ft"):
            e, p = r["tails"][f"{part}_ensemble"], r["tails"][f"{part}_packing"]

            def cell(t):
                if not t or "error" in t:
                    return "–", "–"
                return (f"{t['best']} ({t['fits']['stretched']['beta']:.2f})",
                        f"{t['delta_aic']['exponential']:.1f} / {t['delta_aic']['gaussian']:.1f}")
            (eb, ed), (pb, pd) = cell(e), cell(p)
            lines.append(f"| {r['n']} | {r['mu']:g} | {r['P_target']:g} | {part} | {eb} | {ed} |"
                         f" {pb} | {pd} |")
    return "\n".join(lines) + "\n"


def figure(summary: dict, path: Path) -> None:
    """``(C - q0) / (1 - q0)`` against R / R0 for every mu, one curve per (N, P); and P(fn)
    of the ensemble and of the packings at the largest N."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = summary["rows"]
    mus = sorted({r["mu"] for r in rows})
    ns = sorted({r["n"] for r in rows})
    fig, axes = plt.subplots(2, len(mus), figsize=(3.2 * len(mus), 6.0), squeeze=False)
    for k, mu in enumerate(mus):
        ax, bx = axes[0, k], axes[1, k]
        for r in rows:
            if r["mu"] != mu or not r["curve"]:
                continue
            x = [c["R_over_R0"] for c in r["curve"]]
            y = [c["scaled"] for c in r["curve"]]
            e = [c["scaled_se"] for c in r["curve"]]
            style = "-o" if r["n"] == ns[-1] else "--s"
            ax.errorbar(x, y, yerr=e, fmt=style, ms=3, lw=1,
                        label=f"N={r['n']}, P={r['P_target']:g}")
            if r["n"] == ns[-1]:
                mid = 0.5 * (np.asarray(r["bins"][1:]) + np.asarray(r["bins"][:-1]))
                bx.semilogy(mid, r["hist"]["fn_ensemble"], "-", lw=1,
                            label=f"ensemble, P={r['P_target']:g}")
                bx.semilogy(mid, r["hist"]["fn_packing"], ":", lw=1,
                            label=f"packing, P={r['P_target']:g}")
        ax.set_xscale("log")
        ax.set_title(f"mu = {mu:g}")
        ax.set_xlabel("R / R0")
        ax.set_ylabel("(C - q0) / (1 - q0)")
        ax.legend(fontsize=6)
        bx.set_xlabel("fn / <fn>")
        bx.set_ylabel(f"P(fn), N = {ns[-1]}")
        bx.set_ylim(1e-4, 2)
        bx.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[256, 1024])
    ap.add_argument("--mu", type=float, nargs="+", default=[0.0, 0.1, 1.0, 10.0])
    ap.add_argument("--pressure", type=float, nargs="+", default=[0.1, 0.01, 0.001])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--centers", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=1.5)
    ap.add_argument("--pf-seconds", type=float, default=4.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--store", type=Path, default=Path("friction-store"))
    ap.add_argument("--out", type=Path, default=Path(__file__).parents[1] / "docs" /
                    "reproduction" / "friction" / "ensemble")
    ap.add_argument("--summary-only", action="store_true",
                    help="summarise the records.jsonl in --out again")
    ap.add_argument("--append", action="store_true",
                    help="add to the records.jsonl in --out (a packing measured again"
                         " replaces its record)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "records.jsonl"
    if args.summary_only:
        records = [json.loads(line) for line in path.read_text().splitlines()]
    else:
        tasks = [(n, mu, P, seed, args.centers, args.seconds, args.pf_seconds, str(args.store))
                 for n in args.n for mu in args.mu for P in args.pressure
                 for seed in range(1, args.seeds + 1)]
        old = ([json.loads(line) for line in path.read_text().splitlines()]
               if args.append and path.exists() else [])
        todo = {(n, mu, P, seed) for n, mu, P, seed, *_ in tasks}
        records = [r for r in old if (r["n"], r["mu"], r["P_target"], r["seed"]) not in todo]
        t0 = time.perf_counter()
        with ProcessPoolExecutor(args.workers) as pool, path.open("w") as out:
            for rec in records:
                out.write(json.dumps(rec) + "\n")
            for rec in pool.map(measure, tasks):
                records.append(rec)
                out.write(json.dumps(rec) + "\n")
                out.flush()
                state = rec.get("failed") or (f"q0 = {rec['q0']:.4f}, R0 = "
                                              f"{np.mean(rec['R0']):.2f}, {rec['seconds']:.0f} s")
                print(f"N={rec['n']} mu={rec['mu']:g} P={rec['P_target']:g} seed={rec['seed']}:"
                      f" {state} ({time.perf_counter() - t0:.0f} s)", flush=True)
    summary = summarize_grid(records)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1))
    (args.out / "summary.md").write_text(markdown(summary))
    figure(summary, args.out / "collapse.png")
    print(markdown(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
