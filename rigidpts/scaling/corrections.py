"""Corrections to scaling of the length scale: is ``R0 ~ P^-nu`` one power law?

The report fits ``ln <R0>_g = c - nu ln <P>_g`` over a range of P. If ``nu`` is not
constant over that range the single exponent depends on the range chosen. This module
measures how much, on the per-packing tables (``X = P``, ``Y = R0``: shape
``(packings, points)``, the points being the dphi of one N):

- :func:`local_slopes`: ``nu_eff`` over sliding windows of consecutive points;
- :func:`fit_models`: three models of ``<R0>_g`` against ``<P>_g``, in ``ln R0``,

  ==============  =================================  =====================================
  model           ``R0 =``                           what the extra parameters mean
  ==============  =================================  =====================================
  ``power``       ``A P^-nu``                        the report's fit
  ``offset``      ``A P^-nu + c``                    a lattice-scale offset of the region
                                                     rule (``R`` counts whole grains)
  ``correction``  ``A P^-nu (1 + B P^omega)``        a correction exponent ``omega > 0``
  ==============  =================================  =====================================

  weighted by the covariance of the ``ln <R0>_g`` between points (a bootstrap over packings:
  the same packings give every point, so their errors are correlated), with AIC and BIC and
  the fraction of bootstrap resamples in which each model has the lowest;
- :func:`censored_fit`: every state its own point, with states whose ``R0`` is the system
  (every sweep centre saturated) entering as censored (``R0`` at least what was seen), a
  Tobit likelihood, instead of dropping their dphi;
- :func:`region_shift_fits`: ``nu`` with the region rule shifted by a fraction of a grain
  (exactly ``R0 - delta`` per state with the exact thresholds).

Intervals are percentile bootstraps over packings (rows resampled whole); with fewer than
:data:`~rigidpts.scaling.fits.MIN_PACKINGS` packings there is none, and ``ci_reason`` says so.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares, minimize
from scipy.stats import norm

from rigidpts.scaling.fits import (
    LEVEL,
    _loglog_slope,
    _percentile_ci,
    bootstrap_indices,
    contributing_packings,
    geometry_average,
    too_few_packings,
)

__all__ = ["MODELS", "REGION_SHIFTS", "CensoredFit", "LocalSlope", "ModelFit",
           "censored_fit", "corrections_markdown", "corrections_summary", "fit_models",
           "local_slopes", "log_covariance", "model_r0", "region_shift_fits"]

MODELS = ("power", "offset", "correction")
"""The models of :func:`fit_models`, in order of their number of parameters."""
PARAMETERS = {"power": ("A", "nu"), "offset": ("A", "nu", "c"),
              "correction": ("A", "nu", "B", "omega")}
OMEGA_BOUNDS = (0.05, 5.0)
"""The correction exponent is searched in this range; a fit that ends on a bound has no
``omega`` the data determine (``reason`` says so)."""
SHRINKAGE = 0.1
"""Weight of the diagonal in the covariance of the ``ln <R0>_g``: the bootstrap estimate
``(1 - s) C + s diag(C)`` stays positive definite with as few packings as points."""


def model_r0(model: str, P: ArrayLike, params: ArrayLike) -> NDArray[np.float64]:
    """``R0(P)`` of one of :data:`MODELS`; ``params`` as in :data:`PARAMETERS` but with
    ``ln A`` in place of ``A``.

    Examples
    --------
    >>> model_r0("power", [0.01, 0.04], [np.log(2.0), 0.5]).tolist()
    [20.0, 10.0]
    >>> model_r0("offset", [0.01], [np.log(2.0), 0.5, 1.5]).tolist()
    [21.5]
    >>> model_r0("correction", [0.01], [np.log(2.0), 0.5, 10.0, 1.0]).tolist()
    [22.0]
    """
    P, p = np.asarray(P, float), np.asarray(params, float)
    base = np.exp(p[0]) * P ** -p[1]
    if model == "power":
        return base
    if model == "offset":
        return base + p[2]
    if model == "correction":
        return base * (1.0 + p[2] * P ** p[3])
    raise ValueError(f"model must be one of {MODELS}, got {model!r}")


def log_covariance(Y: ArrayLike, used: ArrayLike, *, n_boot: int = 1000,
                   seed: int = 0) -> NDArray[np.float64]:
    """Covariance of ``ln <Y>_g`` between the ``used`` points, from a bootstrap over
    packings, shrunk by :data:`SHRINKAGE` toward its diagonal.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> g = rng.normal(0, 0.1, (40, 1))            # one geometry shared by both points
    >>> Y = np.exp(np.hstack([g, g]) + rng.normal(0, 0.01, (40, 2)))
    >>> C = log_covariance(Y, [True, True], n_boot=500)
    >>> bool(C[0, 1] / np.sqrt(C[0, 0] * C[1, 1]) > 0.8)   # strongly correlated
    True
    """
    Y = np.asarray(Y, float)
    used = np.asarray(used, bool)
    boots = np.array([np.log(geometry_average(Y[idx]))[used]
                      for idx in bootstrap_indices(Y.shape[0], n_boot, seed)])
    boots = boots[np.all(np.isfinite(boots), axis=1)]
    C = np.cov(boots, rowvar=False).reshape(int(used.sum()), int(used.sum()))
    return (1.0 - SHRINKAGE) * C + SHRINKAGE * np.diag(np.diag(C))


@dataclass(frozen=True)
class LocalSlope:
    """``nu_eff`` over one window of consecutive points: the slope of ``ln <R0>_g`` against
    ``ln <P>_g`` (negated), ``P`` its geometric middle, ``P_range`` its ends."""

    P: float
    P_range: tuple[float, float]
    nu: float
    ci: tuple[float, float]
    points: int
    ci_reason: str = ""


def local_slopes(X: ArrayLike, Y: ArrayLike, used: ArrayLike | None = None, *,
                 window: int = 5, n_boot: int = 1000, seed: int = 0,
                 level: float = LEVEL) -> list[LocalSlope]:
    """``nu_eff`` over every run of ``window`` consecutive used points (in increasing P).

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> P = np.exp(rng.normal(0, 0.02, (30, 1))) * np.logspace(-3.5, -1.5, 9)
    >>> R0 = 2.0 * P**-0.4 * np.exp(rng.normal(0, 0.03, P.shape))
    >>> s = local_slopes(P, R0, window=5, n_boot=200)
    >>> len(s), all(x.ci[0] < 0.4 < x.ci[1] for x in s)
    (5, True)
    """
    X, Y = np.atleast_2d(np.asarray(X, float)), np.atleast_2d(np.asarray(Y, float))
    x, y = geometry_average(X), geometry_average(Y)
    ok = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    if used is not None:
        ok &= np.asarray(used, bool)
    cols = np.flatnonzero(ok)
    cols = cols[np.argsort(x[cols])]
    why = too_few_packings(contributing_packings(X, Y, ok))
    resamples = bootstrap_indices(X.shape[0], 0 if why else n_boot, seed)
    out = []
    for start in range(len(cols) - window + 1):
        w = np.zeros(len(x), bool)
        w[cols[start:start + window]] = True
        nu = -_loglog_slope(x, y, w)
        boot = np.array([-_loglog_slope(geometry_average(X[idx]), geometry_average(Y[idx]), w)
                         for idx in resamples])
        ci = (math.nan, math.nan) if why else _percentile_ci(boot, level)
        xs = x[w]
        out.append(LocalSlope(float(np.exp(np.mean(np.log(xs)))),
                              (float(xs.min()), float(xs.max())), float(nu), ci, window, why))
    return out


@dataclass(frozen=True)
class ModelFit:
    """One model fitted to ``ln <R0>_g``: parameters (``A`` itself, not its log) with their
    bootstrap intervals, ``chi2`` in the covariance of the points, AIC ``chi2 + 2k`` and BIC
    ``chi2 + k ln m`` (``k`` parameters, ``m`` points), and the fraction of bootstrap
    resamples in which this model had the lowest AIC and BIC (``aic_wins``, ``bic_wins``).
    ``reason`` is non-empty when the fit ran to a bound (its parameters are then NaN)."""

    model: str
    params: dict[str, float]
    ci: dict[str, tuple[float, float]]
    chi2: float
    aic: float
    bic: float
    n_points: int
    n_packings: int
    aic_wins: float = math.nan
    bic_wins: float = math.nan
    reason: str = ""
    ci_reason: str = ""
    boot: NDArray[np.float64] = field(repr=False, default_factory=lambda: np.zeros((0, 0)))

    def to_dict(self) -> dict[str, Any]:
        """Scalars and intervals only."""
        return {"model": self.model, "params": self.params,
                "ci": {k: list(v) for k, v in self.ci.items()}, "chi2": self.chi2,
                "aic": self.aic, "bic": self.bic, "n_points": self.n_points,
                "n_packings": self.n_packings, "aic_wins": self.aic_wins,
                "bic_wins": self.bic_wins, "reason": self.reason, "ci_reason": self.ci_reason}


def _start(model: str, lx: NDArray, ly: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Start and bounds of ``[ln A, nu, ...]`` from the straight line."""
    slope, icpt = np.polyfit(lx, ly, 1)
    p0 = [icpt, -slope]
    lo, hi = [-50.0, -5.0], [50.0, 5.0]
    if model == "offset":
        ymin = float(np.exp(ly.min()))
        p0 += [0.0]
        lo, hi = lo + [-ymin], hi + [ymin]
    elif model == "correction":
        p0 += [0.0, 1.0]
        lo, hi = lo + [-1e6], hi + [1e6]
        lo, hi = lo + [OMEGA_BOUNDS[0]], hi + [OMEGA_BOUNDS[1]]
    return np.array(p0, float), np.array(lo, float), np.array(hi, float)


def _fit_one(model: str, x: NDArray, y: NDArray, whiten: NDArray,
             p0: NDArray | None = None) -> tuple[NDArray, float] | str:
    lx, ly = np.log(x), np.log(y)
    start, lo, hi = _start(model, lx, ly)
    if p0 is not None:
        start = np.clip(p0, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))

    def residual(p: NDArray) -> NDArray:
        r0 = model_r0(model, x, p)
        with np.errstate(invalid="ignore", divide="ignore"):
            r = ly - np.where(r0 > 0, np.log(np.maximum(r0, 1e-300)), -700.0)
        return whiten @ r

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = least_squares(residual, start, bounds=(lo, hi), method="trf", x_scale="jac",
                            max_nfev=4000)
    if not sol.success and sol.status <= 0:
        return f"least squares failed ({sol.message})"
    at_bound = np.isclose(sol.x, lo, rtol=0, atol=1e-6 * (hi - lo)) | np.isclose(
        sol.x, hi, rtol=0, atol=1e-6 * (hi - lo))
    if np.any(at_bound[1:]):
        names = PARAMETERS[model]
        hit = ", ".join(names[i] for i in np.flatnonzero(at_bound) if i > 0)
        return f"the fit ran to a bound of {hit}: the data do not determine it"
    return sol.x, float(np.sum(sol.fun**2))


def _as_params(model: str, p: NDArray) -> dict[str, float]:
    out = dict(zip(PARAMETERS[model], (float(v) for v in p), strict=True))
    out["A"] = float(np.exp(p[0]))
    return out


def fit_models(X: ArrayLike, Y: ArrayLike, used: ArrayLike | None = None, *,
               models: tuple[str, ...] = MODELS, n_boot: int = 1000, seed: int = 0,
               level: float = LEVEL) -> dict[str, ModelFit]:
    """Fit each of ``models`` to ``ln <R0>_g`` against ``<P>_g`` over the ``used`` points.

    The weight is the inverse covariance of the ``ln <R0>_g`` (:func:`log_covariance`),
    so that points made of the same packings count once; ``chi2`` is in that metric. Each
    bootstrap resample of packings is refitted by every model (same weights), which gives
    the intervals and how often each model wins by AIC and BIC.

    Examples
    --------
    >>> rng = np.random.default_rng(4)
    >>> P = np.exp(rng.normal(0, 0.02, (40, 1))) * np.logspace(-3.5, -1.3, 14)
    >>> R0 = (2.0 * P**-0.45 + 3.0) * np.exp(rng.normal(0, 0.02, P.shape))
    >>> fits = fit_models(P, R0, n_boot=100)
    >>> off = fits["offset"]
    >>> off.ci["nu"][0] < 0.45 < off.ci["nu"][1], off.ci["c"][0] < 3.0 < off.ci["c"][1]
    (True, True)
    >>> fits["offset"].aic < fits["power"].aic - 10     # the offset is needed
    True
    """
    X, Y = np.atleast_2d(np.asarray(X, float)), np.atleast_2d(np.asarray(Y, float))
    x, y = geometry_average(X), geometry_average(Y)
    ok = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    if used is not None:
        ok &= np.asarray(used, bool)
    m = int(ok.sum())
    k_packings = contributing_packings(X, Y, ok)
    why = too_few_packings(k_packings)
    C = log_covariance(Y, ok, n_boot=max(n_boot, 200), seed=seed + 1)
    whiten = np.linalg.inv(np.linalg.cholesky(C))
    full = {}
    for model in models:
        k = len(PARAMETERS[model])
        r = _fit_one(model, x[ok], y[ok], whiten) if m > k else (
            f"{m} points for {k} parameters")
        full[model] = r
    resamples = bootstrap_indices(X.shape[0], 0 if why else n_boot, seed)
    boots = {model: np.full((len(resamples), len(PARAMETERS[model])), np.nan)
             for model in models}
    crit = {c: np.full((len(resamples), len(models)), np.inf) for c in ("aic", "bic")}
    for b, idx in enumerate(resamples):
        xb, yb = geometry_average(X[idx])[ok], geometry_average(Y[idx])[ok]
        if not (np.all(xb > 0) and np.all(yb > 0)):
            continue
        for j, model in enumerate(models):
            if isinstance(full[model], str):
                continue
            r = _fit_one(model, xb, yb, whiten, full[model][0])
            if isinstance(r, str):
                continue
            boots[model][b] = r[0]
            k = len(PARAMETERS[model])
            crit["aic"][b, j] = r[1] + 2 * k
            crit["bic"][b, j] = r[1] + k * math.log(m)
    counted = np.isfinite(crit["aic"]).any(axis=1)
    out = {}
    for j, model in enumerate(models):
        names = PARAMETERS[model]
        k = len(names)
        if isinstance(full[model], str):
            out[model] = ModelFit(model, {n: math.nan for n in names}, {}, math.nan, math.nan,
                                  math.nan, m, k_packings, reason=full[model], ci_reason=why)
            continue
        p, chi2 = full[model]
        bp = boots[model].copy()
        bp[:, 0] = np.exp(bp[:, 0])
        ci = {n: ((math.nan, math.nan) if why else _percentile_ci(bp[:, i], level))
              for i, n in enumerate(names)}
        wins = {c: (float(np.mean(np.argmin(crit[c][counted], axis=1) == j))
                    if counted.any() else math.nan) for c in ("aic", "bic")}
        out[model] = ModelFit(model, _as_params(model, p), ci, chi2, chi2 + 2 * k,
                              chi2 + k * math.log(m), m, k_packings, wins["aic"],
                              wins["bic"], "", why, bp)
    return out


@dataclass(frozen=True)
class CensoredFit:
    """``ln R0 = ln A - nu ln P + e``, ``e ~ N(0, sigma^2)``, over every state, the censored
    ones (``R0`` the system) entering as ``R0 >= observed``: the Tobit maximum likelihood,
    with a bootstrap interval over packings. ``dropped`` is ``nu`` from the uncensored
    states alone (least squares), ``as_observed`` from every state taken at face value."""

    nu: float
    ci: tuple[float, float]
    A: float
    sigma: float
    n_states: int
    n_censored: int
    n_packings: int
    dropped: float
    as_observed: float
    ci_reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"nu": self.nu, "ci": list(self.ci), "A": self.A, "sigma": self.sigma,
                "n_states": self.n_states, "n_censored": self.n_censored,
                "n_packings": self.n_packings, "dropped": self.dropped,
                "as_observed": self.as_observed, "ci_reason": self.ci_reason}


def _tobit(lx: NDArray, ly: NDArray, cens: NDArray, p0: NDArray) -> NDArray:
    def nll(p: NDArray) -> float:
        mu = p[0] - p[1] * lx
        s = math.exp(p[2])
        z = (ly - mu) / s
        return float(-np.sum(norm.logpdf(z[~cens]) - p[2]) - np.sum(norm.logsf(z[cens])))

    sol = minimize(nll, p0, method="Nelder-Mead",
                   options={"xatol": 1e-8, "fatol": 1e-10, "maxiter": 20000})
    return sol.x


def censored_fit(X: ArrayLike, Y: ArrayLike, censored: ArrayLike, *, n_boot: int = 1000,
                 seed: int = 0, level: float = LEVEL) -> CensoredFit:
    """The Tobit fit of :class:`CensoredFit`; ``censored[k, j]`` marks the states whose
    ``Y`` is only a lower bound.

    Examples
    --------
    >>> rng = np.random.default_rng(5)
    >>> P = np.exp(rng.normal(0, 0.05, (40, 1))) * np.logspace(-3.5, -1.5, 8)
    >>> R0 = 2.0 * P**-0.45 * np.exp(rng.normal(0, 0.15, P.shape))
    >>> cens = R0 > 25.0                         # a box of 25: those states saturate
    >>> f = censored_fit(P, np.minimum(R0, 25.0), cens, n_boot=100)
    >>> f.n_censored > 10, f.ci[0] < 0.45 < f.ci[1], f.as_observed < 0.42
    (True, True, True)
    """
    X, Y = np.atleast_2d(np.asarray(X, float)), np.atleast_2d(np.asarray(Y, float))
    cens = np.atleast_2d(np.asarray(censored, bool))
    ok = (X > 0) & (Y > 0) & np.isfinite(X) & np.isfinite(Y)

    def fit(rows: NDArray, p0: NDArray | None) -> NDArray:
        o = ok[rows]
        lx, ly, c = np.log(X[rows][o]), np.log(Y[rows][o]), cens[rows][o]
        if p0 is None:
            slope, icpt = np.polyfit(lx[~c], ly[~c], 1)
            resid = ly[~c] - (icpt + slope * lx[~c])
            p0 = np.array([icpt, -slope, math.log(max(resid.std(), 1e-6))])
        return _tobit(lx, ly, c, p0)

    if int(np.sum(ok & ~cens)) < 3:
        nan = math.nan
        return CensoredFit(nan, (nan, nan), nan, nan, int(ok.sum()), int((ok & cens).sum()),
                           0, nan, nan, "fewer than 3 uncensored states: no fit")
    rows = np.arange(X.shape[0])
    p = fit(rows, None)
    k = int(ok.any(axis=1).sum())
    why = too_few_packings(k)
    boot = np.array([fit(idx, p)[1] for idx in bootstrap_indices(X.shape[0],
                                                                 0 if why else n_boot, seed)])
    ci = (math.nan, math.nan) if why else _percentile_ci(boot, level)
    lx, ly, c = np.log(X[ok]), np.log(Y[ok]), cens[ok]
    dropped = -float(np.polyfit(lx[~c], ly[~c], 1)[0])
    as_observed = -float(np.polyfit(lx, ly, 1)[0])
    return CensoredFit(float(p[1]), ci, float(np.exp(p[0])), float(np.exp(p[2])),
                       int(ok.sum()), int(c.sum()), k, dropped, as_observed, why)


def corrections_summary(avg: Any, n: int, choices: Any = None, *, window: int = 5,
                        n_boot: int = 1000, seed: int = 0) -> dict[str, Any]:
    """Every corrections-to-scaling fit of ``R0`` against ``P`` at one N, from the
    per-packing table of :func:`rigidpts.scaling.data.per_packing` (or a committed
    ``r0_per_packing.csv``), as a JSON-ready dict.

    The points are the report's (``choices``: the exact or grid ``R0``, the saturation rule
    and the dphi left out; default the baseline), always against ``<P>_g``. It holds
    ``all``, ``lower_half`` and ``upper_half`` (the report's least-squares exponent over all
    the points and over the lower and upper half of their pressures), ``local``
    (:func:`local_slopes`), ``models`` (:func:`fit_models`) and ``censored``
    (:func:`censored_fit` over every state, those whose every sweep centre had ``R0`` at the
    system censored; ``partly_saturated_states`` counts the states with some centres there,
    which enter at their mean).
    """
    from rigidpts.scaling import data as D
    from rigidpts.scaling.choices import BASELINE, excluded
    from rigidpts.scaling.fits import exponent_fit

    ch = BASELINE if choices is None else choices
    grid = "_grid" if ch.r0 == "grid" else ""
    _, dphis, P = D.pivot(avg, n, "pressure")
    R0 = D.pivot(avg, n, "R0" + grid, list(dphis))[2]
    S = D.pivot(avg, n, "at_system" + grid, list(dphis))[2]
    used = (geometry_average(S) <= ch.max_saturated) & ~excluded(dphis, ch.exclude_dphi)
    x = geometry_average(P)
    cols = [c for c in np.argsort(x) if used[c]]
    halves = {"all": used, "lower_half": np.zeros_like(used),
              "upper_half": np.zeros_like(used)}
    halves["lower_half"][cols[:len(cols) // 2]] = True
    halves["upper_half"][cols[len(cols) // 2:]] = True
    out: dict[str, Any] = {"n": int(n), "packings": int(P.shape[0]),
                           "dphi_used": dphis[used].tolist(),
                           "dphi_left_out": dphis[~used].tolist()}
    for name, mask in halves.items():
        if mask.sum() < 2:
            out[name] = {"nu": math.nan, "ci": [math.nan, math.nan],
                         "ci_reason": f"{int(mask.sum())} points", "P_range": [math.nan] * 2}
            continue
        f = exponent_fit(P, R0, mask, n_boot=n_boot, seed=seed)
        out[name] = {"nu": f.value, "ci": list(f.ci), "ci_reason": f.ci_reason,
                     "P_range": ([float(x[mask].min()), float(x[mask].max())] if mask.any()
                                 else [math.nan, math.nan])}
    out["local"] = [{"P": s.P, "P_range": list(s.P_range), "nu": s.nu, "ci": list(s.ci)}
                    for s in local_slopes(P, R0, used, window=window, n_boot=n_boot,
                                          seed=seed)]
    out["models"] = {k: v.to_dict()
                     for k, v in fit_models(P, R0, used, n_boot=n_boot, seed=seed).items()}
    out["censored"] = censored_fit(P, R0, S >= 1.0, n_boot=n_boot, seed=seed).to_dict()
    out["partly_saturated_states"] = int(np.sum((S > 0) & (S < 1)))
    out["region_shift"] = region_shift_fits(P, R0, used, exact=ch.r0 != "grid",
                                            n_boot=n_boot, seed=seed)
    return out


REGION_SHIFTS = (-1.0, -0.5, 0.5, 1.0)
"""Shifts ``delta`` of the region rule (in small-grain diameters) of :func:`region_shift_fits`:
``+1`` is about "every grain touching the square" for the small grains (``+1.4`` for the
large), ``-1`` "every grain whose disk lies inside"."""


def region_shift_fits(P: ArrayLike, R0: ArrayLike, used: ArrayLike, *, exact: bool = True,
                      shifts: tuple[float, ...] = REGION_SHIFTS, n_boot: int = 1000,
                      seed: int = 0) -> list[dict[str, Any]]:
    """``nu`` when the region rule counts the grains whose centre lies in the square of side
    ``R + delta`` instead of ``R`` (``delta`` a fraction of a grain): the region of size
    ``R`` under the shifted rule is the region of size ``R + delta`` under the paper's, so
    with the exact thresholds ``R0`` becomes ``R0 - delta`` exactly, state by state, and
    the sweeps need not be redone. With grid ``R0`` (``exact=False``) the shift is not a
    relabelling of the sizes measured; each row then gives the reason instead.

    Examples
    --------
    >>> P = np.tile(np.logspace(-4, -1, 8), (6, 1))
    >>> R0 = 0.5 * P**-0.5 + 1.0            # a power law seen through a shifted rule
    >>> rows = region_shift_fits(P, R0, np.ones(8, bool), shifts=(1.0,), n_boot=20)
    >>> rows[0]["delta"], round(rows[0]["nu"], 6)
    (1.0, 0.5)
    """
    from rigidpts.scaling.fits import exponent_fit

    P, R0 = np.asarray(P, float), np.asarray(R0, float)
    rows = []
    for delta in shifts:
        if not exact:
            rows.append({"delta": float(delta), "nu": math.nan, "ci": [math.nan, math.nan],
                         "ci_reason": "", "reason": "needs the exact R0 thresholds "
                         "(r0 = 'exact'): a grid R0 does not shift with the rule"})
            continue
        shifted = R0 - delta
        f = exponent_fit(P, np.where(shifted > 0, shifted, np.nan), used, n_boot=n_boot,
                         seed=seed)
        seen = geometry_average(shifted)[np.asarray(used, bool)]
        seen = seen[np.isfinite(seen)]
        rows.append({"delta": float(delta), "nu": f.value, "ci": list(f.ci),
                     "ci_reason": f.ci_reason, "reason": "",
                     "R0_min": float(seen.min()) if len(seen) else math.nan})
    return rows


def _ci(ci: list[float]) -> str:
    return "—" if any(not np.isfinite(v) for v in ci) else f"[{ci[0]:.3g}, {ci[1]:.3g}]"


def corrections_markdown(summaries: list[dict[str, Any]]) -> str:
    """The three tables of :func:`corrections_summary` results (one or more N) as Markdown;
    a summary with an ``"ensemble"`` key is labelled with it in a first column."""
    labelled = any("ensemble" in r for r in summaries)
    head, sep = ("| ensemble ", "|---") if labelled else ("", "")

    def cell(r: dict[str, Any]) -> str:
        return f"| {r.get('ensemble', '')} " if labelled else ""

    lines = [head + "| N | packings | nu, all | nu, lower half of P | nu, upper half |"
             " Tobit nu (censored states) | states, censored dropped |",
             sep + "|---|---|---|---|---|---|---|"]
    for r in summaries:
        c = r["censored"]
        lines.append(
            cell(r) + f"| {r['n']} | {r['packings']} | {r['all']['nu']:.3f}"
            f" {_ci(r['all']['ci'])} | {r['lower_half']['nu']:.3f}"
            f" {_ci(r['lower_half']['ci'])} | {r['upper_half']['nu']:.3f}"
            f" {_ci(r['upper_half']['ci'])} | {c['nu']:.3f} {_ci(c['ci'])}"
            f" ({c['n_censored']} of {c['n_states']}) | {c['dropped']:.3f} |")
    lines += ["", head + "| N | model | nu | extra parameters | chi2 | AIC | BIC | AIC wins |"
              " BIC wins |", sep + "|---|---|---|---|---|---|---|---|---|"]
    for r in summaries:
        for name, m in r["models"].items():
            if m["reason"]:
                lines.append(cell(r) + f"| {r['n']} | {name} | — | {m['reason']} | | | | | |")
                continue
            extra = ", ".join(f"{k} = {v:.3g} {_ci(m['ci'].get(k, [math.nan] * 2))}"
                              for k, v in m["params"].items() if k not in ("A", "nu"))
            lines.append(
                cell(r) + f"| {r['n']} | {name} | {m['params']['nu']:.3f}"
                f" {_ci(m['ci'].get('nu', [math.nan] * 2))} | {extra or '—'} |"
                f" {m['chi2']:.1f} | {m['aic']:.1f} | {m['bic']:.1f} | {m['aic_wins']:.2f} |"
                f" {m['bic_wins']:.2f} |")
    if any(r.get("region_shift") for r in summaries):
        lines += ["", head + "| N | region rule | nu [95 % CI] | smallest <R0 - delta>_g |",
                  sep + "|---|---|---|---|"]
        for r in summaries:
            lines.append(cell(r) + f"| {r['n']} | side R (the paper's) | {r['all']['nu']:.3f}"
                         f" {_ci(r['all']['ci'])} | |")
            for row in r.get("region_shift", []):
                if row["reason"]:
                    lines.append(cell(r) + f"| {r['n']} | side R {row['delta']:+g} | — "
                                 f"({row['reason']}) | |")
                    continue
                lines.append(cell(r) + f"| {r['n']} | side R {row['delta']:+g} | "
                             f"{row['nu']:.3f} {_ci(row['ci'])} | {row['R0_min']:.2f} |")
    lines += ["", head + "| N | P window | nu_eff [95 % CI] |", sep + "|---|---|---|"]
    for r in summaries:
        for s in r["local"]:
            lines.append(cell(r) + f"| {r['n']} | {s['P_range'][0]:.2e} - "
                         f"{s['P_range'][1]:.2e} | {s['nu']:.3f} {_ci(s['ci'])} |")
    return "\n".join(lines) + "\n"
