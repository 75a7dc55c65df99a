"""The decompression sequence of one packing: the isostatic cluster fragmenting as dphi grows.

The paper's five-panel figure: one quench, compressed to ``phi_J + dphi`` for each dphi, and
the same square (fixed ``R`` and centre) classified at each: red locally determined, yellow
isostatic clusters, green underdetermined clusters (one shade each), blue wheel moves. A
sixth panel shows the terms of ``dn - dn_nom`` against dphi.

    python examples/decompression_clusters.py [--n 300] [--seed 1] [--size 16]
        [--dphis 0.001 0.002 0.004 0.006 0.01] [--out decompression_clusters.png]

Generating the N = 300 trajectory takes ~20 s; the classification and drawing a few
seconds. ``--packings FILE`` reuses (or writes) the trajectory as an .npz file.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from rigidpts.analysis import RegionAnalysis  # noqa: E402
from rigidpts.network import ContactNetwork  # noqa: E402
from rigidpts.packing import load_packings, save_packings  # noqa: E402
from rigidpts.plotting import FILL, draw_packing  # noqa: E402

TERMS = ("local", "isostatic", "clusters", "glue", "special")


def trajectory(n: int, dphis: list[float], seed: int, cache: Path | None):
    if cache is not None and cache.exists():
        packings = load_packings(cache)
        if sorted(p.metadata["dphi"] for p in packings) == sorted(dphis):
            return sorted(packings, key=lambda p: p.metadata["dphi"])
    from rigidpts.generate.jamming import generate_trajectory

    packings = generate_trajectory(n, sorted(dphis), seed).packings
    if cache is not None:
        save_packings(cache, packings)
    return packings


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--size", type=float, default=16.0, help="side R of the square")
    ap.add_argument("--center", type=float, nargs=2, help="default: the box centre")
    ap.add_argument("--dphis", type=float, nargs="+", default=[0.001, 0.002, 0.004, 0.006, 0.01])
    ap.add_argument("--packings", type=Path, help="cache the trajectory in this .npz file")
    ap.add_argument("--out", type=Path, default=Path("decompression_clusters.png"))
    args = ap.parse_args()

    t0 = time.perf_counter()
    packings = trajectory(args.n, args.dphis, args.seed, args.packings)
    t1 = time.perf_counter()
    ncols = 3
    nrows = int(np.ceil((len(packings) + 1) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(5 * ncols, 5 * nrows))
    axes = axes.ravel()
    rows = []
    for ax, packing in zip(axes, packings, strict=False):
        net = ContactNetwork.from_packing(packing)
        center = args.center if args.center else packing.box / 2
        a = RegionAnalysis(net, args.size, center)
        a.check()  # the accounting identity closes
        draw_packing(net, size=args.size, center=center, analysis=a, ax=ax, legend=False)
        dphi = packing.metadata["dphi"]
        ax.set_title(f"dphi = {dphi:g}, P = {net.pressure:.2e}\n"
                     f"dn = {a.nullity}, {len(a.isostatic_clusters)} isostatic, {a.k} green"
                     f", {len(a.wheel_blocks)} wheel", fontsize=10)
        rows.append((dphi, a.nullity - a.nominal_nullity, a.terms))
        print(f"dphi={dphi:g}: dn={a.nullity} dn_nom={a.nominal_nullity} terms={a.terms}")
    ax = axes[len(packings)]
    x = np.arange(len(rows))
    bottom_pos, bottom_neg = np.zeros(len(rows)), np.zeros(len(rows))
    for name, colour in zip(TERMS, ("#f08080", "#ffd92f", "#66c2a5", "#6baed6", "#9e9ac8"),
                            strict=True):
        v = np.array([r[2][name] for r in rows], dtype=float)
        base = np.where(v >= 0, bottom_pos, bottom_neg)
        ax.bar(x, v, bottom=base, color=colour, label=name, edgecolor="#555555")
        bottom_pos += np.clip(v, 0, None)
        bottom_neg += np.clip(v, None, 0)
    ax.plot(x, [r[1] for r in rows], "ko-", label="dn - dn_nom")
    ax.set_xticks(x, [f"{r[0]:g}" for r in rows])
    ax.set_xlabel("dphi")
    ax.margins(y=0.1)
    ax.set_title(f"terms of dn - dn_nom at R = {args.size:g}", fontsize=10)
    ax.legend(fontsize="small")
    for extra in axes[len(packings) + 1:]:
        extra.axis("off")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.legend(handles=[Patch(facecolor=FILL[k], edgecolor="#555555", label=label) for k, label in
                        (("local", "locally determined"), ("isostatic", "isostatic cluster"),
                         ("undetermined", "underdetermined cluster"), ("wheel", "wheel move"),
                         ("outside", "outside the square"))],
               loc="lower center", ncol=5, frameon=False)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}  (trajectory {t1 - t0:.1f} s, analysis + drawing"
          f" {time.perf_counter() - t1:.1f} s)")


if __name__ == "__main__":
    main()
