"""The ensemble of a measured frictional region with bounded extra forces: the limit of a
balanced packing with no extra force (its frictional force network ensemble), the
polytope's points, the implicit equalities and the reference's LP."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.errors import ParameterError
from rigidpts.grains import FrictionalDisks
from rigidpts.network import ContactNetwork
from rigidpts.packing import ContactForces, Packing
from rigidpts.sampling import Sampler
from rigidpts.sampling.base_forces import (
    base_force_polytope,
    coulomb_vectors,
    measured_region,
    nearest_with_base,
)
from rigidpts.sampling.facets import implicit_equalities, interior_point
from rigidpts.system import build_system
from tests.conftest import banked_packing
from tests.grains.frictional_cases import jammed_frictional


@pytest.fixture(scope="module")
def balanced():
    return ContactNetwork(jammed_frictional(banked_packing(64, 1e-2, 1), seed=5, n_sliding=12))


def test_a_balanced_packing_without_extra_forces_is_its_frictional_ensemble(balanced):
    """cap = 0: the reference is the packing itself, every extra-force facet is an equation,
    and C against the reference is the frictional ensemble's C of Sampler.from_system."""
    ref = nearest_with_base(balanced, 0.0)
    assert ref.change < 1e-9 and np.abs(ref.base).max() == 0.0
    center = balanced.packing.box / 2
    r = measured_region(balanced, ref, 5.0, center, seconds=3.0, seed=3)
    poly = base_force_polytope(balanced, ref, 5.0, center)
    assert poly.tight >= 4 * len(poly.free)  # both bounds of every extra force
    assert abs(r.C - r.C_reference) < 1e-12  # the measurement is the reference
    system = build_system(balanced, 5.0, center)
    flat = Sampler.from_system(system, "chr", seed=3).run(seconds=3.0)
    assert r.dimension == flat.nullity
    assert abs(r.C_reference - flat.C.mean) < 5 * np.hypot(r.C_reference_se, flat.C.se), \
        (r.C_reference, flat.C.mean)


def test_every_sampled_network_balances_with_bounded_extra_forces(balanced):
    """With forces off balance (a measurement), cap above the frame's minimum: every kept
    point solves A f + B F = b*(R), lies in the cones and has |F| <= cap."""
    rng = np.random.default_rng(1)
    p = balanced.packing
    t = p.contact_forces
    u = rng.uniform(0.8, 1.2, len(t.fn))  # ft with fn: every contact stays in its cone
    noisy = ContactForces(t.i, t.j, t.fn * u, t.ft * u, t.mu, sliding=t.sliding)
    net = ContactNetwork(Packing(p.positions, p.radii, p.box, p.k, p.metadata,
                                 grain_model=FrictionalDisks(), contact_forces=noisy))
    assert net.residual > 1e-3
    cap = 0.5 * float(np.mean(net.force))
    ref = nearest_with_base(net, cap)
    poly = base_force_polytope(net, ref, 5.0, p.box / 2)
    start = interior_point(poly.A, poly.b, poly.G, poly.h)
    s = Sampler.from_facets(poly.A, poly.b, poly.G, poly.h, start.x, "chr", seed=2,
                            keep_forces=True)
    s.run(steps=3000)
    x = s.networks().reshape(-1, poly.A.shape[1])
    scale = float(np.mean(net.force))
    assert np.abs(x @ poly.A.T - poly.b).max() < 1e-10 * scale
    assert (x @ poly.G.T - poly.h).max() < 1e-10 * scale
    assert np.abs(x[:, poly.n_forces:]).max() <= cap * (1 + 1e-9)
    # the reference's restriction is a point of the polytope
    assert np.abs(poly.A @ poly.reference - poly.b).max() < 1e-9 * scale
    v = coulomb_vectors(net, poly.system.contacts, x[:, :poly.n_forces])
    assert np.all(np.abs(v[:, 1::2]) <= v[:, 0::2] * (1 + 1e-9) + 1e-12)  # |ft / mu| <= fn


def _corner(mu: float = 0.5) -> ContactNetwork:
    t = ContactForces([0, 0], [1, 2], [1.0, 2.0], [0.0, 0.0], mu, fixed=[1, 2])
    return ContactNetwork(Packing([[2, 2], [1, 2], [2, 1]], [0.5] * 3, [8, 8],
                                  grain_model=FrictionalDisks(), contact_forces=t))


def test_the_reference_moves_less_as_the_cap_grows():
    """The corner disk carries nothing without extra forces (change 1: the nearest network
    is zero); the change falls as the cap grows and the balanced networks grow."""
    changes = [nearest_with_base(_corner(), cap).change for cap in (0.0, 0.3, 0.75, 1.5)]
    assert changes[0] == pytest.approx(1.0, abs=1e-9)
    assert all(a > b for a, b in zip(changes, changes[1:], strict=False))
    with pytest.raises(ParameterError, match="cap"):
        nearest_with_base(_corner(), -1.0)


def test_implicit_equalities_of_a_flat_box_and_a_wedge():
    """A box flat in x_2, and a wedge x_1 >= |x_2| cut by x_1 <= 0: only the origin."""
    G = [[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]]
    assert implicit_equalities(np.zeros((0, 2)), [], G, [0.0, 1.0, 0.0, 0.0]).tolist() == [
        False, False, True, True]
    wedge = [[-1.0, 1.0], [-1.0, -1.0], [1.0, 0.0]]
    assert implicit_equalities(np.zeros((0, 2)), [], wedge, [0.0, 0.0, 0.0]).all()
    # a box with an equation x_1 + x_2 = 1 through its corner (1, 0)... and (0, 1)
    box = [[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]]
    eq = implicit_equalities([[1.0, 1.0]], [1.0], box, [0.0, 1.0, 0.0, 1.0])
    assert not eq.any()
    with pytest.raises(ParameterError, match="empty"):
        implicit_equalities([[1.0, 1.0]], [3.0], box, [0.0, 1.0, 0.0, 1.0])


def test_a_square_with_a_single_network_is_refused():
    """cap = 0 on the corner disk: no network carries any load, the reference is zero and
    every facet of the square holds with equality (dimension 0)."""
    net = _corner()
    ref = nearest_with_base(net, 0.0)
    assert np.abs(ref.forces).max() < 1e-12
    with pytest.raises(ParameterError, match="dimension 0"):
        measured_region(net, ref, 2.5, (2.0, 2.0), seconds=0.1)
