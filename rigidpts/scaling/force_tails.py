"""The tail of a contact-force distribution ``P(f)``: exponential, Gaussian or stretched, by
maximum likelihood.

The classic test of the force network ensemble against experiments is the shape of the
large-force tail of ``P(f)`` (an exponential in the q-model, faster than exponential, near
Gaussian, in ensembles of balanced networks). With ``x = f / <f>`` and the tail ``x >= x_min``,
each model is a density truncated to the tail,

    p(x) = exp(-(x / theta)^beta) / Z(theta, beta),
    Z = (theta / beta) Gamma(1 / beta, (x_min / theta)^beta),

with ``Gamma(s, u)`` the upper incomplete gamma function: the **exponential** (``beta = 1``,
one parameter; its estimate is closed, ``theta = mean(x - x_min)``), the **Gaussian**
(``beta = 2``) and the **stretched** exponential (``theta`` and ``beta`` free, the other two
nested in it). :func:`fit_force_tail` fits each by maximum likelihood and weighs them by AIC
(``2 k - 2 log L``). Samples of a Markov chain are correlated: with ``ess`` given, every
log-likelihood is counted as ``ess / n`` of its value (the ``ess`` effective samples), so
that the AIC differences are not inflated by the correlation.

Examples
--------
Exponential forces (``theta = 1``) above ``x_min = 1``, in units of a known mean force of 1:
the exponential is preferred (or tied by the stretched one, which nests it) and its scale
recovered.

>>> import numpy as np
>>> x = 1.0 + np.random.default_rng(0).exponential(1.0, 20000)
>>> t = fit_force_tail(x, x_min=1.0, mean=1.0)
>>> t.best in ("exponential", "stretched"), round(t.fits["exponential"].theta, 1)
(True, 1.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize, minimize_scalar
from scipy.special import gammaincc, gammaln

from rigidpts.errors import ParameterError

__all__ = ["TAIL_MODELS", "TailModelFit", "ForceTail", "fit_force_tail", "tail_log_density"]

TAIL_MODELS = ("exponential", "gaussian", "stretched")
"""The models of :func:`fit_force_tail` (``beta = 1``, ``beta = 2``, ``beta`` free)."""
BETA_BOUNDS = (0.2, 6.0)
MIN_TAIL = 20  # forces in the tail below which no fit is attempted


@dataclass(frozen=True)
class TailModelFit:
    """One model fitted to the tail: ``theta``, ``beta``, the log-likelihood (per sample and
    as weighed for the AIC), its AIC and parameter count."""

    model: str
    theta: float
    beta: float
    log_likelihood: float
    aic: float
    parameters: int


@dataclass(frozen=True)
class ForceTail:
    """The tail fits of one sample (:func:`fit_force_tail`).

    Attributes
    ----------
    x_min : float
        Start of the tail (in units of the mean force).
    n_tail, n : int
        Forces in the tail, and in all.
    weight : float
        ``ess / n`` (1 without ``ess``): the factor on every log-likelihood.
    fits : dict
        model -> :class:`TailModelFit`.
    best : str
        The model of smallest AIC.
    delta_aic : dict
        model -> its AIC minus the best's.
    """

    x_min: float
    n_tail: int
    n: int
    weight: float
    fits: dict[str, TailModelFit] = field(default_factory=dict)
    best: str = ""
    delta_aic: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {"x_min": self.x_min, "n_tail": self.n_tail, "n": self.n, "weight": self.weight,
                "best": self.best, "delta_aic": dict(self.delta_aic),
                "fits": {k: {"theta": v.theta, "beta": v.beta, "aic": v.aic,
                             "log_likelihood": v.log_likelihood} for k, v in self.fits.items()}}


def tail_log_density(x: ArrayLike, theta: float, beta: float, x_min: float
                     ) -> NDArray[np.float64]:
    """``log p(x)`` of the truncated model ``exp(-(x/theta)^beta) / Z`` on ``x >= x_min``.

    Examples
    --------
    The truncated exponential of scale 2 above 1 at ``x = 1``: ``log(1/2)``.

    >>> round(float(tail_log_density([1.0], 2.0, 1.0, 1.0)[0]), 6)
    -0.693147
    """
    x = np.asarray(x, dtype=float)
    s = 1.0 / beta
    u = (x_min / theta) ** beta
    # log Z = log(theta / beta) + log Gamma(s) + log Q(s, u); Q underflows far in the tail
    q = gammaincc(s, u)
    log_q = math.log(q) if q > 0 else _log_q_asymptotic(s, u)
    log_z = math.log(theta / beta) + float(gammaln(s)) + log_q
    return -(x / theta) ** beta - log_z


def _log_q_asymptotic(s: float, u: float) -> float:
    """``log Q(s, u)`` for large ``u``: ``Gamma(s, u) ~ u^(s-1) e^-u (1 + (s-1)/u)``."""
    return (s - 1.0) * math.log(u) - u + math.log1p((s - 1.0) / u) - float(gammaln(s))


def _fit(model: str, x: NDArray, x_min: float, weight: float) -> TailModelFit:
    def nll(theta: float, beta: float) -> float:
        return -float(np.sum(tail_log_density(x, theta, beta, x_min)))

    scale = float(np.mean(x))
    if model == "exponential":
        theta, beta = float(np.mean(x - x_min)), 1.0
    elif model == "gaussian":
        res = minimize_scalar(lambda lt: nll(math.exp(lt), 2.0),
                              bounds=(math.log(scale) - 8, math.log(scale) + 8), method="bounded")
        theta, beta = math.exp(res.x), 2.0
    else:
        best = None
        for b0 in (0.7, 1.0, 1.5, 2.0, 3.0):
            t0 = math.log(max(float(np.mean(x - x_min)), 1e-3 * scale)) if b0 == 1.0 else \
                math.log(scale)
            res = minimize(lambda p: nll(math.exp(p[0]), float(np.clip(p[1], *BETA_BOUNDS))),
                           [t0, b0], method="Nelder-Mead",
                           options={"xatol": 1e-7, "fatol": 1e-9, "maxiter": 4000})
            if best is None or res.fun < best.fun:
                best = res
        theta, beta = math.exp(best.x[0]), float(np.clip(best.x[1], *BETA_BOUNDS))
    k = 2 if model == "stretched" else 1
    log_l = -nll(theta, beta)
    return TailModelFit(model, theta, beta, log_l / len(x), 2 * k - 2 * weight * log_l, k)


def fit_force_tail(forces: ArrayLike, x_min: float = 1.0, *, mean: float | None = None,
                   ess: float | None = None) -> ForceTail:
    """Fit the tail ``x = f / <f> >= x_min`` of a force sample with the three models.

    Parameters
    ----------
    forces : array_like
        Force magnitudes (any shape; flattened), ``>= 0``.
    x_min : float
        Start of the tail in units of the mean force.
    mean : float, optional
        The force unit ``<f>`` (default: the sample mean).
    ess : float, optional
        Effective sample size of the whole sample (correlated samples): log-likelihoods count
        ``ess / n`` of their value in the AIC.

    Raises
    ------
    ParameterError
        Negative or non-finite forces, a non-positive ``x_min``, ``mean`` or ``ess``, or fewer
        than 20 forces in the tail.
    """
    f = np.asarray(forces, dtype=float).ravel()
    if f.size == 0 or not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ParameterError("forces must be finite and >= 0 (and not empty)")
    unit = float(f.mean()) if mean is None else float(mean)
    if not unit > 0 or not x_min > 0:
        raise ParameterError(f"the mean force and x_min must be > 0 (got {unit}, {x_min})")
    if ess is not None and not ess > 0:
        raise ParameterError(f"ess must be > 0, got {ess}")
    x = f / unit
    tail = x[x >= x_min]
    if len(tail) < MIN_TAIL:
        raise ParameterError(f"{len(tail)} forces at or above x_min = {x_min:g}: a tail fit"
                             f" needs at least {MIN_TAIL}")
    weight = 1.0 if ess is None else min(float(ess) / f.size, 1.0)
    fits = {m: _fit(m, tail, float(x_min), weight) for m in TAIL_MODELS}
    best = min(fits, key=lambda m: fits[m].aic)
    delta = {m: fits[m].aic - fits[best].aic for m in TAIL_MODELS}
    return ForceTail(float(x_min), int(len(tail)), int(f.size), weight, fits, best, delta)
