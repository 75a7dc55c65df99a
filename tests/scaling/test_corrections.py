"""Corrections to scaling: the models recover exact data, local slopes are the logarithmic
derivative, model selection picks the generating model, the Tobit fit undoes censoring."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rigidpts.scaling.corrections import (
    censored_fit,
    fit_models,
    local_slopes,
    log_covariance,
    model_r0,
)
from rigidpts.scaling.fits import exponent_fit

PRESSURES = np.logspace(-3.5, -1.4, 16)


def ensemble(model: str, params, packings: int = 40, noise: float = 0.02, seed: int = 0):
    """Per-packing P (a geometry factor per packing) and R0 of one model, with log-normal
    noise per state."""
    rng = np.random.default_rng(seed)
    P = np.exp(rng.normal(0, 0.02, (packings, 1))) * PRESSURES
    R0 = model_r0(model, P, params) * np.exp(rng.normal(0, noise, P.shape))
    return P, R0


@pytest.mark.parametrize(("model", "params"), [
    ("power", [math.log(2.0), 0.45]),
    ("offset", [math.log(2.0), 0.45, 2.5]),
    ("correction", [math.log(2.0), 0.45, 3.0, 0.7]),
])
def test_each_model_recovers_exact_data(model, params):
    P, R0 = ensemble(model, params, packings=8, noise=1e-9)
    fit = fit_models(P, R0, models=(model,), n_boot=20)[model]
    assert fit.reason == ""
    got = [math.log(fit.params["A"]), *(fit.params[k] for k in list(fit.params)[1:])]
    np.testing.assert_allclose(got, params, rtol=1e-4, atol=1e-5)


def test_power_model_is_the_least_squares_line_on_a_power_law():
    # with exact power-law data every weighting gives the same line: GLS = OLS
    P, R0 = ensemble("power", [math.log(3.0), 0.4], noise=1e-10)
    assert fit_models(P, R0, models=("power",), n_boot=20)["power"].params["nu"] == (
        pytest.approx(exponent_fit(P, R0, n_boot=20).value, abs=1e-8))


def test_local_slopes_follow_the_logarithmic_derivative():
    # R0 = A P^-nu + c: d ln R0 / d ln (1/P) = nu A P^-nu / R0, below nu and rising toward
    # it as P -> 0; noise-free, a 3-point window's slope is that derivative to O(h^2)
    params = [math.log(2.0), 0.45, 2.5]
    P, R0 = ensemble("offset", params, packings=6, noise=0.0)
    slopes = local_slopes(P, R0, window=3, n_boot=10)
    for s in slopes:
        base = 2.0 * s.P**-0.45
        assert s.nu == pytest.approx(0.45 * base / (base + 2.5), rel=2e-3)
    nus = [s.nu for s in slopes]
    assert all(a > b for a, b in zip(nus, nus[1:], strict=False))  # falls with P


def test_model_selection_picks_the_generating_model():
    P, R0 = ensemble("power", [math.log(2.0), 0.45], noise=0.02, seed=3)
    power = fit_models(P, R0, n_boot=100, seed=1)
    assert power["power"].bic_wins > 0.5 and power["power"].bic < power["offset"].bic
    c = power["offset"].ci["c"]
    assert c[0] < 0 < c[1]                                    # no offset
    P, R0 = ensemble("offset", [math.log(2.0), 0.45, 3.0], noise=0.02, seed=3)
    offset = fit_models(P, R0, n_boot=100, seed=1)
    assert offset["offset"].aic_wins > 0.5 and offset["offset"].aic < offset["power"].aic - 10
    assert offset["offset"].ci["nu"][0] < 0.45 < offset["offset"].ci["nu"][1]
    # the single power law misses the exponent when the offset is there
    assert offset["power"].ci["nu"][1] < 0.45


def test_covariance_counts_a_shared_geometry_once():
    # every point of a packing shares its geometry factor: the points' errors are nearly
    # fully correlated, and the covariance says so (a diagonal weight would count each
    # packing 16 times)
    rng = np.random.default_rng(2)
    g = rng.normal(0, 0.1, (40, 1))
    Y = np.exp(g + rng.normal(0, 0.005, (40, 16)))
    C = log_covariance(Y, np.ones(16, bool), n_boot=400)
    corr = C / np.sqrt(np.outer(np.diag(C), np.diag(C)))
    off = corr[~np.eye(16, dtype=bool)]
    assert off.min() > 0.8 and np.all(np.linalg.eigvalsh(C) > 0)


def test_tobit_is_least_squares_without_censoring_and_undoes_it_with():
    rng = np.random.default_rng(7)
    P = np.exp(rng.normal(0, 0.05, (40, 1))) * PRESSURES
    R0 = 2.0 * P**-0.45 * np.exp(rng.normal(0, 0.1, P.shape))
    none = censored_fit(P, R0, np.zeros(P.shape, bool), n_boot=50)
    assert none.n_censored == 0 and none.nu == pytest.approx(none.as_observed, abs=1e-5)
    box = 30.0
    cens = R0 >= box
    f = censored_fit(P, np.minimum(R0, box), cens, n_boot=200)
    assert f.n_censored > 20
    assert f.ci[0] < 0.45 < f.ci[1]
    assert f.as_observed < f.ci[0] and f.dropped < f.ci[0]  # both naive fits are biased low
    assert f.sigma == pytest.approx(0.1, rel=0.15)


def test_few_packings_give_no_interval():
    P, R0 = ensemble("power", [math.log(2.0), 0.45], packings=3)
    fit = fit_models(P, R0, models=("power",), n_boot=50)["power"]
    assert math.isnan(fit.ci["nu"][0]) and "3 packings" in fit.ci_reason
    assert all(math.isnan(s.ci[0]) for s in local_slopes(P, R0, n_boot=50))
    tob = censored_fit(P, R0, np.zeros(P.shape, bool), n_boot=50)
    assert math.isnan(tob.ci[0]) and tob.ci_reason


def test_a_shifted_region_rule_is_the_exact_threshold_minus_the_shift():
    """R0 = A P^-nu + 1 per packing (the paper's rule seen one grain too small): the plain
    power law is biased; the rule shifted by delta = +1 recovers nu within its interval,
    and a grid R0 is refused."""
    from rigidpts.scaling.corrections import region_shift_fits

    rng = np.random.default_rng(11)
    P = np.logspace(-4, -1, 10)[None, :] * np.exp(rng.normal(0, 0.05, (30, 10)))
    R0 = 0.4 * P**-0.5 * np.exp(rng.normal(0, 0.05, P.shape)) + 1.0
    used = np.ones(10, bool)
    rows = {r["delta"]: r for r in region_shift_fits(P, R0, used, n_boot=200)}
    assert rows[1.0]["ci"][0] < 0.5 < rows[1.0]["ci"][1]
    assert rows[-1.0]["nu"] < rows[-0.5]["nu"] < rows[0.5]["nu"] < rows[1.0]["nu"]
    assert not (rows[-1.0]["ci"][0] < 0.5 < rows[-1.0]["ci"][1])
    grid = region_shift_fits(P, R0, used, exact=False, n_boot=10)
    assert all(np.isnan(r["nu"]) and "exact" in r["reason"] for r in grid)
