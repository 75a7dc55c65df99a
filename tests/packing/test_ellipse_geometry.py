"""Perram-Wertheim contact geometry and the ellipse contact network: exact disk limits,
brute-force maxima, contact points on both scaled ellipses, and forces and torques against
finite differences of the energy."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.data import as_ellipses, overlapping_ellipse_packing
from rigidpts.grains import Ellipses
from rigidpts.network import ContactNetwork
from rigidpts.packing.ellipse import EllipseContacts, contact_function, shape_matrices
from rigidpts.system import build_system
from tests.conftest import dense_random_packing


def _random_pairs(n: int, seed: int):
    rng = np.random.default_rng(seed)
    a = rng.uniform(0.5, 1.5, (n, 2))
    b = a / rng.uniform(1.0, 3.0, (n, 2))
    t = rng.uniform(-4, 4, (n, 2))
    mi = shape_matrices(a[:, 0], b[:, 0], t[:, 0])
    mj = shape_matrices(a[:, 1], b[:, 1], t[:, 1])
    return mi, mj, rng.normal(size=(n, 2)) * 1.5


def test_disks_give_the_disk_contact_function():
    rng = np.random.default_rng(3)
    ri, rj = rng.uniform(0.3, 1.0, 50), rng.uniform(0.3, 1.0, 50)
    r = rng.normal(size=(50, 2))
    F, lam, _ = contact_function(shape_matrices(ri, ri, rng.uniform(0, 3, 50)),
                                 shape_matrices(rj, rj, rng.uniform(0, 3, 50)), r)
    dist = np.hypot(r[:, 0], r[:, 1])
    np.testing.assert_allclose(F, (dist / (ri + rj)) ** 2, rtol=1e-13)
    np.testing.assert_allclose(lam, ri / (ri + rj), rtol=1e-12)


def test_newton_finds_the_maximum_over_lambda():
    mi, mj, r = _random_pairs(40, 1)
    F, lam, _ = contact_function(mi, mj, r)
    grid = np.linspace(1e-9, 1 - 1e-9, 200001)
    for k in range(len(r)):
        c = (1 - grid)[:, None, None] * mi[k] + grid[:, None, None] * mj[k]
        u = np.linalg.solve(c, np.broadcast_to(r[k], (len(grid), 2))[..., None])[..., 0]
        brute = grid * (1 - grid) * (u @ r[k])
        assert brute.max() <= F[k] * (1 + 1e-14)  # nothing on the grid beats Newton
        assert F[k] - brute.max() <= 1e-8 * F[k]
        assert abs(grid[brute.argmax()] - lam[k]) < 1e-3


def test_contact_point_lies_on_both_scaled_ellipses_with_the_common_normal():
    mi, mj, r = _random_pairs(500, 2)
    g = EllipseContacts.compute(mi, mj, r)
    p, q = g.point, g.point - r  # relative to x_i and to x_j
    on_i = np.einsum("ni,nij,nj->n", p, np.linalg.inv(mi), p) / g.F
    on_j = np.einsum("ni,nij,nj->n", q, np.linalg.inv(mj), q) / g.F
    np.testing.assert_allclose(on_i, 1.0, atol=1e-12)
    np.testing.assert_allclose(on_j, 1.0, atol=1e-12)
    # outward normal of ellipse i at p is M_i^-1 p; of ellipse j at p it is M_j^-1 q
    ni = np.einsum("nij,nj->ni", np.linalg.inv(mi), p)
    nj = -np.einsum("nij,nj->ni", np.linalg.inv(mj), q)
    for v in (ni, nj):
        v = v / np.hypot(v[:, 0], v[:, 1])[:, None]
        np.testing.assert_allclose(v, g.normal, atol=1e-10)
    np.testing.assert_allclose(np.hypot(*g.normal.T), 1.0, atol=1e-15)


def _energy(packing) -> float:
    net = ContactNetwork(packing)
    return float(0.5 * packing.k * np.sum((1.0 - np.sqrt(net.ellipse_geometry.F)) ** 2))


def test_forces_and_torques_are_minus_the_energy_gradient():
    p = overlapping_ellipse_packing(30, 6.0, seed=4, aspect=1.7)
    net = ContactNetwork(p)
    assert net.n_contacts > 20
    # the energy of the network's contacts; its grains' generalised forces
    grains = np.unique(np.concatenate([net.i, net.j]))[:8]
    h = 1e-6
    for g in grains:
        for dof in range(3):
            def shifted(s, g=g, dof=dof):
                pos, ang = p.positions.copy(), p.angles.copy()
                if dof < 2:
                    pos[g, dof] += s
                else:
                    ang[g] += s
                return p.with_state(pos, ang)
            fd = -(_energy(shifted(h)) - _energy(shifted(-h))) / (2 * h)
            model = net.net_force[g, dof] if dof < 2 else net.net_torque[g]
            assert model == pytest.approx(fd, rel=1e-6, abs=1e-9), (g, dof)


def test_aspect_one_is_the_disk_network_bit_for_bit():
    disks = dense_random_packing(70, 7.0, seed=5)
    d, e = ContactNetwork(disks), ContactNetwork(as_ellipses(disks))
    assert np.array_equal(d.i, e.i) and np.array_equal(d.j, e.j)
    assert np.array_equal(d.force, e.force) and np.array_equal(d.normal, e.normal)
    assert np.array_equal(d.stress, e.stress) and not np.any(e.lever_arms)
    assert np.array_equal(d.rattler, e.rattler) and d.residual == e.residual
    for size in (3.0, 5.0, 100.0):
        sd = build_system(d, size, (3.0, 3.0), check=False)
        se = build_system(e, size, (3.0, 3.0), check=False)
        rows = np.arange(se.A.shape[0])
        force_rows = (rows >= 3 * se.n_grains) | (rows % 3 < 2)
        assert np.array_equal(se.A.toarray()[force_rows], sd.A.toarray())
        assert not se.A.toarray()[~force_rows].any() and not se.b[~force_rows].any()
        assert np.array_equal(se.b[force_rows], sd.b)
        assert se.nominal_nullity == sd.nominal_nullity - se.n_grains


def test_torque_rows_are_the_lever_arms_of_the_contact_point():
    p = overlapping_ellipse_packing(40, 6.0, seed=6, aspect=2.0)
    net = ContactNetwork(p)
    g = net.ellipse_geometry
    li, lj = g.lever_arms(net.vector)
    rnd = Ellipses.round_ends(net)  # per contact: is end i, end j a circle
    np.testing.assert_allclose(net.lever_arms[:, 0], np.where(rnd[:, 0], 0, li), atol=1e-14)
    np.testing.assert_allclose(net.lever_arms[:, 1], np.where(rnd[:, 1], 0, lj), atol=1e-14)
    # Newton's third law for torques: tau_i + tau_j + r x F_j = 0 for every contact
    fn = net.force[:, None] * net.normal
    tau_i, tau_j = -net.force * net.lever_arms[:, 0], net.force * net.lever_arms[:, 1]
    moment = net.vector[:, 0] * fn[:, 1] - net.vector[:, 1] * fn[:, 0]
    np.testing.assert_allclose(tau_i + tau_j + moment, 0.0, atol=1e-14)


@pytest.mark.parametrize("t", [0.0, 0.3, 1.0, 2.2, 4.0])
def test_single_ellipse_touched_at_a_known_point(t):
    """A disk touching the ellipse (a, b) = (1, 0.4) at its boundary point
    P = (a cos t, b sin t) along the outward normal: the contact point is P, the normal is
    the ellipse's normal there, and the lever arm is P x n (a/b - b/a terms), analytically."""
    a, b, rho = 1.0, 0.4, 0.3
    P = np.array([a * np.cos(t), b * np.sin(t)])
    nrm = np.array([np.cos(t) / a, np.sin(t) / b])
    nrm /= np.hypot(*nrm)
    for gap in (1e-3, 1e-6, 1e-9):  # overlap -> 0: the scaled contact tends to P
        centre = P + (rho * (1 - gap)) * nrm
        mi = shape_matrices([a], [b], [0.0])
        mj = shape_matrices([rho], [rho], [0.0])
        g = EllipseContacts.compute(mi, mj, centre[None, :])
        assert g.F[0] < 1
        tol = 10 * gap
        np.testing.assert_allclose(g.point[0], P, atol=tol)
        np.testing.assert_allclose(g.normal[0], nrm, atol=tol)
        lever_i, lever_j = g.lever_arms(centre[None, :])
        analytic = np.cos(t) * np.sin(t) * (a / b - b / a) / np.hypot(np.cos(t) / a,
                                                                      np.sin(t) / b)
        assert lever_i[0] == pytest.approx(P[0] * nrm[1] - P[1] * nrm[0], abs=tol)
        assert lever_i[0] == pytest.approx(analytic, abs=tol)
        assert abs(lever_j[0]) < tol  # the disk's normal passes through its centre


def _kernel_network(p):
    """Contacts, rattlers, forces, normals, lever arms and residual of an ellipse packing
    from the generator's numba pair kernel alone (:mod:`rigidpts.grains._ellipse_kernels`,
    pairs from the generator's cell list), for comparison with ContactNetwork."""
    from types import SimpleNamespace

    from rigidpts.generate._fire_kernels import _neighbor_list, box_tuple
    from rigidpts.generate.ellipse import axes, coordinates
    from rigidpts.grains._ellipse_kernels import _pair, _shapes, fire_forces
    from rigidpts.network import find_rattlers

    q, (major, minor), box = coordinates(p), axes(p), box_tuple(p.box)
    pi, pj, po = _neighbor_list(q, major, box, 0.0)
    shp = _shapes(q[:, 2].copy(), major, minor)
    rows = np.array([_pair(q, shp, major, p.k, pi[c], pj[c], po[c, 0], po[c, 1], -1.0)
                     for c in range(len(pi))]).reshape(-1, 9)
    hit = rows[:, 0] < 1.0
    rattler = find_rattlers(p.n, pi[hit], pj[hit], 3)
    keep = hit & ~rattler[pi] & ~rattler[pj]
    order = np.lexsort((pj[keep], pi[keep]))
    i, j, off, rows = pi[keep][order], pj[keep][order], po[keep][order], rows[keep][order]
    nrm, pt, r = rows[:, 2:4], rows[:, 4:6], rows[:, 6:8]
    arm_i = pt[:, 0] * nrm[:, 1] - pt[:, 1] * nrm[:, 0]
    arm_j = (pt[:, 0] - r[:, 0]) * nrm[:, 1] - (pt[:, 1] - r[:, 1]) * nrm[:, 0]
    gen = np.zeros_like(q)  # the kernel's generalised forces over the network contacts
    fire_forces(q, (major, minor), box, p.k, i, j, np.ascontiguousarray(off), gen,
                -np.ones(len(i)), np.empty((0, *q.shape)))
    norm = np.sqrt(np.sum(gen[:, :2] ** 2, axis=1) + (gen[:, 2] / major) ** 2)
    residual = float(np.max(norm[~rattler]) / np.mean(rows[:, 1]))
    return SimpleNamespace(i=i, j=j, rattler=rattler, force=rows[:, 1], normal=nrm,
                           arm_i=arm_i, arm_j=arm_j, residual=residual)


def test_generator_kernel_and_contact_network_agree():
    """The numba kernel of the generator and the NumPy reference of ContactNetwork are two
    implementations of the same contacts, forces, normals and lever arms."""
    from rigidpts.generate import minimize
    from rigidpts.generate.starts import random_packing

    p = minimize(random_packing(48, 0.93, seed=7, ellipse_aspect=1.7)).packing
    fast, ref = _kernel_network(p), ContactNetwork(p)
    assert np.array_equal(fast.i, ref.i) and np.array_equal(fast.j, ref.j)
    assert np.array_equal(fast.rattler, ref.rattler)
    np.testing.assert_allclose(fast.force, ref.force, rtol=1e-10)
    np.testing.assert_allclose(fast.normal, ref.normal, atol=1e-12)
    np.testing.assert_allclose(fast.arm_i, ref.lever_arms[:, 0], atol=1e-12)
    np.testing.assert_allclose(fast.arm_j, ref.lever_arms[:, 1], atol=1e-12)
    assert abs(fast.residual - ref.residual) < 1e-11 and ref.residual < 1e-10
