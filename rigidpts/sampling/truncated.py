"""Exact one-dimensional samplers for log-concave measures on a chord ``[lo, hi]``.

A hit-and-run step for a biased (non-flat) measure on a polytope needs, on every chord, an
exact draw of the measure restricted to the chord. For the two log-concave families that
matter here the draw is done in closed form or by a rejection scheme whose every proposal
is exact, so the output has exactly the target law up to floating-point rounding, which
every function below keeps small relative to the *offset from the end the mass sits at*
(not merely relative to ``|lo|`` or ``|hi|``).

Truncated exponential, density ``∝ exp(-rate t)`` on ``[lo, hi]``
    :func:`truncated_exponential` inverts the CDF, which is exact by construction
    (``P(F^{-1}(U) <= t) = F(t)``). With ``b = |rate|``, ``w = hi - lo`` and ``a = b w`` the
    offset ``s`` from the end the mass sits at (``lo`` if ``rate > 0``, ``hi`` if
    ``rate < 0``) solves ``exp(-b s) = 1 + q expm1(-a)`` for the quantile ``q`` (``u``, or
    ``1 - u`` for ``rate < 0`` so that ``t`` stays increasing in ``u``). The logarithm is
    taken as ``log1p(q expm1(-a))`` while that argument is above ``-1/2`` and as the log of
    a sum of non-negative terms (``(1 - u) + u exp(-a)`` or ``exp(-a) + u (-expm1(-a))``)
    otherwise, so nothing cancels for ``a`` from 1e-300 to infinity; ``a < 2^-56`` is the
    uniform law up to a first-order correction below one ulp. The result is
    ``lo + s`` or ``hi - s``: no ``exp(-rate lo)`` ever appears, so huge ``|lo|``, ``|hi|``
    cannot overflow. :func:`truncated_exponential_reference` is the same inverse CDF written
    out plainly in 80-digit :mod:`mpmath`.

Truncated normal, ``N(mean, sd^2)`` restricted to ``[lo, hi]``
    :func:`truncated_normal` standardises to ``[a, b]`` and picks, per interval, the
    rejection sampler of smallest envelope area (smallest expected number of trials). Each
    is exact: a proposal ``Z ~ g`` accepted with probability ``f(Z) / (M g(Z))``,
    ``M >= sup f/g``, returns ``Z ~ f`` (von Neumann), and the number of trials is geometric
    with mean ``M ∫g / ∫f`` (the envelope area over the target mass).

    - ``a < 0 < b``, ``b - a >= sqrt(2 pi)``: draw ``N(0, 1)`` until it lands in
      ``[a, b]`` (the normal is its own envelope; at least ~0.49 of it lies in such a
      window, so fewer than ~2.02 trials on average).
    - ``a < 0 < b``, ``b - a < sqrt(2 pi)``: uniform proposal on ``[a, b]`` under the flat
      envelope ``exp(0)``, accepted with probability ``exp(-z^2/2)`` (< ~2.02 trials).
    - one-sided tails, ``0 <= a`` (``b <= 0`` is mirrored): the cheapest of

      * half-normal ``|N(0, 1)|`` rejected outside ``[a, b]`` (near the mode),
      * uniform on ``[a, b]`` under ``exp(-a^2/2)``, accepted with probability
        ``exp(-(z^2 - a^2)/2)`` (narrow intervals near the mode, ``a`` below ~0.8),
      * Robert (1995): the translated exponential ``a + Exp(alpha)`` with
        ``alpha = (a + sqrt(a^2 + 4))/2``, truncated to ``[a, b]`` and drawn exactly by
        :func:`truncated_exponential`'s inverse CDF, accepted with probability
        ``exp(-(z - alpha)^2/2 + (z* - alpha)^2/2)`` (``z*`` the point of ``[a, b]``
        nearest ``alpha``); its acceptance tends to 1 as ``a`` grows. Because the proposal
        is truncated to ``[a, b]`` (not rejected beyond ``b``) its envelope follows the
        density's decay and beats the flat one for any width once ``a`` exceeds ~0.8.

      The areas are compared in logs relative to ``exp(-a^2/2)`` so the choice is finite for
      any ``a`` (``[40, 41]``, ``[1e3, inf)``, ``a = 1e300``); the sample is returned as
      ``lo + sd s`` from the near end, so far tails keep their full relative precision.

    The expected number of trials is below 2.1 for every interval (see
    ``tests/sampling/test_truncated.py``). A hard cap (10^6 trials, a probability below
    ``0.51^(10^6)`` for a correct draw) turns a would-be infinite loop, e.g. from a bug, into
    a :class:`~rigidpts.errors.ConsistencyError` rather than a hang.

Random numbers of :func:`truncated_normal` come from numba's own generator (``np.random``
inside ``@njit``, one per thread, distinct from NumPy's global state); :func:`seed` seeds it.
The samplers' kernels use :func:`truncated_normal_stream` instead, whose proposals come from
a per-chain SplitMix64 stream (:func:`splitmix_uniform`) held in a one-element ``uint64``
array: its state lives with the chain, not with a thread, so a chain's draws do not depend
on how its steps are cut into kernel calls nor on which thread runs it.
:func:`truncated_exponential` takes its uniform as an argument and draws nothing. The
normal mass of an interval, ``log P(lo <= X <= hi)``, is
:func:`rigidpts.sampling.normal_mass.log_normal_mass`.

Examples
--------
>>> seed(1)
>>> x = [truncated_normal(0.0, 1.0, 40.0, 41.0) for _ in range(2000)]
>>> bool(40.0 <= min(x) and max(x) <= 41.0), bool(abs(np.mean(x) - 40.025) < 0.003)
(True, True)
>>> round(truncated_exponential(1.0, 0.0, np.inf, 0.5), 12)  # the median of Exp(1): log 2
0.69314718056
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from rigidpts.errors import ConsistencyError, ParameterError

__all__ = [
    "seed",
    "splitmix_uniform",
    "truncated_normal_stream",
    "truncated_exponential",
    "truncated_exponential_reference",
    "truncated_normal",
]

DBL_MAX = sys.float_info.max
TINY = 5e-324  # the smallest positive double: stands in for u = 0 when lo = -inf
SMALL_RATE_WIDTH = 2.0**-56  # below this |rate| (hi - lo) the law is uniform to < 1 ulp
MAX_TRIALS = 1_000_000
SQRT_2PI = math.sqrt(2.0 * math.pi)
LOG_SQRT_HALF_PI = 0.5 * math.log(0.5 * math.pi)

# planner codes for the one-sided tail
HALF_NORMAL, UNIFORM, EXPONENTIAL = 0, 1, 2


# --- truncated exponential -------------------------------------------------------------------

@njit(cache=True)
def _exp_offset(b, w, u):
    """Quantile ``u`` of the offset ``s`` in ``[0, w]`` with density ``∝ exp(-b s)``, b > 0."""
    a = b * w
    if a < SMALL_RATE_WIDTH:
        return u * w * (1.0 - 0.5 * a * (1.0 - u))
    em = math.expm1(-a)
    x = u * em
    if x > -0.5:
        return -math.log1p(x) / b
    return -math.log((1.0 - u) + u * math.exp(-a)) / b  # x <= -1/2: u >= 1/2, 1 - u exact


@njit(cache=True)
def _exp_offset_rev(b, w, u):
    """Quantile ``1 - u`` of the same offset (so ``hi - s`` increases with ``u``)."""
    a = b * w
    v = 1.0 - u
    if a < SMALL_RATE_WIDTH:
        return v * w * (1.0 - 0.5 * a * u)
    em = math.expm1(-a)
    x = v * em
    if x > -0.5:
        return -math.log1p(x) / b
    return -math.log(math.exp(-a) + u * -em) / b  # 1 + (1 - u) em without cancelling


@njit(cache=True)
def _texp(rate, lo, hi, u):
    """The inverse CDF for ``rate != 0`` finite, ``lo < hi``, ``hi - lo`` not overflowing."""
    w = hi - lo
    if rate > 0.0:
        return lo + _exp_offset(rate, w, u)
    if lo == -np.inf and u == 0.0:
        u = TINY
    return hi - _exp_offset_rev(-rate, w, u)


@njit(cache=True)
def truncated_exponential(rate: float, lo: float, hi: float, u: float) -> float:
    """The inverse-CDF draw of ``t`` in ``[lo, hi]`` with density ``∝ exp(-rate t)``.

    Parameters
    ----------
    rate : float
        Any sign; ``0`` is the uniform law. ``±inf`` puts all mass on ``lo`` (``+``) or
        ``hi`` (``-``).
    lo, hi : float
        ``lo <= hi``. ``hi = inf`` is allowed when ``rate > 0``, ``lo = -inf`` when
        ``rate < 0`` (the integrable side); otherwise both must be finite.
    u : float
        A uniform number in ``[0, 1)``.

    Returns
    -------
    float
        ``F^{-1}(u)`` (non-decreasing in ``u``), always finite and inside ``[lo, hi]``. It is
        computed as an offset from the end the mass sits at, to a few ulps of that offset,
        for ``|rate| (hi - lo)`` anywhere in ``[0, inf]`` and any finite ``lo``, ``hi``. With
        ``lo = -inf`` the (probability 0) ``u = 0`` is read as the smallest positive
        double; an offset beyond the double range (``|rate|`` subnormal with an infinite
        end) is clamped to ``±DBL_MAX``.

    Raises
    ------
    ParameterError
        ``u`` outside ``[0, 1)``, ``rate`` NaN, ``lo > hi`` or a NaN end, or an infinite end
        on the side the density grows towards.

    Examples
    --------
    >>> round(truncated_exponential(1.0, 0.0, np.inf, 0.5), 12)  # median of Exp(1)
    0.69314718056
    >>> truncated_exponential(0.0, 2.0, 4.0, 0.25)  # uniform
    2.5
    >>> t = truncated_exponential(-1e8, 0.0, 1e300, 0.5)  # mass at hi, offset log(2)/1e8
    >>> t == 1e300, truncated_exponential(1e8, -1e300, 0.0, 0.5)  # lo + log(2)/1e8
    (True, -1e+300)
    >>> round(truncated_exponential(-1.0, -np.inf, 0.0, 0.5), 12)  # -log 2
    -0.69314718056
    """
    if not (u >= 0.0 and u < 1.0):
        raise ParameterError("u must lie in [0, 1)")
    if math.isnan(rate) or not (lo <= hi):
        raise ParameterError("rate must not be NaN and lo <= hi (neither NaN)")
    if lo == np.inf or hi == -np.inf:
        raise ParameterError("the interval must not be a single infinite point")
    if rate >= 0.0 and lo == -np.inf:
        raise ParameterError("lo = -inf needs rate < 0")
    if rate <= 0.0 and hi == np.inf:
        raise ParameterError("hi = inf needs rate > 0")
    if lo == hi:
        return lo
    if rate == 0.0:
        w = hi - lo
        if w == np.inf:
            t = 2.0 * (0.5 * lo + u * (0.5 * hi - 0.5 * lo))
        else:
            t = lo + u * w
    elif rate == np.inf:
        t = lo
    elif rate == -np.inf:
        t = hi
    elif hi - lo == np.inf and lo > -np.inf and hi < np.inf:
        # the width overflows: t = 2 t' with t' ~ exp(-2 rate t') on [lo/2, hi/2] (exact
        # scaling; both ends are then >= 1e292 in size, so the halving loses no bits)
        t = 2.0 * _texp(2.0 * rate, 0.5 * lo, 0.5 * hi, u)
    else:
        t = _texp(rate, lo, hi, u)
    t = min(max(t, lo), hi)
    return min(max(t, -DBL_MAX), DBL_MAX)


def truncated_exponential_reference(rate: float, lo: float, hi: float, u: float) -> float:
    """:func:`truncated_exponential` written out plainly in 80-digit :mod:`mpmath`.

    The exact inverse of ``F(t) = (1 - exp(-rate (t - lo))) / (1 - exp(-rate (hi - lo)))``,
    solved for ``t`` from ``lo`` (``rate > 0``: ``t = lo - log1p(u expm1(-rate w)) / rate``)
    or from ``hi`` (``rate < 0``: ``t = hi + log1p((1 - u) expm1(rate w)) / |rate|``; with
    ``lo = -inf``, ``t = hi + log(u) / |rate|``), then rounded to the nearest double and
    given the same conventions (clamping, ``u = 0`` with ``lo = -inf``). Slow (~50 us); for
    tests.

    Examples
    --------
    >>> truncated_exponential_reference(1e-300, 0.0, 1.0, 0.5)  # uniform to 1e-300
    0.5
    >>> u = 0.3
    >>> truncated_exponential_reference(-2.0, -1.0, 3.0, u) == truncated_exponential(
    ...     -2.0, -1.0, 3.0, u)
    True
    """
    import mpmath

    if not 0.0 <= u < 1.0:
        raise ParameterError("u must lie in [0, 1)")
    if math.isnan(rate) or not lo <= hi:
        raise ParameterError("rate must not be NaN and lo <= hi (neither NaN)")
    if lo == math.inf or hi == -math.inf:
        raise ParameterError("the interval must not be a single infinite point")
    if (rate >= 0.0 and lo == -math.inf) or (rate <= 0.0 and hi == math.inf):
        raise ParameterError("an infinite end needs a rate that makes it integrable")
    if lo == hi:
        return float(lo)
    if math.isinf(rate):
        return float(lo if rate > 0 else hi)
    with mpmath.workdps(80):
        r, L, H, U = (mpmath.mpf(v) for v in (rate, lo, hi, u))
        if rate == 0.0:
            t = L + U * (H - L)
        elif rate > 0.0:
            a = mpmath.inf if hi == math.inf else r * (H - L)
            t = L - mpmath.log1p(U * mpmath.expm1(-a)) / r
        elif lo == -math.inf:
            t = H + mpmath.log(U if u > 0.0 else mpmath.mpf(TINY)) / (-r)
        else:
            t = H + mpmath.log1p((1 - U) * mpmath.expm1(r * (H - L))) / (-r)
        t = float(t)
    t = min(max(t, lo), hi)
    return min(max(t, -DBL_MAX), DBL_MAX)


# --- truncated normal --------------------------------------------------------------------------

@njit(cache=True)
def seed(s: int) -> None:
    """Seed numba's generator (the one :func:`truncated_normal` draws from, this thread).

    Examples
    --------
    >>> seed(7); x = truncated_normal(0.0, 1.0, -1.0, 1.0)
    >>> seed(7); x == truncated_normal(0.0, 1.0, -1.0, 1.0)
    True
    """
    np.random.seed(s)  # noqa: NPY002 (numba's own generator, see module doc)


_SM_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_SM_MUL1 = np.uint64(0xBF58476D1CE4E5B9)
_SM_MUL2 = np.uint64(0x94D049BB133111EB)
_SHIFT = (np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11))


@njit(cache=True)
def splitmix_uniform(state):
    """A uniform double in ``[0, 1)`` from the SplitMix64 stream ``state`` (a ``uint64``
    array of length 1, advanced in place; Steele, Lea & Flood 2014, the seeding generator of
    xoshiro), 53 random bits.

    Examples
    --------
    >>> a, b = np.array([7], dtype=np.uint64), np.array([7], dtype=np.uint64)
    >>> x = [splitmix_uniform(a) for _ in range(3)]
    >>> x == [splitmix_uniform(b) for _ in range(3)], all(0.0 <= v < 1.0 for v in x)
    (True, True)
    """
    z = state[0] + _SM_GAMMA
    state[0] = z
    z = (z ^ (z >> _SHIFT[0])) * _SM_MUL1
    z = (z ^ (z >> _SHIFT[1])) * _SM_MUL2
    z = z ^ (z >> _SHIFT[2])
    return float(z >> _SHIFT[3]) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def _uniform(state):
    """A uniform in ``[0, 1)``: from ``state`` (length 1), or numba's generator (length 0)."""
    if state.shape[0] == 0:
        return np.random.random()  # noqa: NPY002 (numba's own generator, see module doc)
    return splitmix_uniform(state)


@njit(cache=True)
def _normal(state):
    """A standard normal: from ``state`` by Box-Muller (no cached second value, so that the
    one-element array is the whole state), or numba's generator (length 0)."""
    if state.shape[0] == 0:
        return np.random.standard_normal()  # noqa: NPY002
    r = math.sqrt(-2.0 * math.log(1.0 - splitmix_uniform(state)))  # 1 - u in (0, 1]
    return r * math.cos(2.0 * math.pi * splitmix_uniform(state))


@njit(cache=True)
def _standardize(x, mean, sd):
    """``(x - mean) / sd`` without overflow in ``x - mean`` (``x = ±inf`` stays infinite)."""
    if math.isinf(x):
        return x
    d = x - mean
    if math.isinf(d):
        return 2.0 * ((0.5 * x - 0.5 * mean) / sd)
    return d / sd


@njit(cache=True)
def _width(lo, hi, sd):
    """``(hi - lo) / sd`` from the ends themselves (not from two rounded ``z``)."""
    if math.isinf(lo) or math.isinf(hi):
        return np.inf
    d = hi - lo
    if math.isinf(d):
        return 2.0 * ((0.5 * hi - 0.5 * lo) / sd)
    return d / sd


@njit(cache=True)
def _check_normal(mean, sd, lo, hi):
    if not (math.isfinite(mean) and math.isfinite(sd) and sd > 0.0):
        raise ParameterError("mean must be finite and 0 < sd < inf")
    if not (lo <= hi) or lo == np.inf or hi == -np.inf:
        raise ParameterError("need lo <= hi, neither NaN, lo < inf and hi > -inf")


@njit(cache=True)
def _tail_plan(a, w):
    """The cheapest exact sampler of ``z`` in ``[a, a + w]``, ``a >= 0``, and its envelope area.

    Returns ``(method, log area, delta)``: the log of the envelope area relative to
    ``exp(-a^2/2)`` (the target's area relative to the same is ``∫_0^w exp(-a s - s^2/2)``)
    and Robert's ``delta = alpha - a``.
    """
    delta = 1.0 / (0.5 * a + 0.5 * math.hypot(a, 2.0))  # alpha - a, no cancellation
    alpha = a + delta
    sc = min(delta, w)
    le = (0.5 * delta * delta - 0.5 * (sc - delta) ** 2 + math.log(-math.expm1(-alpha * w))
          - math.log(alpha))
    lu = math.log(w)
    lh = LOG_SQRT_HALF_PI + 0.5 * a * a
    if lh <= lu and lh <= le:
        return HALF_NORMAL, lh, delta
    if lu <= le:
        return UNIFORM, lu, delta
    return EXPONENTIAL, le, delta


@njit(cache=True)
def _tail_offset(a, w, state):
    """``s = z - a`` for ``z ~ N(0, 1)`` restricted to ``[a, a + w]``, ``0 <= a < inf``.

    Returns ``(s, trials)``."""
    method, _, delta = _tail_plan(a, w)
    if method == HALF_NORMAL:
        for n in range(1, MAX_TRIALS + 1):
            s = abs(_normal(state)) - a
            if s >= 0.0 and s <= w:
                return s, n
    elif method == UNIFORM:
        for n in range(1, MAX_TRIALS + 1):
            s = w * _uniform(state)
            if _uniform(state) < math.exp(-s * (a + 0.5 * s)):
                return s, n
    else:
        alpha = a + delta
        sc = min(delta, w)
        c = 0.5 * (sc - delta) ** 2
        for n in range(1, MAX_TRIALS + 1):
            s = min(_exp_offset(alpha, w, _uniform(state)), w)
            if _uniform(state) < math.exp(c - 0.5 * (s - delta) ** 2):
                return s, n
    raise ConsistencyError("truncated normal: no acceptance in 10^6 trials")


@njit(cache=True)
def _central(mean, sd, lo, a, b, w, state):
    """``N(mean, sd^2)`` restricted to ``[lo, hi]`` when ``a < 0 < b``: ``(x, trials)``."""
    if w < SQRT_2PI:  # lo is finite here
        for n in range(1, MAX_TRIALS + 1):
            s = w * _uniform(state)
            z = a + s
            if _uniform(state) < math.exp(-0.5 * z * z):
                return lo + sd * s, n
    else:
        for n in range(1, MAX_TRIALS + 1):
            z = _normal(state)
            if z >= a and z <= b:
                return mean + sd * z, n
    raise ConsistencyError("truncated normal: no acceptance in 10^6 trials")


@njit(cache=True)
def _truncated_normal_trials(mean, sd, lo, hi):
    """:func:`truncated_normal` and the number of proposals it took (0 for a point)."""
    return _trials(mean, sd, lo, hi, np.zeros(0, dtype=np.uint64))


@njit(cache=True)
def _trials(mean, sd, lo, hi, state):
    """The draw and its number of proposals, from ``state`` (see :func:`_uniform`)."""
    _check_normal(mean, sd, lo, hi)
    if lo == hi:
        return lo, 0
    a = _standardize(lo, mean, sd)
    b = _standardize(hi, mean, sd)
    w = _width(lo, hi, sd)
    if a >= 0.0:
        if a == np.inf:  # further out than the double range: all mass at lo
            return lo, 0
        s, n = _tail_offset(a, w, state)
        x = lo + sd * s
    elif b <= 0.0:
        if b == -np.inf:
            return hi, 0
        s, n = _tail_offset(-b, w, state)
        x = hi - sd * s
    else:
        x, n = _central(mean, sd, lo, a, b, w, state)
    return min(max(x, lo), hi), n


@njit(cache=True)
def truncated_normal(mean: float, sd: float, lo: float, hi: float) -> float:
    """An exact draw of ``N(mean, sd^2)`` restricted to ``[lo, hi]``.

    Parameters
    ----------
    mean : float
        Finite.
    sd : float
        ``0 < sd < inf`` (subnormal and ~1e300 are fine).
    lo, hi : float
        ``lo <= hi``; ``lo = -inf`` and/or ``hi = inf`` allowed.

    Returns
    -------
    float
        Inside ``[lo, hi]``. The sampler per interval (normal, uniform, half-normal or
        Robert's translated exponential rejection) is in the module docstring; every one is
        exact and needs fewer than 2.1 proposals on average. An interval beyond the double
        range in sd units (``(lo - mean) / sd`` overflows) returns its near end.

    Raises
    ------
    ParameterError
        Non-finite ``mean``, ``sd <= 0`` or non-finite, ``lo > hi``, a NaN or a point
        interval at infinity.

    Examples
    --------
    >>> seed(0)
    >>> x = np.array([truncated_normal(1.0, 2.0, 3.0, np.inf) for _ in range(4000)])
    >>> bool(x.min() >= 3.0), bool(abs(x.mean() - 4.0502) < 0.05)  # 1 + 2 phi(1) / Q(1)
    (True, True)
    >>> bool(1e3 <= truncated_normal(0.0, 1.0, 1e3, np.inf) <= 1e3 + 0.1)  # Robert
    True
    >>> truncated_normal(0.0, 1e-300, 1.0, 2.0)  # 1e300 sd out: all mass at lo
    1.0
    """
    return _truncated_normal_trials(mean, sd, lo, hi)[0]


@njit(cache=True)
def truncated_normal_stream(mean: float, sd: float, lo: float, hi: float, state) -> float:
    """:func:`truncated_normal` with its proposals from the SplitMix64 stream ``state`` (a
    ``uint64`` array of length 1, advanced in place): the samplers' per-chain draw.

    Examples
    --------
    >>> st = np.array([3], dtype=np.uint64)
    >>> x = [truncated_normal_stream(0.0, 1.0, 1.0, 2.0, st) for _ in range(2000)]
    >>> bool(1.0 <= min(x) and max(x) <= 2.0), bool(abs(np.mean(x) - 1.3827) < 0.02)
    (True, True)
    """
    return _trials(mean, sd, lo, hi, state)[0]
