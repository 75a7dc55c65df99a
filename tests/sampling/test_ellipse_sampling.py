"""The samplers on an ellipse force polytope of known shape, and on random ellipse regions.

The whole rectangular ellipse crystal (:func:`rigidpts.data.ellipse_crystal`): its
torque rows vanish, every horizontal ring of contacts carries one force and so does every
vertical one, and the stress rows fix the sum over each family. So the ring forces of a
family are ``S * Dirichlet(1, ..., 1)`` (``ny`` horizontal rings, ``nx`` vertical ones):
``dn = (nx - 1) + (ny - 1)``, mean ``f0``, variance ``f0^2 (k - 1) / (k + 1)`` on ``k``
rings (``f0`` differs between the two families: the axes have different lengths).
"""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.data import ellipse_crystal
from rigidpts.network import ContactNetwork
from rigidpts.sampling import Sampler
from rigidpts.system import build_system

STEPS = {"chr": 60000, "billiard": 15000}
NX, NY = 3, 5


@pytest.fixture(scope="module")
def crystal():
    net = ContactNetwork(ellipse_crystal(NX, NY, 2.0))
    system = build_system(net, 1e3, (1.0, 1.0))
    horizontal = np.abs(net.normal[:, 0]) > 0.5
    return net, system, horizontal


@pytest.mark.parametrize("method", ["chr", "billiard"])
def test_ellipse_crystal_uniform_moments(crystal, method):
    net, system, horizontal = crystal
    s = Sampler.from_system(system, method, seed=5, keep_forces=True)
    r = s.run(steps=STEPS[method])
    assert r.nullity == NX + NY - 2
    f = s.networks()
    f = f[:, int(0.1 * f.shape[1]):].reshape(-1, f.shape[2])
    # every sample balances forces and torques and stays non-negative
    A = system.A.toarray()
    assert np.abs(f @ A.T - system.b).max() < 1e-9 * system.f0.mean()
    assert f.min() >= -1e-12
    z = (r.forces_mean - system.f0) / r.forces_se  # by symmetry the mean is f0
    assert np.all(np.abs(z) < 4), np.abs(z).max()
    for on, k in ((horizontal, NY), (~horizontal, NX)):
        f0 = system.f0[on]
        assert np.ptp(f0) == 0  # one force per family in the crystal
        var = f0[0] ** 2 * (k - 1) / (k + 1)
        assert f[:, on].var(axis=0).mean() == pytest.approx(var, rel=0.12), (method, k)
