"""Statics of frictional LAMMPS packings against friction and pressure.

For every ``(N, mu, P, seed)`` of the grid one packing
(:func:`rigidpts.generate.lammps.generate_frictional`, the ``lammps`` extra; cached in
``--store`` so a re-run only analyses) and its measurements:

- ``z`` of the non-rattlers and the rattler fraction; the sliding fraction (contacts at
  their Coulomb cone, ``|ft| >= mu fn (1 - 1e-9)``) and the mobilised fraction
  (``|ft| >= 0.95 mu fn``);
- the rigid cluster decomposition (:func:`rigidpts.analysis.rigid_clusters`): clusters,
  their sizes, floppy modes and redundant bars per body;
- ``R0``, the first square size with true ``dn > 0`` (an exact events sweep,
  :func:`rigidpts.nullity.sweep_nullity`, method ``auto``) at ``--centers`` random
  centres, against the nominal ``R0_nominal``.

Then, per ``(N, mu)``: ``nu`` of ``<R0>_g ~ <P>_g^-nu`` with its bootstrap interval over
seeds (a seed's packings at every pressure share their random start, so a resample keeps
them together; no interval with fewer than 5 seeds), and the same for ``R0_nominal``.

Writes ``packings.jsonl`` (one record per packing), ``summary.json`` and ``summary.md`` to
``--out`` (default docs/reproduction/friction/statics/) and prints the summary.

``--scan`` instead drives the same packings through the rigidity transition: every contact
whose mobilisation ``|ft| / (mu fn)`` is at least ``m`` counts as sliding (one bar), for
``m`` from 1 down to 0 (:data:`THRESHOLDS`), and the rigid clusters are found at each; it
writes ``transition.json`` and ``transition.md`` (the largest cluster's share, floppy modes
and redundant bars per body against ``m``, and the pooled cluster size distribution where
the largest cluster holds half the grains).

    python examples/frictional_statics.py [--n 256] [--mu 0.01 0.1 0.3 1 10]
        [--pressure 1e-1 3e-2 1e-2 3e-3 1e-3] [--seeds 5] [--centers 4] [--workers 2]
        [--store DIR] [--out DIR] [--scan] [--summary-only]
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from rigidpts.analysis import rigid_clusters
from rigidpts.errors import ConvergenceError
from rigidpts.network import ContactNetwork
from rigidpts.nullity import sweep_nullity
from rigidpts.packing import load_packing, save_packing
from rigidpts.scaling.fits import exponent_fit

MOBILISED = 0.95
"""``|ft| / (mu fn)`` above which a contact counts as mobilised (not as sliding)."""
THRESHOLDS = (1.0, *(round(1.0 - 0.025 * k, 3) for k in range(1, 41)))
"""Mobilisation thresholds of ``--scan``: contacts at or above one slide."""


def packing_for(n: int, mu: float, pressure: float, seed: int, store: Path):
    """The grid point's packing: from the store, else generated and stored."""
    path = store / f"n{n}_mu{mu:g}_P{pressure:g}_s{seed}.npz"
    if path.exists():
        return load_packing(path)
    from rigidpts.generate.lammps import generate_frictional

    p = generate_frictional(n, mu, pressure, seed=seed)
    store.mkdir(parents=True, exist_ok=True)
    save_packing(path, p)
    return p


def measure(task: tuple[int, float, float, int, int, str]) -> dict:
    """One packing's record."""
    n, mu, pressure, seed, centers, store = task
    try:
        p = packing_for(n, mu, pressure, seed, Path(store))
    except ConvergenceError as exc:  # recorded and counted, not dropped
        return {"n": n, "mu": mu, "P_target": pressure, "seed": seed, "failed": str(exc)}
    t0 = time.perf_counter()
    net = ContactNetwork(p)
    table = p.contact_forces
    rows = net.grains.table_rows(net)
    fn, ft = table.fn[rows], table.ft[rows]
    sliding = net.grains.sliding(net)
    with np.errstate(divide="ignore", invalid="ignore"):
        mobilisation = np.where(fn > 0, np.abs(ft) / (table.mu[rows] * fn), 0.0)
    rc = rigid_clusters(net)
    sweep = sweep_nullity(net, "events", method="auto", centers_random=centers, seed=seed)
    m = p.metadata
    return {
        "n": n, "mu": mu, "P_target": pressure, "seed": seed, "P": net.pressure,
        "generate_seconds": m["seconds"], "steps": m["steps"], "polish": m["polish"],
        "residual": net.residual, "z": net.z, "rattlers": float(np.mean(net.rattler)),
        "n_contacts": net.n_contacts,
        "sliding": float(np.mean(sliding)) if net.n_contacts else 0.0,
        "mobilised": float(np.mean(mobilisation >= MOBILISED)) if net.n_contacts else 0.0,
        "n_bodies": rc.n_bodies, "floppy_modes": rc.floppy_modes,
        "redundant_bars": rc.redundant_bars, "n_clusters": rc.n_clusters,
        "largest_fraction": rc.largest_fraction,
        "cluster_sizes": rc.sizes.tolist(),
        "R0": sweep.R0_per_center.tolist(),
        "R0_nominal": sweep.R0_nominal_per_center.tolist(),
        "saturated": int(sweep.n_saturated), "box": float(p.box.max()),
        "analysis_seconds": time.perf_counter() - t0,
    }


def scan(task: tuple[int, float, float, int, int, str]) -> dict:
    """One packing through the thresholds: clusters with every contact of mobilisation
    ``>= m`` sliding (the network's bodies and contacts, one bar per sliding contact, two
    per sticking one, as :func:`rigidpts.analysis.rigid_clusters` plays them)."""
    from rigidpts.rank.body_bar import body_bar_game

    n, mu, pressure, seed, _, store = task
    try:
        p = packing_for(n, mu, pressure, seed, Path(store))
    except ConvergenceError as exc:
        return {"n": n, "mu": mu, "P_target": pressure, "seed": seed, "failed": str(exc)}
    net = ContactNetwork(p)
    t = p.contact_forces
    rows = net.grains.table_rows(net)
    fn, ft, cone = t.fn[rows], t.ft[rows], t.mu[rows] * t.fn[rows]
    with np.errstate(divide="ignore", invalid="ignore"):
        mob = np.where(fn > 0, np.abs(ft) / cone, 0.0)
    bodies = np.flatnonzero(~net.rattler)
    body = np.full(p.n, -1, np.int64)
    body[bodies] = np.arange(len(bodies))
    u0, v0 = body[net.i], body[net.j]
    out = {"n": n, "mu": mu, "P_target": pressure, "seed": seed, "thresholds": []}
    for m in THRESHOLDS:
        slide = net.grains.sliding(net) | ((fn > 0) & (mob >= m))
        per = np.where(slide, 1, 2)
        game = body_bar_game(len(bodies), np.repeat(u0, per), np.repeat(v0, per),
                             components=True)
        sizes = np.sort(np.bincount(game.body_clusters))[::-1]
        nb, bars = len(bodies), int(per.sum())
        out["thresholds"].append({
            "m": m, "sliding": float(np.mean(slide)),
            "largest_fraction": float(sizes[0] / nb),
            "floppy_per_body": (3 * nb - game.generic_rank - 3) / nb,
            "redundant_per_body": (bars - game.generic_rank) / nb,
            "excess_per_body": (bars - 3 * (nb - 1)) / nb,
            "sizes": sizes[sizes >= 2].tolist(), "n_bodies": nb})
    return out


def summarise_scan(records: list[dict]) -> dict:
    """Per ``(N, mu, P)``: the means over seeds against ``m``; the threshold where the
    largest cluster's share crosses 1/2 and the cluster sizes pooled there (the largest
    cluster of each packing left out)."""
    good = [r for r in records if "failed" not in r]
    groups = []
    for key in sorted({(r["n"], r["mu"], r["P_target"]) for r in good}):
        rs = [r for r in good if (r["n"], r["mu"], r["P_target"]) == key]
        curve = []
        for k, m in enumerate(THRESHOLDS):
            rows = [r["thresholds"][k] for r in rs]
            curve.append({"m": m, **{q: float(f"{np.mean([x[q] for x in rows]):.4g}") for q in
                                     ("sliding", "largest_fraction", "floppy_per_body",
                                      "redundant_per_body", "excess_per_body")}})
        share = np.array([c["largest_fraction"] for c in curve])
        below = np.flatnonzero(share < 0.5)
        k_c = int(below[0]) if len(below) else None
        pooled: list[int] = []
        if k_c is not None:
            for r in rs:  # the two thresholds around the crossing
                for k in {max(k_c - 1, 0), k_c}:
                    pooled += r["thresholds"][k]["sizes"][1:]
        groups.append({"n": key[0], "mu": key[1], "P_target": key[2], "packings": len(rs),
                       "curve": curve, "m_half": THRESHOLDS[k_c] if k_c is not None else None,
                       "excess_half": curve[k_c]["excess_per_body"] if k_c is not None
                       else None,
                       "pooled_sizes": sorted(pooled, reverse=True),
                       "tau": power_law_exponent(pooled)})
    pooled_by_n = {str(n): power_law_exponent([x for g in groups if g["n"] == n
                                                for x in g["pooled_sizes"]])
                   for n in sorted({g["n"] for g in groups})}
    return {"thresholds": list(THRESHOLDS), "groups": groups, "pooled_by_n": pooled_by_n,
            "failed": [r for r in records if "failed" in r]}


def power_law_exponent(sizes: list[int], s_min: int = 3) -> dict:
    """Maximum-likelihood exponent of ``p(s) ~ s^-tau`` for the sizes ``>= s_min`` (the
    continuous approximation with the ``s_min - 1/2`` shift of Clauset, Shalizi and Newman
    2009; standard error ``(tau - 1) / sqrt(n)``), and the log-likelihood ratio against a
    geometric distribution on the same range (positive: the power law fits better)."""
    s = np.asarray([x for x in sizes if x >= s_min], float)
    if len(s) < 10:
        return {"tau": None, "se": None, "n": int(len(s)), "llr_vs_geometric": None}
    tau = 1.0 + len(s) / np.sum(np.log(s / (s_min - 0.5)))
    ll_pow = np.sum(np.log(tau - 1) - np.log(s_min - 0.5) - tau * np.log(s / (s_min - 0.5)))
    q = 1.0 / (1.0 + np.mean(s - s_min))  # geometric MLE on s >= s_min
    ll_geo = np.sum(np.log(q) + (s - s_min) * np.log1p(-q))
    return {"tau": float(tau), "se": float((tau - 1) / np.sqrt(len(s))), "n": int(len(s)),
            "llr_vs_geometric": float(ll_pow - ll_geo)}


SHOWN = (1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.0)
"""Thresholds the markdown curve table shows (the JSON has all)."""


def markdown_scan(summary: dict) -> str:
    """The largest cluster's share against the threshold, and the pooled sizes."""
    ms = [m for m in summary["thresholds"] if m in SHOWN]
    lines = ["| N | mu | P | " + " | ".join(f"m={m:g}" for m in ms) + " |",
             "|" + "---|" * (3 + len(ms))]
    for g in summary["groups"]:
        lines.append(f"| {g['n']} | {g['mu']:g} | {g['P_target']:g} | " + " | ".join(
            f"{c['largest_fraction']:.2f}" for c in g["curve"] if c["m"] in SHOWN) + " |")
    lines += ["", "| N | mu | P | m at share < 1/2 | excess bars per body there | clusters"
              " pooled | tau (s >= 3) | log L power - geometric | sizes (largest 8) |",
              "|---|---|---|---|---|---|---|---|---|"]
    for g in summary["groups"]:
        t = g["tau"]
        tau = f"{t['tau']:.2f} ± {t['se']:.2f}" if t["tau"] is not None else f"({t['n']})"
        llr = f"{t['llr_vs_geometric']:.1f}" if t["llr_vs_geometric"] is not None else ""
        ex = f"{g['excess_half']:.3f}" if g["excess_half"] is not None else ""
        lines.append(f"| {g['n']} | {g['mu']:g} | {g['P_target']:g} | {g['m_half']} | {ex} |"
                     f" {len(g['pooled_sizes'])} | {tau} | {llr} | {g['pooled_sizes'][:8]} |")
    lines += ["", "| N | clusters (s >= 3), all groups pooled | tau |", "|---|---|---|"]
    for n, t in summary["pooled_by_n"].items():
        tau = f"{t['tau']:.3f} ± {t['se']:.3f}" if t["tau"] is not None else ""
        lines.append(f"| {n} | {t['n']} | {tau} |")
    return "\n".join(lines) + "\n"


def _grid(records: list[dict], n: int, mu: float, pressures: list[float], key: str
          ) -> tuple[np.ndarray, np.ndarray]:
    """``(seeds, pressures)`` arrays of P and of the per-packing mean of ``key``."""
    seeds = sorted({r["seed"] for r in records if r["n"] == n and r["mu"] == mu})
    X = np.full((len(seeds), len(pressures)), np.nan)
    Y = np.full_like(X, np.nan)
    for r in records:
        if r["n"] == n and r["mu"] == mu and r["P_target"] in pressures:
            a, b = seeds.index(r["seed"]), pressures.index(r["P_target"])
            X[a, b], Y[a, b] = r["P"], float(np.mean(r[key]))
    return X, Y


def summarise(all_records: list[dict]) -> dict:
    """Means over seeds per grid point, and ``nu`` per ``(N, mu)``; packings whose
    generation failed are listed apart."""
    failed = [r for r in all_records if "failed" in r]
    records = [r for r in all_records if "failed" not in r]
    points = []
    for key in sorted({(r["n"], r["mu"], r["P_target"]) for r in records}):
        rs = [r for r in records if (r["n"], r["mu"], r["P_target"]) == key]
        row = {"n": key[0], "mu": key[1], "P_target": key[2], "packings": len(rs)}
        for q in ("P", "z", "rattlers", "sliding", "mobilised", "largest_fraction",
                  "generate_seconds"):
            v = np.array([r[q] for r in rs], float)
            row[q] = float(v.mean())
            row[q + "_se"] = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None
        for q in ("floppy_modes", "redundant_bars", "n_clusters"):
            row[q + "_per_body"] = float(np.mean([r[q] / r["n_bodies"] for r in rs]))
        for q in ("R0", "R0_nominal"):
            v = np.array([np.mean(r[q]) for r in rs])
            row[q] = float(v.mean())
            row[q + "_se"] = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None
        row["saturated"] = int(sum(r["saturated"] for r in rs))
        row["box"] = float(np.mean([r["box"] for r in rs]))
        points.append(row)
    fits = []
    for n, mu in sorted({(r["n"], r["mu"]) for r in records}):
        pressures = sorted({r["P_target"] for r in records if r["n"] == n and r["mu"] == mu})
        entry = {"n": n, "mu": mu, "pressures": pressures}
        for key in ("R0", "R0_nominal"):
            X, Y = _grid(records, n, mu, pressures, key)
            entry["nu" if key == "R0" else "nu_nominal"] = exponent_fit(
                X, Y, n_boot=1000, seed=1).to_dict()
        fits.append(entry)
    return {"points": points, "fits": fits, "mobilised_threshold": MOBILISED,
            "failed": failed}


def markdown(summary: dict) -> str:
    """Two tables: the grid points, and nu per (N, mu)."""
    def pm(row: dict, q: str, fmt: str = ".3g") -> str:
        se = row.get(q + "_se")
        return f"{row[q]:{fmt}}" + (f" ± {se:.2g}" if se is not None else "")

    lines = ["| N | mu | P | packings | z | rattlers | sliding | mobilised | floppy/body"
             " | redundant/body | clusters/body | largest | R0 | R0_nominal | L |",
             "|" + "---|" * 15]
    for r in summary["points"]:
        lines.append(
            f"| {r['n']} | {r['mu']:g} | {pm(r, 'P')} | {r['packings']} | {pm(r, 'z', '.4g')}"
            f" | {r['rattlers']:.3f} | {r['sliding']:.4f} | {r['mobilised']:.3f}"
            f" | {r['floppy_modes_per_body']:.3f} | {r['redundant_bars_per_body']:.3f}"
            f" | {r['n_clusters_per_body']:.3f} | {pm(r, 'largest_fraction')}"
            f" | {pm(r, 'R0')} | {pm(r, 'R0_nominal')} | {r['box']:.1f} |")
    lines += ["", "| N | mu | nu (95 % CI) | nu_nominal (95 % CI) | points | seeds |",
              "|---|---|---|---|---|---|"]
    for f in summary["fits"]:
        def ci(d: dict) -> str:
            if np.isnan(d["ci_low"]):
                return f"{d['value']:.3f} (no interval)"
            return f"{d['value']:.3f} [{d['ci_low']:.3f}, {d['ci_high']:.3f}]"
        lines.append(f"| {f['n']} | {f['mu']:g} | {ci(f['nu'])} | {ci(f['nu_nominal'])}"
                     f" | {f['nu']['n_points']} | {f['nu']['n_packings']} |")
    for r in summary["failed"]:
        lines.append(f"\nNot generated: N = {r['n']}, mu = {r['mu']:g}, P = {r['P_target']:g},"
                     f" seed {r['seed']}: {r['failed']}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[256])
    ap.add_argument("--mu", type=float, nargs="+", default=[0.01, 0.1, 0.3, 1.0, 10.0])
    ap.add_argument("--pressure", type=float, nargs="+",
                    default=[1e-1, 3e-2, 1e-2, 3e-3, 1e-3])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--centers", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--store", type=Path, default=Path("friction-store"))
    ap.add_argument("--scan", action="store_true",
                    help="the mobilisation-threshold scan through the rigidity transition")
    ap.add_argument("--summary-only", action="store_true",
                    help="the grid of the records in --out: summarise (or --scan) them, and"
                    " generate nothing new")
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).resolve().parents[1] / "docs" / "reproduction"
                    / "friction" / "statics")
    args = ap.parse_args(argv)
    tasks = [(n, mu, P, seed, args.centers, str(args.store)) for n in args.n
             for P in sorted(args.pressure, reverse=True) for mu in args.mu
             for seed in range(1, args.seeds + 1)]
    args.out.mkdir(parents=True, exist_ok=True)
    done = args.out / "packings.jsonl"
    records = [json.loads(line) for line in done.read_text().splitlines()] \
        if done.exists() else []
    if args.summary_only:  # the grid is what the records hold
        tasks = [(r["n"], r["mu"], r["P_target"], r["seed"], args.centers, str(args.store))
                 for r in records]
    if args.scan:
        # a packing whose generation failed in the statics run is not tried again
        failed = {(r["n"], r["mu"], r["P_target"], r["seed"]): r for r in records
                  if "failed" in r}
        todo = [t for t in tasks if t[:4] not in failed]
        with ProcessPoolExecutor(args.workers) as pool:
            scanned = list(pool.map(scan, todo)) + [failed[t[:4]] for t in tasks
                                                     if t[:4] in failed]
        summary = summarise_scan(scanned)
        (args.out / "transition.json").write_text(json.dumps(summary) + "\n")  # compact
        text = markdown_scan(summary)
        (args.out / "transition.md").write_text(text)
        print(text, end="")
        return 0
    have = {(r["n"], r["mu"], r["P_target"], r["seed"]) for r in records}
    todo = [] if args.summary_only else [t for t in tasks if t[:4] not in have]
    with ProcessPoolExecutor(args.workers) as pool, done.open("a") as log:
        for record in pool.map(measure, todo):
            records.append(record)
            log.write(json.dumps(record) + "\n")
            log.flush()
            if "failed" in record:
                print(f"N={record['n']} mu={record['mu']:g} P={record['P_target']:g}"
                      f" seed={record['seed']}: failed: {record['failed']}", flush=True)
                continue
            print(f"N={record['n']} mu={record['mu']:g} P={record['P']:.3g}"
                  f" seed={record['seed']}: z={record['z']:.3f}"
                  f" R0={np.mean(record['R0']):.2f}"
                  f" ({record['generate_seconds']:.0f} + {record['analysis_seconds']:.1f} s)",
                  flush=True)
    wanted = {t[:4] for t in tasks}
    records = [r for r in records if (r["n"], r["mu"], r["P_target"], r["seed"]) in wanted]
    summary = summarise(records)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    text = markdown(summary)
    (args.out / "summary.md").write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
