"""alpha of G(y) against its window, the collapse of the connected correlation, and the jump
of C at the whole system, from per-packing C(R) tables of the paper ensemble (compress).

The tables (``docs/reproduction/connected/correlation_per_packing.csv.gz``: per packing
state and region size the centre-averaged ``C`` and ``eta_bar2`` of the reliable regions
and the pressure; ``r0_per_packing.csv``: ``R0`` and the fraction of sweeps at the system
per state) are written from a study store with ``--store`` (the run of
``docs/reproduction/paper_full.toml`` with ``protocol = "compress"``) and read back from
the committed copies otherwise. Per N with sampled C(R) (300 and 900):

- :func:`rigidpts.scaling.scaling_function.alpha_windows`: ``G0 exp(-(b/y)^alpha)`` fitted
  in linear ``G = P^(1/2) eta_bar^2`` against ``y = R P^(1/2)`` with each point's error,
  for windows ``y <= 0.5 ... all``, bootstrap over packings;
- :func:`rigidpts.scaling.connected.score_variants`: the collapse quality of
  ``h = (C - q0)/(1 - q0)`` against ``R/R0`` and of the alternatives, over the dphi whose
  ``R0`` is set inside the box (at most half of the sweeps at the system);
- the decay of the collapsed curve beyond ``R = R0``
  (:func:`rigidpts.scaling.tails.compare_tails` on the pooled points);
- :func:`rigidpts.scaling.connected.whole_vs_largest`: ``q0`` against ``C`` of the largest
  sub-region, per dphi.

Writes ``connected.json``, ``connected.md`` and ``connected.png`` to ``--out`` (default
docs/reproduction/connected/) and prints the markdown.

    python examples/connected_correlation.py [--store DIR] [--n-boot 200] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from rigidpts.scaling import data as D
from rigidpts.scaling.connected import (
    MAX_AT_SYSTEM,
    collapse_curves,
    connected_markdown,
    connected_summary,
    packing_r0,
)
from rigidpts.scaling.scaling_function import WindowFit, alpha_windows, windows_markdown
from rigidpts.serialize import to_jsonable

OUT = Path(__file__).resolve().parents[1] / "docs" / "reproduction" / "connected"
CORR = "correlation_per_packing.csv.gz"
R0S = "r0_per_packing.csv"
CORR_COLUMNS = ["n", "seed", "dphi", "pressure", "size", "box_max", "center_index", "C",
                "C_se", "eta_bar2", "eta_bar2_se", "reliable"]


def export(store: Path, out: Path) -> None:
    """The compact per-packing tables of a store's compress tasks."""
    _, tables = D.load_tables(store, "compress")
    corr = tables["correlation"]
    corr = corr[corr["bias"] == "flat"] if "bias" in corr else corr
    corr[CORR_COLUMNS].to_csv(out / CORR, index=False, float_format="%.10g")
    avg = D.per_packing(D.sweep_lengths(tables["nullity"]))
    avg = avg[avg["n"].isin(set(corr["n"]))]
    avg[["n", "seed", "dphi", "R0", "at_system", "pressure", "box_max"]].to_csv(
        out / R0S, index=False, float_format="%.10g")


def g_points(c: dict) -> tuple[np.ndarray, np.ndarray]:
    """Per packing ``(y, G)`` of the sub-regions, as the report builds them."""
    sub = np.isfinite(c["keys"])
    few = D.few_packings(c["C"])
    sqP = np.sqrt(c["P"])[:, :, None]
    eta = np.where(few[None], np.nan, c["eta_bar2"])
    Y = (c["sizes"][None, None, sub] * sqP).reshape(len(c["seeds"]), -1)
    G = (sqP * eta[:, :, sub]).reshape(len(c["seeds"]), -1)
    return Y, G


def analyse(corr: pd.DataFrame, avg: pd.DataFrame, n: int, n_boot: int) -> dict:
    c = D.correlation_points(corr, n)
    Y, G = g_points(c)
    return {"n": n, "packings": len(c["seeds"]),
            "windows": [w.to_dict() for w in alpha_windows(Y, G, n_boot=n_boot)],
            "connected": connected_summary(c, avg, n, n_boot=n_boot)}


def markdown(results: list[dict]) -> str:
    out = []
    for r in results:
        windows = [WindowFit.from_dict(w) for w in r["windows"]]
        out += [f"## N = {r['n']} ({r['packings']} packings)", "",
                "alpha of G(y) = G0 exp(-(b/y)^alpha), fitted in linear G with each point's"
                " error:", "", windows_markdown(windows), "",
                connected_markdown(r["connected"]), ""]
    return "\n".join(out)


def figure(results: list[dict], corr: pd.DataFrame, avg: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(1, len(results), figsize=(5 * len(results), 4), squeeze=False)
    cmap = plt.get_cmap("viridis")
    for ax, r in zip(axes[0], results, strict=True):
        c = D.correlation_points(corr, r["n"])
        R0, at = packing_r0(avg, r["n"], c)
        include = np.nanmean(at, axis=0) <= MAX_AT_SYSTEM
        curves = collapse_curves(c, R0, "h vs R/R0", include)
        for k, (d, x, y, se) in enumerate(curves):
            ax.errorbar(x, y, se, fmt="o-", ms=3, lw=0.6, capsize=1.5,
                        color=cmap(k / max(len(curves) - 1, 1)), label=f"{d:g}")
        ax.set(xscale="log", xlabel=r"$R / \langle R_0\rangle_g$",
               ylabel=r"$\langle (C - q_0)/(1 - q_0) \rangle_g$", title=f"N = {r['n']}")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.axhline(0, color="k", lw=0.6)
        ax.legend(title="dphi", fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", type=Path, help="write the per-packing tables from this store")
    ap.add_argument("--n-boot", type=int, default=200)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.store is not None:
        export(args.store, args.out)
    corr = pd.read_csv(args.out / CORR)
    avg = pd.read_csv(args.out / R0S)
    results = [analyse(corr, avg, int(n), args.n_boot) for n in sorted(set(corr["n"]))]
    # strict JSON: NaN and infinity (the window "all") as null
    (args.out / "connected.json").write_text(json.dumps(to_jsonable(results), indent=1))
    md = markdown(results)
    (args.out / "connected.md").write_text(md)
    figure(results, corr, avg, args.out / "connected.png")
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
