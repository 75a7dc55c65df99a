"""Contact detection, rattlers, observables and their symmetries."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigidpts.network import ContactNetwork, find_contacts, find_rattlers
from rigidpts.packing import Packing
from rigidpts.packing.reference import bruteforce_contacts, grain_forces

from .conftest import banked_packing, dense_random_packing


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 60), lx=st.floats(3.0, 9.0),
       ly=st.floats(3.0, 9.0))
def test_contacts_equal_bruteforce_across_images(seed, n, lx, ly):
    rng = np.random.default_rng(seed)
    radii = rng.choice([0.5, 0.7], n)
    p = Packing(rng.uniform(-lx, 2 * lx, (n, 2)) * [1, ly / lx], radii, [lx, ly])
    i, j, shift, vec = find_contacts(p)
    bi, bj, bshift, bvec = bruteforce_contacts(p.positions, p.radii, p.box)
    order = np.lexsort((bj, bi))
    assert np.array_equal(i, bi[order]) and np.array_equal(j, bj[order])
    assert np.array_equal(shift, bshift[order])
    assert np.allclose(vec, bvec[order], atol=1e-12)
    # the image shift reproduces the vector from the stored positions
    assert np.array_equal(p.positions[j] + shift * p.box - p.positions[i], vec)


def test_net_force_matches_reference_forces_without_rattlers():
    p = dense_random_packing(80, 7.5, seed=3)
    net = ContactNetwork.from_packing(p)
    full = grain_forces(p.positions, p.radii, p.box)
    # a grain with no rattler neighbours feels exactly the network forces
    rattler_nbr = np.zeros(p.n, bool)
    i, j, _, _ = find_contacts(p)
    mixed = net.rattler[i] != net.rattler[j]
    rattler_nbr[i[mixed]] = rattler_nbr[j[mixed]] = True
    clean = ~net.rattler & ~rattler_nbr
    assert clean.sum() > 20
    assert np.allclose(net.net_force[clean], full[clean], atol=1e-13)


def test_rattlers_are_removed_recursively():
    # a chain hanging off a triangle: with min_contacts=2 the chain peels from its tip
    i = np.array([0, 0, 1, 2, 3])
    j = np.array([1, 2, 2, 3, 4])
    assert find_rattlers(5, i, j, 2).tolist() == [False, False, False, True, True]
    net = ContactNetwork.from_packing(dense_random_packing(80, 7.5, seed=5))
    deg = net.degree
    assert np.all(deg[~net.rattler] >= 3) and np.all(deg[net.rattler] == 0)


def _observables(net: ContactNetwork):
    return (net.n_contacts, round(net.pressure, 12), round(net.z, 12), net.rattler.sum())


def test_translation_rotation_relabelling_invariance():
    p = dense_random_packing(70, 7.0, seed=9)
    base = ContactNetwork.from_packing(p)
    moved = ContactNetwork.from_packing(p.with_positions(p.positions + [2.3, -5.1]))
    assert _observables(moved) == _observables(base)
    L = p.box[0]
    rot = np.column_stack([L - p.positions[:, 1], p.positions[:, 0]])  # 90 degrees
    rotated = ContactNetwork.from_packing(p.with_positions(rot))
    assert _observables(rotated) == _observables(base)
    assert np.allclose(rotated.stress, base.stress[::-1, ::-1] * [[1, -1], [-1, 1]], atol=1e-13)
    perm = np.random.default_rng(0).permutation(p.n)
    relabelled = ContactNetwork.from_packing(Packing(p.positions[perm], p.radii[perm], p.box))
    assert _observables(relabelled) == _observables(base)
    assert np.array_equal(relabelled.rattler, base.rattler[perm])


def test_pressure_is_minus_energy_derivative_under_affine_scaling():
    """P = tr(sigma)/2 of the network equals -dU/dV under affine scaling (central finite
    difference of the reference energy). On a jammed packing the rattlers carry no force, so
    the network's pressure is the whole system's."""
    from rigidpts.packing.reference import energy

    for p in (banked_packing(64, 0.05, seed=3), banked_packing(64, 0.002, seed=4)):
        net = ContactNetwork.from_packing(p)

        def U(scale, p=p):
            return energy(p.positions * scale, p.radii, p.box * scale)

        h = 1e-7  # well below the overlaps (~1e-3): the central difference error is O(h^2)
        dUdV = (U(1 + h) - U(1 - h)) / (p.volume * ((1 + h) ** 2 - (1 - h) ** 2))
        assert np.isclose(-dUdV, net.pressure, rtol=1e-6), (-dUdV, net.pressure)
        assert np.isclose(net.pressure, np.trace(net.stress) / 2)


def test_networkx_export_carries_forces_and_geometry():
    net = ContactNetwork.from_packing(dense_random_packing(60, 7.0, seed=4))
    g = net.to_networkx()
    assert g.number_of_nodes() == net.n_nonrattlers
    assert g.number_of_edges() == net.n_contacts
    c = 5
    e = g.edges[int(net.i[c]), int(net.j[c])]
    assert e["force"] == net.force[c] and e["index"] == c
    assert set(g.nodes) == set(np.flatnonzero(~net.rattler).tolist())
    assert nx.number_connected_components(g) == nx.number_connected_components(
        nx.Graph(list(zip(net.i.tolist(), net.j.tolist(), strict=True))))


def test_isostatic_count_and_z_iso():
    net = ContactNetwork.from_packing(dense_random_packing(60, 7.0, seed=4))
    Np = net.n_nonrattlers
    assert net.n_contacts_isostatic == 2 * Np - 1
    assert np.isclose(net.z_iso, 4 - 2 / Np)


def test_network_from_the_packing_alone_equals_from_packing():
    p = dense_random_packing(50, 6.0, seed=4)
    a, b = ContactNetwork(p), ContactNetwork.from_packing(p)
    for name in ("i", "j", "shift", "vector", "rattler"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert a.n_all_contacts == b.n_all_contacts
    with pytest.raises(TypeError, match="packing alone"):
        ContactNetwork(p, a.i)
    with pytest.raises(TypeError, match="needs a Packing"):
        ContactNetwork(p.positions)


def test_reprs_are_short_summaries(random_network):
    from rigidpts.analysis import RegionAnalysis
    from rigidpts.nullity import sweep_nullity

    net = random_network
    text = repr(net)
    assert text.startswith("ContactNetwork(N=80, dim=2,") and len(text) < 120
    assert f"contacts={net.n_contacts}" in text
    sweep = sweep_nullity(net, [2.0, 4.0, 7.5])
    assert f"R0={sweep.R0:.6g}" in repr(sweep) and "array" not in repr(sweep)
    a = RegionAnalysis(net, 4.0, (3.0, 3.0))
    assert "not computed yet" in repr(a)
    a.nullity  # noqa: B018
    assert f"dn={a.nullity}" in repr(a) and len(repr(a)) < 200
