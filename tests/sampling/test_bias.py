"""Biased measures: parsing, the density terms against their formulas, the shear moment
against a direct sum, the gradient against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.errors import ParameterError
from rigidpts.sampling.bias import Bias, bias_terms, parse_bias, shear_moment
from rigidpts.system import build_system
from tests.conftest import banked_network


@pytest.fixture(scope="module")
def system():
    net = banked_network(100, 0.02, seed=3)
    return build_system(net, 6.0, net.packing.box * np.array([0.4, 0.6]))


def test_parse_and_validate():
    assert parse_bias("tilt:4") == Bias("tilt", 4.0)
    assert str(parse_bias(" gauss:0.5")) == "gauss:0.5"
    assert parse_bias("flat").is_flat and parse_bias("shear:0").is_flat
    for bad in ("tilt", "tilt:x", "heat:1", "gauss:-1", "tilt:nan", "tilt:inf", "flat:1", 3):
        with pytest.raises(ParameterError):
            parse_bias(bad)


def random_networks(system, k, seed=0):
    """Points of the polytope's affine hull near f0 (density terms are defined on it)."""
    from scipy.linalg import null_space

    G = null_space(system.A.toarray())
    rng = np.random.default_rng(seed)
    return system.f0 + 0.1 * system.f0.mean() * rng.normal(size=(k, G.shape[1])) @ G.T


def test_each_measure_is_its_formula(system):
    F = random_networks(system, 5)
    f0, fbar = system.f0, system.f0.mean()
    beta = 1.7
    tilt = bias_terms(f"tilt:{beta}", system)
    gauss = bias_terms(f"gauss:{beta}", system)
    shear = bias_terms(f"shear:{beta}", system)
    V = 6.0**2
    for f in F:
        assert tilt.log_density(f) == pytest.approx(-beta * f.sum() / fbar, rel=1e-12)
        assert gauss.log_density(f) == pytest.approx(-beta * np.sum((f - f0) ** 2) / fbar**2,
                                                     rel=1e-12)
        assert shear.log_density(f) == pytest.approx(beta * shear_moment(system, f) / (fbar * V),
                                                     rel=1e-12)
    # every kind is flat at beta = 0
    for kind in ("tilt", "gauss", "shear"):
        t = bias_terms(f"{kind}:0", system)
        assert np.all(t.log_density(F) == 0)


def test_shear_moment_is_a_direct_sum_over_interior_pairs(system):
    net = system.network
    interior = set(system.region.interior.tolist())
    f = random_networks(system, 1, seed=2)[0]
    total = 0.0
    for col, c in enumerate(system.contacts):
        i, j = net.i[c], net.j[c]
        if i in interior and j in interior:
            r = net.vector[c]
            n = r / np.linalg.norm(r)
            total += f[col] * r[0] * n[1]
    assert shear_moment(system, f) == pytest.approx(total, rel=1e-12)
    # a boundary contact does not count: some variable contacts have one end outside
    weight = shear_moment(system, np.eye(system.n_contacts))
    assert np.count_nonzero(weight == 0) > 0 and np.count_nonzero(weight) > 0


def test_gradient_is_the_derivative(system):
    f = random_networks(system, 1, seed=5)[0]
    for kind in ("tilt:2", "gauss:3", "shear:-1.5"):
        t = bias_terms(kind, system)
        g = t.gradient(f)
        rng = np.random.default_rng(1)
        d = rng.normal(size=f.shape)
        h = 1e-6 * system.f0.mean()
        fd = (t.log_density(f + h * d) - t.log_density(f - h * d)) / (2 * h)
        assert fd == pytest.approx(g @ d, rel=1e-6, abs=1e-9)


def test_whole_system_volume_is_the_box(system):
    net = system.network
    whole = build_system(net, net.packing.box.max(), net.packing.box / 2)
    assert bias_terms("shear:1", whole).volume == pytest.approx(float(net.packing.box.prod()))
    assert bias_terms("shear:1", system).volume == 36.0
