"""Tail of y(R) = C(R) - q0: power law or stretched exponential, on synthetic seeded data."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats

from rigidpts.errors import ParameterError
from rigidpts.scaling import tails
from rigidpts.scaling.tails import (
    AIC_THRESHOLD,
    MODELS,
    compare_tails,
    exponential_tail,
    fit_tail,
    power_law,
    stretched_exponential_tail,
)

R = np.arange(2.0, 31.0)
FUNCS = {"power": power_law, "stretched": stretched_exponential_tail,
         "exponential": exponential_tail}
TRUE = {"power": (0.8, 1.2), "stretched": (0.6, 5.0, 0.7), "exponential": (0.6, 6.0)}


def noisy(model, params, seed, rel=0.02, floor=2e-3, r=R):
    """``y = model + se * N(0, 1)`` with ``se = rel * model + floor``."""
    truth = FUNCS[model](r, *params)
    se = rel * truth + floor
    return truth + se * np.random.default_rng(seed).standard_normal(len(r)), se


@pytest.fixture(scope="module")
def stretched_data():
    y, se = noisy("stretched", TRUE["stretched"], seed=0)
    return y, se, compare_tails(R, y, se, n_boot=100, seed=1)


def test_model_functions():
    assert power_law([1.0, 4.0], 2.0, 0.5).tolist() == [2.0, 1.0]
    assert stretched_exponential_tail(10.0, 3.0, 10.0, 0.3) == pytest.approx(3 / math.e)
    np.testing.assert_allclose(exponential_tail(R, 0.5, 4.0),
                               stretched_exponential_tail(R, 0.5, 4.0, 1.0))


def test_power_law_data_favour_the_power_law():
    y, se = noisy("power", TRUE["power"], seed=0, rel=0.03, floor=1e-3)
    c = compare_tails(R, y, se, n_boot=30, seed=0)
    assert c.delta_aic < 0 and c.weights["power"] > c.weights["stretched"]
    w = np.exp(-0.5 * np.array([c.power.aic, c.stretched.aic]))  # Akaike weights
    assert [c.weights["power"], c.weights["stretched"]] == pytest.approx(w / w.sum())
    a, a_se = c.power.params["a"], c.power.errors["a"]
    assert 0 < a_se < 0.05 and abs(a - 1.2) < 4 * a_se
    assert c.power.converged and c.power.chi2 < c.power.dof + 4 * math.sqrt(2 * c.power.dof)
    assert not c.length and "delta_aic" in c.reason
    assert c.stretched.params["b"] == pytest.approx(tails.B_BOUNDS[0])  # the power-law limit


def test_a_stretched_fit_in_its_power_law_limit_is_no_length(monkeypatch):
    y, se = noisy("power", TRUE["power"], seed=0, rel=0.03, floor=1e-3)
    monkeypatch.setattr(tails, "AIC_THRESHOLD", -1e9)  # AIC alone would now say "length"
    c = compare_tails(R, y, se, n_boot=20, seed=0)
    assert c.stretched.at_bound and not c.length and "lower bound" in c.reason


def test_stretched_data_show_a_length(stretched_data):
    _, _, c = stretched_data
    assert c.delta_aic > AIC_THRESHOLD and c.weights["stretched"] > 0.99
    assert c.xi_ci[0] < 5.0 < c.xi_ci[1] and c.xi_ci[1] < 2 * R.max()
    p, e = c.stretched.params, c.stretched.errors
    assert abs(p["xi"] - 5.0) < 4 * e["xi"] and abs(p["b"] - 0.7) < 4 * e["b"]
    assert c.length and c.reason.startswith("stretched exponential favoured")
    assert c.n_boot == 100 and c.n_boot_failed == 0 and (c.r_min, c.r_max) == (2.0, 30.0)
    assert c.lr_pvalue < 1e-6  # b = 0.7 is not an exponential


def test_xi_beyond_the_data_is_not_a_length():
    y, se = noisy("stretched", (0.6, 100.0, 0.7), seed=1, rel=0.01)
    c = compare_tails(R, y, se, n_boot=60, seed=0)
    assert c.delta_aic > AIC_THRESHOLD  # curved in log-log, yet xi is not measured
    assert c.xi_ci[1] > 2 * R.max() and not c.length and "interval of xi reaches" in c.reason


def test_the_verdict_uses_the_module_thresholds(stretched_data, monkeypatch):
    y, se, c = stretched_data
    assert c.length
    monkeypatch.setattr(tails, "XI_RANGE_FACTOR", 0.1)  # 3 < upper end of the xi interval
    assert not compare_tails(R, y, se, n_boot=20, seed=1).length
    monkeypatch.undo()
    monkeypatch.setattr(tails, "AIC_THRESHOLD", c.delta_aic + 1)
    assert not compare_tails(R, y, se, n_boot=20, seed=1).length


@pytest.mark.parametrize("model", list(MODELS))
def test_exact_data_recover_the_parameters(model):
    y = FUNCS[model](R, *TRUE[model])
    f = fit_tail(R, y, np.full_like(R, 0.01), model)
    np.testing.assert_allclose(list(f.params.values()), TRUE[model], rtol=1e-6)
    assert f.chi2 < 1e-12 and f.converged and not f.at_bound
    assert list(f.params) == list(MODELS[model]) and f.dof == len(R) - len(MODELS[model])


def test_aic_and_likelihood_bookkeeping(stretched_data):
    y, se, c = stretched_data
    for f in (c.power, c.stretched, c.exponential):
        k = len(f.params)
        model = FUNCS[f.model](R, *f.params.values())
        chi2 = float(np.sum(((y - model) / se) ** 2))
        assert f.chi2 == pytest.approx(chi2, rel=1e-10)
        assert f.aic == pytest.approx(chi2 + 2 * k, rel=1e-10)
        assert f.loglike == pytest.approx(stats.norm.logpdf(y, model, se).sum(), rel=1e-10)
        assert (f.n_points, f.dof) == (len(R), len(R) - k)
    assert c.delta_aic == pytest.approx(c.power.aic - c.stretched.aic)
    w = np.exp(-0.5 * np.array([c.power.aic, c.stretched.aic]) + 0.5 * c.stretched.aic)
    assert c.weights["stretched"] == pytest.approx(w[1] / w.sum())
    assert c.weights["power"] + c.weights["stretched"] == pytest.approx(1.0)
    assert c.lr_stat == pytest.approx(c.exponential.chi2 - c.stretched.chi2)
    assert c.lr_pvalue == pytest.approx(stats.chi2.sf(c.lr_stat, 1))


def test_parameter_errors_are_the_jacobian_errors(stretched_data):
    """``sqrt(diag((J^T J)^-1))`` with a finite-difference Jacobian of ``(y - model) / se``."""
    y, se, c = stretched_data
    for f in (c.power, c.stretched, c.exponential):
        p = np.array(list(f.params.values()))
        J = np.empty((len(R), len(p)))
        for j in range(len(p)):
            h = np.zeros_like(p)
            h[j] = 1e-6 * p[j]
            J[:, j] = (FUNCS[f.model](R, *(p + h)) - FUNCS[f.model](R, *(p - h))) / (2 * h[j])
        err = np.sqrt(np.diag(np.linalg.inv((J / se[:, None]).T @ (J / se[:, None]))))
        np.testing.assert_allclose(list(f.errors.values()), err, rtol=1e-4)


def test_parameter_errors_match_the_scatter_of_refits():
    """The Jacobian errors of the power law agree with the spread over noise realisations."""
    fits = [fit_tail(R, *noisy("power", TRUE["power"], seed=s, rel=0.03), "power")
            for s in range(40)]
    spread = np.std([f.params["a"] for f in fits], ddof=1)
    assert 0.7 < spread / np.median([f.errors["a"] for f in fits]) < 1.3


def test_exponential_data_give_b_near_one():
    y, se = noisy("exponential", TRUE["exponential"], seed=2)
    c = compare_tails(R, y, se, n_boot=30, seed=0)
    b, b_se = c.stretched.params["b"], c.stretched.errors["b"]
    assert abs(b - 1) < 0.1 and abs(b - 1) < 3 * b_se
    assert c.exponential.chi2 >= c.stretched.chi2 - 1e-9 and c.lr_pvalue > 0.05
    assert c.exponential.params["xi"] == pytest.approx(6.0, rel=0.1) and c.length


def test_r_min_keeps_the_tail_and_negative_values_are_fine():
    r = np.arange(1.0, 41.0)
    truth = np.where(r < 6, 0.5, 0.5 * (r / 6) ** -2.5)  # plateau below the crossover R0 = 6
    se = np.full_like(r, 4e-3)
    y = truth + se * np.random.default_rng(5).standard_normal(len(r))
    assert np.any(y < 0)
    c = compare_tails(r, y, se, r_min=6, n_boot=20, seed=0)
    assert (c.r_min, c.r_max, c.power.n_points) == (6.0, 40.0, 35)
    assert c.power.converged and abs(c.power.params["a"] - 2.5) < 4 * c.power.errors["a"]
    assert not c.length
    assert compare_tails(r, y, se, n_boot=20, seed=0).length  # with the plateau: R0 is a length


def test_bootstrap_is_seeded_and_to_dict_is_json(stretched_data):
    y, se, c = stretched_data
    again = compare_tails(R, y, se, n_boot=100, seed=1)
    assert again.xi_ci == c.xi_ci
    assert compare_tails(R, y, se, n_boot=100, seed=2).xi_ci != c.xi_ci
    d = json.loads(json.dumps(c.to_dict()))
    assert d["length"] is True and d["xi_ci"] == list(c.xi_ci) and d["n_boot"] == 100
    assert d["stretched"]["params"]["xi"] == c.stretched.params["xi"]
    none = compare_tails(R, y, se, n_boot=0).to_dict()  # no bootstrap: NaN interval, no length
    assert math.isnan(none["xi_ci"][0]) and none["length"] is False
    assert "not finite" in none["reason"]
    json.dumps(none)
    assert all(type(v) in (float, int, bool, str, dict, list) for v in d.values())


@pytest.mark.parametrize(("args", "kwargs", "match"), [
    ((R, np.ones(5), np.ones(5)), {}, "same length"),
    ((R.reshape(1, -1), R, R), {}, "1D"),
    ((R, np.where(R == 5, np.nan, 1 / R), np.ones_like(R)), {}, "finite"),
    ((R, 1 / R, np.where(R == 5, np.inf, 1.0)), {}, "finite"),
    ((R, 1 / R, np.where(R == 5, 0.0, 1.0)), {}, "> 0"),
    ((R, 1 / R, -np.ones_like(R)), {}, "> 0"),
    ((R - 5, 1 / R, np.ones_like(R)), {}, "> 0"),
    ((R[:3], 1 / R[:3], np.ones(3)), {}, "at least 4"),
    ((R, 1 / R, np.ones_like(R)), {"r_min": 28}, "at least 4"),
    ((R, 1 / R, np.ones_like(R)), {"r_min": float("nan")}, "r_min"),
    ((R, 1 / R, np.ones_like(R)), {"n_boot": -1}, "n_boot"),
    ((R, 1 / R, np.ones_like(R)), {"n_boot": 2.5}, "n_boot"),
    ((R, 1 / R, np.ones_like(R)), {"level": 1.5}, "level"),
])
def test_bad_input_to_compare_tails(args, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        compare_tails(*args, **kwargs)


def test_bad_input_to_fit_tail():
    with pytest.raises(ParameterError, match="model must be one of"):
        fit_tail(R, 1 / R, np.ones_like(R), "gaussian")
    with pytest.raises(ParameterError, match="2 parameters needs at least 3 points, got 2"):
        fit_tail(R[:2], 1 / R[:2], np.ones(2), "power")
    with pytest.raises(ParameterError, match="3 parameters needs at least 4 points, got 3"):
        fit_tail(R[:3], 1 / R[:3], np.ones(3), "stretched")
    assert fit_tail(R[:3], 1 / R[:3], np.ones(3), "power").dof == 1
