"""Fits on synthetic ensembles with known exponents: recovered within their intervals."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.scaling.fits import (
    exponent_fit,
    geometry_average,
    linear_fit,
    stretched_exponential,
    stretched_fit,
)


def ensemble(nu=0.46, packings=40, points=10, noise=0.08, seed=0, L=None):
    """Per-packing P and R0 = A P^-nu (log-normal scatter), optionally capped at L."""
    rng = np.random.default_rng(seed)
    base = np.logspace(-3.5, -1.4, points)
    P = base * np.exp(rng.normal(0, 0.05, (packings, points)))
    R0 = 1.5 * P**-nu * np.exp(rng.normal(0, noise, P.shape))
    return P, (np.minimum(R0, L) if L else R0)


def test_linear_fit_exact_and_degenerate():
    f = linear_fit([1, 2, 3, 4], [3, 5, 7, 9])
    assert f.slope == pytest.approx(2) and f.intercept == pytest.approx(1)
    assert f.r2 == pytest.approx(1) and f.slope_ci[1] - f.slope_ci[0] < 1e-9
    assert np.isnan(linear_fit([1, 1], [2, 3]).slope)
    assert np.isnan(linear_fit([1], [2]).slope)


@pytest.mark.parametrize("nu, seed", [(0.46, 1), (0.5, 2), (0.3, 3)])
def test_exponent_recovered_within_ci(nu, seed):
    P, R0 = ensemble(nu, seed=seed)
    fit = exponent_fit(P, R0, n_boot=400, seed=seed)
    assert fit.ci[0] < nu < fit.ci[1]
    assert abs(fit.value - nu) < 0.02 and fit.ci[1] - fit.ci[0] < 0.06
    assert fit.n_points == 10 and fit.n_packings == 40
    assert fit.ols_ci[0] < fit.value < fit.ols_ci[1]


def test_bootstrap_ci_has_its_coverage():
    hits = 0
    for seed in range(40):
        P, R0 = ensemble(0.46, packings=20, points=6, noise=0.2, seed=100 + seed)
        fit = exponent_fit(P, R0, n_boot=200, seed=seed)
        hits += fit.ci[0] < 0.46 < fit.ci[1]
    assert hits >= 33  # 95 % nominal; a percentile bootstrap with 20 packings undercovers a bit


def test_saturated_points_bias_the_fit_and_are_left_out():
    P, R0 = ensemble(0.46, seed=4, L=20.0)
    frac = geometry_average(R0 >= 20.0)
    keep = frac <= 0.5
    assert 0 < (~keep).sum() < len(keep) - 3
    fair = exponent_fit(P, R0, keep, n_boot=300)
    biased = exponent_fit(P, R0, n_boot=300)
    assert fair.ci[0] < 0.46 < fair.ci[1]
    assert biased.value < fair.value and not biased.ci[0] < 0.46 < biased.ci[1]
    assert fair.n_points == keep.sum() and list(fair.points) == list(keep)


def test_growth_exponent_sign():
    P, _ = ensemble()
    dz = 3.0 * P**0.5
    fit = exponent_fit(P, dz, sign=1.0, n_boot=50)
    assert fit.value == pytest.approx(0.5, abs=1e-3)  # <P^1/2>_g is not <P>_g^1/2


def test_missing_values_are_ignored():
    P, R0 = ensemble(seed=5)
    R0[:5, 3] = np.nan
    R0[:, 7] = np.nan  # a dphi nobody reached
    fit = exponent_fit(P, R0, n_boot=200)
    assert fit.n_points == 9 and fit.ci[0] < 0.46 < fit.ci[1]


def test_stretched_fit_recovers_parameters():
    rng = np.random.default_rng(6)
    y = np.tile(np.geomspace(20, 800, 30), (30, 1)) * np.exp(rng.normal(0, 0.02, (30, 30)))
    G = stretched_exponential(y, 3e4, 161.0, 0.86) * np.exp(rng.normal(0, 0.1, y.shape))
    f = stretched_fit(y, G, n_boot=100, seed=1)
    assert f.reason == ""
    for name, true in (("G0", 3e4), ("b", 161.0), ("alpha", 0.86)):
        lo, hi = f.ci[name]
        assert lo < true < hi, name
    assert f.alpha == pytest.approx(0.86, rel=0.1)


def test_stretched_fit_reports_failure():
    f = stretched_fit(np.ones((3, 2)), np.zeros((3, 2)))
    assert np.isnan(f.G0) and "fewer than 4" in f.reason
