"""The scaling analysis of a study store and its report (table, JSON, figures).

:func:`analyze` reduces the store to geometry averages and runs every fit; quantities whose
measurements are not in the store are reported as absent with the reason. The headline
exponents are those of the largest system size (the paper quotes N = 900); per-size values
are reported as ``name[N=...]``.

Rules (the paper's, made explicit):

- ``nu``: slope of ``ln <R0>_g`` against ``ln <P>_g`` at one N, leaving out the dphis at
  which more than half of the sweeps have ``R0`` at the system size (no sub-region with
  ``dn > 0``); ``nu_with_saturated`` keeps every dphi (also those the choices leave out by
  name, ``exclude_dphi``: under the paper's choices it is the paper's "inclusion of
  dphi = 0.001"). Likewise ``nu_nominal`` from ``R0_nom``.
  Each of these choices is a field of :class:`~rigidpts.scaling.choices.Choices`, and the
  report's systematics table (:mod:`rigidpts.scaling.systematics`) changes them one at a
  time; its corrections to scaling (:mod:`rigidpts.scaling.corrections`: nu over halves
  and windows of P, an additive constant, a correction exponent, a censored fit) go with
  it (``corrections`` in the JSON).
- ``nu_fss`` / ``nu_nominal_fss``: the minimum of the collapse quality (all points, all N).
- ``dz_exponent``: ``<dz>_g ~ <P>_g^e`` at one N.
- ``mu``: the slope in R of ``<gamma>_g = <dn - dn_nom>_g`` (sizes ``R >= 2`` at which no
  region wraps around the box) scales as ``<P>_g^-mu``.
- ``G0``, ``b``, ``alpha``: fit of ``P^(1/2) eta_bar^2`` against ``y = R P^(1/2)`` over the
  sampled sub-regions (the whole system, with its stress rows, is left out). The same fit
  in linear G with each point's error, against the fitting window ``y <= y_max``, is
  ``g_windows`` in the JSON (:mod:`rigidpts.scaling.scaling_function`).
- ``connected`` (JSON): the collapse of ``(C - q0)/(1 - q0)`` against ``R/R0`` and its
  alternatives, the decay of the collapsed curve and the whole system against the largest
  sub-region (:mod:`rigidpts.scaling.connected`), at the largest sampled N.
- ``dn_nominal_a``, ``dn_nominal_b``: ``P^(1/2) dn_nom = a y^2 - b y`` (least squares over
  the regions that do not wrap around the box).

Every interval is a 95 % bootstrap over packings (trajectories). A fit with fewer than
:data:`~rigidpts.scaling.fits.MIN_PACKINGS` packings at its points has no interval, and
its ``ci_reason`` says so. A report of an incomplete store says so at its top, with the
counts of tasks done per table (``complete``, ``tasks_failed`` and ``task_tables`` in the
JSON).

The C(R) averages (``correlation_N<N>.csv``, the G(y) fit, the counting model) leave out
the regions whose sampling failed its reliability checks (``reliable = False``: R-hat,
effective sample size) and count them; a table row averaged over fewer than
:data:`MIN_ROW_FRACTION` of the packings of its dphi (or fewer than ``MIN_PACKINGS``) is
marked ``few_packings`` and left out of the G(y) fit and the counting-model comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rigidpts.scaling import data as D
from rigidpts.scaling.choices import (
    BASELINE,
    Choices,
    mu_exponent,
    r0_exponent,
    select_tables,
)
from rigidpts.scaling.collapse import fss_exponent
from rigidpts.scaling.connected import connected_markdown, connected_summary
from rigidpts.scaling.corrections import corrections_markdown, corrections_summary
from rigidpts.scaling.data import MIN_ROW_FRACTION
from rigidpts.scaling.fits import (
    MIN_PACKINGS,
    bootstrap_indices,
    exponent_fit,
    geometry_average,
    stretched_fit,
    too_few_packings,
)
from rigidpts.scaling.scaling_function import WindowFit, alpha_windows, windows_markdown
from rigidpts.scaling.systematics import mu_windows, systematics_markdown
from rigidpts.scaling.systematics import systematics as systematics_table
from rigidpts.serialize import to_jsonable

__all__ = ["PAPER", "OURS", "Analysis", "analyze", "report_json", "report_markdown",
           "write_report", "MAX_SATURATED", "MIN_ROW_FRACTION", "correlation_table",
           "correlation_note", "incomplete_text"]

MAX_SATURATED = BASELINE.max_saturated
"""A dphi enters ``nu`` only if at most this fraction of its sweeps has R0 = L."""

PAPER: dict[str, tuple[float | None, float | None, str]] = {
    "nu": (0.461, 0.012, "N = 900, dphi = 0.001 left out"),
    "nu_with_saturated": (0.45, 0.015, "N = 900, dphi = 0.001 included"),
    "nu_nominal": (0.50, 0.04, "from finite-size scaling only (no fit in the paper)"),
    "nu_fss": (0.46, 0.04, "best of nu = 0.42, 0.46, 0.50 by eye"),
    "nu_nominal_fss": (0.50, 0.04, "best of nu = 0.46, 0.50, 0.54 by eye"),
    "dz_exponent": (0.5, None, "mean field (dz ~ P^1/2, harmonic disks); implied, not fitted"),
    "mu": (0.25, None, "slope of gamma vs R ~ P^-1/4"),
    "G0": (3e4, None, "units of the paper's pressure (not stated)"),
    "b": (161.0, None, "units of the paper's pressure (not stated)"),
    "alpha": (0.86, None, "dimensionless"),
    "dn_nominal_a": (None, None, "dn_nom = a R^2 P^1/2 - b R; no value quoted"),
    "dn_nominal_b": (None, None, "no value quoted"),
    "counting_model_rmsd": (None, None, "'rough agreement' (figure only)"),
}
"""Paper value, its quoted +- and the paper's note, by quantity name."""

OURS: dict[str, str] = {
    "nu": "slope of ln <R0>_g against ln <P>_g at one N; dphi with more than half of the"
          " sweeps saturated (R0 = L) left out",
    "nu_with_saturated": "slope of ln <R0>_g against ln <P>_g at one N, every dphi",
    "nu_nominal": "slope of ln <R0_nom>_g against ln <P>_g at one N; saturated dphi left out",
    "nu_fss": "minimum of the collapse measure Q(nu) of <R0>_g, every N and dphi",
    "nu_nominal_fss": "minimum of the collapse measure Q(nu) of <R0_nom>_g, every N and dphi",
    "dz_exponent": "slope of ln <dz>_g against ln <P>_g at one N",
    "mu": "<gamma>_g = <dn - dn_nom>_g: its slope in R^(d-1) (R >= 2, no wrapped region)"
          " fitted as <P>_g^-mu",
    "G0": "P^1/2 eta_bar^2 = G0 exp(-(b/y)^alpha), y = R P^1/2, over the sampled"
          " sub-regions (whole system left out)",
    "b": "as G0",
    "alpha": "as G0",
    "dn_nominal_a": "least squares P^((d-1)/2) dn_nom = a y^d - b y^(d-1), y = R P^1/2,"
                    " over the regions that do not wrap",
    "dn_nominal_b": "as dn_nominal_a",
    "counting_model_rmsd": "RMS over (dphi, R) of (1 + rank/n)/2 minus <<C(R)>>_g",
}
"""What rigidpts fitted, by quantity name: the report's ``note`` (the paper's note is
``paper_note``). Every interval is a 95 % bootstrap over packings."""


@dataclass
class Analysis:
    """Everything :func:`analyze` computed (inputs of the report and the figures)."""

    study: str
    out: str
    rows: int
    tasks_done: int
    tasks_total: int
    dim: int = 2
    quantities: list[dict[str, Any]] = field(default_factory=list)
    tables: dict[str, Any] = field(default_factory=dict, repr=False)
    lengths: Any = None
    packing_avg: Any = None
    fits: dict[str, Any] = field(default_factory=dict, repr=False)
    collapse: dict[str, Any] = field(default_factory=dict, repr=False)
    gamma: dict[int, dict[str, Any]] = field(default_factory=dict, repr=False)
    correlation: dict[int, dict[str, Any]] = field(default_factory=dict, repr=False)
    biased: dict[tuple[int, str], dict[str, Any]] = field(default_factory=dict, repr=False)
    model: dict[int, Any] = field(default_factory=dict, repr=False)
    headline_n: int | None = None
    choices: Choices = BASELINE
    protocol: str = "compress"
    systematics: list[dict[str, Any]] = field(default_factory=list)
    mu_windows: list[dict[str, Any]] = field(default_factory=list)
    corrections: dict[str, Any] = field(default_factory=dict)
    g_windows: list[dict[str, Any]] = field(default_factory=list)
    connected: dict[str, Any] = field(default_factory=dict)
    tasks_failed: int = 0
    task_tables: dict[str, dict[str, int]] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        """Every task of the study is done."""
        return self.tasks_done >= self.tasks_total


def _quantity(name: str, value: float | None = None, lo: float | None = None,
              hi: float | None = None, n_points: int = 0, reason: str = "",
              **extra: Any) -> dict[str, Any]:
    base = name.split("[")[0]
    paper, paper_pm, note = PAPER.get(base, (None, None, ""))
    if "[" in name:  # per-N values have no paper counterpart except the quoted N
        paper = paper if name.endswith("[N=900]") else None
        paper_pm = paper_pm if paper is not None else None

    def clean(v: float | None) -> float | None:
        return None if v is None or not math.isfinite(v) else float(v)

    q = {"name": name, "value": clean(value), "ci_low": clean(lo), "ci_high": clean(hi),
         "paper": paper, "n_points": int(n_points), "paper_pm": paper_pm,
         "note": OURS.get(base, ""),
         "paper_note": note if paper is not None or "[" not in name else ""}
    if q["value"] is None:
        q["reason"] = reason or "no estimate"
    return q | extra


def _fit_quantity(name: str, fit: Any, **extra: Any) -> dict[str, Any]:
    """The quantity of an :class:`~rigidpts.scaling.fits.ExponentFit` (with its
    ``ci_reason`` when it has no interval)."""
    if fit.ci_reason and math.isfinite(fit.value):
        extra["ci_reason"] = fit.ci_reason
    return _quantity(name, fit.value, *fit.ci, fit.n_points, **extra)


def _absent(names: list[str], reason: str) -> list[dict[str, Any]]:
    return [_quantity(n, reason=reason) for n in names]


def analyze(out: str | Path, *, choices: Choices | None = None, n_boot: int = 1000,
            seed: int = 0, max_saturated: float | None = None,
            systematics: bool = True) -> Analysis:
    """Run every analysis the store's measurements allow (see the module docstring).

    ``choices`` (default :data:`~rigidpts.scaling.choices.BASELINE`) sets how ``R0`` is
    read, averaged and fitted; ``max_saturated`` overrides its saturation rule.
    ``systematics`` adds the table of nu, nu_nominal and mu under each choice changed one
    at a time (:func:`rigidpts.scaling.systematics.systematics`).
    """
    from rigidpts.study.runner import study_status

    choices = BASELINE if choices is None else choices
    if max_saturated is not None:
        choices = choices.changed(max_saturated=max_saturated)
    from rigidpts.study.runner import load_study

    status = study_status(out)
    protocol = choices.protocol or load_study(out).protocol  # one preparation at a time
    spec, tables = D.load_tables(out, protocol)
    tables = select_tables(tables, choices)
    an = Analysis(spec.name, str(out), status["rows"], status["tasks_done"],
                  status["tasks_total"], dim=spec.dim, tables=tables, choices=choices,
                  protocol=protocol, tasks_failed=status["tasks_failed"],
                  task_tables={k: {c: int(v[c]) for c in ("done", "total", "failed")}
                               for k, v in status["tables"].items()})
    qs = an.quantities
    pk = tables.get("packing")
    null = tables.get("nullity")
    ns = sorted(null["n"].unique()) if null is not None else []
    an.headline_n = int(ns[-1]) if ns else (int(pk["n"].max()) if pk is not None else None)
    if null is None:
        qs += _absent(["nu", "nu_with_saturated", "nu_nominal", "nu_fss", "nu_nominal_fss",
                       "mu", "dn_nominal_a", "dn_nominal_b"],
                      "no nullity rows in the store ([measure.nullity] not run)")
    else:
        _lengths(an, null, ns, n_boot, seed)
        _gamma(an, null, ns, n_boot, seed)
        _dn_quadratic(an, null, n_boot, seed)
        an.model[an.headline_n] = D.counting_model(null, an.headline_n)
    if pk is None:
        qs += _absent(["dz_exponent"], "no packings in the store yet")
    else:
        for n in sorted(pk["n"].unique()):
            _, P, Y = D.packing_observable(pk, n, "dz")
            fit = exponent_fit(P, Y, sign=1.0, n_boot=n_boot, seed=seed)
            an.fits[("dz", int(n))] = fit
        head = an.fits[("dz", int(pk["n"].max()))]
        qs.append(_fit_quantity("dz_exponent", head, N=int(pk["n"].max())))
        qs += [_fit_quantity(f"dz_exponent[N={k[1]}]", f, N=k[1])
               for k, f in an.fits.items() if isinstance(k, tuple) and k[0] == "dz"]
    corr = tables.get("correlation")
    if corr is not None and "bias" in corr:  # the flat measure feeds the paper's analysis
        for (n, bias), rows in corr[corr["bias"] != "flat"].groupby(["n", "bias"]):
            an.biased[(int(n), str(bias))] = D.correlation_points(rows, int(n))
        corr = corr[corr["bias"] == "flat"]
    _correlation(an, corr if corr is not None and len(corr) else None, null, n_boot, seed)
    if systematics and null is not None:
        an.systematics = systematics_table(out, n=an.headline_n, base=choices, n_boot=n_boot,
                               seed=seed, loaded={(protocol, choices.centers): tables})
        an.mu_windows = mu_windows(null, an.headline_n, choices, n_boot=n_boot, seed=seed)
        an.corrections = corrections_summary(an.packing_avg, an.headline_n, choices,
                                             n_boot=n_boot, seed=seed)
    return an


def _lengths(an: Analysis, null: Any, ns: list[int], n_boot: int, seed: int) -> None:
    ch = an.choices
    an.lengths = D.sweep_lengths(null)
    an.packing_avg = D.per_packing(an.lengths)
    avg = an.packing_avg
    qs = an.quantities
    per_n: list[dict[str, Any]] = []
    fss_data: dict[str, list] = {"R0": [], "R0_nominal": []}
    grid = "_grid" if ch.r0 == "grid" else ""
    for n in ns:
        _, dphis, P = D.pivot(avg, n, "pressure")
        an.fits[("dphis", int(n))] = dphis
        for col, name in (("R0", "nu"), ("R0_nominal", "nu_nominal")):
            fit, _ = r0_exponent(avg, n, ch, nominal=col == "R0_nominal", n_boot=n_boot,
                                 seed=seed)
            an.fits[(name, int(n))] = fit
            per_n.append(_fit_quantity(f"{name}[N={n}]", fit, N=int(n),
                                       **_left_out(fit, dphis, ch)))
            if name == "nu":  # every dphi: no saturation rule, none left out by name
                all_fit, _ = r0_exponent(avg, n, ch.changed(max_saturated=1.0,
                                                            exclude_dphi=()),
                                         n_boot=n_boot, seed=seed)
                an.fits[("nu_with_saturated", int(n))] = all_fit
            _, _, Y = D.pivot(avg, n, col + grid, list(dphis))
            fss_data[col].append((math.sqrt(n), P, Y))
    head = an.headline_n
    for name in ("nu", "nu_with_saturated", "nu_nominal"):
        f = an.fits[(name, head)]
        qs.append(_fit_quantity(name, f, N=head, n_packings=f.n_packings,
                                **_left_out(f, an.fits[("dphis", head)], ch),
                                **_nu_note(name, ch)))
    for col, name in (("R0", "nu_fss"), ("R0_nominal", "nu_nominal_fss")):
        if len(fss_data[col]) < 2:
            qs.append(_quantity(name, reason="finite-size scaling needs at least 2 system "
                                "sizes with nullity sweeps"))
            continue
        res = fss_exponent(fss_data[col], n_boot=max(n_boot // 5, 20), seed=seed)
        an.collapse[col] = (res, fss_data[col])
        extra = {"ci_reason": res.ci_reason} if res.ci_reason else {}
        qs.append(_quantity(name, res.nu, *res.ci, res.n_points, N=list(map(int, ns)),
                            quality_min=float(np.nanmin(res.quality)), **extra))
    qs += per_n


def _nu_note(name: str, ch: Choices) -> dict[str, Any]:
    """``{"note": ...}`` for an R0 fit whose rule is not the baseline's (else ``{}``)."""
    rule_of = ("x", "average", "bins", "max_saturated", "exclude_dphi")
    if all(getattr(ch, k) == getattr(BASELINE, k) for k in rule_of):
        return {}
    y = "<R0_nom>_g" if name == "nu_nominal" else "<R0>_g"
    x = "ln <P>_g" if ch.x == "pressure" else "ln <dphi>_g"
    points = {"dphi": "geometry averages at fixed dphi",
              "pressure_bins": f"geometry averages in {ch.bins} logarithmic bins of x",
              "states": "every (packing, dphi) state its own point"}[ch.average]
    if name == "nu_with_saturated":
        rule = "every dphi"
    else:
        parts = []
        if ch.max_saturated < 1.0:
            parts.append(f"dphi with more than {ch.max_saturated:.0%} of the sweeps at "
                         "R0 = L left out")
        if ch.exclude_dphi:
            parts.append("dphi = " + ", ".join(f"{d:g}" for d in ch.exclude_dphi)
                         + " left out by name")
        rule = "; ".join(parts) or "every dphi"
    return {"note": f"slope of ln {y} against {x} at one N ({points}); {rule}"}


def _left_out(fit: Any, dphis: Any, ch: Choices) -> dict[str, Any]:
    """The dphis a fit at fixed dphi left out (other averages have no dphi points)."""
    if ch.average != "dphi":
        return {}
    return {"left_out": [float(d) for d in dphis[~fit.points]]}


def _gamma(an: Analysis, null: Any, ns: list[int], n_boot: int, seed: int) -> None:
    qs = an.quantities
    for n in ns:
        fit, g = mu_exponent(null, n, an.choices, n_boot=n_boot, seed=seed)
        an.gamma[int(n)] = g
        if fit is not None:
            an.fits[("mu", int(n))] = fit
    head = an.headline_n
    if ("mu", head) not in an.fits:
        qs.append(_quantity("mu", reason="too few sizes below the box for a slope in R"))
        return
    f = an.fits[("mu", head)]
    qs.append(_fit_quantity("mu", f, N=head))
    qs += [_fit_quantity(f"mu[N={k[1]}]", f, N=k[1])
           for k, f in an.fits.items() if isinstance(k, tuple) and k[0] == "mu"]


def _dn_quadratic(an: Analysis, null: Any, n_boot: int, seed: int) -> None:
    """``P^((d-1)/2) dn_nom = a y^d - b y^(d-1)`` at the headline N (bulk minus surface:
    ``dn_nom = a R^d P^(1/2) - b R^(d-1)``), bootstrap over packings."""
    n = an.headline_n
    d = D.table_dim(null)
    # regions that wrap round the box have another count (n - 2m + 2): not the bulk-surface form
    sub = null[(null["n"] == n) & ~null["whole"] & ~null["wraps"]]
    per = sub.groupby([*D.KEYS, "size"]).agg(dn=("nominal_nullity", "mean"),
                                            P=("pressure", "first")).reset_index()
    seeds = np.array(sorted(per["seed"].unique()))

    def fit(chosen: np.ndarray) -> tuple[float, float]:
        rows = per[per["seed"].isin(seeds[chosen])]
        # duplicates from resampling must count twice: merge by multiplicity
        mult = np.bincount(chosen, minlength=len(seeds))
        w = rows["seed"].map(dict(zip(seeds, mult, strict=True))).to_numpy(float)
        m = rows.assign(w=w, wdn=rows["dn"] * w, wP=rows["P"] * w).groupby(
            ["dphi", "size"]).agg(w=("w", "sum"), wdn=("wdn", "sum"), wP=("wP", "sum"))
        P = (m["wP"] / m["w"]).to_numpy()
        dn = (m["wdn"] / m["w"]).to_numpy()
        R = m.index.get_level_values("size").to_numpy(float)
        y, Y = R * np.sqrt(P), np.sqrt(P) ** (d - 1) * dn
        A = np.column_stack([y**d, -y ** (d - 1)])
        coef, *_ = np.linalg.lstsq(A, Y, rcond=None)
        return float(coef[0]), float(coef[1])

    if len(per) < 3:
        an.quantities += _absent(["dn_nominal_a", "dn_nominal_b"], "too few points")
        return
    a, b = fit(np.arange(len(seeds)))
    an.fits["dn_nominal"] = (a, b)
    why = too_few_packings(len(seeds))
    if why:
        an.quantities += [_quantity(name, v, None, None, len(per), N=n, ci_reason=why)
                          for name, v in (("dn_nominal_a", a), ("dn_nominal_b", b))]
        return
    boots = np.array([fit(idx) for idx in bootstrap_indices(len(seeds), max(n_boot // 5, 20),
                                                             seed)])
    for k, (name, v) in enumerate((("dn_nominal_a", a), ("dn_nominal_b", b))):
        lo, hi = np.percentile(boots[:, k], [2.5, 97.5])
        an.quantities.append(_quantity(name, v, float(lo), float(hi), len(per), N=n))


def _correlation(an: Analysis, corr: Any, null: Any, n_boot: int, seed: int) -> None:
    names = ["G0", "b", "alpha", "counting_model_rmsd"]
    if corr is None:
        an.quantities += _absent(names, "no correlation rows in the store "
                                 "([measure.correlation] not in the study or not run)")
        return
    n = int(corr["n"].max())
    c = D.correlation_points(corr, n)
    an.correlation[n] = c  # first: the figures and fits use the largest sampled N
    for m in sorted(set(corr["n"]) - {n}):  # the other sampled sizes: their tables only
        an.correlation[int(m)] = D.correlation_points(corr, int(m))
    # sub-regions only: the whole system carries the stress rows, another ensemble
    sub = np.isfinite(c["keys"])
    few = D.few_packings(c["C"])  # (dphi, size): a selection of packings, not a sample
    sqP = np.sqrt(c["P"])[:, :, None]
    eta = np.where(few[None], np.nan, c["eta_bar2"])
    Y = (c["sizes"][None, None, sub] * sqP).reshape(len(c["seeds"]), -1)
    G = (sqP * eta[:, :, sub]).reshape(len(c["seeds"]), -1)
    fit = stretched_fit(Y, G, n_boot=max(n_boot // 5, 20), seed=seed)
    an.fits["G"] = fit
    an.g_windows = [dict(w.to_dict(), N=n) for w in
                    alpha_windows(Y, G, n_boot=max(n_boot // 5, 20), seed=seed)]
    extra = {"ci_reason": fit.ci_reason} if fit.ci_reason else {}
    extra |= {"unreliable_regions": c["n_unreliable"], "sampled_regions": c["n_sampled"],
              "few_packing_points": int(few[:, sub].sum())}
    for name in ("G0", "b", "alpha"):
        lo, hi = fit.ci.get(name, (None, None))
        an.quantities.append(_quantity(name, getattr(fit, name), lo, hi, fit.n_points, N=n,
                                       reason=fit.reason, **extra))
    if null is None or n not in set(null["n"]):
        an.quantities.append(_quantity("counting_model_rmsd",
                                       reason="needs nullity rows at the same N"))
        return
    if c["whole"] and an.packing_avg is not None:
        an.connected = connected_summary(c, an.packing_avg, n,
                                         n_boot=min(max(n_boot // 5, 20), 200), seed=seed)
    if n not in an.model:
        an.model[n] = D.counting_model(null, n)
    model = an.model[n]
    Cg = np.where(few, np.nan, geometry_average(c["C"]))  # (dphi, size)
    diffs = []
    for rec in model.itertuples(index=False):
        di = np.flatnonzero(np.isclose(c["dphis"], rec.dphi))
        ri = np.flatnonzero(c["keys"] == rec.key)
        if len(di) and len(ri) and np.isfinite(Cg[di[0], ri[0]]):
            diffs.append(rec.C_model - Cg[di[0], ri[0]])
    rmsd = float(np.sqrt(np.mean(np.square(diffs)))) if diffs else None
    an.quantities.append(_quantity("counting_model_rmsd", rmsd, None, None, len(diffs), N=n,
                                   reason="no (dphi, size) in common",
                                   unreliable_regions=c["n_unreliable"],
                                   few_packing_points=int(few.sum())))


def report_json(an: Analysis) -> dict[str, Any]:
    """The ``rigidpts study report --json`` object (fixed keys; see docs/studies.md)."""
    from dataclasses import asdict

    return {"study": an.study, "rows": an.rows, "tasks_done": an.tasks_done,
            "tasks_total": an.tasks_total, "headline_n": an.headline_n,
            "quantities": an.quantities, "dim": an.dim,
            "choices": asdict(an.choices) | {"protocol": an.protocol},
            "systematics": an.systematics, "mu_windows": an.mu_windows,
            "corrections": an.corrections or None,
            "g_windows": an.g_windows or None, "connected": an.connected or None,
            "complete": an.complete, "tasks_failed": an.tasks_failed,
            "task_tables": an.task_tables, "incomplete": incomplete_text(an) or None,
            "min_packings": MIN_PACKINGS}


def incomplete_text(an: Analysis) -> str:
    """The warning of an incomplete store, with its counts (``""`` when complete).

    Examples
    --------
    >>> an = Analysis("s", "o", 10, 46, 195, tasks_failed=2,
    ...               task_tables={"packing": {"done": 20, "total": 30, "failed": 2}})
    >>> print(incomplete_text(an).split(". ")[0])
    **Incomplete store: 46 of 195 tasks done** (149 not done, 2 of them failed; packing 20 of 30)
    """
    if an.complete:
        return ""
    per = "; ".join(f"{k} {v['done']} of {v['total']}" for k, v in an.task_tables.items())
    missing = an.tasks_total - an.tasks_done
    failed = f", {an.tasks_failed} of them failed" if an.tasks_failed else ""
    return (f"**Incomplete store: {an.tasks_done} of {an.tasks_total} tasks done** "
            f"({missing} not done{failed}{'; ' + per if per else ''}). Every value below is "
            "from the finished tasks only and will change as the study runs; a bootstrap "
            f"interval needs at least {MIN_PACKINGS} packings at the fitted points.")


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}g}" if abs(v) < 1e4 else f"{v:.2e}"
    return str(v)


def report_markdown(an: Analysis) -> str:
    """The table of every quantity beside the paper's value, as Markdown."""
    lines = [f"# Study `{an.study}`: {an.tasks_done}/{an.tasks_total} tasks, {an.rows} rows",
             ""]
    if not an.complete:
        lines += [incomplete_text(an), ""]
    if an.dim != 2:  # the paper is 2D: its values are the 2D ones to compare with
        lines += [f"Dimension {an.dim}; the paper column holds the paper's 2D values.", ""]
    lines += ["| quantity | value | 95% CI | paper | points | this fit | paper's |",
             "|---|---|---|---|---|---|---|"]
    for q in an.quantities:
        ci = ("-" if q["ci_low"] is None else f"[{_fmt(q['ci_low'])}, {_fmt(q['ci_high'])}]")
        paper = _fmt(q["paper"]) + (f" +- {_fmt(q['paper_pm'])}" if q.get("paper_pm") else "")
        ours = []
        if q.get("N") is not None and not isinstance(q["N"], list) and "[" not in q["name"]:
            ours.append(f"N = {q['N']}")
        if "left_out" in q:
            ours.append("left out dphi " + (", ".join(f"{d:g}" for d in q["left_out"])
                                            if q["left_out"] else "none"))
        if q.get("reason"):
            ours.append(q["reason"])
        if q.get("ci_reason"):
            ours.append(q["ci_reason"])
        lines.append(f"| {q['name']} | {_fmt(q['value'])} | {ci} | {paper} | "
                     f"{q['n_points']} | {'; '.join(ours)} | {q.get('paper_note', '')} |")
    names = {q["name"].split("[")[0] for q in an.quantities}
    lines += ["", "How rigidpts fits each quantity (95 % bootstrap intervals over packings):",
              ""]
    notes = {q["name"]: q["note"] for q in an.quantities if q.get("note")}
    lines += [f"- `{name}`: {notes.get(name, text)}" for name, text in OURS.items()
              if name in names]
    lines += ["", f"Choices: {an.choices.describe()} (protocol {an.protocol}; see "
              "rigidpts.scaling.choices).", ""]
    lines += [correlation_note(c, n) for n, c in sorted(an.correlation.items())]
    if an.systematics:
        lines += ["", systematics_markdown(an.systematics, an.mu_windows)]
    if an.g_windows:
        lines += ["", f"## alpha of G(y) against the fitting window (N = "
                  f"{an.g_windows[0]['N']})", "",
                  "G0 exp(-(b/y)^alpha) fitted in linear G with each point's standard error "
                  "over packings, on y <= y_max (rigidpts.scaling.scaling_function).", "",
                  windows_markdown([WindowFit.from_dict(w) for w in an.g_windows])]
    if an.connected:
        lines += ["", "## The connected correlation (C - q0)/(1 - q0)", "",
                  connected_markdown(an.connected)]
    if an.corrections:
        lines += ["", f"## Corrections to scaling (N = {an.corrections['n']})", "",
                  "nu over the halves of the pressure range and over windows of 5 dphi; "
                  "R0 = A P^-nu, A P^-nu + c and A P^-nu (1 + B P^omega) in the covariance "
                  "of the points, with AIC, BIC and how often each wins over bootstrap "
                  "resamples; the Tobit fit of every state with the saturated ones censored "
                  "(rigidpts.scaling.corrections).", "",
                  corrections_markdown([an.corrections])]
    return "\n".join(lines) + "\n"


def correlation_note(c: dict[str, Any], n: int) -> str:
    """One line of the report on what the C(R) averages at ``n`` left out."""
    few = int(D.few_packings(c["C"]).sum())
    return (f"C(R) at N = {n}: {c.get('n_unreliable', 0)} of {c.get('n_sampled', 0)} sampled "
            "regions failed the reliability checks (R-hat, effective sample size) and enter "
            f"no average; {few} (dphi, R) rows are averaged over fewer than "
            f"{MIN_ROW_FRACTION:.0%} of their dphi's packings (or fewer than {MIN_PACKINGS}),"
            " are marked `few_packings` in correlation_N*.csv and are left out of the G(y) "
            "fit and the counting model.\n")


def _sem(a: np.ndarray) -> float:
    """Standard error of the mean of the finite entries (NaN with fewer than two)."""
    a = a[np.isfinite(a)]
    return float(np.std(a, ddof=1) / math.sqrt(len(a))) if len(a) > 1 else float("nan")


def correlation_table(c: dict[str, Any], n: int) -> Any:
    """Geometry averages of ``C``, the connected ``C - q0`` and ``eta_bar2`` per (dphi,
    size) with their standard errors over packings (the compact table of a sampled
    ensemble; ``whole`` marks the whole system, whose size is the mean box side and whose
    ``C`` is ``q0``).

    ``connected`` is averaged per packing (``C_p(R) - q0_p``, then the mean over
    packings) and ``connected_se`` is the standard error of those per-packing
    differences: it treats ``q0`` as fully correlated with every region of its packing
    (``Var(C - q0) = Var C + Var q0 - 2 Cov(C, q0)``, estimated from the packings), which
    adding ``C_se`` and the SE of ``q0`` in quadrature would not. The averages leave out the
    regions that failed the reliability checks (:func:`~rigidpts.scaling.data.
    correlation_points`): ``unreliable`` counts them; ``packings`` (``connected_packings``)
    counts the packings averaged. ``few_packings`` marks a row averaged over fewer than
    :data:`MIN_ROW_FRACTION` of its dphi's packings or fewer than ``MIN_PACKINGS``
    (:func:`~rigidpts.scaling.data.few_packings`); the report's G(y) fit and counting
    model leave those rows out.
    """
    import pandas as pd

    rows = []
    P = geometry_average(c["P"])
    last = len(c["sizes"]) - 1
    few = D.few_packings(c["C"])
    U = c.get("unreliable")
    for i, d in enumerate(c["dphis"]):
        for k, R in enumerate(c["sizes"]):
            C, E = c["C"][:, i, k], c["eta_bar2"][:, i, k]
            bad = int(U[:, i, k].sum()) if U is not None else 0
            if not np.isfinite(C).any() and not bad:
                continue
            q = C - c["C"][:, i, last] if c["whole"] else np.full_like(C, np.nan)
            rows.append({"n": int(n), "dphi": float(d), "pressure": float(P[i]),
                         "size": float(R), "whole": bool(c["whole"] and k == last),
                         "packings": int(np.isfinite(C).sum()),
                         "C": float(np.nanmean(C)) if np.isfinite(C).any() else float("nan"),
                         "C_se": _sem(C), "eta_bar2": float(np.nanmean(E))
                         if np.isfinite(E).any() else float("nan"), "eta_bar2_se": _sem(E),
                         "connected": float(np.nanmean(q)) if np.isfinite(q).any()
                         else float("nan"), "connected_se": _sem(q),
                         "connected_packings": int(np.isfinite(q).sum()),
                         "unreliable": bad, "few_packings": bool(few[i, k])})
    return pd.DataFrame(rows)


def write_report(an: Analysis, outdir: str | Path, figures: bool = True) -> list[Path]:
    """Write ``report.json``, ``report.md``, per-packing R0 as CSV, the geometry-averaged
    C(R) per sampled N as CSV (``correlation_N<N>.csv``; ``correlation_N<N>_<measure>.csv``
    for each biased measure, e.g. ``_tilt4``) and (optionally) the figures into ``outdir``;
    returns the paths written."""
    import json

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = [outdir / "report.json", outdir / "report.md"]
    paths[0].write_text(json.dumps(to_jsonable(report_json(an)), indent=1) + "\n")
    paths[1].write_text(report_markdown(an))
    if an.packing_avg is not None:
        p = outdir / "r0_per_packing.csv"
        an.packing_avg.to_csv(p, index=False)
        paths.append(p)
    for n, c in an.correlation.items():
        p = outdir / f"correlation_N{n}.csv"
        correlation_table(c, n).to_csv(p, index=False)
        paths.append(p)
    for (n, bias), c in an.biased.items():  # e.g. correlation_N900_tilt4.csv
        p = outdir / f"correlation_N{n}_{bias.replace(':', '')}.csv"
        correlation_table(c, n).assign(bias=bias).to_csv(p, index=False)
        paths.append(p)
    if figures:
        from rigidpts.scaling.figures import write_figures

        paths += write_figures(an, outdir)
    return paths
