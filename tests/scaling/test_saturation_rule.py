"""The saturation rule belongs to a dphi (or a P bin), never to a state: a rule applied to
each state's own R0 selects on the outcome (it keeps the short R0 and drops the long)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rigidpts.scaling.choices import Choices, r0_exponent

DPHIS = np.array([0.001, 0.002, 0.004, 0.008, 0.01, 0.02, 0.04, 0.06, 0.08, 0.1])


def truncated_ensemble(packings=40, L=93.0, spread=0.3, seed=5):
    """R0 = 2 P^-0.45 with a log-normal spread per state; a state whose R0 would exceed
    the box L has R0 = L and is at the system size (about 30 % at the lowest dphi)."""
    rng = np.random.default_rng(seed)
    rows = []
    for s in range(packings):
        for d in DPHIS:
            P = 0.4 * d**1.05 * np.exp(rng.normal(0, 0.03))
            R0 = 2.0 * P**-0.45 * np.exp(rng.normal(0, spread))
            at = float(R0 >= L)
            rows.append({"n": 900, "seed": s, "dphi": d, "pressure": P, "R0": min(R0, L),
                         "at_system": at})
    return pd.DataFrame(rows)


def test_states_keep_every_state_of_a_kept_dphi_even_those_at_L():
    df = truncated_ensemble()
    fit, frac = r0_exponent(df, 900, Choices(average="states", max_saturated=0.5), n_boot=50)
    saturated = int(df["at_system"].sum())
    assert 0.15 < frac[0] < 0.5 and saturated > 5  # the lowest dphi is kept by the rule
    assert fit.n_points == 40 * len(DPHIS)  # no state dropped for its own outcome
    assert int(np.sum(fit.y == 93.0)) == saturated  # the long R0 (at L) are in the fit


def test_states_and_dphi_averages_leave_out_the_same_dphis():
    df = truncated_ensemble()
    for rule in (0.1, 0.5, 1.0):
        per_dphi, frac = r0_exponent(df, 900, Choices(max_saturated=rule), n_boot=20)
        states, frac_s = r0_exponent(df, 900, Choices(average="states", max_saturated=rule),
                                     n_boot=20)
        assert frac_s == pytest.approx(frac)
        assert states.n_points == 40 * per_dphi.n_points
        kept = set(df["dphi"].to_numpy()[np.isin(df["pressure"], states.x)])
        assert kept == set(DPHIS[per_dphi.points])


def test_per_state_selection_would_bias_the_lowest_dphi_low():
    """The reason for the rule: the states of a dphi below L are a biased sample."""
    df = truncated_ensemble()
    low = df[df["dphi"] == DPHIS[0]]
    fit, _ = r0_exponent(df, 900, Choices(average="states"), n_boot=20)
    used = fit.y[np.isin(fit.x, low["pressure"])]
    assert np.mean(np.log(used)) == pytest.approx(np.mean(np.log(low["R0"])))
    assert np.mean(np.log(low["R0"][low["at_system"] == 0])) < np.mean(np.log(used)) - 0.05
