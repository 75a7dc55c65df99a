"""Power law or length? The tail of the connected point-to-set correlation ``y(R) = C(R) - q0``.

Beyond the crossover ``R0`` the tail is fitted, by weighted least squares on the residuals
``(y - model) / se``, with a power law ``A R^-a`` (no length scale) and with a stretched
exponential ``A exp(-(R/xi)^b)`` (a length ``xi``); the plain exponential (``b = 1``) is the
nested special case. :func:`compare_tails` weighs the two by AIC and says whether the data
show a length: only if the stretched exponential is favoured by ``delta_aic >
AIC_THRESHOLD`` (:data:`AIC_THRESHOLD` = 2), its ``b`` has not run to the lower bound
``B_BOUNDS[0]`` (the power-law limit), *and* the bootstrap interval of ``xi`` is finite with
its upper end at most :data:`XI_RANGE_FACTOR` (= 2) times the largest ``R`` fitted -- a ``xi``
far outside the data is not a measured length.

The standard errors ``se`` are taken as known (absolute): ``chi2`` is not rescaled, the
log-likelihood is Gaussian with these ``se``, and the parameter errors come from the
Jacobian, ``sqrt(diag((J^T J)^-1))``.
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import ParameterError, show
from rigidpts.scaling.fits import LEVEL

__all__ = ["TailFit", "TailComparison", "power_law", "stretched_exponential_tail",
           "exponential_tail", "fit_tail", "compare_tails", "MODELS", "AIC_THRESHOLD",
           "XI_RANGE_FACTOR", "B_BOUNDS"]

AIC_THRESHOLD = 2.0
"""``delta_aic`` (power minus stretched) above which the stretched exponential is favoured."""
XI_RANGE_FACTOR = 2.0
"""A length needs the upper end of the ``xi`` interval within this factor of the largest R."""
B_BOUNDS = (0.05, 5.0)
"""Bounds of the stretching exponent ``b`` in the fits."""
MODELS = {"power": ("A", "a"), "stretched": ("A", "xi", "b"), "exponential": ("A", "xi")}
"""The models :func:`fit_tail` knows, and their parameters in order."""


def power_law(R: ArrayLike, A: float, a: float) -> NDArray[np.float64]:
    """``A R^-a``.

    Examples
    --------
    >>> power_law([1.0, 2.0], 3.0, 1.0).tolist()
    [3.0, 1.5]
    """
    return A * np.asarray(R, float) ** -a


def stretched_exponential_tail(R: ArrayLike, A: float, xi: float, b: float) -> NDArray:
    """``A exp(-(R/xi)^b)``.

    Examples
    --------
    >>> bool(stretched_exponential_tail(8.0, 2.0, 2.0, 0.5)[()] == 2.0 * np.exp(-2.0))
    True
    """
    return A * np.exp(-((np.asarray(R, float) / xi) ** b))


def exponential_tail(R: ArrayLike, A: float, xi: float) -> NDArray[np.float64]:
    """``A exp(-R/xi)``, the stretched exponential with ``b = 1``.

    Examples
    --------
    >>> bool(exponential_tail(3.0, 1.0, 3.0)[()] == np.exp(-1.0))
    True
    """
    return stretched_exponential_tail(R, A, xi, 1.0)


_FUNCS = {"power": power_law, "stretched": stretched_exponential_tail,
          "exponential": exponential_tail}


def _model_jac(model: str, R: NDArray, p: NDArray) -> NDArray:
    """Derivatives of the model with respect to its parameters, shape ``(len(R), k)``."""
    if model == "power":
        f = power_law(R, *p)
        return np.column_stack([R ** -p[1], -np.log(R) * f])
    b = p[2] if model == "stretched" else 1.0
    lu = b * np.log(R / p[1])  # ln u with u = (R/xi)^b; exp(lu - u) stays finite
    ue = np.exp(lu - np.exp(lu))
    cols = [np.exp(-np.exp(lu)), p[0] * ue * b / p[1]]
    if model == "stretched":
        cols.append(-p[0] * ue * np.log(R / p[1]))
    return np.column_stack(cols)


@dataclass(frozen=True)
class TailFit:
    """One weighted least-squares fit of a tail model.

    ``aic = chi2 + 2 k`` (the data-only constant ``2 sum(ln se) + n ln(2 pi)`` dropped, so
    ``aic = 2 k - 2 loglike - const``); ``converged`` is the optimiser's success;
    ``at_bound`` says a parameter ended on a bound (its error is then not meaningful).
    """

    model: str
    params: dict[str, float]
    errors: dict[str, float]
    chi2: float
    dof: int
    n_points: int
    loglike: float
    aic: float
    converged: bool
    at_bound: bool

    def predict(self, R: ArrayLike) -> NDArray[np.float64]:
        """The fitted model at ``R``."""
        return _FUNCS[self.model](R, *self.params.values())

    def to_dict(self) -> dict[str, Any]:
        """Plain floats, ints and bools (NaN allowed)."""
        return asdict(self)


def _check(R: ArrayLike, y: ArrayLike, se: ArrayLike, k: int) -> tuple[NDArray, ...]:
    arrs = [np.asarray(v, dtype=float) for v in (R, y, se)]
    if any(a.ndim != 1 for a in arrs) or len({a.shape for a in arrs}) != 1:
        raise ParameterError("R, y and se must be 1D arrays of the same length, got shapes "
                             + ", ".join(show(list(a.shape)) for a in arrs))
    R, y, se = arrs
    if not all(np.all(np.isfinite(a)) for a in arrs):
        raise ParameterError(f"R, y and se must be finite, got R={show(R)}, y={show(y)}, "
                             f"se={show(se)}")
    if np.any(R <= 0) or np.any(se <= 0):
        raise ParameterError(f"R and se must be > 0, got R={show(R)}, se={show(se)}")
    if len(R) < k + 1:
        raise ParameterError(f"a fit with {k} parameters needs at least {k + 1} points, got "
                             f"{len(R)}")
    return R, y, se


def _starts(model: str, R: NDArray, y: NDArray, se: NDArray) -> list[NDArray]:
    """Starting values from weighted straight lines through the positive points."""
    ok = y > 0
    fallback = [max(float(np.max(np.abs(y))), float(np.max(se))), float(np.median(R)), 1.0]
    if ok.sum() < 2:
        return [np.array(fallback[:1] + ([1.0] if model == "power" else fallback[1:]))]
    w, ly = y[ok] / se[ok], np.log(y[ok])  # weights 1 / se(ln y)
    if model == "power":
        s, c = np.polyfit(np.log(R[ok]), ly, 1, w=w)
        return [np.array([math.exp(c), max(-s, 1e-3)])]
    starts = []
    for b in ((1.0,) if model == "exponential" else (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)):
        s, c = np.polyfit(R[ok] ** b, ly, 1, w=w)  # ln y = ln A - xi^-b R^b
        if s < 0:
            p = [math.exp(c), (-s) ** (-1 / b), b]
            starts.append(np.array(p[:2] if model == "exponential" else p))
    if not starts:
        starts.append(np.array(fallback[:2] if model == "exponential" else fallback))
    chi2 = [np.sum(((y - _FUNCS[model](R, *p)) / se) ** 2) for p in starts]
    return [starts[i] for i in np.argsort(chi2)[:2]]


def _solve(model: str, R: NDArray, y: NDArray, se: NDArray, starts: list[NDArray]):
    """Best least-squares result over ``starts``; ``A`` and ``xi`` are fitted as logarithms
    (``ln xi`` within 150 of the data's ``ln R``), ``a > 0``, ``b`` within :data:`B_BOUNDS`."""
    from scipy.optimize import least_squares

    names = MODELS[model]
    box = {"A": (-np.inf, np.inf), "a": (0.0, np.inf), "b": B_BOUNDS,
           "xi": (math.log(R.min()) - 150, math.log(R.max()) + 150)}
    lo, hi = np.array([box[n] for n in names], float).T
    log = np.array([n in ("A", "xi") for n in names])
    inside = 1e-9 * (1 + np.abs(np.nan_to_num(lo, posinf=0, neginf=0)))

    def nat(t: NDArray) -> NDArray:
        return np.where(log, np.exp(t), t)

    def fun(t: NDArray) -> NDArray:
        return (y - _FUNCS[model](R, *nat(t))) / se

    def jac(t: NDArray) -> NDArray:
        p = nat(t)
        return -_model_jac(model, R, p) * np.where(log, p, 1.0) / se[:, None]

    best = None
    for x0 in starts:
        t0 = np.where(log, np.log(np.where(x0 > 0, x0, 1.0)), x0)
        t0 = np.clip(t0, lo + inside, hi - inside)
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            res = least_squares(fun, t0, jac=jac, bounds=(lo, hi), x_scale="jac", ftol=1e-12,
                                xtol=1e-12, gtol=1e-12, max_nfev=1000)
        if best is None or (res.status > 0, -res.cost) > (best.status > 0, -best.cost):
            best = res
    return nat(best.x), best, np.where(log, nat(best.x), 1.0)


def fit_tail(R: ArrayLike, y: ArrayLike, se: ArrayLike, model: str = "power", *,
             start: ArrayLike | None = None) -> TailFit:
    """Weighted least-squares fit of one tail model (one of :data:`MODELS`).

    Parameters
    ----------
    R, y, se : array_like, shape (n,)
        Region sizes (> 0), estimates of ``y(R)`` (may be slightly negative) and their
        standard errors (> 0); all finite, ``n >= k + 1`` for ``k`` parameters.
    model : {"power", "stretched", "exponential"}
    start : array_like, optional
        Starting parameters (default: from a weighted log-log / log-linear fit of the
        positive points).

    Examples
    --------
    >>> R = np.arange(2.0, 21.0)
    >>> f = fit_tail(R, power_law(R, 0.8, 1.3), 0.01 * np.ones_like(R), "power")
    >>> round(f.params["a"], 6), f.dof, f.converged
    (1.3, 17, True)
    """
    if model not in MODELS:
        raise ParameterError(f"model must be one of {', '.join(MODELS)}, got {show(model)}")
    k = len(MODELS[model])
    R, y, se = _check(R, y, se, k)
    starts = _starts(model, R, y, se) if start is None else [np.asarray(start, float)]
    p, res, scale = _solve(model, R, y, se, starts)
    chi2 = float(np.sum(res.fun ** 2))
    with np.errstate(all="ignore"):  # errors of ln A, ln xi times A, xi (delta method)
        var = np.diag(np.linalg.pinv(res.jac.T @ res.jac))
        err = scale * np.sqrt(np.where(var >= 0, var, np.nan))
    loglike = -0.5 * chi2 - float(np.sum(np.log(se))) - 0.5 * len(R) * math.log(2 * math.pi)
    names = MODELS[model]
    return TailFit(model, {n: float(v) for n, v in zip(names, p, strict=True)},
                   {n: float(v) for n, v in zip(names, err, strict=True)}, chi2,
                   len(R) - k, len(R), loglike, chi2 + 2 * k, bool(res.status > 0),
                   bool(np.any(res.active_mask != 0)))


@dataclass(frozen=True)
class TailComparison:
    """Power law against stretched exponential on the points ``R >= r_min``.

    ``delta_aic`` is ``aic(power) - aic(stretched)`` (> 0 favours the stretched exponential);
    ``weights`` the Akaike weights of the two; ``lr_stat = chi2(exponential) -
    chi2(stretched)`` tests ``b = 1`` (chi-square with one degree of freedom, ``lr_pvalue``);
    ``xi_ci`` the bootstrap percentile interval of ``xi`` at ``level`` (resamples whose fit
    failed count as ``xi = inf``); ``length`` the verdict and ``reason`` why.
    """

    power: TailFit
    stretched: TailFit
    exponential: TailFit
    delta_aic: float
    weights: dict[str, float]
    lr_stat: float
    lr_pvalue: float
    xi_ci: tuple[float, float]
    level: float
    n_boot: int
    n_boot_failed: int
    r_min: float
    r_max: float
    length: bool
    reason: str

    def to_dict(self) -> dict[str, Any]:
        """For JSON: plain floats, ints, bools and strings (NaN allowed)."""
        return asdict(self)


def compare_tails(R: ArrayLike, y: ArrayLike, se: ArrayLike, r_min: float | None = None, *,
                  n_boot: int = 500, seed: int = 0, level: float = LEVEL) -> TailComparison:
    """Fit both tails on ``R >= r_min`` and decide whether the data show a length.

    The verdict ``length`` is True only if ``delta_aic > AIC_THRESHOLD``, the stretched fit's
    ``b`` is above its lower bound (``b -> 0``, ``xi -> 0`` is a power law in disguise), and
    the bootstrap interval of ``xi`` is finite with upper end ``<= XI_RANGE_FACTOR *
    max(R fitted)``; ``reason`` says which conditions failed.
    Bootstrap: ``n_boot`` resamples ``y* ~ N(y, se)`` (seeded), each refitted by the
    stretched exponential from the full-data optimum; with fewer than 10, ``xi_ci`` is NaN.

    Examples
    --------
    >>> R = np.arange(2.0, 31.0)
    >>> y = stretched_exponential_tail(R, 0.6, 5.0, 0.7)
    >>> c = compare_tails(R, y, 0.002 + 0.02 * y, n_boot=50)
    >>> c.delta_aic > AIC_THRESHOLD, c.xi_ci[0] < 5.0 < c.xi_ci[1], c.length
    (True, True, True)
    """
    from scipy import special, stats

    R, y, se = _check(R, y, se, 0)
    if r_min is not None and not (isinstance(r_min, numbers.Real) and math.isfinite(r_min)):
        raise ParameterError(f"r_min must be a finite number or None, got {show(r_min)}")
    if isinstance(n_boot, bool) or not isinstance(n_boot, int | np.integer) or n_boot < 0:
        raise ParameterError(f"n_boot must be an integer >= 0, got {show(n_boot)}")
    if not (isinstance(level, numbers.Real) and 0 < level < 1):
        raise ParameterError(f"level must be in (0, 1), got {show(level)}")
    keep = R >= (r_min if r_min is not None else -np.inf)
    if keep.sum() < len(MODELS["stretched"]) + 1:
        raise ParameterError(f"{int(keep.sum())} points have R >= r_min = {show(r_min)}; the "
                             f"stretched exponential needs at least 4")
    R, y, se = R[keep], y[keep], se[keep]
    fits = {m: fit_tail(R, y, se, m) for m in MODELS}
    delta = fits["power"].aic - fits["stretched"].aic
    weights = {"power": float(special.expit(-delta / 2)),  # exp(-aic/2) / sum over both
               "stretched": float(special.expit(delta / 2))}
    lr = max(fits["exponential"].chi2 - fits["stretched"].chi2, 0.0)
    boot = np.full(n_boot, np.inf)  # a resample whose fit fails counts as xi = inf
    rng = np.random.default_rng(seed)
    start = np.array(list(fits["stretched"].params.values()))
    for i in range(n_boot):
        p, res, _ = _solve("stretched", R, y + se * rng.standard_normal(len(R)), se, [start])
        if res.status > 0 and np.isfinite(p[1]):
            boot[i] = p[1]
    ci = (math.nan, math.nan)
    if n_boot >= 10:
        q = np.percentile(boot, [50 * (1 - level), 50 * (1 + level)], method="nearest")
        ci = (float(q[0]), float(q[1]))
    limit = XI_RANGE_FACTOR * float(R.max())
    b = fits["stretched"].params["b"]
    checks = [
        (delta > AIC_THRESHOLD, f"delta_aic = {delta:.3g} is not above {AIC_THRESHOLD:g}"),
        (b > B_BOUNDS[0] * (1 + 1e-6), f"b ran to its lower bound {B_BOUNDS[0]:g} (the "
         "power-law limit of the stretched exponential)"),
        (all(math.isfinite(v) for v in ci), "the bootstrap interval of xi is not finite"),
        (not (math.isfinite(ci[1]) and ci[1] > limit), f"the interval of xi reaches "
         f"{ci[1]:.3g} > {limit:.3g} ({XI_RANGE_FACTOR:g} x the largest R fitted)"),
    ]
    failed = [why for ok, why in checks if not ok]
    reason = "; ".join(failed) if failed else (
        f"stretched exponential favoured (delta_aic = {delta:.3g}) and xi in "
        f"[{ci[0]:.3g}, {ci[1]:.3g}] is inside the data")
    return TailComparison(fits["power"], fits["stretched"], fits["exponential"], float(delta),
                          weights, float(lr), float(stats.chi2.sf(lr, 1)), ci, float(level),
                          n_boot, int(np.sum(~np.isfinite(boot))), float(R.min()),
                          float(R.max()), not failed, reason)
