"""The normalised connected correlation: an ensemble built to collapse in h against R/R0
collapses there within its errors and not in the other variants; q0 is paired within each
packing; the jump at R = L is measured against the last step inside."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.errors import ParameterError
from rigidpts.scaling.connected import (
    collapse_chi2,
    collapse_curves,
    normalised_connected,
    pooled_curve,
    score_variants,
    whole_vs_largest,
)

DPHIS = np.array([0.002, 0.005, 0.01, 0.02, 0.05])
SIZES = np.arange(1.0, 25.0)
L = 30.0


def ensemble(n_packings=30, noise=0.004, seed=0):
    """C_p(R) = q0_p + (1 - q0_p) exp(-R / R0(dphi)) + noise, q0 growing with dphi and
    scattered per packing; R0 = 0.6 dphi^-0.5 (2.7 to 13) and P = 0.3 dphi."""
    rng = np.random.default_rng(seed)
    R0 = 0.6 * DPHIS**-0.5
    q0 = 0.3 + 2.0 * DPHIS[None, :] + 0.03 * rng.standard_normal((n_packings, len(DPHIS)))
    h = np.exp(-SIZES[None, None, :] / R0[None, :, None])
    C = q0[:, :, None] + (1 - q0[:, :, None]) * h
    C = C + noise * rng.standard_normal(C.shape)
    C = np.concatenate([C, q0[:, :, None]], axis=2)   # the whole system last
    c = {"seeds": np.arange(n_packings), "dphis": DPHIS, "sizes": np.append(SIZES, L),
         "keys": np.append(SIZES, np.inf), "whole": True, "C": C,
         "P": np.tile(0.3 * DPHIS, (n_packings, 1))}
    R0p = np.tile(R0, (n_packings, 1)) * (1 + 0.02 * rng.standard_normal((n_packings, 5)))
    return c, R0p


def test_normalised_connected_limits():
    assert normalised_connected(1.0, 0.4) == 1.0          # every force determined
    assert normalised_connected(0.4, 0.4) == 0.0          # no more than the whole system
    assert np.isnan(normalised_connected(1.0, 1.0))       # nothing to decay


def test_identical_curves_have_zero_distance():
    x = np.linspace(1, 5, 9)
    cur = (0, x, np.exp(-x), np.full(9, 0.01))
    chi2, msd, terms = collapse_chi2([cur, (1, *cur[1:])])
    assert chi2 == 0.0 and msd == 0.0 and terms == 18
    assert np.isnan(collapse_chi2([cur])[0])              # one curve: no pair


def test_the_built_collapse_is_found_and_the_others_are_not():
    c, R0 = ensemble()
    scores = {s.variant: s for s in score_variants(c, R0, np.ones(5, bool), n_boot=40)}
    best = scores["h vs R/R0"]
    # of order 1: R0 of each dphi is a mean over packings, and the curves are interpolated
    assert best.chi2 < 5 and best.curves == 5
    for other in ("C vs R/R0", "C - q0 vs R/R0", "h vs R"):
        assert scores[other].chi2 > 10 * best.chi2, other
        assert scores[other].chi2_ci[0] > best.chi2_ci[1], other
    # P = 0.3 dphi and R0 ~ dphi^-1/2: R P^1/2 is R / R0 up to a constant, so it collapses too
    assert scores["h vs R P^1/2"].chi2 < 5
    assert scores["h vs R/R0"].wins + scores["h vs R P^1/2"].wins == 1.0


def test_pooled_curve_follows_the_built_function():
    c, R0 = ensemble(noise=0.0)
    x, y, se, d = pooled_curve(c, R0, np.ones(5, bool))
    assert np.all(np.diff(x) >= 0) and set(d) <= set(DPHIS)
    # R/<R0>_g with a 2 % scatter of R0 per packing: exp(-x) to within a few per cent
    assert np.allclose(y, np.exp(-x), rtol=0.05, atol=1e-3)


def test_jump_at_the_box_is_paired_within_packings():
    """C_p(R) = a(R) + x_p and q0_p = b + x_p + e_p: the jump's error is sd(e) / sqrt(n),
    not sd(x) sqrt(2 / n)."""
    rng = np.random.default_rng(4)
    n = 400
    x = 0.1 * rng.standard_normal(n)
    e = 0.002 * rng.standard_normal(n)
    C = np.stack([0.80 + x, 0.79 + x, 0.70 + x + e], axis=1)[:, None, :]
    c = {"dphis": np.array([0.01]), "sizes": np.array([20.0, 21.0, 22.5]),
         "keys": np.array([20.0, 21.0, np.inf]), "whole": True, "C": C}
    r = whole_vs_largest(c)[0]
    assert r["R_1"] == 21.0 and r["R_2"] == 20.0 and r["packings"] == n
    assert r["jump"] == pytest.approx(-0.09, abs=5 * 0.002 / np.sqrt(n))
    assert r["jump_se"] == pytest.approx(0.002 / np.sqrt(n), rel=0.15)
    assert r["last_step"] == pytest.approx(-0.01, abs=1e-12)


def test_without_the_whole_system_it_says_so():
    c, R0 = ensemble()
    c = dict(c, whole=False)
    with pytest.raises(ParameterError, match="whole system"):
        collapse_curves(c, R0, "h vs R/R0", np.ones(5, bool))
    with pytest.raises(ParameterError, match="whole system"):
        whole_vs_largest(c)
    with pytest.raises(ParameterError, match="unknown collapse"):
        collapse_curves(c, R0, "h vs R^2", np.ones(5, bool))
