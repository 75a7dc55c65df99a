"""Rigid clusters of frictional networks: a partition of the non-rattlers whose clusters are
rigid by an independent rank (random body-bar columns over F_p), and the counts."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.analysis import rigid_clusters
from rigidpts.errors import InvalidPackingError
from rigidpts.network import ContactNetwork
from rigidpts.rank.exact import rank_mod_p
from tests.conftest import banked_packing
from tests.grains.frictional_cases import jammed_frictional, square_piece


@pytest.fixture(scope="module")
def network() -> ContactNetwork:
    return ContactNetwork(jammed_frictional(banked_packing(64, 1e-2, 1), seed=5,
                                            n_sliding=100))


def test_clusters_partition_the_non_rattlers(network):
    r = rigid_clusters(network)
    assert r.sizes.sum() == r.n_bodies == network.n_nonrattlers
    assert np.all(r.grain_cluster[network.rattler] == -1)
    assert np.all(np.diff(r.sizes) <= 0)
    assert r.n_bars == network.n_unknowns
    assert r.floppy_modes == 3 * r.n_bodies - r.generic_rank - 3
    assert r.redundant_bars == r.n_bars - r.generic_rank
    inside = r.contact_cluster >= 0
    assert np.array_equal(r.grain_cluster[network.i[inside]], r.contact_cluster[inside])


def _random_bar_rank(n_bodies, u, v, seed=0) -> int:
    """Rank over F_p of bars on random lines (force F at point w): an independent generic
    rank of the body-bar framework."""
    rng = np.random.default_rng(seed)
    rows, cols, vals = [], [], []
    for e, (a, b) in enumerate(zip(u.tolist(), v.tolist(), strict=True)):
        F = [int(x) for x in rng.integers(0, 2**40, 2)]
        w = [int(x) for x in rng.integers(0, 2**40, 2)]
        torque = w[0] * F[1] - w[1] * F[0]
        for body, sign in ((a, -1), (b, 1)):
            for k, value in enumerate((F[0], F[1], torque)):
                rows.append(3 * body + k)
                cols.append(e)
                vals.append(sign * value)
    return rank_mod_p(rows, cols, vals, (3 * n_bodies, len(u)), (1 << 61) - 1)


@pytest.mark.parametrize("n_sliding", [70, 80])
def test_two_grains_share_a_cluster_iff_three_more_bars_add_no_rank(n_sliding):
    """Against random F_p bars: the game's rank, and for the two grains of every contact,
    mutual rigidity (three bars between them leave the rank unchanged)."""
    net = ContactNetwork(jammed_frictional(banked_packing(64, 1e-2, 1), seed=5,
                                           n_sliding=n_sliding))
    r = rigid_clusters(net)
    bodies = np.flatnonzero(~net.rattler)
    row = np.full(net.packing.n, -1)
    row[bodies] = np.arange(len(bodies))
    u = np.repeat(row[net.i], net.unknown_counts)
    v = np.repeat(row[net.j], net.unknown_counts)
    base = _random_bar_rank(len(bodies), u, v)
    assert base == r.generic_rank
    for c in range(0, net.n_contacts, 3):
        a, b = row[net.i[c]], row[net.j[c]]
        more = _random_bar_rank(len(bodies), np.r_[u, [a] * 3], np.r_[v, [b] * 3])
        assert (more == base) == (r.grain_cluster[net.i[c]] == r.grain_cluster[net.j[c]])


def test_sliding_makes_clusters_smaller():
    """The 3x3 piece: one cluster of 9 when every contact sticks, 9 of 1 when all slide."""
    assert rigid_clusters(ContactNetwork(square_piece(3))).sizes.tolist() == [9]
    every = ContactNetwork(square_piece(3, sliding=[True] * 12))
    assert rigid_clusters(every).sizes.tolist() == [1] * 9


def test_only_frictional_networks():
    with pytest.raises(InvalidPackingError, match="frictional disks"):
        rigid_clusters(ContactNetwork(banked_packing(64, 1e-2, 1)))
