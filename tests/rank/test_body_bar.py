"""The (3,3) pebble game of plane body-bar frameworks against two independent references: the
matroid greedy with every body subset counted, and the rank of random body-bar columns over
``F_p`` with the same combinatorics (frictional disk regions)."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.network import ContactNetwork
from rigidpts.rank.body_bar import body_bar_game, body_bar_rank_bruteforce
from rigidpts.rank.generic import generic_rank
from rigidpts.system import build_system
from tests.conftest import banked_packing
from tests.grains.frictional_cases import jammed_frictional


@pytest.mark.parametrize("seed", range(40))
def test_game_matches_the_bruteforce_count(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    m = int(rng.integers(1, 3 * n + 2))
    u = rng.integers(0, n, m)
    v = (u + rng.integers(1, n, m)) % n  # no self-loops; parallel bars allowed
    assert body_bar_game(n, u, v).generic_rank == body_bar_rank_bruteforce(n, u, v)


def test_counts_by_hand():
    # a chain of 3 bodies, 3 bars per link: rigid, 6 = 3 * 3 - 3
    r = body_bar_game(3, [0, 0, 0, 1, 1, 1], [1, 1, 1, 2, 2, 2])
    assert r.generic_rank == 6 and r.dof == 3
    # a 4-cycle of pins (2 bars per contact): 8 bars, independent, one floppy mode
    u, v = [0, 0, 1, 1, 2, 2, 3, 3], [1, 1, 2, 2, 3, 3, 0, 0]
    r = body_bar_game(4, u, v)
    assert r.generic_rank == 8 and r.dof - 3 == 1 and r.n_redundant == 0
    with pytest.raises(ValueError, match="self-loop"):
        body_bar_game(2, [0], [0])


def test_pebble_game_is_the_random_body_bar_rank_on_frictional_regions():
    """Non-wrapping regions of a jammed frictional packing: the (3,3) game and the rank of
    random F_p pins with the same combinatorics agree."""
    p = jammed_frictional(banked_packing(64, 1e-2, 1), seed=1, n_sliding=8)
    net = ContactNetwork(p)
    checked = 0
    for R in (2.5, 3.5, 4.5, 5.5, 6.5):
        for center in ((2.0, 2.0), tuple(p.box / 2), (6.0, 3.0)):
            s = build_system(net, R, center)
            if s.wraps:
                continue
            pebble = generic_rank(net, s.contacts, s.grains, wraps=False)
            randomized = generic_rank(net, s.contacts, s.grains, wraps=True, seed=int(R))
            assert pebble == randomized, (R, center)
            checked += 1
    assert checked >= 10


def _bruteforce_clusters(n, u, v) -> list[set[int]]:
    """Bodies x, y are mutually rigid iff three more bars between them add no rank."""
    base = body_bar_rank_bruteforce(n, u, v)
    rigid = {(x, y) for x in range(n) for y in range(x + 1, n)
             if body_bar_rank_bruteforce(n, [*u, x, x, x], [*v, y, y, y]) == base}
    clusters: list[set[int]] = []
    for x in range(n):
        for c in clusters:
            if all((min(x, y), max(x, y)) in rigid for y in c):
                c.add(x)
                break
        else:
            clusters.append({x})
    return clusters


@pytest.mark.parametrize("seed", range(30))
def test_rigid_clusters_match_the_bruteforce_relation(seed):
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(2, 6))
    m = int(rng.integers(1, 3 * n + 1))
    u = rng.integers(0, n, m)
    v = (u + rng.integers(1, n, m)) % n
    r = body_bar_game(n, u, v, components=True)
    got = sorted(sorted(np.flatnonzero(r.body_clusters == k).tolist())
                 for k in range(r.n_clusters))
    want = sorted(sorted(c) for c in _bruteforce_clusters(n, u.tolist(), v.tolist()))
    assert got == want
    for e in range(m):  # a bar is in a cluster iff its two bodies are
        same = r.body_clusters[u[e]] == r.body_clusters[v[e]]
        assert (r.rigid_components[e] >= 0) == same
