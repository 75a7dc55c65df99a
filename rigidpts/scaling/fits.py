"""Fits with confidence intervals: straight lines, power laws of geometry averages, and the
stretched exponential ``G(y) = G0 exp(-(b/y)^alpha)``.

Ensemble data are arrays indexed ``[packing, point]``: a *packing* is one trajectory (one
quench, one seed), a *point* one dphi (or one size). Geometry averages ``<.>_g`` are
means over packings (NaN-aware). The 95 % intervals come from a bootstrap over packings:
whole trajectories are resampled with replacement, because the states of one trajectory
at different dphi are correlated. A fit also reports the ordinary least-squares interval
of its slope (``ols_ci``), which ignores that correlation.

A bootstrap over packings needs packings: with ``k`` of them there are only
``C(2k - 1, k)`` distinct resamples (1, 3, 10, 35 for ``k = 1 ... 4``; one packing gives
a zero-width interval), and percentile intervals from so few clusters undercover. Below
:data:`MIN_PACKINGS` packings contributing to the fitted points, a fit reports no
interval (NaN) and says why in ``ci_reason``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["LinearFit", "ExponentFit", "StretchedFit", "linear_fit", "geometry_average",
           "exponent_fit", "stretched_exponential", "stretched_fit", "bootstrap_indices",
           "MIN_PACKINGS", "too_few_packings", "contributing_packings"]

LEVEL = 0.95

MIN_PACKINGS = 5
"""The fewest packings a bootstrap interval is reported from (5 packings give 126
distinct resamples; 4 give 35)."""


def too_few_packings(k: int, minimum: int = MIN_PACKINGS) -> str:
    """The reason a bootstrap over ``k`` packings gives no interval, or ``""`` when
    ``k >= minimum``.

    Examples
    --------
    >>> too_few_packings(1)
    'no interval: 1 packing, a bootstrap over packings needs at least 5'
    >>> too_few_packings(5)
    ''
    """
    if k >= minimum:
        return ""
    return (f"no interval: {k} packing{'' if k == 1 else 's'}, a bootstrap over packings "
            f"needs at least {minimum}")


def contributing_packings(X: NDArray, Y: NDArray, used: NDArray) -> int:
    """Packings (rows) with at least one finite ``(X, Y)`` pair among the ``used``
    points (columns)."""
    ok = np.isfinite(X[:, used]) & np.isfinite(Y[:, used])
    return int(ok.any(axis=1).sum())


@dataclass(frozen=True)
class LinearFit:
    """``y = intercept + slope x`` by least squares, with t-intervals at ``level``."""

    slope: float
    intercept: float
    slope_se: float
    intercept_se: float
    slope_ci: tuple[float, float]
    n_points: int
    r2: float


def linear_fit(x: ArrayLike, y: ArrayLike, level: float = LEVEL) -> LinearFit:
    """Ordinary least squares with the usual t-interval of the slope.

    Examples
    --------
    >>> f = linear_fit([0, 1, 2, 3], [1.0, 3.1, 4.9, 7.0])
    >>> round(f.slope, 2), f.slope_ci[0] < f.slope < f.slope_ci[1], f.n_points
    (1.98, True, 4)
    """
    from scipy import stats

    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = len(x)
    if n < 2 or np.ptp(x) == 0:
        nan = float("nan")
        return LinearFit(nan, nan, nan, nan, (nan, nan), n, nan)
    xm, ym = x.mean(), y.mean()
    sxx = float(np.sum((x - xm) ** 2))
    slope = float(np.sum((x - xm) * (y - ym)) / sxx)
    intercept = float(ym - slope * xm)
    resid = y - intercept - slope * x
    dof = n - 2
    s2 = float(np.sum(resid**2) / dof) if dof > 0 else float("nan")
    se = math.sqrt(s2 / sxx) if dof > 0 else float("nan")
    ise = math.sqrt(s2 * (1 / n + xm**2 / sxx)) if dof > 0 else float("nan")
    t = float(stats.t.ppf(0.5 + level / 2, dof)) if dof > 0 else float("nan")
    sst = float(np.sum((y - ym) ** 2))
    r2 = 1 - float(np.sum(resid**2)) / sst if sst > 0 else 1.0
    return LinearFit(slope, intercept, se, ise, (slope - t * se, slope + t * se), n, r2)


def geometry_average(values: ArrayLike) -> NDArray[np.float64]:
    """``<.>_g``: the mean over packings (axis 0), ignoring NaN (NaN where all are).

    Examples
    --------
    >>> geometry_average([[1.0, np.nan], [3.0, np.nan]]).tolist()
    [2.0, nan]
    """
    a = np.asarray(values, float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns stay NaN
        return np.nanmean(a, axis=0)


def bootstrap_indices(n: int, n_boot: int, seed: int) -> NDArray[np.int64]:
    """``(n_boot, n)`` resamples of ``range(n)`` with replacement (reproducible)."""
    return np.random.default_rng(seed).integers(0, n, size=(n_boot, n))


@dataclass(frozen=True)
class ExponentFit:
    """Exponent ``e`` of ``<Y>_g ~ <X>_g^(sign e)`` from a line in log-log.

    ``value`` is ``sign * slope`` on the full ensemble; ``ci`` the bootstrap percentile
    interval (over packings; NaN with fewer than :data:`MIN_PACKINGS` packings, and
    ``ci_reason`` says so); ``ols_ci`` the least-squares interval; ``points`` the mask of
    the points used; ``x`` and ``y`` the geometry averages; ``n_packings`` the packings
    with data at the points used.
    """

    value: float
    ci: tuple[float, float]
    ols_ci: tuple[float, float]
    intercept: float
    n_points: int
    n_packings: int
    points: NDArray[np.bool_]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    boot: NDArray[np.float64] = field(repr=False, default_factory=lambda: np.zeros(0))
    ci_reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Scalars only."""
        return {"value": self.value, "ci_low": self.ci[0], "ci_high": self.ci[1],
                "ols_ci": list(self.ols_ci), "intercept": self.intercept,
                "n_points": self.n_points, "n_packings": self.n_packings,
                "ci_reason": self.ci_reason}


def _loglog_slope(x: NDArray, y: NDArray, mask: NDArray) -> float:
    ok = mask & (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        return float("nan")
    lx, ly = np.log(x[ok]), np.log(y[ok])
    lxm = lx.mean()
    sxx = np.sum((lx - lxm) ** 2)
    return float(np.sum((lx - lxm) * (ly - ly.mean())) / sxx) if sxx > 0 else float("nan")


def exponent_fit(X: ArrayLike, Y: ArrayLike, include: ArrayLike | None = None, *,
                 sign: float = -1.0, n_boot: int = 1000, seed: int = 0,
                 level: float = LEVEL) -> ExponentFit:
    """Fit ``ln <Y>_g = c + s ln <X>_g`` over the included points; exponent ``sign * s``.

    Parameters
    ----------
    X, Y : array_like, shape (packings, points)
        Per-packing values (NaN where missing), e.g. pressure and ``R0`` per dphi.
    include : array_like of bool, shape (points,), optional
        Points that enter the fit (default all with positive averages). Fixed from the full
        ensemble, not re-decided per bootstrap resample.
    sign : float
        ``-1`` for a divergence (``R0 ~ P^-nu`` gives ``nu``), ``+1`` for a growth.

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> P = np.exp(rng.uniform(-8, -2, (40, 1))) * np.logspace(0, 2, 8)
    >>> R0 = 2.0 * P**-0.45 * np.exp(rng.normal(0, 0.1, P.shape))
    >>> fit = exponent_fit(P, R0, n_boot=200)
    >>> fit.ci[0] < 0.45 < fit.ci[1], fit.n_points, fit.n_packings
    (True, 8, 40)
    >>> one = exponent_fit(P[:1], R0[:1], n_boot=200)   # one packing: a value, no interval
    >>> abs(one.value - 0.45) < 0.05, one.ci, one.ci_reason
    (True, (nan, nan), 'no interval: 1 packing, a bootstrap over packings needs at least 5')
    """
    X, Y = np.atleast_2d(np.asarray(X, float)), np.atleast_2d(np.asarray(Y, float))
    if X.shape != Y.shape:
        raise ValueError(f"X and Y must have the same shape, got {X.shape} and {Y.shape}")
    mask = np.ones(X.shape[1], bool) if include is None else np.asarray(include, bool)
    x, y = geometry_average(X), geometry_average(Y)
    used = mask & (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    with np.errstate(divide="ignore", invalid="ignore"):
        ols = linear_fit(np.log(x[used]), np.log(y[used]), level)
    value = sign * ols.slope
    k = contributing_packings(X, Y, used)
    why = too_few_packings(k)
    boot = np.full(0 if why else n_boot, np.nan)
    for b, idx in enumerate(bootstrap_indices(X.shape[0], len(boot), seed)):
        boot[b] = sign * _loglog_slope(geometry_average(X[idx]), geometry_average(Y[idx]),
                                       used)
    ci = (math.nan, math.nan) if why else _percentile_ci(boot, level)
    ols_ci = tuple(sorted((sign * ols.slope_ci[0], sign * ols.slope_ci[1])))
    return ExponentFit(float(value), ci, ols_ci, ols.intercept, int(used.sum()), k, used,
                       x, y, boot, why)


def _percentile_ci(boot: NDArray, level: float) -> tuple[float, float]:
    ok = boot[np.isfinite(boot)]
    if len(ok) < 10:
        return (float("nan"), float("nan"))
    lo, hi = np.percentile(ok, [50 * (1 - level), 50 * (1 + level)])
    return (float(lo), float(hi))


def stretched_exponential(y: ArrayLike, G0: float, b: float, alpha: float) -> NDArray:
    """``G(y) = G0 exp(-(b/y)^alpha)`` (the paper's scaling function of eta_bar^2).

    Examples
    --------
    >>> bool(float(stretched_exponential(2.0, 10.0, 2.0, 1.0)) == 10.0 * np.exp(-1.0))
    True
    """
    y = np.asarray(y, float)
    return G0 * np.exp(-((b / y) ** alpha))


@dataclass(frozen=True)
class StretchedFit:
    """Parameters of :func:`stretched_exponential` with bootstrap intervals (None: no fit)."""

    G0: float
    b: float
    alpha: float
    ci: dict[str, tuple[float, float]]
    n_points: int
    n_packings: int
    reason: str = ""
    ci_reason: str = ""


def _fit_stretched(y: NDArray, G: NDArray, p0: tuple[float, float, float] | None):
    from scipy.optimize import curve_fit

    ok = np.isfinite(y) & np.isfinite(G) & (y > 0) & (G > 0)
    if ok.sum() < 4:
        return "fewer than 4 points with y > 0 and G > 0"
    y, lg = y[ok], np.log(G[ok])
    if p0 is None:  # G0 above the data, b at the middle of the range, alpha 1
        p0 = (float(lg.max()) + 1.0, float(np.median(y)), 1.0)

    def model(yy, lnG0, lnb, lnalpha):  # log parameters keep G0, b, alpha positive
        return lnG0 - (np.exp(lnb) / yy) ** np.exp(lnalpha)

    # bounds keep the optimiser away from overflow; a fit that ends on one is no fit
    lo = (-50.0, math.log(1e-6 * y.min()), math.log(0.05))
    hi = (50.0, math.log(1e6 * y.max()), math.log(20.0))
    start = np.clip((p0[0], math.log(p0[1]), math.log(p0[2])), np.add(lo, 1e-9),
                    np.subtract(hi, 1e-9))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            popt, _ = curve_fit(model, y, lg, p0=start, bounds=(lo, hi), maxfev=20000)
    except (RuntimeError, ValueError) as exc:
        return f"least squares failed ({exc})"
    if np.any(np.isclose(popt, lo, atol=1e-6)) or np.any(np.isclose(popt, hi, atol=1e-6)):
        return ("the fit ran to a parameter bound: the data do not determine G0, b and "
                "alpha (a power law fits as well)")
    return float(np.exp(popt[0])), float(np.exp(popt[1])), float(np.exp(popt[2]))


def stretched_fit(Y: ArrayLike, G: ArrayLike, *, n_boot: int = 200, seed: int = 0,
                  level: float = LEVEL) -> StretchedFit:
    """Fit ``ln <G>_g = ln G0 - (b / <y>_g)^alpha`` (least squares in log G).

    ``Y`` and ``G`` have shape ``(packings, points)``: per packing the scaling variable
    ``R P^(1/2)`` and ``P^(1/2) eta_bar^2`` of each (dphi, size) point. Intervals: bootstrap
    over packings (each resample refitted from the full-data optimum).

    Examples
    --------
    >>> rng = np.random.default_rng(2)
    >>> y = np.tile(np.linspace(0.5, 6, 25), (20, 1))
    >>> G = stretched_exponential(y, 30.0, 2.0, 0.9) * np.exp(rng.normal(0, 0.05, y.shape))
    >>> f = stretched_fit(y, G, n_boot=50)
    >>> f.ci["alpha"][0] < 0.9 < f.ci["alpha"][1], f.n_points
    (True, 25)
    """
    Y, G = np.atleast_2d(np.asarray(Y, float)), np.atleast_2d(np.asarray(G, float))
    y, g = geometry_average(Y), geometry_average(G)
    best = _fit_stretched(y, g, None)
    n_points = int(np.sum(np.isfinite(y) & np.isfinite(g) & (y > 0) & (g > 0)))
    nan = float("nan")
    k = contributing_packings(Y, G, np.isfinite(y) & np.isfinite(g))
    if isinstance(best, str):
        return StretchedFit(nan, nan, nan, {}, n_points, k, best)
    why = too_few_packings(k)
    if why:
        return StretchedFit(*best, {name: (nan, nan) for name in ("G0", "b", "alpha")},
                            n_points, k, ci_reason=why)
    boots = []
    for idx in bootstrap_indices(Y.shape[0], n_boot, seed):
        r = _fit_stretched(geometry_average(Y[idx]), geometry_average(G[idx]), best)
        if not isinstance(r, str):
            boots.append(r)
    arr = np.array(boots) if boots else np.full((1, 3), np.nan)
    ci = {k: _percentile_ci(arr[:, i], level) for i, k in enumerate(("G0", "b", "alpha"))}
    return StretchedFit(*best, ci, n_points, k)
