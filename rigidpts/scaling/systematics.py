"""The systematics table: nu, nu_nominal and mu under each analysis choice, changed one at
a time from a baseline, then the paper's choices (as its text states them: dphi = 0.001
left out by name) and, in a row of its own, the paper's choices with dphi = 0.001
included (the paper's second number, nu = 0.45), all from the same store.

Every row reads the same packings and sweeps (nothing is generated or measured twice):
only the choices of :class:`~rigidpts.scaling.choices.Choices` differ. The protocol row
needs a study with both protocols (``protocol = ["compress", "decompress"]``); without
one it is reported as absent with the reason. Intervals are 95 % bootstraps over packings.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rigidpts.scaling import data as D
from rigidpts.scaling.choices import (
    BASELINE,
    PAPER_CHOICES,
    PAPER_WITH_LOWEST,
    Choices,
    mu_exponent,
    r0_exponent,
    select_tables,
)
from rigidpts.scaling.fits import geometry_average

__all__ = ["VARIANTS", "PAPER_ROWS", "variants", "systematics", "mu_windows",
           "systematics_markdown"]

VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("R0 the first integer size with dn > 0", {"r0": "grid"}),
    ("x-axis dphi (from the trajectory's phi_J)", {"x": "dphi"}),
    ("averages in logarithmic P bins", {"average": "pressure_bins"}),
    ("every state its own point", {"average": "states"}),
    ("saturation rule: leave out when > 90 % at L", {"max_saturated": 0.9}),
    ("no saturated point left out", {"max_saturated": 1.0}),
    ("the box centre only (one sweep per state)", {"centers": "first"}),
)
"""One-at-a-time changes from the baseline: (label, changed choices)."""

PAPER_ROWS: tuple[tuple[str, Choices], ...] = (
    ("the paper's choices (dphi = 0.001 left out)", PAPER_CHOICES),
    ("the paper's choices with dphi = 0.001", PAPER_WITH_LOWEST),
)
"""The paper's two numbers: nu = 0.461 without dphi = 0.001, 0.45 with it."""


def variants(base: Choices, protocols: tuple[str, ...]) -> list[tuple[str, Choices | None,
                                                                     str]]:
    """``(label, choices or None, reason)`` of every row: the baseline, each change of
    :data:`VARIANTS`, the other protocol, the two rows of :data:`PAPER_ROWS`. Every
    label is distinct."""
    first = base.protocol or protocols[0]
    rows: list[tuple[str, Choices | None, str]] = [("baseline", base.changed(protocol=first),
                                                    "")]
    rows += [(label, base.changed(protocol=first, **kw), "") for label, kw in VARIANTS
             if any(getattr(base, k) != v for k, v in kw.items())]
    for p in ("compress", "decompress"):
        if p == first:
            continue
        label = f"protocol {p}"
        rows.append((label, base.changed(protocol=p), "") if p in protocols else
                    (label, None, f"the study has no {p} packings (protocol = "
                     f"[\"compress\", \"decompress\"] runs both)"))
    for label, paper in PAPER_ROWS:
        rows.append((label, paper, "") if paper.protocol in protocols else
                    (label, None, f"needs {paper.protocol} packings; this study has "
                     f"{', '.join(protocols)}"))
    return rows


class _Cache:
    """Tables per (protocol, centres) and per-packing R0 tables, each read once."""

    def __init__(self, out: str | Path, loaded: dict[tuple, dict[str, Any]] | None = None
                 ) -> None:
        self.out = out
        self._tables: dict[tuple, dict[str, Any]] = dict(loaded or {})
        self._avg: dict[tuple, Any] = {}

    def tables(self, ch: Choices) -> dict[str, Any]:
        key = (ch.protocol, ch.centers)
        if key not in self._tables:
            _, tables = D.load_tables(self.out, ch.protocol)
            self._tables[key] = select_tables(tables, ch)
        return self._tables[key]

    def avg(self, ch: Choices) -> Any:
        key = (ch.protocol, ch.centers)
        if key not in self._avg:
            self._avg[key] = D.per_packing(D.sweep_lengths(self.tables(ch)["nullity"]))
        return self._avg[key]


def _fit_entry(fit: Any) -> dict[str, Any]:
    if fit is None or not np.isfinite(fit.value):
        return {"value": None, "ci_low": None, "ci_high": None, "n_points": 0}
    lo, hi = fit.ci
    out = {"value": float(fit.value), "ci_low": None if not np.isfinite(lo) else float(lo),
           "ci_high": None if not np.isfinite(hi) else float(hi),
           "n_points": int(fit.n_points), "n_packings": int(fit.n_packings)}
    return out | ({"ci_reason": fit.ci_reason} if fit.ci_reason else {})


def systematics(out: str | Path, *, n: int | None = None, base: Choices = BASELINE,
                n_boot: int = 1000, seed: int = 0,
                loaded: dict[tuple, dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """One row per choice: ``choice`` (label), ``changed`` (from the baseline), ``N``,
    ``protocol``, and ``nu``, ``nu_nominal``, ``mu``, each ``{value, ci_low, ci_high,
    n_points}``; a row that cannot be computed has ``reason``.

    ``n`` is the system size (default the largest with nullity sweeps). ``loaded`` maps
    ``(protocol, centers)`` to tables already read and selected (e.g. by
    :func:`~rigidpts.scaling.report.analyze`), which are then not read again.
    """
    from rigidpts.study.runner import load_study

    spec = load_study(out)
    cache = _Cache(out, loaded)
    rows = []
    for label, ch, reason in variants(base, spec.protocols):
        row: dict[str, Any] = {"choice": label, "changed": "" if ch is None else
                               ch.describe(base.changed(protocol=base.protocol
                                                        or spec.protocols[0]))}
        if ch is None:
            rows.append(row | {"reason": reason})
            continue
        tables = cache.tables(ch)
        null = tables.get("nullity")
        if null is None:
            rows.append(row | {"reason": "no nullity rows for this protocol"})
            continue
        size = int(null["n"].max()) if n is None else int(n)
        avg = cache.avg(ch)
        nu, _ = r0_exponent(avg, size, ch, n_boot=n_boot, seed=seed)
        nu_nom, _ = r0_exponent(avg, size, ch, nominal=True, n_boot=n_boot, seed=seed)
        mu, _ = mu_exponent(null, size, ch, n_boot=n_boot, seed=seed)
        rows.append(row | {"N": size, "protocol": ch.protocol, "nu": _fit_entry(nu),
                           "nu_nominal": _fit_entry(nu_nom), "mu": _fit_entry(mu)})
    return rows


def mu_windows(nullity: Any, n: int, base: Choices = BASELINE, *, n_boot: int = 1000,
               seed: int = 0) -> list[dict[str, Any]]:
    """``mu`` against the window of its fit at one N: sizes ``[2, L/4]``, ``[L/4, L/2]``,
    ``[L/2, L]`` and all, and the lower and upper halves of the pressures (split at the
    median of ``<P>_g``). Each row also gives the median ``<R0>_g`` at that N, since
    below ``R0`` gamma is purely nominal (``dn = 0``)."""
    sub = nullity[nullity["n"] == n]
    L = float(sub["box_max"].median())
    r0 = D.per_packing(D.sweep_lengths(sub))["R0"].median()
    lo_r = base.mu_sizes[0]
    windows = [("all sizes", (lo_r, None)), ("R in [2, L/4]", (lo_r, L / 4)),
               ("R in [L/4, L/2]", (L / 4, L / 2)), ("R in [L/2, L]", (L / 2, None))]
    out = []
    pressures = None
    for label, win in windows:
        row = {"window": label, "sizes": [win[0], win[1] if win[1] else L],
               "pressure": [None, None]}
        if win[1] is not None and win[1] <= win[0]:  # a small box: the window is empty
            out.append(row | {"mu": _fit_entry(None), "reason": "empty window"})
            continue
        fit, g = mu_exponent(sub, n, base.changed(mu_sizes=win), n_boot=n_boot, seed=seed)
        pressures = g["P"] if pressures is None else pressures  # the same in every window
        out.append(row | {"mu": _fit_entry(fit)})
    p = geometry_average(pressures) if pressures is not None else np.zeros(0)
    if np.isfinite(p).sum() >= 4:
        mid = float(np.nanmedian(p))
        for label, pr in (("P below the median", (None, mid)),
                          ("P above the median", (mid, None))):
            fit, _ = mu_exponent(sub, n, base.changed(mu_pressure=pr), n_boot=n_boot,
                                 seed=seed)
            out.append({"window": label, "sizes": [lo_r, L], "pressure": list(pr),
                        "mu": _fit_entry(fit)})
    for row in out:
        row |= {"N": int(n), "L": L, "R0_median": float(r0)}
    return out


def _cell(e: dict[str, Any] | None) -> str:
    if not e or e.get("value") is None:
        return "-"
    ci = ("" if e["ci_low"] is None else f" [{e['ci_low']:.3f}, {e['ci_high']:.3f}]")
    if e.get("ci_reason"):
        ci = f" ({e['ci_reason']})"
    return f"{e['value']:.3f}{ci}"


def systematics_markdown(rows: list[dict[str, Any]], windows: list[dict[str, Any]]) -> str:
    """The two tables as Markdown."""
    if not rows:
        return ""
    lines = ["## Systematics: one choice at a time", "",
             "| choice | changed | nu | nu_nominal | mu | points (nu) |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        if "reason" in r:
            lines.append(f"| {r['choice']} | {r['changed']} | - | - | - | {r['reason']} |")
            continue
        lines.append(f"| {r['choice']} | {r['changed']} | {_cell(r['nu'])} | "
                     f"{_cell(r['nu_nominal'])} | {_cell(r['mu'])} | {r['nu']['n_points']} |")
    if windows:
        w0 = windows[0]
        lines += ["", f"### mu against its window (N = {w0['N']}, L = {w0['L']:.1f}, median "
                  f"R0 = {w0['R0_median']:.1f}; below R0, dn = 0 and gamma = -dn_nom is "
                  "purely nominal)", "", "| window | sizes | mu | points |", "|---|---|---|---|"]
        for w in windows:
            sz = f"{w['sizes'][0]:.1f} - {w['sizes'][1]:.1f}"
            lines.append(f"| {w['window']} | {sz} | {_cell(w['mu'])} | "
                         f"{w['mu']['n_points']} |")
    return "\n".join(lines) + "\n"
