"""Exact rank: the exact integer state, the |d|-scaled integer matrix, mod-p and fmpz ranks."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
import sympy

from rigidpts.network import ContactNetwork
from rigidpts.packing.model import Packing
from rigidpts.rank.exact import (
    exact_integer_state,
    exact_rank,
    failure_bound,
    integer_matrix,
    integer_matrix_from_geometry,
    random_primes,
    rank_mod_p,
    rank_of_integer_matrix,
)
from rigidpts.rank.numeric import numeric_rank

from .test_numeric import QUAD, TRIANGLE, float_matrix, framework


def dense_network(seed: int, n: int = 30, box: float = 5.0) -> ContactNetwork:
    rng = np.random.default_rng(seed)
    p = Packing(rng.uniform(0, box, (n, 2)), rng.uniform(0.5, 0.7, n), [box, box])
    return ContactNetwork.from_packing(p)


def whole(net: ContactNetwork):
    return np.arange(net.n_contacts), np.flatnonzero(~net.rattler)


def exact_rank_of_float(a) -> int:
    """Exact rank of a float matrix taken at face value (entries are dyadic rationals)."""
    a = a.tocoo()
    ratios = [float(v).as_integer_ratio() for v in a.data]
    k = max(d.bit_length() for _, d in ratios)
    vals = [num << (k - d.bit_length()) for num, d in ratios]
    return rank_of_integer_matrix(a.row, a.col, vals, a.shape, method="fmpz").rank


def to_dense(rows, cols, values, shape):
    out = [[0] * shape[1] for _ in range(shape[0])]
    for r, c, v in zip(rows.tolist(), cols.tolist(), values, strict=True):
        out[r][c] = v
    return out


def sympy_rank(rows, cols, values, shape) -> int:
    return sympy.Matrix(to_dense(rows, cols, values, shape)).rank()


# -- exact state and the integer matrix ----------------------------------------------------
def test_exact_state_is_exact():
    net = dense_network(0)
    pos, box, k = exact_integer_state(net.packing)
    assert pos.shape == (30, 2) and box.shape == (2,)
    scale = Fraction(1, 2**k)
    for x, xi in zip(net.packing.positions.ravel().tolist(), pos.ravel().tolist(), strict=True):
        assert Fraction(x) == xi * scale
    assert Fraction(5.0) == box[0] * scale
    assert any(Fraction(x) * 2 ** (k - 1) % 1 for x in net.packing.positions.ravel())  # minimal


def test_integer_matrix_is_scaled_float_matrix():
    net = dense_network(1)
    c, g = whole(net)
    rows, cols, vals, shape = integer_matrix(net, c, g, stress_rows=True)
    _, _, k = exact_integer_state(net.packing)
    a_int = np.array(to_dense(rows, cols, vals, shape), dtype=float)
    a_float = float_matrix(net, c, g, stress_rows=True).toarray()
    scale = 2.0**k * net.distance
    a_int[:-3] /= scale
    a_int[-3:] /= scale * 2.0**k
    np.testing.assert_allclose(a_int, a_float, rtol=1e-12, atol=1e-14)


def test_geometry_layering_and_overrides():
    net = dense_network(2)
    c, g = whole(net)
    pos, box, _ = exact_integer_state(net.packing)
    ref = integer_matrix(net, c, g)
    direct = integer_matrix_from_geometry(net.i, net.j, net.shift, pos, box, c, g)
    same = integer_matrix(net, c, g, positions_override=lambda p, b: p)
    for out in (direct, same):
        assert out[3] == ref[3] and out[2] == ref[2]
        np.testing.assert_array_equal(out[0], ref[0])
    rng = np.random.default_rng(0)
    rand = rng.integers(0, 2**40, (net.packing.n, 2))
    over = integer_matrix(net, c, g, positions_override=rand, box_override=[2**40, 2**40])
    assert over[2] == integer_matrix_from_geometry(net.i, net.j, net.shift, rand,
                                                   np.array([2**40, 2**40]), c, g)[2]
    with pytest.raises(ValueError):
        integer_matrix(net, c, g, positions_override=rand)
    with pytest.raises(TypeError):
        integer_matrix(net, c, g, positions_override=rand * 1.0, box_override=[2**40] * 2)
    with pytest.raises(ValueError):
        integer_matrix(net, c, [g[0], g[0]])
    with pytest.raises(ValueError):
        integer_matrix(net, [net.n_contacts], g)


def test_triangle_entries():
    rows, cols, vals, shape = integer_matrix_from_geometry(
        [0, 0, 1], [1, 2, 2], [[0, 0], [0, 0], [-1, 0]], [[0, 0], [2, 0], [9, 2]], [10, 10],
        [0, 1, 2], [0, 1], stress_rows=True)
    assert shape == (7, 3)
    dense = to_dense(rows, cols, vals, shape)
    # contact 2 joins grain 1 to the image of grain 2 at (-1, 2): D = (-3, 2)
    assert [row[2] for row in dense] == [0, 0, 3, -2, 9, -6, 4]
    assert [row[0] for row in dense] == [-2, 0, 2, 0, 4, 0, 0]


# -- rank back-ends -------------------------------------------------------------------------
@pytest.mark.parametrize(("m", "n", "r"), [(4, 6, 2), (7, 5, 3), (6, 6, 6), (3, 8, 1)])
def test_known_integer_rank(m, n, r):
    rng = np.random.default_rng(100 * m + n)
    a = rng.integers(-9, 10, (m, r)) @ rng.integers(-9, 10, (r, n))
    big = [[int(x) * 2**200 for x in row] for row in a.tolist()]  # far beyond int64
    rows, cols = np.nonzero(a)
    vals = [big[i][j] for i, j in zip(rows.tolist(), cols.tolist(), strict=True)]
    expected = sympy_rank(rows, cols, vals, (m, n))
    assert expected == np.linalg.matrix_rank(a.astype(float))
    for method in ("modp", "fmpz"):
        res = rank_of_integer_matrix(rows, cols, vals, (m, n), method=method)
        assert (res.rank, res.nullity, res.method) == (expected, n - expected, method)
        assert res.gap is None and res.relative_sigma is None and not res.ambiguous
    assert numeric_rank(a.astype(float)).rank == expected


def test_mod_p_is_a_lower_bound():
    rows, cols, vals = [0, 0, 1, 1], [0, 1, 0, 1], [1, 2, 3, 13]  # det = 7
    assert rank_mod_p(rows, cols, vals, (2, 2), 7) == 1
    assert rank_mod_p(rows, cols, vals, (2, 2), 11) == 2
    res = rank_of_integer_matrix(rows, cols, vals, (2, 2), primes=[7, 11])
    assert res.rank == 2 and res.details["ranks_mod_p"] == [1, 2]
    assert res.details["ranks_disagree"] and "failure_probability_bound" not in res.details
    with pytest.raises(ValueError):
        rank_mod_p(rows, cols, vals, (2, 2), 15)
    with pytest.raises(ValueError):
        rank_mod_p([0, 0], [0, 0], [1, 2], (2, 2), 7)
    with pytest.raises(ValueError):
        rank_of_integer_matrix(rows, cols, vals, (2, 2), method="float")


def test_random_primes():
    ps = random_primes(3, seed=5)
    assert ps == random_primes(3, seed=5) != random_primes(3, seed=6)
    assert len(set(ps)) == 3 and all(2**62 <= p < 2**63 and sympy.isprime(p) for p in ps)
    assert random_primes(2) == random_primes(2, seed=None)
    assert all(2**49 <= p < 2**50 for p in random_primes(2, seed=1, bits=50))
    with pytest.raises(ValueError):
        random_primes(1, bits=65)


def test_failure_bound():
    assert failure_bound(1e5, 2) < 1e-27
    assert failure_bound(1e5, 1) == pytest.approx(1e5 / 62 / 7.65e16, rel=0.01)
    assert failure_bound(100.0, 1, bits=5) == 1.0


def test_empty_and_blocks():
    assert rank_of_integer_matrix([], [], [], (4, 0)).rank == 0
    assert rank_of_integer_matrix([], [], [], (0, 3)).nullity == 3
    # two blocks, each a 2x2 rank-1 piece, plus an isolated entry: rank 3
    rows, cols, vals = [0, 0, 1, 1, 2, 2, 3, 3, 5], [0, 2, 0, 2, 1, 3, 1, 3, 4], \
        [1, 2, 2, 4, 3, 1, 6, 2, 7]
    res = rank_of_integer_matrix(rows, cols, vals, (6, 5))
    assert res.rank == 3 == sympy_rank(np.array(rows), np.array(cols), vals, (6, 5))
    assert res.details["n_blocks"] == 3


# -- frameworks -----------------------------------------------------------------------------
def test_frameworks_exact_equals_numeric():
    tri = framework(TRIANGLE, 0.6)
    quad = framework(QUAD, 1.0)
    cases = [(tri, [0, 1, 2], 3), (tri, [0, 1], 3), (tri, [0], 2), (quad, [0, 1, 2, 3], 5)]
    for net, grains, expected in cases:
        c = np.arange(net.n_contacts)
        rows, cols, vals, shape = integer_matrix(net, c, grains)
        assert sympy_rank(rows, cols, vals, shape) == expected
        assert exact_rank(net, c, grains).rank == expected
        assert exact_rank(net, c, grains, method="fmpz").rank == expected
        assert numeric_rank(float_matrix(net, c, grains)).rank == expected


def test_torque_pitfall_hand_made():
    """A quadrilateral with both diagonals: rounding n breaks the exact torque identity."""
    quad = framework(QUAD, 1.0)
    c, g = np.arange(6), np.arange(4)
    a = float_matrix(quad, c, g)
    assert exact_rank(quad, c, g).rank == 5 == numeric_rank(a).rank
    assert exact_rank_of_float(a) == 6  # the rounded unit normals have no self-stress


@pytest.mark.parametrize("seed", range(4))
def test_random_networks_exact_equals_numeric(seed):
    net = dense_network(seed)
    c, g = whole(net)
    for stress_rows in (False, True):
        a = float_matrix(net, c, g, stress_rows)
        num = numeric_rank(a)
        assert not num.ambiguous
        modp = exact_rank(net, c, g, stress_rows)
        other = exact_rank(net, c, g, stress_rows, seed=seed + 99)
        fmpz = exact_rank(net, c, g, stress_rows, method="fmpz")
        assert set(other.details["primes"]).isdisjoint(modp.details["primes"])
        assert len(set(modp.details["ranks_mod_p"] + other.details["ranks_mod_p"])) == 1
        assert modp.rank == other.rank == fmpz.rank == num.rank
        assert modp.details["failure_probability_bound"] < 1e-27
        # taken at face value, the rounded float matrix loses the exact dependencies that
        # need n parallel to d (rotations of unwrapped clusters, their zero total stress)
        face_value = exact_rank_of_float(a)
        assert face_value > modp.rank if stress_rows else face_value >= modp.rank


def test_region_with_boundary_grains():
    net = dense_network(5)
    x = net.packing.positions[:, 0]
    inner = np.flatnonzero(~net.rattler & (x < 2.5))
    c = np.flatnonzero(np.isin(net.i, inner) | np.isin(net.j, inner))
    exact = exact_rank(net, c, inner)
    assert exact.rank == numeric_rank(float_matrix(net, c, inner)).rank
    assert exact.rank == exact_rank(net, c, inner, method="fmpz").rank
    assert exact.details["build_seconds"] <= exact.seconds


def jittered_lattice(seed: int = 0) -> ContactNetwork:
    """900 grains on a jittered triangular lattice: ~850 non-rattlers, ~2000 contacts."""
    from rigidpts.data import jittered_lattice as lattice

    return ContactNetwork.from_packing(lattice(30, seed))


@pytest.mark.slow
def test_whole_900_grain_system_under_30_s():
    net = jittered_lattice()
    c, g = whole(net)
    res = exact_rank(net, c, g, stress_rows=True)
    assert res.seconds < 30
    assert res.details["failure_probability_bound"] < 1e-27
    assert res.rank == numeric_rank(float_matrix(net, c, g, stress_rows=True)).rank


def test_values_must_be_integers():
    with pytest.raises(TypeError):
        rank_of_integer_matrix([0], [0], [1.5], (1, 1))
    assert rank_of_integer_matrix([0], [0], [np.int64(3)], (1, 1)).rank == 1
