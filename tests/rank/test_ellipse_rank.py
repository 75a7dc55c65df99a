"""Rank methods on ellipse regions: exact rigid rotations, methods agree, the rectangular
crystal counted by hand, and circles (aspect ratio 1) giving the disk nullities exactly."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.data import as_ellipses, ellipse_crystal, overlapping_ellipse_packing
from rigidpts.network import ContactNetwork
from rigidpts.nullity import nullity, sweep_nullity
from rigidpts.rank.exact import integer_matrix
from rigidpts.rank.integer import _ints
from rigidpts.system import build_system
from tests.conftest import banked_packing, dense_random_packing

METHODS = ("numeric", "exact", "auto")


@pytest.fixture(scope="module")
def ellipse_network() -> ContactNetwork:
    return ContactNetwork(overlapping_ellipse_packing(90, 8.0, seed=3, aspect=1.6))


def test_rigid_motions_are_exact_left_null_vectors(ellipse_network):
    """Translations and the rotation of a non-wrapping region annihilate its integer matrix
    exactly (one anchor per contact), so the exact rank is not spoiled by round-off."""
    net = ellipse_network

    for size in (3.0, 4.0, 5.0):
        system = build_system(net, size, (4.0, 4.0), check=False)
        assert not system.wraps
        rows, cols, vals, shape = integer_matrix(net, system.contacts, system.grains)
        M = np.zeros(shape, dtype=object)
        M[rows, cols] = vals
        # integer positions at the scale of the columns: X = 2^K x (unwrapped by minimum
        # image about the centre, as the region sees them)
        g = system.grains
        pts = net.packing.positions[g]
        box = net.packing.box
        pts = pts - box * np.round((pts - 4.0) / box)
        K = max(_ints(np.concatenate([net.packing.positions.ravel(), box,
                                      net.ellipse_geometry.point.ravel()]))[1], 0)
        P, _ = _ints(pts, K)
        for motion in ("x", "y", "rotation"):
            u = np.zeros(shape[0], dtype=object)
            for k in range(len(g)):
                if motion == "x":
                    u[3 * k] = 1
                elif motion == "y":
                    u[3 * k + 1] = 1
                else:
                    u[3 * k], u[3 * k + 1], u[3 * k + 2] = -P[k, 1], P[k, 0], 1
            assert not np.any(u @ M), (size, motion)


@pytest.mark.parametrize("size", [2.5, 3.5, 4.5, 6.0, 100.0])
def test_methods_agree_on_ellipse_regions(ellipse_network, size):
    system = build_system(ellipse_network, size, (4.0, 4.0), check=False)
    values = {m: nullity(system, m).nullity for m in METHODS}
    assert len(set(values.values())) == 1, values
    assert nullity(system, "generic").nullity <= values["exact"]  # special positions only add


def test_sweeps_agree_and_events_give_the_grid_nullities(ellipse_network):
    sizes = np.arange(1.0, 8.5, 0.5)
    ref = sweep_nullity(ellipse_network, sizes, (4.0, 4.0), "exact")
    auto = sweep_nullity(ellipse_network, sizes, (4.0, 4.0), "auto")
    assert [r.nullity for r in ref.records] == [r.nullity for r in auto.records]
    assert [r.nominal_nullity for r in ref.records] == [r.nominal_nullity for r in auto.records]


@pytest.mark.parametrize("nx,ny,aspect", [(4, 6, 2.0), (3, 5, 1.5), (5, 7, 2.0), (4, 5, 1.25)])
def test_rectangular_crystal_nullity_by_hand(nx, ny, aspect):
    net = ContactNetwork(ellipse_crystal(nx, ny, aspect))
    assert net.n_contacts == 2 * nx * ny and not net.rattler.any()
    system = build_system(net, 1e3, (1.0, 1.0))
    assert system.nominal_nullity == 2 * nx * ny - 3 * nx * ny - 3
    for m in METHODS:
        assert nullity(system, m).nullity == nx + ny - 2, m


def test_circles_reproduce_disk_nullities_exactly():
    disks = dense_random_packing(80, 7.5, seed=9)
    d, e = ContactNetwork(disks), ContactNetwork(as_ellipses(disks))
    for size in (2.0, 3.0, 4.5, 6.0, 100.0):
        for m in METHODS:
            rd = nullity(build_system(d, size, (3.7, 3.7), check=False), m)
            re = nullity(build_system(e, size, (3.7, 3.7), check=False), m)
            assert rd.nullity == re.nullity, (size, m)
            assert re.nominal_nullity == rd.nominal_nullity - rd.n_grains


def test_turning_an_ellipse_changes_its_torque_row_rank():
    """One grain of the crystal, its three rows over its four contacts: rank 2 when the
    normals pass through the centre, 3 once the ellipse is turned (overlapping random
    packing: generic contact points)."""
    net = ContactNetwork(ellipse_crystal(4, 6, 2.0))
    at_i, at_j = net.row_entries()
    for g in range(net.packing.n):
        block = [at_i[c] if net.i[c] == g else at_j[c] for c in range(net.n_contacts)
                 if g in (net.i[c], net.j[c])]
        assert len(block) == 4 and np.linalg.matrix_rank(np.array(block).T) == 2
    rand = ContactNetwork(overlapping_ellipse_packing(60, 7.0, seed=2, aspect=2.0))
    at_i, at_j = rand.row_entries()
    full = 0
    for g in range(rand.packing.n):
        block = [at_i[c] if rand.i[c] == g else at_j[c] for c in range(rand.n_contacts)
                 if g in (rand.i[c], rand.j[c])]
        if len(block) >= 3:
            full += np.linalg.matrix_rank(np.array(block).T) == 3
    assert full > 0


@pytest.fixture(scope="module")
def jammed_ellipses():
    from rigidpts.generate import generate_trajectory

    traj = generate_trajectory(48, [0.001, 0.1], 2, ellipse_aspect=1.5)
    return [ContactNetwork(p) for p in traj.packings]


def test_equilibrium_self_stress_of_a_region_with_no_boundary(jammed_ellipses):
    """Every contact variable, no stress rows: f0 is a null vector (the free force scale).
    The packing is hypostatic, so rounding the geometry loses it; the exact methods count
    it, and agree with the float SVD, whose last singular vector is f0."""
    from rigidpts.analysis import RegionAnalysis
    from rigidpts.errors import RegionError
    from rigidpts.rank.integer import keeps_equilibrium_stress

    for net in jammed_ellipses:
        assert keeps_equilibrium_stress(net) and net.z <= 6
        L = float(net.packing.box.max())
        system = build_system(net, L - 1e-9, net.packing.box / 2)
        assert system.n_contacts == net.n_contacts and not system.b.any()
        values = {m: nullity(system, m).nullity for m in METHODS}
        assert len(set(values.values())) == 1 and values["exact"] >= 1, values
        _, sv, vt = np.linalg.svd(system.A.toarray())
        if values["exact"] == 1:  # hypostatic: the force scale is the only null vector
            null = vt[-1] * np.sign(vt[-1].sum())
            np.testing.assert_allclose(null, system.f0 / np.linalg.norm(system.f0), atol=1e-8)
        assert np.abs(system.A @ system.f0).max() < 1e-9 * system.f0.mean()
        with pytest.raises(RegionError, match="equilibrium self-stress"):
            RegionAnalysis(net, L - 1e-9, net.packing.box / 2).region  # noqa: B018
        # a smaller region has a boundary: no correction, the methods still agree
        small = build_system(net, 0.6 * L, net.packing.box / 2)
        assert len({nullity(small, m).nullity for m in METHODS}) == 1


def test_no_equilibrium_correction_without_equilibrium_or_for_disks():
    from rigidpts.rank.integer import keeps_equilibrium_stress

    assert not keeps_equilibrium_stress(
        ContactNetwork(overlapping_ellipse_packing(60, 7.0, seed=1)))
    assert not keeps_equilibrium_stress(ContactNetwork(banked_packing(40, 0.01, seed=1)))
