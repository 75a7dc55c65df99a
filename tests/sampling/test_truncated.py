"""The exact 1-d samplers of :mod:`rigidpts.sampling.truncated` against closed forms, scipy
and mpmath: moments within 4 standard errors, KS tests, the jitted inverse CDF against the
80-digit reference, log-masses in the far tails, and bounded expected trials everywhere.

Every random test is seeded, so it either always passes or always fails; the checks are
shown to reject plausible wrong samplers (naive formulas, missing accept steps) of the same
size, so a pass is evidence.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import special, stats

from rigidpts.errors import ParameterError
from rigidpts.sampling import truncated as T
from rigidpts.sampling.normal_mass import LOG_SQRT_2PI, log_normal_mass
from rigidpts.sampling.truncated import (
    seed,
    truncated_exponential,
    truncated_exponential_reference,
    truncated_normal,
)

N = 20_000
INF = math.inf


def z_scores(x, mean, var):
    """(sample mean - mean, sample var - var) in standard errors; the SE of the variance
    from the sample's fourth central moment."""
    x = np.asarray(x, dtype=float)
    n = x.size
    d = x - x.mean()
    mu4 = float(np.mean(d**4))
    z_mean = (x.mean() - mean) / math.sqrt(var / n)
    z_var = (float(np.mean(d**2)) - var) / math.sqrt(max(mu4 - var * var, 1e-300 * var * var) / n)
    return z_mean, z_var


def assert_moments(x, mean, var, what=""):
    zm, zv = z_scores(x, mean, var)
    assert abs(zm) < 4.0 and abs(zv) < 4.0, f"{what}: mean {zm:+.1f} SE, variance {zv:+.1f} SE"


# --- truncated exponential ---------------------------------------------------------------------

def exp_offset_moments(a):
    """Mean and variance of ``x = b s`` with density ``∝ exp(-x)`` on ``[0, a]`` (closed form,
    80 digits); ``a = 0`` means the uniform law of ``s / w`` on ``[0, 1]`` instead."""
    if a == 0.0:
        return 0.5, 1.0 / 12.0
    if a == INF:
        return 1.0, 1.0
    with mpmath.workdps(80):
        A = mpmath.mpf(a)
        mean = 1 - A / mpmath.expm1(A)
        var = 1 - A**2 / (4 * mpmath.sinh(A / 2) ** 2)
        return float(mean), float(var)


def scaled_offsets(t, rate, lo, hi):
    """``b s`` (``s`` the offset from the mass end, ``b = |rate|``), or ``s / w`` if rate = 0."""
    t = np.asarray(t)
    if rate == 0.0:
        return (t - lo) / (hi - lo)
    return abs(rate) * (t - lo if rate > 0 else hi - t)


EXP_CASES = [
    (1.0, 0.0, 1.0),
    (1e3, 0.0, 1.0),
    (1e-6, 0.0, 1.0),
    (1e8, 0.0, 1.0),
    (1e-14, 0.0, 1.0),
    (-1.0, -2.0, 3.0),
    (-1e3, 5.0, 6.0),
    (-1e8, -1.0, 1.0),
    (-1e-14, 0.0, 1.0),
    (0.0, -1.0, 2.0),
    (2.5, 1.0, INF),
    (-0.5, -INF, 3.0),
    (3.0, 1e6, 1e6 + 2.0),
    (-7.0, -1e9, -1e9 + 1.0),
    (1e300, 0.0, 1e-300),
    (-0.02, -50.0, 50.0),
]


def exp_draws(rate, lo, hi, seed_):
    u = np.random.default_rng(seed_).random(N)
    return np.array([truncated_exponential(rate, lo, hi, ui) for ui in u])


@pytest.mark.parametrize(("rate", "lo", "hi"), EXP_CASES)
def test_truncated_exponential_moments(rate, lo, hi):
    t = exp_draws(rate, lo, hi, seed_=hash((rate, lo)) % 2**32)
    assert np.all(np.isfinite(t)) and np.all((t >= lo) & (t <= hi))
    a = abs(rate) * (hi - lo)
    mean, var = exp_offset_moments(a)
    assert_moments(scaled_offsets(t, rate, lo, hi), mean, var, f"rate {rate} on [{lo}, {hi}]")


def naive_truncated_exponential(rate, lo, hi, u):
    """The textbook formula without expm1/log1p (what the module must not do)."""
    return lo - math.log(1.0 - u * (1.0 - math.exp(-rate * (hi - lo)))) / rate


def test_the_moment_check_rejects_the_naive_formula():
    # a = 3e-16: 1 - exp(-a) rounds to 3 ulps of 1 (+11 %), the naive draws take 4 values
    # {0, 0.37, 0.74, 1.11} and the mean of s / w moves by ~27 SE; ours is uniform to 1 ulp
    rate, lo, hi = 3e-16, 0.0, 1.0
    u = np.random.default_rng(3).random(N)
    naive = np.array([naive_truncated_exponential(rate, lo, hi, ui) for ui in u])
    zm, _ = z_scores(naive, 0.5, 1 / 12)
    assert abs(zm) > 10 and naive.max() > hi
    ours = np.array([truncated_exponential(rate, lo, hi, ui) for ui in u])
    assert_moments(ours, 0.5, 1 / 12, "ours at a = 3e-16")
    # the untruncated exponential (hi ignored, then clipped) is caught on [0, 1] at rate 1
    clipped = np.minimum(-np.log1p(-u), 1.0)
    mean, var = exp_offset_moments(1.0)
    assert max(map(abs, z_scores(clipped, mean, var))) > 4


@st.composite
def exp_problems(draw):
    """(rate, lo, hi, u) with |rate| (hi - lo) in [1e-20, 1e10] and ends up to 1e300, plus
    infinite ends, overflowing widths, rate 0 and the edge uniforms."""
    kind = draw(st.sampled_from(["finite"] * 6 + ["inf_end", "overflow", "zero"]))
    sign = draw(st.sampled_from([-1.0, 1.0]))
    u = draw(st.one_of(st.floats(0.0, 1.0, exclude_max=True),
                       st.sampled_from([0.0, 2.0**-53, 1e-10, 0.5, 1 - 1e-10, 1 - 2.0**-53])))
    if kind == "overflow":
        rate = sign * 10.0 ** draw(st.floats(-310.0, -300.0))
        return rate, -1.7e308, 1.6e308, u
    a = 10.0 ** draw(st.floats(-20.0, 10.0))
    w = 10.0 ** draw(st.floats(-250.0, 250.0))
    lo = draw(st.one_of(st.floats(-10.0, 10.0),
                        st.builds(lambda s, e: s * 10.0**e, st.sampled_from([-1.0, 1.0]),
                                  st.floats(-300.0, 300.0))))
    hi = lo + w
    if not (lo < hi < INF):
        hi = math.nextafter(lo, INF)
    if kind == "zero":
        return 0.0, lo, hi, u
    rate = sign * a / w
    if kind == "inf_end":
        lo, hi = (lo, INF) if rate > 0 else (-INF, hi)
    return rate, lo, hi, u


@settings(max_examples=400, deadline=None, derandomize=True, database=None)
@given(exp_problems())
def test_truncated_exponential_matches_the_80_digit_reference(problem):
    rate, lo, hi, u = problem
    if not (math.isfinite(rate) and lo < hi):
        return
    t = truncated_exponential(rate, lo, hi, u)
    ref = truncated_exponential_reference(rate, lo, hi, u)
    assert math.isfinite(t) and lo <= t <= hi
    end = lo if rate >= 0 else hi  # error measured on the offset from the mass end, and on t
    scale = max(abs(ref), abs(ref - end))
    assert abs(t - ref) <= 1e-12 * scale + 1e-320, (t, ref)


@pytest.mark.parametrize(("rate", "lo", "hi"), EXP_CASES)
def test_truncated_exponential_is_the_monotone_inverse_cdf(rate, lo, hi):
    u = np.sort(np.concatenate([[0.0, 2.0**-53, 1 - 2.0**-53],
                                np.random.default_rng(0).random(300)]))
    t = np.array([truncated_exponential(rate, lo, hi, ui) for ui in u])
    assert np.all(np.diff(t) >= 0) and np.all(np.isfinite(t))
    assert t[0] == lo or lo == -INF
    # the CDF in closed form at the draws gives back u (where t resolves it)
    if rate > 0 and hi - lo < INF and 1e-3 < rate * (hi - lo) < 1e3:
        F = -np.expm1(-rate * (t - lo)) / -np.expm1(-rate * (hi - lo))
        dF = rate / -np.expm1(-rate * (hi - lo))  # max density: t is known to spacing(t)
        assert np.all(np.abs(F - u) <= 1e-12 + 2 * dF * np.spacing(np.abs(t)))


def test_truncated_exponential_edge_values():
    assert truncated_exponential(5.0, 2.0, 2.0, 0.3) == 2.0
    assert truncated_exponential(math.inf, 2.0, 3.0, 0.7) == 2.0
    assert truncated_exponential(-math.inf, 2.0, 3.0, 0.7) == 3.0
    # lo = -inf with u = 0 is the quantile at the smallest double, finite
    t = truncated_exponential(-1.0, -INF, 0.0, 0.0)
    assert t == pytest.approx(math.log(5e-324))
    # a subnormal rate on an infinite ray: the offset exceeds the double range, clamped
    assert truncated_exponential(1e-320, 0.0, INF, 0.999) == T.DBL_MAX
    # an overflowing width with a tiny rate is (nearly) uniform on the whole line, not a point
    t = np.array([truncated_exponential(1e-320, -1.7e308, 1.7e308, u) for u in (0.25, 0.75)])
    np.testing.assert_allclose(t, [-0.85e308, 0.85e308], rtol=1e-6)


@pytest.mark.parametrize("args", [(1.0, 0.0, 1.0, 1.0), (1.0, 0.0, 1.0, -0.1),
                                  (math.nan, 0.0, 1.0, 0.5), (1.0, 1.0, 0.0, 0.5),
                                  (1.0, math.nan, 1.0, 0.5), (-1.0, 0.0, INF, 0.5),
                                  (1.0, -INF, 0.0, 0.5), (0.0, 0.0, INF, 0.5)])
def test_truncated_exponential_rejects_bad_input(args):
    with pytest.raises(ParameterError):
        truncated_exponential(*args)
    with pytest.raises(ParameterError):
        truncated_exponential_reference(*args)


# --- truncated normal --------------------------------------------------------------------------

def normal_draws(mean, sd, lo, hi, seed_, n=N):
    seed(seed_)
    return np.array([truncated_normal(mean, sd, lo, hi) for _ in range(n)])


def truncnorm_mv(a, b):
    m, v = stats.truncnorm(a, b).stats("mv")
    return float(m), float(v)


# (mean, sd, a, b): the interval is [mean + sd a, mean + sd b]
NORMAL_CASES = {
    "central": (0.0, 1.0, -1.0, 2.0),
    "central wide": (3.0, 2.0, -5.0, 5.0),
    "central narrow": (-1.0, 0.5, -0.1, 0.2),
    "central uniform": (0.0, 1.0, -0.4, 2.0),
    "tail uniform": (2.0, 0.5, 0.1, 1.0),
    "narrow": (0.0, 1.0, 0.3, 0.35),
    "narrow tail": (10.0, 3.0, 8.0, 8.001),
    "half line": (0.0, 1.0, 0.0, INF),
    "one-sided": (1.0, 2.0, 1.5, INF),
    "left one-sided": (0.0, 1.0, -INF, -0.7),
    "two-sided tail": (0.0, 1.0, 2.0, 3.5),
    "tail [5, inf)": (0.0, 1.0, 5.0, INF),
    "far [40, 41]": (0.0, 1.0, 40.0, 41.0),
    "far (-inf, -30]": (0.0, 1.0, -INF, -30.0),
    "far shifted": (-7.0, 0.25, 40.0, 41.0),
    "whole line": (2.0, 3.0, -INF, INF),
}


def interval(mean, sd, a, b):
    return mean + sd * a, mean + sd * b


def sampler_of(a, b):
    """Which rejection sampler :func:`truncated_normal` uses on the standard ``[a, b]``."""
    if a < 0.0 < b:
        return "normal" if b - a >= math.sqrt(2 * math.pi) else "central uniform"
    method = T._tail_plan(a if a >= 0 else -b, b - a)[0]
    return {T.HALF_NORMAL: "half-normal", T.UNIFORM: "tail uniform",
            T.EXPONENTIAL: "Robert"}[method]


def test_the_cases_cover_every_sampler():
    used = {sampler_of(a, b) for _, _, a, b in NORMAL_CASES.values()}
    assert used == {"normal", "central uniform", "half-normal", "tail uniform", "Robert"}


@pytest.mark.parametrize("name", sorted(NORMAL_CASES))
def test_truncated_normal_moments_match_scipy(name):
    mean, sd, a, b = NORMAL_CASES[name]
    lo, hi = interval(mean, sd, a, b)
    x = normal_draws(mean, sd, lo, hi, seed_=sorted(NORMAL_CASES).index(name))
    assert np.all(np.isfinite(x)) and np.all((x >= lo) & (x <= hi))
    m, v = truncnorm_mv((lo - mean) / sd, (hi - mean) / sd)
    assert_moments(x, mean + sd * m, sd * sd * v, name)


def mp_tail_moments(a):
    """Mean and variance of N(0, 1) on [a, inf) by 40-digit quadrature (scipy gives up at
    a = 1e3): offsets s with density exp(-a s - s^2/2)."""
    with mpmath.workdps(40):
        A = mpmath.mpf(a)
        M = [mpmath.quad(lambda s, k=k: s**k * mpmath.exp(-A * s - s * s / 2),
                         [0, 1 / A, 30 / A, mpmath.inf]) for k in range(3)]
        m = M[1] / M[0]
        return float(A + m), float(M[2] / M[0] - m * m)


def test_truncated_normal_far_tail_1e3():
    x = normal_draws(0.0, 1.0, 1e3, INF, seed_=11)
    assert np.all(x >= 1e3) and np.all(np.isfinite(x))
    m, v = mp_tail_moments(1e3)
    assert m == pytest.approx(1e3 + 1e-3 - 2e-9, rel=1e-15)  # a + 1/a - 2/a^3
    assert_moments(x - 1e3, m - 1e3, v, "[1e3, inf)")  # offsets keep the precision


@pytest.mark.parametrize("name", ["central", "central uniform", "narrow", "tail uniform",
                                  "half line", "one-sided", "far [40, 41]", "far (-inf, -30]",
                                  "two-sided tail"])
def test_truncated_normal_ks_against_scipy(name):
    mean, sd, a, b = NORMAL_CASES[name]
    lo, hi = interval(mean, sd, a, b)
    x = normal_draws(mean, sd, lo, hi, seed_=100 + sorted(NORMAL_CASES).index(name), n=5000)
    z = (x - mean) / sd
    p = stats.kstest(z, stats.truncnorm((lo - mean) / sd, (hi - mean) / sd).cdf).pvalue
    assert p > 1e-3, f"{name}: KS p = {p:.2g}"


def test_the_moment_check_rejects_wrong_normal_samplers():
    rng = np.random.default_rng(8)
    # the exponential tail approximation a + Exp(a) on [5, inf), no accept step: +10 SE
    m, v = truncnorm_mv(5.0, INF)
    approx = 5.0 + rng.exponential(1 / 5.0, N)
    assert abs(z_scores(approx, m, v)[0]) > 8
    # Robert's proposal without the accept step on [0.5, inf): the mean moves
    alpha = (0.5 + math.sqrt(0.5**2 + 4)) / 2
    m, v = truncnorm_mv(0.5, INF)
    assert max(map(abs, z_scores(0.5 + rng.exponential(1 / alpha, N), m, v))) > 4
    # the uniform proposal without the accept step on [1, 2]
    m, v = truncnorm_mv(1.0, 2.0)
    assert abs(z_scores(rng.uniform(1.0, 2.0, N), m, v)[0]) > 20
    # clipping instead of truncating on [-1, 2]
    m, v = truncnorm_mv(-1.0, 2.0)
    assert abs(z_scores(np.clip(rng.normal(size=N), -1.0, 2.0), m, v)[1]) > 4


def test_truncated_normal_extreme_sd():
    # sd = 1e-300: the standardised interval is (-1, 2)
    x = normal_draws(0.0, 1e-300, -1e-300, 2e-300, seed_=4, n=5000)
    assert np.all((x >= -1e-300) & (x <= 2e-300))
    m, v = truncnorm_mv(-1.0, 2.0)
    assert_moments(x / 1e-300, m, v, "sd = 1e-300")
    # sd = 1e300 on [-1, 1]: uniform to 1e-600
    x = normal_draws(5.0, 1e300, -1.0, 1.0, seed_=5, n=5000)
    assert np.all((x >= -1.0) & (x <= 1.0))
    assert_moments(x, 0.0, 1.0 / 3.0, "sd = 1e300")
    # further out than the double range in sd units: all mass at the near end
    assert truncated_normal(0.0, 1e-300, 1.0, 2.0) == 1.0
    assert truncated_normal(0.0, 1e-300, -2.0, -1.0) == -1.0
    assert truncated_normal(-1e308, 1.0, 1e308, INF) == 1e308
    # 1e10 sd out with sd = 1e-160: offsets of ~1e-170 vanish against lo
    assert truncated_normal(0.0, 1e-160, 1e-150, 1.0) == 1e-150


@pytest.mark.parametrize(("lo", "hi"), [(1e8, INF), (1e150, INF), (1e300, 1.5e300),
                                        (1e8, 1e8 + 1e-9), (-INF, -1e200), (-1e-300, 1e-300),
                                        (0.0, 1e-310), (-INF, 1e-300), (-1.7e308, 1.7e308),
                                        (40.0, 40.0 + 1e-12)])
def test_truncated_normal_never_hangs_and_stays_inside(lo, hi):
    seed(6)
    out = [T._truncated_normal_trials(0.0, 1.0, lo, hi) for _ in range(2000)]
    x = np.array([o[0] for o in out])
    assert np.all(np.isfinite(x)) and np.all((x >= lo) & (x <= hi))
    assert np.mean([o[1] for o in out]) < 2.1
    if lo >= 1e8 and hi == INF:  # Robert: the offset is Exp(a) to O(1/a^2)
        assert np.mean(x - lo) == pytest.approx(1 / lo, rel=0.1)


@pytest.mark.parametrize("name", sorted(NORMAL_CASES))
def test_truncated_normal_mean_trials_are_the_envelope_ratio(name):
    # trials are geometric with mean (envelope area) / (target area): a sampler that
    # proposes from a wider law or accepts too rarely shows up here even when exact
    mean, sd, a, b = NORMAL_CASES[name]
    lo, hi = interval(mean, sd, a, b)
    seed(9)
    trials = np.array([T._truncated_normal_trials(mean, sd, lo, hi)[1] for _ in range(4000)])
    expected = expected_trials(a, b)
    se = math.sqrt(expected * (expected - 1) / trials.size)  # geometric: var (1-p)/p^2
    assert abs(trials.mean() - expected) <= 4 * se + 1e-12, (trials.mean(), expected)
    assert trials.mean() < 2.1


def expected_trials(a, b):
    """Envelope area over target area for the plan the sampler picks on [a, b]."""
    w = b - a
    if a < 0.0 < b:
        return min(w, math.sqrt(2 * math.pi)) / math.exp(log_normal_mass(0.0, 1.0, a, b)
                                                         + LOG_SQRT_2PI)
    c = a if a >= 0 else -b
    _, log_area, _ = T._tail_plan(c, w)
    return math.exp(log_area - log_normal_mass(0.0, 1.0, a, b) - LOG_SQRT_2PI - 0.5 * c * c)


def test_expected_trials_are_bounded_on_a_grid():
    ends = np.concatenate([-np.logspace(-6, 2, 40), [0.0], np.logspace(-6, 2, 40), [INF]])
    worst = max(expected_trials(a, b) for a in ends for b in ends if a < b and a < INF)
    assert 1.0 <= worst < 2.05
    # the tail plan picks the cheapest sampler: half-normal at the mode, uniform when narrow
    # near it, Robert's truncated exponential beyond a ~ 0.8 (whatever the width: its
    # envelope follows the density's decay, so it beats the flat one there)
    assert T._tail_plan(0.0, INF)[0] == T.HALF_NORMAL
    assert T._tail_plan(0.3, 0.01)[0] == T.UNIFORM
    assert T._tail_plan(40.0, 1.0)[0] == T._tail_plan(40.0, 1e-6)[0] == T.EXPONENTIAL
    assert expected_trials(1e3, INF) < 1.000001


def test_seed_reproduces_and_rejects_bad_input():
    a = normal_draws(0.0, 1.0, 1.0, 3.0, seed_=42, n=10)
    b = normal_draws(0.0, 1.0, 1.0, 3.0, seed_=42, n=10)
    assert np.array_equal(a, b) and not np.array_equal(a, normal_draws(0.0, 1.0, 1.0, 3.0, 43, 10))
    assert truncated_normal(0.0, 1.0, 2.5, 2.5) == 2.5
    for bad in [(0.0, 0.0, -1.0, 1.0), (0.0, -1.0, -1.0, 1.0), (0.0, INF, -1.0, 1.0),
                (math.nan, 1.0, -1.0, 1.0), (0.0, 1.0, 1.0, -1.0), (0.0, 1.0, INF, INF),
                (0.0, 1.0, math.nan, 1.0)]:
        with pytest.raises(ParameterError):
            truncated_normal(*bad)
        with pytest.raises(ParameterError):
            log_normal_mass(*bad)


# --- log of the normal mass --------------------------------------------------------------------

def mp_log_mass(mean, sd, lo, hi):
    """log P(lo <= X <= hi) in 400-digit mpmath from the exact double inputs."""
    with mpmath.workdps(400):
        m, s = mpmath.mpf(mean), mpmath.mpf(sd)
        a = (mpmath.mpf(lo) - m) / s if math.isfinite(lo) else mpmath.mpf(lo)
        b = (mpmath.mpf(hi) - m) / s if math.isfinite(hi) else mpmath.mpf(hi)
        r = 1 / mpmath.sqrt(2)
        if a >= 0:
            v = (mpmath.erfc(a * r) - mpmath.erfc(b * r)) / 2
        elif b <= 0:
            v = (mpmath.erfc(-b * r) - mpmath.erfc(-a * r)) / 2
        else:
            v = (mpmath.erf(b * r) - mpmath.erf(a * r)) / 2
        return float(mpmath.log(v))


def scipy_log_mass(a, b):
    """Differences of scipy's log-survival (log-CDF) functions, for a tail (or a <= 0 <= b)."""
    if a >= 0:
        la, lb = stats.norm.logsf(a), stats.norm.logsf(b)
    elif b <= 0:
        la, lb = stats.norm.logcdf(b), stats.norm.logcdf(a)
    else:
        return math.log(special.ndtr(b) - special.ndtr(a))
    return la + (np.log(-np.expm1(lb - la)) if lb > -INF else 0.0)


LOG_MASS_CASES = [(5.0, INF), (40.0, 41.0), (-INF, -30.0), (1e3, INF), (37.0, 38.0),
                  (29.9, 30.1), (30.0, INF), (31.0, 31.5), (-38.5, -37.5), (8.0, 9.0),
                  (-INF, -1.0), (-1.0, 2.0), (0.0, INF), (-12.0, 12.0), (-3.0, INF)]


@pytest.mark.parametrize(("a", "b"), LOG_MASS_CASES)
def test_log_normal_mass_against_scipy_and_mpmath(a, b):
    got = log_normal_mass(0.0, 1.0, a, b)
    # tails: the log to a few ulps (its absolute error is the relative error of the mass);
    # central: log1p of the tails, as accurate as erfc of a rounded x / sqrt(2)
    rel = 1e-15 if (a >= 0 or b <= 0) else 1e-12
    assert got == pytest.approx(mp_log_mass(0.0, 1.0, a, b), rel=rel)
    if abs(a) < 1e3:
        assert got == pytest.approx(scipy_log_mass(a, b), rel=1e-9)


@pytest.mark.parametrize(("mean", "sd", "lo", "hi"), [
    (0.0, 1.0, 1e8, 1e8 + 1e-6),  # narrow and far: the tails would cancel
    (0.0, 1.0, 40.0, 40.0 + 1e-12),
    (0.0, 1.0, 0.3, 0.35),
    (0.0, 1.0, -1e-9, 1e-9),
    (0.0, 1.0, -0.2, 0.9),
    (3.0, 1e-200, 3.0 + 4e-199, INF),  # 40 sd out with a tiny sd
    (-1e10, 1e5, 1e10, 1e10 + 1.0),  # 2e5 sd out
    (0.0, 1e300, -1e300, 1e300),
    (0.0, 1.0, -INF, INF),
    (0.0, 1.0, 1e150, 1e150 * (1 + 1e-15)),
])
def test_log_normal_mass_hard_cases(mean, sd, lo, hi):
    got = log_normal_mass(mean, sd, lo, hi)
    ref = mp_log_mass(mean, sd, lo, hi)
    assert got == pytest.approx(ref, rel=1e-12, abs=1e-300)


def test_log_normal_mass_edges():
    assert log_normal_mass(0.0, 1.0, 1.0, 1.0) == -INF
    assert log_normal_mass(0.0, 1.0, -INF, INF) == 0.0
    assert log_normal_mass(0.0, 1.0, 1e200, INF) == -INF  # -5e399 is below the double range
    # the log-mass is what the sampler is normalised by: a sharp check of the far tail,
    # log P(Z > a) = -a^2/2 - log(a sqrt(2 pi)) - 1/a^2 + ...
    a = 1e4
    expected = -a * a / 2 - math.log(a) - LOG_SQRT_2PI - 1 / a**2
    assert log_normal_mass(0.0, 1.0, a, INF) == pytest.approx(expected, rel=1e-15)
