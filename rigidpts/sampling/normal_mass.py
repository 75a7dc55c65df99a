"""``log P(lo <= X <= hi)`` for ``X ~ N(mean, sd^2)``, stable from the mode to far tails.

:func:`log_normal_mass` is ``log P(lo <= X <= hi)``: ``log1p`` of the two tails for central
intervals, ``log Q(a) + log(1 - Q(b)/Q(a))`` in a tail (``Q(x) = erfc(x/sqrt 2)/2`` below 30,
the asymptotic Mills-ratio series beyond, differences of ``log Q`` formed without
cancelling ``a^2/2``), and a 16-point Gauss-Legendre rule on ``exp(-(z^2 - c^2)/2)`` for
intervals too narrow for a difference of tails.

Examples
--------
>>> round(log_normal_mass(0.0, 1.0, 40.0, np.inf), 6)  # log P(Z > 40)
-804.608442
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from rigidpts.sampling.truncated import _check_normal, _standardize, _width

__all__ = ["log_normal_mass", "LOG_SQRT_2PI"]

SQRT2 = math.sqrt(2.0)
LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
ASYMPTOTIC_Q = 30.0  # log Q(x) by erfc below, by the Mills-ratio series above
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


@njit(cache=True)
def _log_series(x):
    """``log(x Q(x) / phi(x))`` by the asymptotic series, for ``x >= 30`` (error < 5e-18)."""
    y = 1.0 / (x * x)
    s = 1.0 + y * (-1.0 + y * (3.0 + y * (-15.0 + y * (105.0 + y * (-945.0 + y * (
        10395.0 + y * -135135.0))))))
    return math.log(s)


@njit(cache=True)
def _log_q(x):
    """``log Q(x) = log P(Z > x)`` for ``x >= 0``."""
    if x < ASYMPTOTIC_Q:
        return math.log(0.5 * math.erfc(x / SQRT2))
    if x == np.inf:
        return -np.inf
    return -(0.5 * x) * x - math.log(x) - LOG_SQRT_2PI + _log_series(x)


@njit(cache=True)
def _log1mexp(d):
    """``log(1 - exp(d))`` for ``d <= 0``."""
    if d > -0.6931471805599453:
        return math.log(-math.expm1(d))
    return math.log1p(-math.exp(d))


@njit(cache=True)
def _log_gl(a, w, c):
    """``log ∫_a^{a+w} exp(-(z - c)(z + c)/2) dz`` by 16-point Gauss-Legendre."""
    tot = 0.0
    for k in range(_GL_X.shape[0]):
        s = 0.5 * w * (1.0 + _GL_X[k])
        z = a + s
        zc = s if c == a else z - c
        tot += _GL_W[k] * math.exp(-0.5 * zc * (z + c))
    return math.log(0.5 * w * tot)


@njit(cache=True)
def _log_tail_mass(a, w):
    """``log P(a <= Z <= a + w)`` for ``a >= 0``, ``w > 0``."""
    if w * max(1.0, a) <= 1.0:  # narrow: a difference of tails would cancel
        return -(0.5 * a) * a - LOG_SQRT_2PI + _log_gl(a, w, a)
    la = _log_q(a)
    if a >= ASYMPTOTIC_Q:
        b = a + w
        if w == np.inf:
            d = -np.inf
        else:
            d = -w * (0.5 * a + 0.5 * b) - math.log1p(w / a) + _log_series(b) - _log_series(a)
    else:
        d = _log_q(a + w) - la
    return la + _log1mexp(min(d, 0.0))


@njit(cache=True)
def log_normal_mass(mean: float, sd: float, lo: float, hi: float) -> float:
    """``log P(lo <= X <= hi)`` for ``X ~ N(mean, sd^2)``, accurate in the tails.

    Parameters
    ----------
    mean, sd, lo, hi : float
        As for :func:`truncated_normal`.

    Returns
    -------
    float
        ``<= 0``; ``-inf`` for ``lo == hi`` (or a mass below the double range). Relative
        accuracy ~1e-14 (of the value, or of ``hi - lo`` for narrow intervals): central
        intervals by ``log1p`` of the two tails, tails by ``log Q`` (``erfc`` up to 30 sd,
        the asymptotic series beyond), narrow intervals by Gauss-Legendre quadrature.

    Examples
    --------
    >>> round(log_normal_mass(0.0, 1.0, -np.inf, 0.0), 15)  # log 1/2
    -0.693147180559945
    >>> round(log_normal_mass(0.0, 1.0, 1e3, np.inf), 4)  # -1e6/2 - log(1e3 sqrt(2 pi))
    -500007.8267
    >>> print(f"{log_normal_mass(0.0, 1.0, -12.0, 12.0):.6e}")  # log(1 - 2 Q(12))
    -3.552964e-33
    """
    _check_normal(mean, sd, lo, hi)
    if lo == hi:
        return -np.inf
    a = _standardize(lo, mean, sd)
    b = _standardize(hi, mean, sd)
    w = _width(lo, hi, sd)
    if a >= 0.0:
        return _log_tail_mass(a, w)
    if b <= 0.0:
        return _log_tail_mass(-b, w)
    if w <= 1.0:
        return _log_gl(a, w, 0.0) - LOG_SQRT_2PI
    tails = 0.5 * math.erfc(-a / SQRT2) + 0.5 * math.erfc(b / SQRT2)
    if tails < 0.5:
        return math.log1p(-tails)
    return math.log(0.5 * (math.erf(b / SQRT2) - math.erf(a / SQRT2)))
