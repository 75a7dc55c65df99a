"""Corrections to scaling of R0(P) from the committed per-packing tables.

For each report folder (default: the paper ensemble's compress and decompress reports,
N = 300 and 900, the large-N report, N = 1600 and 3600, and the N = 10000 report down to
dphi = 1e-4) this reads
``r0_per_packing.csv`` (per state: ``R0`` averaged over the sweep centres, the fraction of
centres whose ``R0`` is the system, ``at_system``, and the pressure) and, per N
(:func:`rigidpts.scaling.corrections.corrections_summary`, which ``rigidpts study report``
runs at the headline N):

- the report's exponent (least squares of ``ln <R0>_g`` against ``ln <P>_g`` over the dphi
  with at most half of the sweeps at the system) and the same fit over the lower and the
  upper half of those pressures;
- ``nu_eff`` over sliding windows of 5 consecutive dphi;
- the three models of :func:`rigidpts.scaling.corrections.fit_models` with AIC, BIC and
  how often each wins over bootstrap resamples of packings;
- the Tobit fit of every state, the states with every centre at the system censored
  (:func:`rigidpts.scaling.corrections.censored_fit`), against dropping them.

Writes ``corrections.json``, ``corrections.md`` and ``nu_eff.png`` to ``--out`` (default
docs/reproduction/corrections/) and prints the markdown.

    python examples/corrections_to_scaling.py [--n-boot 1000] [--out DIR] [--ensembles ...]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from rigidpts.scaling.corrections import corrections_markdown, corrections_summary

ROOT = Path(__file__).resolve().parents[1] / "docs" / "reproduction"
TABLES = {"compress": (ROOT, (300, 900)), "decompress": (ROOT / "decompress", (300, 900)),
          "large": (ROOT / "large", (1600, 3600)), "n10000": (ROOT / "n10000", (10000,))}


def markdown(results: dict) -> str:
    """One set of tables over every ensemble."""
    return corrections_markdown([r | {"ensemble": proto} for proto, per_n in results.items()
                                 for r in per_n])


def figure(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for (proto, per_n), marker in zip(results.items(), "os^vD<>", strict=False):
        for r in per_n:
            P = np.array([s["P"] for s in r["local"]])
            nu = np.array([s["nu"] for s in r["local"]])
            lo = np.array([s["ci"][0] for s in r["local"]])
            hi = np.array([s["ci"][1] for s in r["local"]])
            ax.errorbar(P, nu, yerr=[nu - lo, hi - nu], fmt=marker, ms=4, capsize=2,
                        label=f"{proto}, N = {r['n']}")
    ax.axhline(0.5, color="k", lw=0.8, ls="--")
    ax.set(xscale="log", xlabel="P (window middle)", ylabel=r"$\nu_{eff}$ (5 dphi per window)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-boot", type=int, default=1000)
    ap.add_argument("--out", type=Path, default=ROOT / "corrections")
    ap.add_argument("--ensembles", nargs="+", choices=sorted(TABLES), default=None,
                    help="only these report folders (default: all)")
    args = ap.parse_args(argv)
    results = {}
    for proto, (folder, sizes) in TABLES.items():
        if args.ensembles is not None and proto not in args.ensembles:
            continue
        table = pd.read_csv(folder / "r0_per_packing.csv")
        results[proto] = [corrections_summary(table, n, n_boot=args.n_boot) for n in sizes
                          if n in set(table["n"])]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "corrections.json").write_text(json.dumps(results, indent=1))
    md = markdown(results)
    (args.out / "corrections.md").write_text(md)
    figure(results, args.out / "nu_eff.png")
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
