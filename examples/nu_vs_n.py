"""nu(N): the apparent exponent of R0 ~ P^-nu against system size, from study reports.

Reads the ``report.json`` of one or more ``rigidpts study report --figures DIR`` runs (by
default the ones committed in docs/reproduction/), collects ``nu[N=...]`` and
``nu_nominal[N=...]`` with their 95 % bootstrap intervals per protocol, prints the table,
fits the drift ``nu(N) = a + s ln N`` (weighted by the intervals; N >= 120 and fits through
at least 5 dphi) and draws the figure.
The paper's question: does the apparent nu approach the mean-field 1/2 as N grows?

    python examples/nu_vs_n.py                                   # the committed reports
    python examples/nu_vs_n.py out/a/report.json out/b/report.json --figure nu_vs_n.png
"""

from __future__ import annotations

import argparse
import json
import math
import re
from pathlib import Path

import numpy as np

REPRO = Path(__file__).resolve().parents[1] / "docs" / "reproduction"
DEFAULT = [REPRO / "report.json", REPRO / "decompress" / "report.json",
           REPRO / "large" / "report.json", REPRO / "large" / "decompress" / "report.json"]


def collect(paths: list[Path]) -> list[dict]:
    """One row per (protocol, N, quantity) found in the reports."""
    rows = []
    for path in paths:
        rep = json.loads(Path(path).read_text())
        protocol = rep.get("choices", {}).get("protocol", "compress")
        for q in rep["quantities"]:
            m = re.fullmatch(r"(nu|nu_nominal)\[N=(\d+)\]", q["name"])
            if m and q["value"] is not None and q["ci_low"] is not None:
                rows.append({"quantity": m[1], "N": int(m[2]), "protocol": protocol,
                             "value": q["value"], "ci_low": q["ci_low"],
                             "ci_high": q["ci_high"], "n_points": q["n_points"],
                             "report": str(path)})
    return sorted(rows, key=lambda r: (r["quantity"], r["protocol"], r["N"]))


def drift(rows: list[dict]) -> dict:
    """Weighted least squares of nu on ln N (weights 1/sigma^2, sigma = CI width / 3.92):
    the slope s with its 95 % interval, and the N at which the line reaches 1/2."""
    N = np.array([r["N"] for r in rows], float)
    y = np.array([r["value"] for r in rows])
    sig = np.array([(r["ci_high"] - r["ci_low"]) / 3.92 for r in rows])
    if len(rows) < 3:
        return {}
    w = 1 / sig**2
    X = np.column_stack([np.ones_like(N), np.log(N)])
    cov = np.linalg.inv(X.T @ (w[:, None] * X))
    a, s = cov @ X.T @ (w * y)
    chi2 = float(np.sum(w * (y - a - s * np.log(N)) ** 2))
    scale = max(1.0, chi2 / (len(rows) - 2))  # inflate when the line does not fit
    se = math.sqrt(cov[1, 1] * scale)
    return {"slope": float(s), "slope_ci": (float(s - 1.96 * se), float(s + 1.96 * se)),
            "chi2_per_dof": chi2 / (len(rows) - 2),
            "N_half": float(math.exp((0.5 - a) / s)) if s > 0 else math.inf}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reports", nargs="*", type=Path, help="report.json files")
    ap.add_argument("--figure", type=Path, help="write the figure here (PNG or PDF)")
    args = ap.parse_args()
    paths = [p for p in (args.reports or DEFAULT) if p.exists()]
    if not paths:
        raise SystemExit("no report.json found; run `rigidpts study report DIR --figures OUT`")
    rows = collect(paths)
    print(f"{'quantity':<11} {'protocol':<10} {'N':>5} {'nu':>6}  95% CI          points")
    for r in rows:
        print(f"{r['quantity']:<11} {r['protocol']:<10} {r['N']:>5} {r['value']:6.3f}  "
              f"[{r['ci_low']:.3f}, {r['ci_high']:.3f}]  {r['n_points']:>3}")
    print()
    for q in ("nu", "nu_nominal"):
        for p in sorted({r["protocol"] for r in rows}):
            # a fit through fewer than 5 dphi says little: left out of the drift
            sel = [r for r in rows if r["quantity"] == q and r["protocol"] == p
                   and r["N"] >= 120 and r["n_points"] >= 5]
            d = drift(sel)
            if d:
                print(f"{q} ({p}, N >= 120): d nu / d ln N = {d['slope']:.4f} "
                      f"[{d['slope_ci'][0]:.4f}, {d['slope_ci'][1]:.4f}], chi2/dof "
                      f"{d['chi2_per_dof']:.2f}; reaches 1/2 at N ~ {d['N_half']:.3g}")
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5.5, 4))
        styles = {("nu", "compress"): ("o", "C0"), ("nu", "decompress"): ("s", "C1"),
                  ("nu_nominal", "compress"): ("o", "C2"),
                  ("nu_nominal", "decompress"): ("s", "C3")}
        for (q, p), (marker, colour) in styles.items():
            sel = [r for r in rows if r["quantity"] == q and r["protocol"] == p]
            if not sel:
                continue
            N = np.array([r["N"] for r in sel]) * (1.04 if p == "decompress" else 1.0)
            v = np.array([r["value"] for r in sel])
            err = np.array([[r["value"] - r["ci_low"] for r in sel],
                            [r["ci_high"] - r["value"] for r in sel]])
            ax.errorbar(N, v, err, fmt=marker, color=colour, capsize=3,
                        label=f"{q.replace('_', ' ')}, {p}")
        ax.axhline(0.5, color="k", ls="--", lw=1, label="mean field 1/2")
        ax.axhspan(0.461 - 0.012, 0.461 + 0.012, color="grey", alpha=0.3,
                   label="paper, N = 900: 0.461 +- 0.012")
        ax.set_xscale("log")
        ax.set_xlabel("N")
        ax.set_ylabel("apparent exponent (95 % CI)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(args.figure, dpi=150)
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
