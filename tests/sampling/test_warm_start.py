"""Warm starts: nested sizes start from the previous size's chains, with the same answer."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.errors import ParameterError
from rigidpts.nullity import sweep_nullity
from rigidpts.sampling import Sampler, correlate
from rigidpts.system import build_system
from tests.conftest import banked_network


@pytest.fixture(scope="module")
def network():
    return banked_network(120, 0.05, seed=2)


@pytest.fixture(scope="module")
def sizes(network):
    box = network.packing.box
    recs = sweep_nullity(network, np.arange(5.0, float(box.min()), 1.0), box / 2).records
    return [r.size for r in recs if 3 <= r.nullity <= 40][:3]


def test_warm_and_cold_sweeps_agree(network, sizes):
    assert len(sizes) >= 2
    kw = {"q0": False, "steps": 30000, "seed": 5}
    warm = correlate(network, sizes, warm_start=True, **kw).records
    cold = correlate(network, sizes, warm_start=False, **kw).records
    for w, c in zip(warm, cold, strict=True):
        assert w.nullity == c.nullity > 0
        assert abs(w.C - c.C) < 4 * np.hypot(w.C_se, c.C_se) + 1e-12


def test_a_smaller_region_extended_by_f0_is_inside_the_larger_one(network, sizes):
    box = network.packing.box
    small = build_system(network, sizes[0], box / 2)
    big = build_system(network, sizes[-1], box / 2)
    s = Sampler.from_system(small, seed=1)
    s.run(steps=2000)
    full = np.tile(network.force, (s.K, 1))
    full[:, small.contacts] = s.engine.forces()
    start = full[:, big.contacts]
    assert np.all(start > 0)
    assert max(np.abs(big.A @ f - big.b).max() for f in start) < 1e-9 * network.force.mean()
    t = Sampler.from_system(big, seed=2, start=start)
    t._setup(None, False)  # prepared and rounded, no step taken yet
    # the chains start exactly where they were put (to the round-off of f = x + W y)
    assert np.abs(t.engine.forces() - start).max() < 1e-9 * network.force.mean()


def test_bad_start_networks_are_refused(network, sizes):
    big = build_system(network, sizes[-1], network.packing.box / 2)
    with pytest.raises(ParameterError, match="shape"):
        Sampler.from_system(big, start=np.ones(3)).run(steps=10)
    with pytest.raises(ParameterError, match="A f = b"):
        Sampler.from_system(big, start=2.0 * big.f0).run(steps=10)
    bad = big.f0.copy()
    bad[0] = -1.0
    with pytest.raises(ParameterError, match="positive"):
        Sampler.from_system(big, start=bad).run(steps=10)
