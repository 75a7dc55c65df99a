"""Each analysis choice on synthetic ensembles with known exponents: the x-axis, the three
averaging modes, the saturation rule, grid against exact R0, and the window of mu."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rigidpts.errors import ParameterError
from rigidpts.scaling import data as D
from rigidpts.scaling.choices import (
    BASELINE,
    PAPER_CHOICES,
    Choices,
    binned,
    mu_exponent,
    r0_exponent,
    states_fit,
)

DPHIS = np.array([0.001, 0.002, 0.004, 0.008, 0.01, 0.02, 0.04, 0.06, 0.08, 0.1])


def ensemble(nu=0.45, nu_grid=0.3, nu_nom=0.5, a=1.1, packings=30, noise=0.08, L=60.0,
             seed=0, saturate=None):
    """Per-packing table: P = 0.4 dphi^a (scattered per state), R0 = 2 P^-nu, etc.

    ``saturate = (k, fraction)``: at the k-th dphi that fraction of packings has R0 = L.
    """
    rng = np.random.default_rng(seed)
    rows = []
    for s in range(packings):
        for k, d in enumerate(DPHIS):
            dr = d * np.exp(rng.normal(0, 0.02))
            P = 0.4 * dr**a * np.exp(rng.normal(0, 0.05))
            eps = np.exp(rng.normal(0, noise))
            R0 = 2.0 * P**-nu * eps
            at = 0.0
            if saturate and k == saturate[0] and s < saturate[1] * packings:
                R0, at = L, 1.0
            rows.append({"n": 900, "seed": s, "dphi": d, "dphi_realised": dr, "pressure": P,
                         "R0": R0, "at_system": at, "R0_grid": 3.0 * P**-nu_grid * eps,
                         "at_system_grid": at, "R0_nominal": 1.5 * P**-nu_nom * eps,
                         "at_system_nominal": 0.0, "R0_nominal_grid": 1.5 * P**-nu_nom,
                         "at_system_nominal_grid": 0.0})
    return pd.DataFrame(rows)


def test_bad_choices_are_parameter_errors():
    for kw in ({"r0": "integer"}, {"x": "phi"}, {"average": "median"}, {"bins": 1},
               {"bins": 2.5}, {"max_saturated": 1.5}, {"centers": "two"},
               {"mu_sizes": (5.0, 2.0)}, {"mu_sizes": (-1.0, None)},
               {"mu_pressure": (0.0, None)}, {"mu_pressure": (1e-2, 1e-3)},
               {"protocol": "shear"}):
        with pytest.raises(ParameterError):
            Choices(**kw)
    assert PAPER_CHOICES.r0 == "grid" and PAPER_CHOICES.protocol == "decompress"
    assert BASELINE.changed(x="dphi").describe() == "x = dphi"


@pytest.mark.parametrize("average", ["dphi", "pressure_bins", "states"])
def test_every_average_recovers_the_exponent(average):
    fit, _ = r0_exponent(ensemble(), 900, Choices(average=average), n_boot=300)
    assert fit.ci[0] < 0.45 < fit.ci[1]
    assert fit.n_points == {"dphi": 10, "pressure_bins": 12, "states": 300}[average]


def test_grid_and_nominal_read_their_own_columns():
    df = ensemble()
    grid, _ = r0_exponent(df, 900, Choices(r0="grid"), n_boot=200)
    nom, _ = r0_exponent(df, 900, nominal=True, n_boot=200)
    assert grid.ci[0] < 0.3 < grid.ci[1] and nom.ci[0] < 0.5 < nom.ci[1]


def test_x_dphi_gives_the_exponent_against_dphi():
    # P ~ dphi^1.1, R0 ~ P^-0.45: against dphi the exponent is 1.1 * 0.45
    fit, _ = r0_exponent(ensemble(a=1.1), 900, Choices(x="dphi"), n_boot=300)
    assert fit.ci[0] < 1.1 * 0.45 < fit.ci[1]
    assert not fit.ci[0] < 0.45 < fit.ci[1]


def test_saturation_rule_leaves_out_points_above_the_fraction():
    df = ensemble(saturate=(0, 0.7))  # at the lowest dphi 70 % of packings have R0 = L
    strict, frac = r0_exponent(df, 900, Choices(max_saturated=0.5), n_boot=200)
    loose, _ = r0_exponent(df, 900, Choices(max_saturated=0.9), n_boot=200)
    assert frac[0] == pytest.approx(0.7) and np.all(frac[1:] == 0)
    assert strict.n_points == 9 and loose.n_points == 10
    assert strict.ci[0] < 0.45 < strict.ci[1]
    assert loose.value < strict.value  # the pinned point flattens the fit
    states, _ = r0_exponent(df, 900, Choices(average="states", max_saturated=0.5), n_boot=100)
    assert states.n_points == 300 - 30  # the rule drops the whole dphi, not single states


def test_states_fit_bootstraps_whole_packings():
    rng = np.random.default_rng(4)
    # each packing spans a narrow range of P with its own offset, so its 8 states count
    # about as one: the interval must be wider than the OLS one of 200 independent points
    P = np.exp(rng.uniform(-8, -2, (25, 1)) + rng.uniform(-0.3, 0.3, (25, 8)))
    R0 = 2.0 * P**-0.4 * np.exp(rng.normal(0, 0.3, (25, 1)) + rng.normal(0, 0.02, P.shape))
    f = states_fit(P, R0, np.ones(P.shape, bool), n_boot=400)
    assert f.ci[0] < 0.4 < f.ci[1]
    assert f.ci[1] - f.ci[0] > 2 * (f.ols_ci[1] - f.ols_ci[0])


def test_bins_average_within_each_packing():
    X = np.array([[1.0, 1.1, 100.0], [1.05, 90.0, 110.0]])
    Xb, Yb = binned(X, np.log(X), bins=2)
    assert Xb[0].tolist() == pytest.approx([1.05, 100.0])
    assert Xb[1].tolist() == pytest.approx([1.05, 100.0])
    assert Yb[1, 1] == pytest.approx((np.log(90.0) + np.log(110.0)) / 2)


def nullity_rows(mu_low=0.25, mu_high=0.1, split=8.0, L=20.5, seeds=6):
    """gamma(R) with slope 0.2 P^-mu_low below ``split`` and 0.05 P^-mu_high above."""
    rows = []
    rng = np.random.default_rng(1)
    for s in range(seeds):
        for d in DPHIS:
            P = 0.4 * d * np.exp(rng.normal(0, 0.05))
            s1, s2 = 0.2 * P**-mu_low, 0.05 * P**-mu_high
            for R in [*np.arange(1.0, 20.0), L]:
                g = s1 * min(R, split) + s2 * max(R - split, 0.0)
                nom = int(R * R)
                rows.append({"n": 900, "seed": s, "dphi": d, "center_index": 0,
                             "pressure": P, "box_max": L, "size": R, "whole": R >= L,
                             "wraps": R >= 19.0, "nominal_nullity": nom,
                             "nullity": nom + g})
    return pd.DataFrame(rows)


def test_mu_window_selects_its_sizes_and_pressures():
    null = nullity_rows()
    low, g = mu_exponent(null, 900, Choices(mu_sizes=(2.0, 8.0)), n_boot=200)
    high, _ = mu_exponent(null, 900, Choices(mu_sizes=(8.0, None)), n_boot=200)
    assert low.value == pytest.approx(0.25, abs=0.01) and high.value == pytest.approx(0.1,
                                                                                      abs=0.01)
    assert g["sizes"].tolist() == list(range(2, 9))
    assert D.gamma_slopes(null, 900, 8.0)["sizes"].max() == 18  # R >= 19 wraps
    p = np.sort(np.unique(null["pressure"]))
    part, _ = mu_exponent(null, 900, Choices(mu_sizes=(2.0, 8.0),
                                             mu_pressure=(None, 1e-3)), n_boot=50)
    assert 0 < part.n_points < low.n_points and p[0] < 1e-3
    none, _ = mu_exponent(null, 900, Choices(mu_sizes=(2.0, 2.5)), n_boot=10)
    assert none is None  # one size: no slope
