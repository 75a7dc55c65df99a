"""Force-distribution tails: the truncated models are normalised, each model recovers its own
samples and is preferred on them."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from rigidpts.errors import ParameterError
from rigidpts.scaling.force_tails import fit_force_tail, tail_log_density


@pytest.mark.parametrize("theta, beta, x_min", [(1.0, 1.0, 1.0), (0.8, 2.0, 1.5),
                                                (1.3, 1.5, 0.5), (0.5, 0.6, 3.0),
                                                (0.3, 2.0, 4.0)])
def test_the_truncated_densities_integrate_to_one(theta, beta, x_min):
    total, _ = quad(lambda x: np.exp(tail_log_density([x], theta, beta, x_min)[0]), x_min,
                    np.inf)
    assert total == pytest.approx(1.0, rel=1e-7)


def draw(theta, beta, n, x_min, seed):
    """Samples of exp(-(x/theta)^beta) above x_min: x = theta u^(1/beta), u ~ Gamma(1/beta)."""
    rng = np.random.default_rng(seed)
    x = theta * rng.gamma(1.0 / beta, 1.0, 40 * n) ** (1.0 / beta)
    return x[x >= x_min][:n]


@pytest.mark.parametrize("beta, model", [(1.0, "exponential"), (2.0, "gaussian"),
                                         (1.5, "stretched")])
def test_each_model_is_preferred_on_its_own_samples(beta, model):
    theta, x_min = 1.0, 1.0
    x = draw(theta, beta, 20000, x_min, seed=int(10 * beta))
    tail = fit_force_tail(x, x_min, mean=1.0)
    assert tail.n_tail == 20000
    fit = tail.fits["stretched"]
    assert fit.beta == pytest.approx(beta, abs=0.08) and fit.theta == pytest.approx(theta, rel=0.08)
    if model == "stretched":
        assert tail.best == "stretched" and min(tail.delta_aic["exponential"],
                                                tail.delta_aic["gaussian"]) > 10
    else:  # the nested true model: the stretched one may tie, not win by more than its penalty
        assert tail.delta_aic[model] < 2.0
        other = "gaussian" if model == "exponential" else "exponential"
        assert tail.delta_aic[other] > 10
        assert tail.fits[model].theta == pytest.approx(theta, rel=0.05)


def test_correlated_samples_count_as_their_effective_number():
    x = draw(1.0, 1.5, 5000, 1.0, seed=4)
    full, thinned = fit_force_tail(x, 1.0, mean=1.0), fit_force_tail(x, 1.0, mean=1.0, ess=500)
    assert thinned.weight == pytest.approx(0.1)
    gap = full.fits["exponential"].aic - full.fits["stretched"].aic
    gap_thin = thinned.fits["exponential"].aic - thinned.fits["stretched"].aic
    assert gap_thin == pytest.approx(0.1 * (gap + 2) - 2, rel=1e-6)  # the penalty stays


def test_bad_samples_are_refused():
    with pytest.raises(ParameterError, match="finite and >= 0"):
        fit_force_tail([1.0, -1.0])
    with pytest.raises(ParameterError, match="at least 20"):
        fit_force_tail(np.ones(100), x_min=2.0)
    with pytest.raises(ParameterError, match="ess"):
        fit_force_tail(np.ones(100), ess=0)
