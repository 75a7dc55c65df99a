"""The collapse measure is minimal at the true exponent of synthetic scaling data."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.scaling.collapse import Curve, collapse_quality, fss_exponent, scan_collapse


def g(u, nu):
    """Plateau 1 for small u, u^-nu for large u: R0 = L g(L^(1/nu) P) -> P^-nu."""
    return (1.0 + u ** (2 * nu)) ** -0.5


def synthetic(nu, Ms=(30, 120, 300, 900), packings=12, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for M in Ms:
        L = np.sqrt(M)
        P = np.logspace(-4, -1.3, 18) * np.exp(rng.normal(0, 0.03, (packings, 18)))
        R0 = L * g(L ** (1 / nu) * P, nu) * np.exp(rng.normal(0, noise, P.shape))
        out.append((L, P, R0))
    return out


@pytest.mark.parametrize("nu", [0.42, 0.46, 0.5])
def test_quality_is_minimal_at_the_true_nu(nu):
    curves = [Curve(L, P.mean(0), R.mean(0)) for L, P, R in synthetic(nu)]
    nus = np.round(np.arange(0.3, 0.7001, 0.005), 3)
    q = scan_collapse(curves, nus)
    assert abs(nus[np.argmin(q)] - nu) <= 0.005
    q_true, terms = collapse_quality(curves, nu)
    assert terms > 20 and q_true <= q.min() + 1e-12
    # away from the minimum the measure grows on both sides
    assert collapse_quality(curves, nu - 0.05)[0] > 10 * q_true
    assert collapse_quality(curves, nu + 0.05)[0] > 10 * q_true


def test_fss_exponent_with_noise_has_the_true_nu_in_its_interval():
    res = fss_exponent(synthetic(0.46, noise=0.05, seed=3), n_boot=60, seed=1)
    assert res.ci[0] <= 0.46 <= res.ci[1] and abs(res.nu - 0.46) <= 0.02
    assert res.n_sizes == 4 and res.quality.shape == res.nus.shape


def test_no_overlap_is_infinite():
    a = Curve(1.0, np.array([1e-4, 2e-4, 3e-4]), np.array([1.0, 1.0, 1.0]))
    b = Curve(100.0, np.array([1e-4, 2e-4, 3e-4]), np.array([5.0, 4.0, 3.0]))
    assert collapse_quality([a, b], 0.5)[0] == np.inf
