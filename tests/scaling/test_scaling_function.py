"""G(y) = G0 exp(-(b/y)^alpha) in linear G against the fitting window: exact recovery,
the bias a too-wide window gives when G grows past the stretched exponential, exact zeros,
interval coverage, and the refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rigidpts.errors import ParameterError
from rigidpts.scaling.fits import stretched_exponential
from rigidpts.scaling.scaling_function import alpha_windows, point_means, window_fit

Y_GRID = np.linspace(0.15, 6.0, 30)


def ensemble(n_packings, G, noise=0.0, seed=0, spread=0.05):
    """(Y, G) of n packings: each packing the curve times (1 + spread * u_p), plus noise."""
    rng = np.random.default_rng(seed)
    Y = np.tile(Y_GRID, (n_packings, 1))
    scale = 1 + spread * rng.standard_normal((n_packings, 1))
    return Y, G(Y) * scale + noise * rng.standard_normal(Y.shape)


def test_noise_free_curve_is_recovered_in_every_window():
    Y, G = ensemble(12, lambda y: stretched_exponential(y, 3.0, 1.2, 0.7))
    for f in alpha_windows(Y, G, (1.0, 2.0, math.inf), n_boot=30):
        assert f.reason == ""
        # the packings differ by a common factor: the mean curve is the model times 1 + eps
        assert f.alpha == pytest.approx(0.7, rel=1e-6)
        assert f.b == pytest.approx(1.2, rel=1e-6)
        assert f.G0_over_b == pytest.approx(f.G0 / f.b)
        assert f.ci["alpha"][0] <= 0.7 + 1e-6 and f.ci["alpha"][1] >= 0.7 - 1e-6


def test_a_window_reaching_the_quadratic_growth_biases_alpha():
    """G follows the stretched exponential for y < 2 and grows as y^2 beyond: the small
    window recovers alpha, a window to y = 4 does not (0.7 outside its own interval, and
    chi2/dof far above 1), and every point together runs the fit to a bound."""
    def G(y):
        return stretched_exponential(y, 3.0, 1.2, 0.7) + 0.4 * np.clip(y - 2.0, 0, None) ** 2
    Y, Gv = ensemble(40, G, noise=0.01, seed=1)
    small, wide, full = alpha_windows(Y, Gv, (2.0, 4.0, math.inf), n_boot=100)
    assert small.ci["alpha"][0] < 0.7 < small.ci["alpha"][1]
    assert wide.ci["alpha"][1] < 0.7 and wide.chi2_dof > 100 * small.chi2_dof
    assert "bound" in full.reason and math.isnan(full.alpha)


def test_exact_zeros_stay_in_the_fit_with_a_finite_weight():
    def G(y):  # exactly zero below y = 0.4 (the model is < 1e-3 there): every force of
        # those regions determined
        return np.where(y < 0.4, 0.0, stretched_exponential(y, 3.0, 1.2, 2.0))
    Y, Gv = ensemble(20, G, seed=2)
    _, g, se, _ = point_means(Y, Gv)
    assert np.all(se[Y_GRID < 0.4] == 0) and np.all(g[Y_GRID < 0.4] == 0)
    f = window_fit(Y, Gv, 2.0, n_boot=20)
    assert f.n_zero == int(np.sum(Y_GRID < 0.4)) > 0
    assert f.n_points == int(np.sum(Y_GRID <= 2.0))
    assert math.isfinite(f.chi2_dof) and f.alpha == pytest.approx(2.0, rel=1e-2)


def test_intervals_cover_the_truth():
    """Gaussian noise per packing and point: the 95 % interval of alpha covers the true
    value in at least 9 of 12 independent ensembles (seeded)."""
    def G(y):
        return stretched_exponential(y, 3.0, 1.2, 0.7)
    covered = 0
    for seed in range(12):
        Y, Gv = ensemble(30, G, noise=0.05, seed=100 + seed, spread=0.0)
        f = window_fit(Y, Gv, 3.0, n_boot=80, seed=seed)
        covered += f.ci["alpha"][0] < 0.7 < f.ci["alpha"][1]
    assert covered >= 9


def test_refusals_are_stated():
    Y, Gv = ensemble(3, lambda y: stretched_exponential(y, 3.0, 1.2, 0.7), noise=0.01)
    few = window_fit(Y, Gv, 2.0, n_boot=50)
    assert "3 packings" in few.ci_reason and all(math.isnan(v) for v in few.ci["alpha"])
    narrow = window_fit(Y, Gv, 0.3, n_boot=50)
    assert narrow.reason and math.isnan(narrow.alpha) and narrow.n_points < 5
    with pytest.raises(ParameterError, match="y_min < y_max"):
        window_fit(Y, Gv, 1.0, y_min=2.0)
    with pytest.raises(ParameterError, match="same shape"):
        point_means(Y, Gv[:, :-1])
