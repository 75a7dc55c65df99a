"""Numeric rank and null space: SVD/QR, tolerance, ambiguity flag, block splitting."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from rigidpts.network import ContactNetwork, find_contacts
from rigidpts.packing.model import Packing
from rigidpts.rank.numeric import connected_blocks, default_tolerance, null_space, numeric_rank
from rigidpts.rank.result import RankResult


def float_matrix(net: ContactNetwork, contacts, grains, stress_rows: bool = False):
    """Reference float A(R): unit normals -n / +n, stress rows r^a r^b / r; CSR."""
    contacts = np.asarray(contacts, dtype=np.int64)
    row_of = np.full(net.packing.n, -1)
    row_of[np.asarray(grains, dtype=np.int64)] = np.arange(len(grains))
    rows, cols, vals = [], [], []
    for col, c in enumerate(contacts):
        for g, sign in ((net.i[c], -1.0), (net.j[c], 1.0)):
            if row_of[g] >= 0:
                rows += [2 * row_of[g], 2 * row_of[g] + 1]
                cols += [col, col]
                vals += list(sign * net.normal[c])
    m = 2 * len(grains)
    if stress_rows:
        v, r = net.vector[contacts], net.distance[contacts]
        for off, (a, b) in enumerate(((0, 0), (0, 1), (1, 1))):
            rows += [m + off] * len(contacts)
            cols += list(range(len(contacts)))
            vals += list(v[:, a] * v[:, b] / r)
        m += 3
    return sp.csr_matrix((vals, (rows, cols)), shape=(m, len(contacts)))


def framework(positions, radius, box=10.0) -> ContactNetwork:
    """All touching pairs of hand-placed disks, rattler removal skipped."""
    p = Packing(positions, np.full(len(positions), radius), [box, box])
    i, j, shift, vector = find_contacts(p)
    return ContactNetwork(p, i, j, shift, vector, np.zeros(p.n, dtype=bool), len(i))


def low_rank(rng, m, n, r):
    return rng.standard_normal((m, r)) @ rng.standard_normal((r, n))


TRIANGLE = [[1.0, 1.0], [2.0, 1.1], [1.4, 1.9]]
QUAD = [[1.0, 1.0], [2.1, 1.3], [2.3, 2.4], [0.9, 2.2]]


@pytest.mark.parametrize("method", ["svd", "qr"])
@pytest.mark.parametrize(("m", "n", "r"), [(8, 5, 3), (5, 9, 5), (12, 12, 7), (6, 4, 4)])
def test_known_rank(method, m, n, r):
    a = low_rank(np.random.default_rng(m * n + r), m, n, r)
    for mat in (a, sp.csr_matrix(a)):
        res = numeric_rank(mat, method=method)
        assert (res.rank, res.nullity, res.n_columns) == (r, n - r, n)
        assert not res.ambiguous
        assert res.gap > 1e10
        assert 0 < res.relative_sigma <= 1


@pytest.mark.parametrize("shape", [(0, 4), (3, 0), (0, 0)])
def test_empty(shape):
    for mat in (np.zeros(shape), sp.csr_matrix(shape)):
        res = numeric_rank(mat)
        assert (res.rank, res.nullity) == (0, shape[1])
        assert res.gap is None and res.relative_sigma is None and not res.ambiguous
        g, res2 = null_space(mat)
        assert g.shape == (shape[1], shape[1]) and res2.nullity == shape[1]


def test_all_zero():
    for mat in (np.zeros((3, 5)), sp.csr_matrix((3, 5))):
        res = numeric_rank(mat)
        assert (res.rank, res.nullity, res.ambiguous) == (0, 5, False)
        assert res.details["tol"] == 0.0
        g, _ = null_space(mat)
        np.testing.assert_allclose(g.T @ g, np.eye(5), atol=1e-14)


def test_full_rank_gap_is_inf_and_default_tolerance():
    a = np.array([[3.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    res = numeric_rank(a)
    assert res.rank == 2 and res.gap == np.inf
    assert res.relative_sigma == pytest.approx(1 / 3)
    assert res.details["tol"] == default_tolerance(3.0, (3, 2)) == 3.0 * 3 * 2.0**-52


def test_ambiguous_nearly_collinear():
    rng = np.random.default_rng(1)
    u = rng.standard_normal(6)
    near = np.c_[u, u + 1e-13 * rng.standard_normal(6), rng.standard_normal(6)]
    res = numeric_rank(near)
    assert res.rank == 3 and res.ambiguous and res.relative_sigma < 1e-12
    exact = np.c_[u, 2 * u, rng.standard_normal(6)]
    res = numeric_rank(exact)
    assert res.rank == 2 and not res.ambiguous and res.gap > 1e12
    # a gap below the threshold always flags
    res = numeric_rank(np.diag([1.0, 1e-8, 1e-10]), tol=1e-9)
    assert res.rank == 2 and res.gap == pytest.approx(100) and res.ambiguous


def test_user_tolerance():
    a = np.diag([1.0, 1e-3, 1e-6])
    assert numeric_rank(a, tol=1e-4).rank == 2
    assert numeric_rank(a, tol=0.0).rank == 3
    with pytest.raises(ValueError):
        numeric_rank(a, tol=-1.0)


def test_bad_input():
    with pytest.raises(ValueError):
        numeric_rank(np.array([[1.0, np.nan]]))
    with pytest.raises(ValueError):
        numeric_rank(sp.csr_matrix(np.array([[1.0, np.inf]])))
    with pytest.raises(ValueError):
        numeric_rank(np.ones(3))
    with pytest.raises(ValueError):
        numeric_rank(np.ones((2, 2)), method="lu")


def block_matrix(seed):
    """A sparse matrix made of low-rank blocks, rows and columns shuffled, plus empty ones."""
    rng = np.random.default_rng(seed)
    blocks = [low_rank(rng, m, n, r) for m, n, r in [(4, 6, 3), (5, 2, 2), (1, 3, 1), (7, 7, 5)]]
    a = sp.block_diag(blocks + [np.zeros((2, 3))]).toarray()
    a = a[rng.permutation(a.shape[0])][:, rng.permutation(a.shape[1])]
    return a, 11


@pytest.mark.parametrize("seed", range(3))
def test_blocks_match_dense(seed):
    a, rank = block_matrix(seed)
    dense = numeric_rank(a)
    split = numeric_rank(sp.csr_matrix(a))
    assert dense.rank == split.rank == rank
    assert split.details["n_blocks"] == 4 and dense.details["n_blocks"] == 1
    assert split.details["tol"] == pytest.approx(dense.details["tol"], rel=1e-12)
    assert split.relative_sigma == pytest.approx(dense.relative_sigma, rel=1e-10)
    assert split.gap > 1e12 and dense.gap > 1e12
    assert split.details["min_block_gap"] >= split.gap
    assert numeric_rank(a, split=True).rank == rank
    assert numeric_rank(sp.csr_matrix(a), split=False).rank == rank


def test_connected_blocks_indices():
    rows, cols = [0, 3, 3, 1], [2, 2, 0, 4]
    blocks = connected_blocks(rows, cols, (5, 6))
    assert [(b.rows.tolist(), b.cols.tolist()) for b in blocks] == [([0, 3], [0, 2]), ([1], [4])]
    for b in blocks:
        np.testing.assert_array_equal(b.rows[b.local_rows], np.asarray(rows)[b.entries])
        np.testing.assert_array_equal(b.cols[b.local_cols], np.asarray(cols)[b.entries])
    assert connected_blocks([], [], (3, 3)) == []
    with pytest.raises(ValueError):
        connected_blocks([3], [0], (3, 3))


@pytest.mark.parametrize("seed", range(2))
def test_null_space(seed):
    a, rank = block_matrix(seed)
    for mat in (a, sp.csr_matrix(a)):
        g, res = null_space(mat)
        assert res.rank == rank and g.shape == (a.shape[1], a.shape[1] - rank)
        np.testing.assert_allclose(a @ g, 0, atol=1e-12)
        np.testing.assert_allclose(g.T @ g, np.eye(g.shape[1]), atol=1e-12)
        assert isinstance(res, RankResult) and res.method == "svd"


def test_frameworks():
    tri = framework(TRIANGLE, 0.6)
    assert tri.n_contacts == 3
    c = np.arange(3)
    assert numeric_rank(float_matrix(tri, c, [0, 1, 2])).rank == 3
    assert numeric_rank(float_matrix(tri, c, [0, 1])).rank == 3  # grain 2 is boundary
    # only grain 0 constrained: two rows, the (1, 2) column is empty
    res = numeric_rank(float_matrix(tri, c, [0]))
    assert res.rank == 2 and res.nullity == 1
    quad = framework(QUAD, 1.0)  # every pair touches: a quadrilateral with both diagonals
    assert quad.n_contacts == 6
    all4 = np.arange(4)
    assert numeric_rank(float_matrix(quad, np.arange(6), all4)).rank == 5  # one self-stress
    one_diag = [k for k in range(6) if (quad.i[k], quad.j[k]) != (1, 3)]
    assert numeric_rank(float_matrix(quad, one_diag, all4)).rank == 5  # isostatic


def test_stress_rows_whole_system():
    rng = np.random.default_rng(4)
    p = Packing(rng.uniform(0, 5, (30, 2)), rng.uniform(0.5, 0.7, 30), [5.0, 5.0])
    net = ContactNetwork.from_packing(p)
    g, c = np.flatnonzero(~net.rattler), np.arange(net.n_contacts)
    a = float_matrix(net, c, g, stress_rows=True)
    assert a.shape == (2 * len(g) + 3, len(c))
    r_sparse, r_dense = numeric_rank(a), numeric_rank(a.toarray())
    assert r_sparse.rank == r_dense.rank and not r_sparse.ambiguous
    assert numeric_rank(a, method="qr").rank == r_sparse.rank
