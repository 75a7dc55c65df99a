"""Does a biased force network ensemble give C(R) a tail with a length?

Reads the tables ``rigidpts study report --figures DIR`` writes for a study with
``[measure.correlation] bias = [...]`` (by default the committed ones in
docs/reproduction/biased/): ``correlation_N<N>.csv`` (flat), ``correlation_N<N>_<measure>.csv``
(each biased measure) and ``r0_per_packing.csv`` (the exact R0 of every packing). For every
(N, dphi, measure) it fits the tail of the connected function ``y = C(R) - q0`` beyond the
geometry-averaged R0, ``R0 <= R < L`` (the whole system, where ``y = 0`` by construction, is
left out), with a power law and a stretched exponential weighted by the standard errors over
packings (:func:`rigidpts.scaling.tails.compare_tails`: AIC, the length ``xi`` with its
bootstrap interval, and the verdict), and again on the inner window ``R0 <= R <= L/2``.

``y`` must vanish at ``R = L``, so the tail bends down near the box whatever the measure:
a stretched exponential with ``xi`` of order ``L`` is the box, not a length of the
ensemble. A fit counts as a length *inside* the system (``inside``) only if
``compare_tails`` finds a length and the upper end of its ``xi`` interval is below ``L/2``.

Prints the table, writes ``tails.json``, ``tails.md`` and ``ratio_to_flat.csv`` (each
measure's connected function over the flat one, per R), and draws C(R), C - q0 against
R / R0 and eta_bar^2 per measure. With ``--store`` it also writes ``reliability.csv``
from the study store: per (N, measure) the sampled regions, the fraction whose error bar
is reliable, the largest SE and the CPU time.

    python examples/biased_tails.py                                  # the committed tables
    python examples/biased_tails.py --tables out/biased-report --store out/biased
"""

from __future__ import annotations

import argparse
import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from rigidpts.errors import ParameterError
from rigidpts.scaling.tails import compare_tails

TABLES = Path(__file__).resolve().parents[1] / "docs" / "reproduction" / "biased"
MIN_POINTS = 4  # the stretched exponential has 3 parameters: a fit needs at least 4 points


def load(tables: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every correlation table of ``tables`` in one frame (column ``bias``), and the
    geometry-averaged exact R0 per (n, dphi)."""
    frames = []
    for path in sorted(tables.glob("correlation_N*.csv")):
        if not re.fullmatch(r"correlation_N\d+(?:_.+)?\.csv", path.name):
            continue
        df = pd.read_csv(path)
        if "bias" not in df:
            df["bias"] = "flat"
        frames.append(df)
    if not frames:
        raise FileNotFoundError(f"no correlation_N*.csv in {tables}")
    corr = pd.concat(frames, ignore_index=True)
    r0 = pd.read_csv(tables / "r0_per_packing.csv")
    r0 = r0.groupby(["n", "dphi"], as_index=False)["R0"].mean()
    return corr, r0


WINDOWS = {"tail": 1.0, "inner": 0.5}
"""The fitted windows: ``R0 <= R < L`` and ``R0 <= R <= L/2``."""


def tail_points(rows: pd.DataFrame, r0: float, r_max: float = math.inf
                ) -> tuple[np.ndarray, ...]:
    """``R``, ``y = C - q0`` and its SE over packings on ``R0 <= R < L`` and ``R <= r_max``
    (sizes whose error is zero, every packing still at ``C = 1``, carry no information and
    are left out)."""
    t = rows[(~rows["whole"]) & (rows["size"] >= r0) & (rows["size"] <= r_max)
             & (rows["connected_se"] > 0)]
    return (t["size"].to_numpy(float), t["connected"].to_numpy(float),
            t["connected_se"].to_numpy(float))


def analyse(corr: pd.DataFrame, r0: pd.DataFrame, n_boot: int = 300, seed: int = 0,
            window: str = "tail") -> list[dict]:
    """One row per (n, dphi, measure): the tail comparison on ``window``
    (:data:`WINDOWS`), or why there is none."""
    out = []
    R0 = {(int(a), float(b)): float(c) for a, b, c in r0[["n", "dphi", "R0"]].itertuples(
        index=False)}
    for (n, dphi, bias), rows in corr.groupby(["n", "dphi", "bias"], sort=True):
        r0v = R0.get((int(n), float(dphi)), math.nan)
        whole = rows[rows["whole"]]
        L = float(whole["size"].iloc[0]) if len(whole) else float(rows["size"].max())
        R, y, se = tail_points(rows, r0v, WINDOWS[window] * L)
        base = {"n": int(n), "dphi": float(dphi), "bias": str(bias), "window": window,
                "L": L, "R0": r0v,
                "q0": float(whole["C"].iloc[0]) if len(whole) else math.nan,
                "q0_se": float(whole["C_se"].iloc[0]) if len(whole) else math.nan,
                "points": len(R), "r_max": float(R.max()) if len(R) else math.nan}
        if len(R) < MIN_POINTS:
            out.append(base | {"length": False, "inside": False,
                               "reason": f"{len(R)} tail points (< {MIN_POINTS})"})
            continue
        try:
            cmp = compare_tails(R, y, se, n_boot=n_boot, seed=seed)
        except ParameterError as exc:
            out.append(base | {"length": False, "inside": False, "reason": str(exc)})
            continue
        st, pw = cmp.stretched, cmp.power
        out.append(base | {
            "length": bool(cmp.length), "reason": cmp.reason,
            "inside": bool(cmp.length and cmp.xi_ci[1] < 0.5 * L),
            "delta_aic": cmp.delta_aic, "weight_stretched": cmp.weights["stretched"],
            "a": pw.params["a"], "a_se": pw.errors["a"], "chi2_power": pw.chi2,
            "xi": st.params["xi"], "xi_ci": list(cmp.xi_ci), "b": st.params["b"],
            "chi2_stretched": st.chi2, "dof_power": pw.dof, "dof_stretched": st.dof})
    return out


def ratios(corr: pd.DataFrame, r0: pd.DataFrame) -> pd.DataFrame:
    """Per (n, dphi, measure, R >= R0, R < L): the ratio of the measure's connected function
    to the flat one, ``(C - q0)_bias / (C - q0)_flat``, with its error (the two errors in
    quadrature: the measures were sampled in independent runs). A bias that only rescales
    the tail gives a ratio independent of R; a new length would make it drift with R."""
    flat = corr[corr["bias"] == "flat"].set_index(["n", "dphi", "size"])
    R0 = r0.set_index(["n", "dphi"])["R0"]
    out = []
    for (n, dphi, bias), rows in corr[corr["bias"] != "flat"].groupby(["n", "dphi", "bias"]):
        for rec in rows[~rows["whole"]].itertuples(index=False):
            key = (n, dphi, rec.size)
            if key not in flat.index or rec.size < R0.get((n, dphi), math.inf):
                continue
            f = flat.loc[key]
            if not f["connected"] > 0:
                continue
            q = rec.connected / f["connected"]
            se = abs(q) * math.hypot(rec.connected_se / rec.connected if rec.connected else 0,
                                     f["connected_se"] / f["connected"])
            out.append({"n": int(n), "dphi": float(dphi), "bias": bias, "size": rec.size,
                        "ratio": q, "ratio_se": se})
    return pd.DataFrame(out)


def markdown(rows: list[dict]) -> str:
    """The table of every fit: one line per (N, dphi, measure)."""
    head = ("| N | dphi | measure | window | R0 | L | q0 | points | dAIC | power a |"
            " stretched xi [95 % CI] | b | length | inside |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    lines = []

    def cell(r: dict, key: str, fmt: str = ".3g") -> str:
        v = r.get(key)
        return "" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)

    for r in rows:
        def f(key, fmt=".3g", r=r):
            return cell(r, key, fmt)
        xi = ""
        if "xi" in r:
            lo, hi = r["xi_ci"]
            xi = f"{r['xi']:.3g} [{lo:.3g}, {hi:.3g}]"
        lines.append(f"| {r['n']} | {r['dphi']:g} | {r['bias']} | {r['window']} | {f('R0')}"
                     f" | {f('L')} | {f('q0', '.4f')} | {r['points']} | {f('delta_aic', '.2f')}"
                     f" | {f('a')} | {xi} | {f('b')} | {'yes' if r['length'] else 'no'}"
                     f" | {'yes' if r['inside'] else 'no'} |")
    return head + "\n".join(lines) + "\n"


def figure(corr: pd.DataFrame, r0: pd.DataFrame, n: int, dphi: float, path: Path) -> None:
    """C(R), C - q0 against R / R0 and eta_bar^2 against R for every measure, one (N, dphi)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sub = corr[(corr["n"] == n) & np.isclose(corr["dphi"], dphi)]
    r0v = float(r0[(r0["n"] == n) & np.isclose(r0["dphi"], dphi)]["R0"].mean())
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8), constrained_layout=True)
    for bias, rows in sub.groupby("bias", sort=False):
        rows = rows[~rows["whole"]].sort_values("size")
        kw = {"marker": "o", "ms": 3, "capsize": 2, "label": bias}
        if bias == "flat":  # the reference: black, drawn over the measures that match it
            kw |= {"color": "black", "lw": 2.2, "zorder": 5, "ms": 4}
        ax[0].errorbar(rows["size"], rows["C"], rows["C_se"], **kw)
        ax[1].errorbar(rows["size"] / r0v, rows["connected"], rows["connected_se"], **kw)
        ax[2].errorbar(rows["size"], rows["eta_bar2"], rows["eta_bar2_se"], **kw)
    ax[0].set(xlabel="R", ylabel="<<C(R)>>_g", title=f"N = {n}, dphi = {dphi:g}")
    ax[1].set(xlabel="R / R0", ylabel="C - q0", xscale="log", yscale="log",
              title=f"connected (R0 = {r0v:.3g})")
    ax[1].xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax[2].set(xlabel="R", ylabel="eta_bar^2", yscale="log", title="eta_bar^2")
    ax[0].legend(fontsize=7)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def reliability(store: Path) -> pd.DataFrame:
    """Per (n, bias): sampled regions (dn > 0), reliable fraction, worst SE of C, seconds."""
    from rigidpts.scaling.data import load_tables

    _, tables = load_tables(store)
    corr = tables["correlation"]
    s = corr[(corr["nullity"] > 0) & np.isfinite(corr["C"])]
    return s.groupby(["n", "bias"]).agg(
        regions=("C", "size"), reliable=("reliable", "mean"), se_max=("C_se", "max"),
        se_median=("C_se", "median"), seconds=("seconds", "sum")).reset_index()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tables", type=Path, default=TABLES, help="the report's CSV tables")
    p.add_argument("--out", type=Path, help="where tails.json, tails.md and the figures go"
                   " (default: --tables)")
    p.add_argument("--n-boot", type=int, default=300, help="bootstrap resamples per fit")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--store", type=Path, help="the study store: also write reliability.csv")
    args = p.parse_args(argv)
    out = args.out or args.tables
    out.mkdir(parents=True, exist_ok=True)
    corr, r0 = load(args.tables)
    rows = [r for w in WINDOWS for r in analyse(corr, r0, n_boot=args.n_boot, window=w)]
    (out / "tails.json").write_text(json.dumps(rows, indent=1, default=float) + "\n")
    table = markdown(rows)
    (out / "tails.md").write_text(table)
    print(table)
    rat = ratios(corr, r0)
    rat.to_csv(out / "ratio_to_flat.csv", index=False)
    spread = rat.groupby(["n", "dphi", "bias"])["ratio"].agg(["min", "max", "count"])
    print(spread.round(3).to_string())
    if args.store:
        rel = reliability(args.store)
        rel.to_csv(out / "reliability.csv", index=False)
        print(rel.to_string(index=False))
    if not args.no_figures:
        for n in sorted(corr["n"].unique()):
            for dphi in sorted(corr["dphi"].unique()):
                figure(corr, r0, int(n), float(dphi), out / f"biased_N{n}_dphi{dphi:g}.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
