"""The (2,3) pebble game and the randomized generic rank against brute-force references."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigidpts.rank.generic import (
    generic_rank_float,
    generic_rank_randomized,
    laman_rank_bruteforce,
)
from rigidpts.rank.pebble import PebbleResult, generic_rank_pebble, pebble_game

BOX = [10.0, 10.0]


def bars(pairs):
    arr = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    return arr[:, 0], arr[:, 1]


def float_rank(n, u, v, seed=0):
    """Numeric rank of the rigidity matrix at random real positions (same for a given seed)."""
    u, v = np.asarray(u, np.int64), np.asarray(v, np.int64)
    return generic_rank_float(u, v, np.zeros((len(u), 2), np.int64), n, BOX, seed=seed)


def complete(n):
    return bars(list(itertools.combinations(range(n), 2)))


def henneberg(n, rng):
    """A random Laman graph by Henneberg moves: I adds a joint on 2 bars; II splits a bar."""
    edges = [(0, 1)]
    for x in range(2, n):
        if x >= 3 and rng.random() < 0.5:
            a, b = edges.pop(rng.integers(len(edges)))
            c = rng.choice([y for y in range(x) if y not in (a, b)])
            edges += [(a, x), (b, x), (int(c), x)]
        else:
            a, b = rng.choice(x, 2, replace=False)
            edges += [(int(a), x), (int(b), x)]
    return bars(edges)


# -- known graphs -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "n", "pairs", "rank", "n_redundant"),
    [
        ("triangle", 3, [(0, 1), (1, 2), (2, 0)], 3, 0),
        ("K4 = square with both diagonals", 4,
         [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (1, 3)], 5, 6),
        ("two triangles sharing a joint", 5,
         [(0, 1), (1, 2), (2, 0), (2, 3), (3, 4), (4, 2)], 6, 0),
        ("double bar", 2, [(0, 1), (1, 0)], 1, 2),
        ("square", 4, [(0, 1), (1, 2), (2, 3), (3, 0)], 4, 0),
        ("triangle with a double bar", 3, [(0, 1), (1, 2), (2, 0), (0, 1)], 3, 2),
    ],
)
def test_known_graphs(name, n, pairs, rank, n_redundant):
    u, v = bars(pairs)
    r = pebble_game(n, u, v)
    assert isinstance(r, PebbleResult)
    assert r.generic_rank == rank == generic_rank_pebble(n, u, v)
    assert r.n_redundant == n_redundant
    assert int(r.independent.sum()) == rank and r.dof == 2 * n - rank


def test_k4_and_double_bar_details():
    r = pebble_game(2, [0, 0], [1, 1])
    assert r.independent.tolist() == [True, False] and r.rigid_components.tolist() == [0, 0]
    u, v = bars([(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (1, 3)])
    r = pebble_game(4, u, v)
    assert r.independent.tolist() == [True] * 5 + [False]
    assert r.redundant.all() and r.n_rigid_components == 1


@pytest.mark.parametrize("n", range(2, 9))
def test_complete_graph(n):
    u, v = complete(n)
    r = pebble_game(n, u, v)
    assert r.generic_rank == 2 * n - 3
    assert r.n_redundant == (len(u) if n >= 4 else 0)
    assert r.n_rigid_components == 1


@pytest.mark.parametrize("seed", range(6))
def test_henneberg_laman_graphs(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 40))
    u, v = henneberg(n, rng)
    perm = rng.permutation(len(u))
    r = pebble_game(n, u[perm], v[perm])
    assert len(u) == 2 * n - 3
    assert r.generic_rank == 2 * n - 3 and r.independent.all()
    assert r.n_redundant == 0 and r.n_rigid_components == 1


def test_disconnected_ranks_add():
    u1, v1 = complete(5)
    u2, v2 = henneberg(7, np.random.default_rng(3))
    u = np.concatenate([u1, u2 + 5, [12, 13]])
    v = np.concatenate([v1, v2 + 5, [13, 14]])
    r = pebble_game(15, u, v)
    assert r.generic_rank == 7 + 11 + 2
    assert r.redundant.tolist() == [True] * 10 + [False] * 13
    assert r.n_rigid_components == 4  # K5, the Laman graph, two pendant bars


def test_empty_and_isolated():
    r = pebble_game(4, [], [])
    assert r.generic_rank == 0 and r.n_bars == 0 and r.n_rigid_components == 0
    assert pebble_game(0, np.zeros(0, int), np.zeros(0, int)).dof == 0
    assert pebble_game(5, [3], [4], components=False).rigid_components is None


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((3, [0, 1], [1, 1]), "self-loop"),
        ((3, [0, 1], [1, 3]), "endpoints"),
        ((3, [0, 1], [1]), "length"),
        ((3, [0.0, 1.0], [1.0, 2.0]), "integer"),
        ((-1, [], []), "n_joints"),
    ],
)
def test_invalid_input(args, match):
    with pytest.raises(ValueError, match=match):
        pebble_game(*args)
    with pytest.raises(ValueError, match=match):
        generic_rank_pebble(*args)


def test_result_arrays_read_only():
    r = pebble_game(3, [0, 1, 2], [1, 2, 0])
    with pytest.raises(ValueError):
        r.redundant[0] = True


# -- random graphs against brute force ------------------------------------------------------


@st.composite
def small_graphs(draw, max_n=8, max_m=16):
    n = draw(st.integers(2, max_n))
    pair = st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)).filter(lambda p: p[0] != p[1])
    pairs = draw(st.lists(pair, max_size=max_m))
    u, v = bars(pairs) if pairs else (np.zeros(0, np.int64), np.zeros(0, np.int64))
    return n, u, v


@settings(max_examples=60, deadline=None)
@given(small_graphs())
def test_rank_matches_references(graph):
    n, u, v = graph
    rank = generic_rank_pebble(n, u, v)
    assert rank == float_rank(n, u, v)
    shift = np.zeros((len(u), 2), np.int64)
    assert rank == generic_rank_randomized(u, v, shift, n, BOX, seed=1)
    assert rank == generic_rank_randomized(u, v, shift, n, BOX, seed=2, prime=2**31 - 1)
    if n <= 6:
        assert rank == laman_rank_bruteforce(n, u, v)


@settings(max_examples=60, deadline=None)
@given(small_graphs())
def test_independent_and_redundant_masks(graph):
    n, u, v = graph
    r = pebble_game(n, u, v)
    m = len(u)
    full = float_rank(n, u, v)
    # independent: greedy basis in the given order; redundant: rank(E - e) == rank(E).
    for e in range(m):
        before = float_rank(n, u[:e], v[:e])
        assert r.independent[e] == (float_rank(n, u[: e + 1], v[: e + 1]) > before)
        keep = np.arange(m) != e
        assert r.redundant[e] == (float_rank(n, u[keep], v[keep]) == full)


@settings(max_examples=40, deadline=None)
@given(small_graphs(max_n=7, max_m=14))
def test_rigid_components(graph):
    n, u, v = graph
    r = pebble_game(n, u, v)
    full = float_rank(n, u, v)
    for e, f in itertools.combinations(range(len(u)), 2):
        # Same component iff the four ends are mutually rigid: all their pairs add no rank.
        ends = sorted({u[e], v[e], u[f], v[f]})
        ku, kv = bars(list(itertools.combinations(ends, 2)))
        rigid = float_rank(n, np.concatenate([u, ku]), np.concatenate([v, kv])) == full
        assert (r.rigid_components[e] == r.rigid_components[f]) == rigid


# -- periodic frameworks ----------------------------------------------------------------------


def torus_lattice(k):
    """Triangular lattice on a k x k torus (in lattice coordinates): i, j, shift."""
    from rigidpts.data import triangular_torus_bars

    return triangular_torus_bars(k)


@pytest.mark.parametrize("k", [2, 3, 4])
def test_triangular_torus(k):
    i, j, shift = torus_lattice(k)
    n = k * k
    box = [float(k), float(k)]
    plain = generic_rank_pebble(n, i, j)
    periodic = generic_rank_randomized(i, j, shift, n, box, seed=0)
    with_stress = generic_rank_randomized(i, j, shift, n, box, stress_rows=True, seed=0)
    assert plain == 2 * n - 3
    assert periodic == 2 * n - 2 == generic_rank_float(i, j, shift, n, box, seed=0)
    assert with_stress == 2 * n + 1
    assert with_stress == generic_rank_float(i, j, shift, n, box, stress_rows=True, seed=0)


@st.composite
def periodic_frameworks(draw):
    n = draw(st.integers(2, 7))
    m = draw(st.integers(0, 18))
    pair = st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)).filter(lambda p: p[0] != p[1])
    pairs = draw(st.lists(pair, min_size=m, max_size=m))
    shifts = draw(st.lists(st.tuples(st.integers(-1, 1), st.integers(-1, 1)),
                           min_size=m, max_size=m))
    grains = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    contacts = draw(st.lists(st.booleans(), min_size=m, max_size=m))
    u, v = bars(pairs) if m else (np.zeros(0, np.int64), np.zeros(0, np.int64))
    shift = np.asarray(shifts, np.int64).reshape(-1, 2)
    return n, u, v, shift, np.array(grains, bool), np.array(contacts, bool)


@settings(max_examples=60, deadline=None)
@given(periodic_frameworks(), st.booleans())
def test_randomized_matches_float_periodic(fw, stress_rows):
    n, u, v, shift, grains, contacts = fw
    box = [4.0, 5.0]
    for cols, rows in ((None, None), (contacts, grains)):
        expected = generic_rank_float(u, v, shift, n, box, cols, rows, stress_rows, seed=3)
        got = generic_rank_randomized(u, v, shift, n, box, cols, rows, stress_rows, seed=4)
        assert got == expected


def test_randomized_reproducible_and_validated():
    i, j, shift = torus_lattice(3)
    a = generic_rank_randomized(i, j, shift, 9, [3.0, 3.0], seed=7, prime=1_000_003)
    assert a == generic_rank_randomized(i, j, shift, 9, [3.0, 3.0], seed=7, prime=1_000_003)
    with pytest.raises(ValueError, match="prime"):
        generic_rank_randomized(i, j, shift, 9, [3.0, 3.0], prime=1_000_001)
    with pytest.raises(ValueError, match="box"):
        generic_rank_randomized(i, j, shift, 9, [3.0, -1.0])
    with pytest.raises(ValueError, match="grain indices"):
        generic_rank_randomized(i, j, shift, 5, [3.0, 3.0])
    assert generic_rank_randomized(i, j, shift, 9, [3.0, 3.0], contacts=[], seed=0) == 0


def test_pebble_large_network_runs():
    # A Delaunay-like random planar network at z = 4: sanity at benchmark size.
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(5)
    tri = Delaunay(rng.random((2000, 2))).simplices
    e = np.unique(np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [0, 2]]]),
                          axis=1), axis=0)
    e = e[rng.choice(len(e), 4000, replace=False)]
    r = pebble_game(2000, e[:, 0], e[:, 1])
    assert r.generic_rank <= 2 * 2000 - 3
    assert r.generic_rank == generic_rank_pebble(2000, e[::-1, 0], e[::-1, 1])
    # Every stressed bar's removal keeps the rank: spot-check a few.
    for c in rng.choice(np.flatnonzero(r.redundant), 3, replace=False):
        keep = np.arange(len(e)) != c
        assert generic_rank_pebble(2000, e[keep, 0], e[keep, 1]) == r.generic_rank
