"""The connected point-to-set correlation: its collapse against ``R / R0``, and the whole system.

Per packing ``p`` and state, ``q0_p`` is ``C`` of the whole system (its own force network
ensemble, with the stress rows) and the normalised connected correlation of a sub-region of
side ``R`` is

    h_p(R) = (C_p(R) - q0_p) / (1 - q0_p),

which is 1 where every force of the region is determined (``C = 1``) and 0 where the region
knows no more about the packing's forces than the whole system does. Its ensemble average
``<h>_g`` at each ``(dphi, R)`` has the standard error of the mean over packings, with
``q0`` taken from the same packing (the two are correlated within a packing: the difference
is formed first).

**Collapse.** Each dphi gives one curve ``(x, y, se)``; a *variant* names what is plotted:
``y`` is ``C``, ``C - q0`` or ``h``, and ``x`` is ``R / <R0>_g`` (``R0`` of the nullity
sweeps of the same packings), ``R <P>_g^(1/2)`` (the paper's ``y`` of ``eta_bar^2``) or
``R`` itself (no rescaling, the reference). The quality of a collapse is

    chi2_collapse = mean over ordered pairs (i, j) of curves and points k of curve i inside
                    the x range of curve j of (y_ik - y_j(x_ik))^2 / (se_ik^2 + se_j(x_ik)^2)

with ``y_j`` and ``se_j`` interpolated linearly in ``ln x``: about 1 when the curves agree
within their errors (of order 1: the interpolation and the
estimated ``R0`` add to it), much more when they do not. ``msd`` is the same mean without the
errors (in the units of ``y``). Intervals are bootstrap percentiles over packings.

**Whole system against the largest sub-region.** The whole system is another ensemble (its
rows include the stress boundary conditions), so ``C`` jumps at ``R = L``.
:func:`whole_vs_largest` gives, per dphi, ``C`` of the largest sub-region, ``q0``, their
paired difference with its error, and the step between the two largest sub-regions for
comparison.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import ParameterError
from rigidpts.scaling.fits import LEVEL, _percentile_ci, bootstrap_indices, too_few_packings

__all__ = ["VARIANTS", "normalised_connected", "collapse_curves", "collapse_chi2",
           "CollapseScore", "score_variants", "pooled_curve", "whole_vs_largest",
           "packing_r0", "connected_summary", "connected_markdown", "scores_markdown",
           "whole_markdown", "MAX_AT_SYSTEM"]

VARIANTS = {
    "h vs R/R0": ("h", "R/R0"),
    "C - q0 vs R/R0": ("C - q0", "R/R0"),
    "C vs R/R0": ("C", "R/R0"),
    "h vs R P^1/2": ("h", "R P^1/2"),
    "h vs R": ("h", "R"),
}
"""The collapses :func:`score_variants` compares: name -> (plotted quantity, abscissa)."""
MAX_AT_SYSTEM = 0.5
"""A dphi enters the collapse when at most this fraction of its sweeps have ``R0`` at the
system (the report's saturation rule): beyond it ``<R0>_g`` is the box, not a length."""
MIN_OVERLAP = 3  # points of curve i inside curve j's range that a pair needs
MIN_DISTINCT = 3
"""Distinct packings a point's mean needs (in a bootstrap resample too): two nearly equal
values give a standard error near zero and one point would dominate ``chi2``."""


def normalised_connected(C: ArrayLike, q0: ArrayLike) -> NDArray[np.float64]:
    """``(C - q0) / (1 - q0)`` elementwise (NaN where ``q0 = 1``: nothing left to decay).

    Examples
    --------
    >>> normalised_connected([0.75, 0.5, 1.0], [0.5, 0.5, 1.0]).tolist()
    [0.5, 0.0, nan]
    """
    C, q0 = np.asarray(C, float), np.asarray(q0, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(q0 < 1.0, (C - q0) / (1.0 - q0), np.nan)


def _mean_se(a: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Mean over axis 0, its standard error and the count, ignoring NaN."""
    k = np.isfinite(a).sum(axis=0)
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        m = np.nanmean(a, axis=0)
        se = np.where(k >= 2, np.nanstd(a, axis=0, ddof=1) / np.sqrt(k), np.nan)
    return m, se, k


def _quantity(c: dict[str, Any], what: str) -> NDArray:
    """Per packing ``(seed, dphi, sub-region size)`` of ``C``, ``C - q0`` or ``h``."""
    sub = np.isfinite(c["keys"])
    C = c["C"][:, :, sub]
    if what == "C":
        return C
    if not c["whole"]:
        raise ParameterError("the connected correlation needs the whole system (q0) rows")
    q0 = c["C"][:, :, -1][:, :, None]
    return C - q0 if what == "C - q0" else normalised_connected(C, q0)


def collapse_curves(c: dict[str, Any], R0: ArrayLike, variant: str, include: ArrayLike,
                    rows: NDArray[np.int64] | None = None) -> list[tuple[float, NDArray, ...]]:
    """One curve ``(dphi, x, y, se)`` per included dphi, points with an error only.

    A point enters if it is not averaged over few packings
    (:func:`rigidpts.scaling.data.few_packings`, the report's rule) and has at least
    :data:`MIN_DISTINCT` distinct packings among ``rows``. ``c`` is
    :func:`rigidpts.scaling.data.correlation_points` of one N, ``R0[seed, dphi]`` the
    packings' ``R0`` in the same order, ``include[dphi]`` the dphis to use; ``rows`` picks
    packings (a bootstrap resample; default all).
    """
    if variant not in VARIANTS:
        raise ParameterError(f"unknown collapse {variant!r}; choose from {list(VARIANTS)}")
    what, axis = VARIANTS[variant]
    from rigidpts.scaling.data import few_packings

    rows = np.arange(c["C"].shape[0]) if rows is None else rows
    full = _quantity(c, what)
    # the report's rule: a point averaged over few of the packings is a selection
    full = np.where(few_packings(full)[None], np.nan, full)
    distinct = np.isfinite(full[np.unique(rows)]).sum(axis=0)      # (dphi, size)
    Y = np.where(distinct[None] >= MIN_DISTINCT, full[rows], np.nan)
    R = np.asarray(c["sizes"], float)[np.isfinite(c["keys"])]
    R0 = np.asarray(R0, float)[rows]
    P = np.asarray(c["P"], float)[rows]
    curves = []
    for d in np.flatnonzero(np.asarray(include, bool)):
        m, se, _ = _mean_se(Y[:, d, :])
        if axis == "R/R0":
            scale = 1.0 / float(np.nanmean(R0[:, d]))
        elif axis == "R P^1/2":
            scale = math.sqrt(float(np.nanmean(P[:, d])))
        else:
            scale = 1.0
        x = R * scale
        ok = np.isfinite(m) & np.isfinite(se) & (se > 0) & np.isfinite(x) & (x > 0)
        if ok.sum() >= 2:
            curves.append((float(c["dphis"][d]), x[ok], m[ok], se[ok]))
    return curves


def collapse_chi2(curves: list[tuple[float, NDArray, ...]]) -> tuple[float, float, int]:
    """``(chi2_collapse, msd, terms)`` of a set of curves ``(label, x, y, se)`` (see the
    module docstring); NaN with 0 terms when no pair overlaps.

    Examples
    --------
    >>> x = np.array([1.0, 2.0, 3.0, 4.0])
    >>> a = (0, x, np.exp(-x), np.full(4, 0.01))
    >>> b = (1, x * 1.1, np.exp(-x * 1.1) + 0.01, np.full(4, 0.01))
    >>> chi2, msd, terms = collapse_chi2([a, b])
    >>> terms, 0.3 < chi2 < 0.7, msd < 2e-4
    (6, True, True)
    """
    total = raw = 0.0
    terms = 0
    for i, (_, xi, yi, si) in enumerate(curves):
        for j, (_, xj, yj, sj) in enumerate(curves):
            if i == j:
                continue
            lx = np.log(xj)
            inside = (xi >= xj.min()) & (xi <= xj.max())
            if inside.sum() < MIN_OVERLAP:
                continue
            lxi = np.log(xi[inside])
            yint = np.interp(lxi, lx, yj)
            sint = np.interp(lxi, lx, sj)
            d2 = (yi[inside] - yint) ** 2
            total += float(np.sum(d2 / (si[inside] ** 2 + sint**2)))
            raw += float(np.sum(d2))
            terms += int(inside.sum())
    if terms == 0:
        return math.nan, math.nan, 0
    return total / terms, raw / terms, terms


@dataclass(frozen=True)
class CollapseScore:
    """One variant's collapse: ``chi2`` and ``msd`` with bootstrap intervals over packings, and
    ``wins``, the fraction of the resamples in which this variant has the lowest ``chi2`` of
    those scored together (the intervals are percentiles of the resampled statistic, which
    a resample with repeated packings biases upwards; ``wins`` compares like with like)."""

    variant: str
    chi2: float
    chi2_ci: tuple[float, float]
    msd: float
    msd_ci: tuple[float, float]
    terms: int
    curves: int
    n_packings: int
    wins: float = float("nan")
    dphis: list[float] = field(default_factory=list)
    ci_reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain floats, ints, lists and strings (NaN allowed)."""
        return asdict(self)


def score_variants(c: dict[str, Any], R0: ArrayLike, include: ArrayLike,
                   variants: tuple[str, ...] = tuple(VARIANTS), *, n_boot: int = 200,
                   seed: int = 0, level: float = LEVEL) -> list[CollapseScore]:
    """:func:`collapse_chi2` of each variant, with intervals from the same packing
    resamples for every variant (so their differences are comparable)."""
    n = c["C"].shape[0]
    have = np.isfinite(c["C"][:, np.asarray(include, bool), :]).any(axis=(1, 2))
    k = int(have.sum())
    why = too_few_packings(k)
    boots = [] if why else list(bootstrap_indices(n, n_boot, seed))
    full, resampled = [], []
    for v in variants:
        curves = collapse_curves(c, R0, v, include)
        full.append((curves, *collapse_chi2(curves)))
        resampled.append([collapse_chi2(collapse_curves(c, R0, v, include, rows))[:2]
                          for rows in boots])
    chi2s = np.array([[q for q, _ in r] for r in resampled]).reshape(len(variants), -1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        best = np.nanargmin(np.where(np.isfinite(chi2s), chi2s, np.inf), axis=0) \
            if chi2s.shape[1] else np.zeros(0, int)
    out = []
    for i, v in enumerate(variants):
        curves, chi2, msd, terms = full[i]
        wins = float(np.mean(best == i)) if len(best) else math.nan
        msds = np.array([m for _, m in resampled[i]], float)
        out.append(CollapseScore(v, chi2, _percentile_ci(chi2s[i], level), msd,
                                 _percentile_ci(msds, level), terms, len(curves), k, wins,
                                 [cv[0] for cv in curves], why))
    return out


def pooled_curve(c: dict[str, Any], R0: ArrayLike, include: ArrayLike,
                 variant: str = "h vs R/R0") -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Every point of the variant's curves, sorted by ``x``: ``(x, y, se, dphi)``."""
    curves = collapse_curves(c, R0, variant, include)
    if not curves:
        empty = np.zeros(0)
        return empty, empty, empty, empty
    x = np.concatenate([cv[1] for cv in curves])
    y = np.concatenate([cv[2] for cv in curves])
    se = np.concatenate([cv[3] for cv in curves])
    d = np.concatenate([np.full(len(cv[1]), cv[0]) for cv in curves])
    order = np.argsort(x, kind="stable")
    return x[order], y[order], se[order], d[order]


def whole_vs_largest(c: dict[str, Any]) -> list[dict[str, Any]]:
    """Per dphi: ``C`` of the two largest sub-regions with data in at least half of the
    packings (:func:`rigidpts.scaling.data.few_packings`), ``q0``, and the paired
    differences ``q0 - C(R_1)`` (the jump at ``R = L``) and ``C(R_1) - C(R_2)`` (the last
    step inside), with standard errors; every mean is over the packings that have both
    ``C(R_1)`` and ``q0`` (so ``jump = q0 - C_R1`` exactly).

    Examples
    --------
    >>> C = np.array([[[0.9, 0.8, 0.6]], [[0.92, 0.83, 0.61]], [[0.88, 0.79, 0.58]]])
    >>> c = {"dphis": np.array([0.01]), "sizes": np.array([5.0, 6.0, 7.5]),
    ...      "keys": np.array([5.0, 6.0, np.inf]), "whole": True, "C": C}
    >>> r = whole_vs_largest(c)[0]
    >>> r["R_1"], round(r["jump"], 4), round(r["last_step"], 4), r["packings"]
    (6.0, -0.21, -0.0933, 3)
    """
    from rigidpts.scaling.data import few_packings

    if not c["whole"]:
        raise ParameterError("the comparison needs the whole system (q0) rows")
    sub = np.flatnonzero(np.isfinite(c["keys"]))
    # near L most regions wrap round the box (unbounded: not sampled) and only the packings
    # with the larger boxes have a value: such a size is a selection, not the ensemble
    few = few_packings(c["C"], minimum=2)
    out = []
    for d, dphi in enumerate(c["dphis"]):
        C = c["C"][:, d, :]
        with_data = [s for s in sub if np.isfinite(C[:, s]).sum() >= 2 and not few[d, s]]
        if len(with_data) < 2:
            continue
        r1, r2 = with_data[-1], with_data[-2]
        # every mean over the same packings: those with both R_1 and the whole system
        both = np.isfinite(C[:, r1]) & np.isfinite(C[:, -1])
        q0, c1 = C[both, -1], C[both, r1]
        jump, jse, k = _mean_se((q0 - c1)[:, None])
        step, sse, _ = _mean_se((c1 - C[both, r2])[:, None])
        m1 = _mean_se(c1[:, None])[0][0]
        mq = _mean_se(q0[:, None])[0][0]
        out.append({"dphi": float(dphi), "R_1": float(c["sizes"][r1]),
                    "R_2": float(c["sizes"][r2]), "L": float(c["sizes"][-1]),
                    "C_R1": float(m1), "q0": float(mq), "jump": float(jump[0]),
                    "jump_se": float(jse[0]), "last_step": float(step[0]),
                    "last_step_se": float(sse[0]), "packings": int(k[0])})
    return out


def _ci_text(ci: tuple[float, float]) -> str:
    return "–" if not all(math.isfinite(v) for v in ci) else f"[{ci[0]:.3g}, {ci[1]:.3g}]"


def scores_markdown(scores: list[CollapseScore]) -> str:
    """The variants as a Markdown table, best ``chi2`` first."""
    rows = ["| collapse | chi2_collapse | 95 % CI | msd | 95 % CI | best in resamples | "
            "curves | terms |", "|---|---|---|---|---|---|---|---|"]
    for s in sorted(scores, key=lambda s: (math.isnan(s.chi2), s.chi2)):
        wins = "–" if math.isnan(s.wins) else f"{100 * s.wins:.0f} %"
        rows.append(f"| {s.variant} | {s.chi2:.3g} | {_ci_text(s.chi2_ci)} | {s.msd:.3g} | "
                    f"{_ci_text(s.msd_ci)} | {wins} | {s.curves} | {s.terms} |")
    return "\n".join(rows)


def whole_markdown(rows: list[dict[str, Any]]) -> str:
    """:func:`whole_vs_largest` as a Markdown table."""
    out = ["| dphi | R_1 | L | C(R_1) | q0 | q0 - C(R_1) | C(R_1) - C(R_2) | packings |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['dphi']:g} | {r['R_1']:g} | {r['L']:.3g} | {r['C_R1']:.4f} | "
                   f"{r['q0']:.4f} | {r['jump']:+.4f} ± {r['jump_se']:.4f} | "
                   f"{r['last_step']:+.4f} ± {r['last_step_se']:.4f} | {r['packings']} |")
    return "\n".join(out)


def packing_r0(avg: Any, n: int, c: dict[str, Any]) -> tuple[NDArray, NDArray]:
    """``R0[seed, dphi]`` and the fraction of sweeps at the system, from the per-packing
    table ``avg`` (:func:`rigidpts.scaling.data.per_packing`), in ``c``'s seed and dphi
    order (NaN where a state has no sweep)."""
    sub = avg[avg["n"] == n]
    R0 = sub.pivot_table(index="seed", columns="dphi", values="R0")
    at = sub.pivot_table(index="seed", columns="dphi", values="at_system")
    R0 = R0.reindex(index=c["seeds"], columns=c["dphis"]).to_numpy(float)
    at = at.reindex(index=c["seeds"], columns=c["dphis"]).to_numpy(float)
    return R0, at


def connected_summary(c: dict[str, Any], avg: Any, n: int, *, n_boot: int = 200,
                      seed: int = 0, level: float = LEVEL) -> dict[str, Any]:
    """The collapse variants, the decay of the collapsed ``h`` beyond ``R0`` and the jump at
    the whole system, for the report's JSON (key ``connected``).

    ``tail`` is :func:`rigidpts.scaling.tails.compare_tails` on the pooled points of
    ``h`` against ``R/R0`` with ``R/R0 >= 1`` (None with fewer than 6); ``h_at_x`` the
    inverse-variance mean of the pooled points within 10 % of ``x = 0.5, 1, 2, 3``.
    """
    from rigidpts.scaling.tails import compare_tails

    R0, at = packing_r0(avg, n, c)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        include = np.nanmean(at, axis=0) <= MAX_AT_SYSTEM
    scores = score_variants(c, R0, include, n_boot=n_boot, seed=seed, level=level)
    x, y, se, _ = pooled_curve(c, R0, include)
    tail = None
    beyond = x >= 1.0
    if beyond.sum() >= 6:
        t = compare_tails(x[beyond], y[beyond], se[beyond], n_boot=n_boot, seed=seed,
                          level=level)
        dof = {m: max(int(beyond.sum()) - len(getattr(t, m).params), 1)
               for m in ("power", "stretched", "exponential")}
        tail = {"x_min": 1.0, "points": int(beyond.sum()), "delta_aic": t.delta_aic,
                "length": t.length, "reason": t.reason, "xi_ci": list(t.xi_ci),
                **{m: getattr(t, m).params for m in dof},
                "chi2_dof": {m: getattr(t, m).chi2 / dof[m] for m in dof}}
    at_x = {}
    for target in (0.5, 1.0, 2.0, 3.0):
        near = np.abs(np.log(x / target)) < 0.1 if len(x) else np.zeros(0, bool)
        if near.any():
            w = 1 / se[near] ** 2
            at_x[f"{target:g}"] = {"h": float(np.sum(w * y[near]) / w.sum()),
                                   "se": float(1 / math.sqrt(w.sum())),
                                   "points": int(near.sum())}
    return {"n": int(n), "packings": int(len(c["seeds"])),
            "dphis": [float(d) for d in c["dphis"][include]],
            "collapse": [s.to_dict() for s in scores], "tail": tail, "h_at_x": at_x,
            "whole_vs_largest": whole_vs_largest(c) if c["whole"] else []}


def connected_markdown(summary: dict[str, Any]) -> str:
    """:func:`connected_summary` as Markdown: the variants, h on the collapsed curve, the
    decay and the jump at the whole system."""
    scores = [CollapseScore(**{**d, "chi2_ci": tuple(d["chi2_ci"]),
                               "msd_ci": tuple(d["msd_ci"])}) for d in summary["collapse"]]
    out = ["Collapse over dphi = " + ", ".join(f"{d:g}" for d in summary["dphis"])
           + f" (N = {summary['n']}, {summary['packings']} packings):", "",
           scores_markdown(scores), ""]
    if summary["h_at_x"]:
        out += ["h = (C - q0)/(1 - q0) on the collapsed curve: " + ", ".join(
            f"R/R0 = {k}: {v['h']:.3f} ± {v['se']:.3f}" for k, v in summary["h_at_x"].items())
            + ".", ""]
    t = summary["tail"]
    if t:
        out += [f"Decay of h beyond R0 ({t['points']} points): stretched exponential "
                f"xi = {t['stretched']['xi']:.3g} R0 (95 % CI [{t['xi_ci'][0]:.3g}, "
                f"{t['xi_ci'][1]:.3g}]), b = {t['stretched']['b']:.3g}, chi2/dof "
                f"{t['chi2_dof']['stretched']:.3g}; exponential xi = "
                f"{t['exponential']['xi']:.3g} R0, chi2/dof {t['chi2_dof']['exponential']:.3g};"
                f" power law a = {t['power']['a']:.3g}, chi2/dof "
                f"{t['chi2_dof']['power']:.3g}; delta AIC (power - stretched) = "
                f"{t['delta_aic']:.3g}.", ""]
    if summary["whole_vs_largest"]:
        out += ["The whole system against the largest sub-region:", "",
                whole_markdown(summary["whole_vs_largest"]), ""]
    return "\n".join(out)
