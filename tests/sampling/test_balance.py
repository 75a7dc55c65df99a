"""The balanced network nearest to measured forces: exact cases, and the characterisation of
a projection onto a convex set checked against independent feasible networks."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.errors import ParameterError
from rigidpts.grains import FrictionalDisks
from rigidpts.network import ContactNetwork
from rigidpts.packing import ContactForces, Packing
from rigidpts.sampling import Sampler
from rigidpts.sampling.balance import (
    balance_forces,
    load_bearing,
    minimum_base_force,
    project_cones,
)
from rigidpts.sampling.facets import coulomb_facets
from rigidpts.system import build_system, force_matrix
from tests.conftest import banked_packing
from tests.grains.frictional_cases import jammed_frictional, with_forces


def test_a_disk_between_two_walls_takes_the_mean_load():
    """One free disk between two wall disks: balance needs equal normal forces, and the
    nearest equal pair to (1, 2) is (1.5, 1.5); the walls take any load."""
    p = Packing([[2.0, 2.0], [1.0, 2.0], [3.0, 2.0]], [0.5] * 3, [8.0, 8.0],
                grain_model=FrictionalDisks(),
                contact_forces=ContactForces([0, 0], [1, 2], [1.0, 2.0], [0.0, 0.0], 0.5,
                                             fixed=[1, 2]))
    b = balance_forces(ContactNetwork(p))
    assert np.allclose(b.forces, [1.5, 0.0, 1.5, 0.0], atol=1e-9) and b.residual < 1e-9
    t = b.packing.contact_forces
    assert np.allclose(t.fn, 1.5) and list(t.fixed) == [1, 2]


@pytest.fixture(scope="module")
def balanced():
    return ContactNetwork(jammed_frictional(banked_packing(64, 1e-2, 1), seed=5, n_sliding=12))


def test_a_balanced_network_is_its_own_nearest(balanced):
    b = balance_forces(balanced)
    assert b.change < 1e-12 and b.iterations <= 2


def test_noisy_forces_project_onto_the_balanced_cones(balanced):
    """20 % noise on every unknown: the result balances every grain and lies in every cone,
    is nearer to the noisy forces than the true network, and satisfies the projection's
    variational inequality (f_m - f*) . (z - f*) <= 0 against independent feasible
    networks z (the true one, its multiples, and samples of the whole system's ensemble)."""
    f0 = balanced.unknown_forces
    rng = np.random.default_rng(3)
    noisy_f = f0 * (1 + 0.2 * rng.standard_normal(len(f0)))
    counts = balanced.unknown_counts
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    stick = counts == 2
    table = balanced.packing.contact_forces
    rows = balanced.grains.table_rows(balanced)
    fn, ft = noisy_f[first], np.zeros(balanced.n_contacts)
    ft[stick] = noisy_f[first[stick] + 1]
    ft[~stick] = table.sign[rows][~stick] * table.mu[rows][~stick] * fn[~stick]
    mu = table.mu[rows]
    ft = np.clip(ft, -mu * fn, mu * fn)  # a reading: inside the cones, not balanced
    noisy = ContactNetwork(with_forces(balanced.packing, balanced.i, balanced.j, fn, ft, mu,
                                       sliding=~stick))
    assert np.array_equal(noisy.unknown_counts, counts)
    b = balance_forces(noisy, tol=1e-12)
    f_m, f_s = b.measured, b.forces
    scale = float(np.mean(f_m[first]))
    A = force_matrix(noisy, np.arange(noisy.n_contacts), np.flatnonzero(~noisy.rattler))
    G, _ = coulomb_facets(noisy, np.arange(noisy.n_contacts))
    assert np.max(np.abs(A @ f_s)) < 1e-9 * scale and np.max(G @ f_s) < 1e-9 * scale
    assert np.linalg.norm(f_s - f_m) <= np.linalg.norm(f0 - f_m)
    whole = build_system(balanced, 100.0, balanced.packing.box / 2)
    s = Sampler.from_system(whole, "billiard", seed=1, keep_forces=True)
    s.run(steps=500)
    feasible = [f0, 0.5 * f0, 2.0 * f0, *s.networks().reshape(-1, len(f0))[::50]]
    for z in feasible:
        assert np.max(np.abs(A @ z)) < 1e-9 * scale and np.max(G @ z) < 1e-9 * scale
        assert (f_m - f_s) @ (z - f_s) <= 1e-8 * scale**2 * len(f0)


def test_cone_projection_is_the_nearest_point():
    rng = np.random.default_rng(0)
    pts = rng.standard_normal((200, 2)) * 2
    mu = 0.7
    out = np.array([project_cones(p, np.array([0]), np.array([0]), np.array([mu]),
                                  np.array([], dtype=np.int64)) for p in pts])
    assert np.all(np.abs(out[:, 1]) <= mu * out[:, 0] + 1e-12)
    # nearer than any of 2000 points of the cone
    cone = rng.random((2000, 2)) * [4, 1]
    cone[:, 1] = (2 * cone[:, 1] - 1) * mu * cone[:, 0]
    for p, q in zip(pts, out, strict=True):
        assert np.linalg.norm(p - q) <= np.min(np.linalg.norm(cone - p, axis=1)) + 1e-12


def test_only_frictional_packings_are_balanced():
    with pytest.raises(ParameterError, match="Coulomb cones"):
        balance_forces(ContactNetwork(banked_packing(64, 1e-2, 1)))


def test_a_jammed_network_bears_load_everywhere_and_a_one_sided_disk_nowhere(balanced):
    """Every contact of a jammed packing carries force in its own network; a disk pressed
    by two walls on one side (60 degrees apart, mu = 0.5 < tan 60) cannot balance."""
    assert load_bearing(balanced).all()
    a = np.deg2rad(150.0)
    pos = [[2.0, 2.0], [2.0 + np.cos(a), 2.0 + np.sin(a)], [2.0 + np.cos(a), 2.0 - np.sin(a)]]
    p = Packing(pos, [0.5] * 3, [8.0, 8.0], grain_model=FrictionalDisks(),
                contact_forces=ContactForces([0, 0], [1, 2], [1.0, 1.0], [0.0, 0.0], 0.5,
                                             fixed=[1, 2]))
    net = ContactNetwork(p)
    assert not load_bearing(net).any()
    assert np.allclose(balance_forces(net).forces, 0.0, atol=1e-9)


def _triangle(mu: float = 0.5) -> ContactNetwork:
    t = ContactForces([0, 0, 1], [1, 2, 2], [1.0] * 3, [0.0] * 3, mu)
    return ContactNetwork(Packing([[4, 4], [5, 4], [4.5, 4 + 3 ** 0.5 / 2]], [0.5] * 3,
                                  [16, 16], grain_model=FrictionalDisks(), contact_forces=t))


def test_a_balanced_network_needs_no_base_force(balanced):
    b = minimum_base_force(balanced)
    assert b.relative < 1e-9 and len(b.free) == balanced.n_nonrattlers


def test_the_minimum_base_force_is_a_certified_minimum():
    """The LP's network and extra forces balance every grain, lie in the cones and carry the
    measured load; with every extra force held 1 % below the bound, no network balances
    (a feasibility LP of its own)."""
    from scipy.optimize import linprog

    net = _triangle()
    b = minimum_base_force(net)
    A = force_matrix(net, np.arange(3), np.arange(3)).toarray()
    G, _ = coulomb_facets(net, np.arange(3))
    total = A @ b.forces
    total[[0, 1, 3, 4, 6, 7]] += b.base.ravel()
    assert np.abs(total).max() < 1e-9 and (G @ b.forces).max() < 1e-9
    assert np.abs(b.base).max() <= b.bound + 1e-12
    assert b.forces[0::2].sum() == pytest.approx(3.0, abs=1e-9) and b.relative > 1
    cap = 0.99 * b.bound
    n = A.shape[1]
    B = np.zeros((9, 6))
    B[[0, 1, 3, 4, 6, 7], np.arange(6)] = 1.0
    load = np.zeros(n + 6)
    load[[0, 2, 4]] = 1.0
    res = linprog(np.zeros(n + 6), A_ub=np.hstack([G.toarray(), np.zeros((G.shape[0], 6))]),
                  b_ub=np.zeros(G.shape[0]), A_eq=np.vstack([np.hstack([A, B]), load]),
                  b_eq=np.concatenate([np.zeros(9), [3.0]]),
                  bounds=[(None, None)] * n + [(-cap, cap)] * 6, method="highs")
    assert res.status == 2  # infeasible
    # friction does not help here: the extra forces carry no torque, so each disk's torque
    # row leaves its two tangential forces only the counter-rotating gear mode, which adds
    # no net force
    assert minimum_base_force(_triangle(2.0)).bound == pytest.approx(b.bound, rel=1e-9)


@pytest.mark.parametrize("mu", [0.0, 0.3, 0.9])
def test_a_disk_in_a_corner_needs_its_load_less_what_friction_turns(mu):
    """Walls to the left and below, measured load 3: F = 1.5 (1 - mu) exactly (the torque
    row pairs the tangential forces, each at most mu fn = 1.5 mu)."""
    t = ContactForces([0, 0], [1, 2], [1.0, 2.0], [0.0, 0.0], mu, fixed=[1, 2])
    net = ContactNetwork(Packing([[2, 2], [1, 2], [2, 1]], [0.5] * 3, [8, 8],
                                 grain_model=FrictionalDisks(), contact_forces=t))
    b = minimum_base_force(net)
    assert b.bound == pytest.approx(1.5 * (1 - mu), abs=1e-9)
    assert b.relative == pytest.approx(b.bound / 1.5, rel=1e-12)
