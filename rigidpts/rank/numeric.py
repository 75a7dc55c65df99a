"""Floating-point rank and null space: SVD (default) or pivoted QR, block by block.

The rank of ``A`` is the number of singular values above a tolerance ``tol``. The default is
the LAPACK / MATLAB / ``numpy.linalg.matrix_rank`` rule

    ``tol = sigma_1 * max(m, n) * eps``,   ``eps = 2**-52``,

i.e. a singular value counts as zero when it is at the level of the backward error of a
stable SVD of an ``m x n`` matrix (``~ eps * ||A||`` per entry, summed over a dimension).

A sparse matrix is first split into the connected components of its bipartite row/column
graph (:func:`connected_blocks`). In a suitable ordering the matrix is block diagonal, its
singular values are the union of the blocks' singular values (plus zeros), and the rank is
the sum of the blocks' ranks. The tolerance and the gap are computed from the merged
spectrum with the *global* ``sigma_1`` and ``max(m, n)``, so a split matrix gets exactly
the rank and the gap of the unsplit one, only faster.

Ambiguity rule: a rank ``r >= 1`` is flagged ``ambiguous`` when ``sigma_r < gap_threshold *
tol``, i.e. when the smallest kept singular value does not clear the tolerance line by a
factor ``gap_threshold`` (default ``1e3``). Since every discarded value is ``<= tol``, a gap
``sigma_r / sigma_(r+1) < gap_threshold`` always sets the flag too; the rule additionally
catches a lone tiny singular value of a full-rank matrix (there ``sigma_(r+1)`` does not
exist and the gap is ``inf``). Why ``1e3``: rounding noise sits at ``~eps * sigma_1``, up to
``max(m, n) * eps * sigma_1`` = ``tol``; a kept value ``>= 1e3 * tol`` is at least a thousand
times the largest noise a stable SVD can produce, while a value inside that window may be
noise on a genuinely singular matrix (or a true but tiny value); such cases should be
settled by :func:`rigidpts.rank.exact.exact_rank`.

The band is two-sided: the result is also ambiguous when the largest *discarded* value
``sigma_(r+1)`` exceeds ``tol / noise_band`` (default ``noise_band = 10``). Round-off zeros
of a stable SVD sit well below ``tol`` (measured: at most ``0.05 tol`` on exactly collinear
contacts and ``0.02 tol`` over 60 random regions), while a genuine singular value squeezed
just under the line by near-degenerate geometry lands at ``0.3``-``0.5 tol``; that case
(numeric rank too low) would otherwise pass unflagged with a huge gap.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any, Literal, NamedTuple

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

from rigidpts.rank.result import RankResult

__all__ = [
    "Block",
    "connected_blocks",
    "default_tolerance",
    "numeric_rank",
    "null_space",
    "DEFAULT_GAP_THRESHOLD",
]

DEFAULT_GAP_THRESHOLD = 1e3
"""Kept singular values must exceed ``DEFAULT_GAP_THRESHOLD * tol`` to be unambiguous."""
NOISE_BAND = 10.0
"""Discarded singular values must lie below ``tol / NOISE_BAND`` to be unambiguous."""

_EPS = float(np.finfo(np.float64).eps)


class Block(NamedTuple):
    """One connected component of a sparse pattern.

    ``rows`` and ``cols`` are the sorted global row / column indices of the block;
    ``entries`` indexes the input entry arrays; ``local_rows`` / ``local_cols`` are those
    entries' positions inside the block (``rows[local_rows] == input_rows[entries]``).
    """

    rows: NDArray[np.int64]
    cols: NDArray[np.int64]
    entries: NDArray[np.int64]
    local_rows: NDArray[np.int64]
    local_cols: NDArray[np.int64]


def _groups(labels: NDArray[np.int64]) -> dict[int, NDArray[np.int64]]:
    """Map each label to the sorted positions carrying it."""
    order = np.argsort(labels, kind="stable")
    uniq, starts = np.unique(labels[order], return_index=True)
    return dict(zip(uniq.tolist(), np.split(order, starts[1:]), strict=True))


def connected_blocks(rows: ArrayLike, cols: ArrayLike, shape: tuple[int, int]) -> list[Block]:
    """Split a sparse pattern into independent blocks (connected components).

    Rows and columns are the two vertex classes of a bipartite graph with an edge per entry.
    Rows or columns without entries belong to no block. The rank of the matrix is the sum
    of the blocks' ranks, whatever the entries' values (zero entries included).

    Parameters
    ----------
    rows, cols : array_like of int
        Entry coordinates (duplicates allowed).
    shape : (int, int)
        Matrix shape.

    Returns
    -------
    list of Block
        Ordered by their smallest column index.

    Examples
    --------
    >>> blocks = connected_blocks([0, 1, 2], [0, 0, 2], (3, 3))
    >>> [(b.rows.tolist(), b.cols.tolist()) for b in blocks]
    [([0, 1], [0]), ([2], [2])]
    """
    m, n = (int(s) for s in shape)
    rows = np.asarray(rows, dtype=np.int64).ravel()
    cols = np.asarray(cols, dtype=np.int64).ravel()
    if rows.shape != cols.shape:
        raise ValueError(f"rows and cols differ in length: {rows.shape} vs {cols.shape}")
    if len(rows) == 0:
        return []
    if rows.min() < 0 or rows.max() >= m or cols.min() < 0 or cols.max() >= n:
        raise ValueError(f"entry coordinates out of range for shape {(m, n)}")
    graph = sp.coo_matrix((np.ones(len(rows)), (rows, m + cols)), shape=(m + n, m + n))
    _, labels = connected_components(graph, directed=False)
    row_groups = _groups(labels[:m])
    col_groups = _groups(labels[m:])
    entry_groups = _groups(labels[rows])
    local = np.empty(m + n, dtype=np.int64)
    blocks = []
    for lab, entries in entry_groups.items():
        brows = row_groups[lab]
        bcols = col_groups[lab]
        local[brows] = np.arange(len(brows))
        local[m + bcols] = np.arange(len(bcols))
        blocks.append(Block(brows, bcols, entries, local[rows[entries]],
                            local[m + cols[entries]]))
    blocks.sort(key=lambda b: int(b.cols[0]))
    return blocks


def default_tolerance(sigma_1: float, shape: tuple[int, int]) -> float:
    """The LAPACK/MATLAB rank tolerance ``sigma_1 * max(m, n) * eps``.

    Examples
    --------
    >>> default_tolerance(1.0, (3, 4)) == 4 * 2.0**-52
    True
    """
    return float(sigma_1) * max(int(shape[0]), int(shape[1]), 1) * _EPS


def _as_coo(a: Any) -> sp.coo_matrix:
    coo = sp.coo_matrix(a, dtype=np.float64)
    coo.sum_duplicates()
    coo.eliminate_zeros()
    return coo


def _check_finite(values: NDArray) -> None:
    if not np.all(np.isfinite(values)):
        raise ValueError("matrix contains NaN or inf")


def _spectrum(dense: NDArray[np.float64], method: str, want_v: bool) -> tuple[NDArray, Any]:
    """Descending singular values (or |diag R| for QR) and, if asked, the full V^H."""
    if dense.size == 0:
        return np.zeros(0), np.eye(dense.shape[1]) if want_v else None
    if want_v:
        _, s, vh = sla.svd(dense, full_matrices=True, check_finite=False)
        return s, vh
    if method == "qr":
        r = sla.qr(dense, mode="r", pivoting=True, check_finite=False)[0]
        return np.sort(np.abs(np.diag(r)))[::-1], None
    return sla.svdvals(dense, check_finite=False), None


def _spectra(a: Any, method: str, split: bool | None, want_v: bool):
    """Shape, and per block (columns, spectrum, V^H or None, block shape)."""
    if method not in ("svd", "qr"):
        raise ValueError(f"method must be 'svd' or 'qr', got {method!r}")
    if sp.issparse(a):
        split = True if split is None else split
        if split:
            coo = _as_coo(a)
            _check_finite(coo.data)
            out = []
            for b in connected_blocks(coo.row, coo.col, coo.shape):
                dense = np.zeros((len(b.rows), len(b.cols)))
                dense[b.local_rows, b.local_cols] = coo.data[b.entries]
                out.append((b.cols, *_spectrum(dense, method, want_v), dense.shape))
            return coo.shape, out
        a = a.toarray()
    dense = np.asarray(a, dtype=np.float64)
    if dense.ndim != 2:
        raise ValueError(f"matrix must be 2-D, got shape {dense.shape}")
    _check_finite(dense)
    if split:
        return _spectra(sp.coo_matrix(dense), method, True, want_v)
    spec = _spectrum(dense, method, want_v)
    return dense.shape, [(np.arange(dense.shape[1]), *spec, dense.shape)]


def _summarize(shape, blocks, tol, gap_threshold, method, t0, rtol=None
               ) -> tuple[RankResult, list[int]]:
    m, n = (int(s) for s in shape)
    allsv = np.sort(np.concatenate([b[1] for b in blocks] + [np.zeros(0)]))[::-1]
    sigma_1 = float(allsv[0]) if len(allsv) else 0.0
    if rtol is not None:
        if tol is not None:
            raise ValueError("give tol or rtol, not both")
        if not (np.isfinite(rtol) and rtol >= 0):
            raise ValueError(f"rtol must be a finite non-negative number, got {rtol!r}")
        tol = float(rtol) * sigma_1
    rule = ("rtol * sigma_1" if rtol is not None else "user" if tol is not None
            else "sigma_1 * max(m, n) * eps")
    tol = default_tolerance(sigma_1, shape) if tol is None else float(tol)
    if not (np.isfinite(tol) and tol >= 0):
        raise ValueError(f"tol must be a finite non-negative number, got {tol!r}")
    block_ranks = [int(np.count_nonzero(b[1] > tol)) for b in blocks]
    rank = sum(block_ranks)
    gap = relative = None
    sigma_next: float | None = None
    if rank < len(allsv):
        sigma_next = float(allsv[rank])
    elif rank < min(m, n):
        sigma_next = 0.0  # structural zero singular value (empty row/column or thin block)
    if rank > 0:
        sigma_r = float(allsv[rank - 1])
        gap = sigma_r / sigma_next if sigma_next else float("inf")
        relative = sigma_r / sigma_1
    ambiguous = bool(rank > 0 and float(allsv[rank - 1]) < gap_threshold * tol) or bool(
        sigma_next is not None and sigma_next > tol / NOISE_BAND)
    block_gaps = []
    for (_, s, _, _), rb in zip(blocks, block_ranks, strict=True):
        if rb > 0:
            block_gaps.append(s[rb - 1] / s[rb] if rb < len(s) and s[rb] > 0 else np.inf)
    details = {
        "shape": (m, n),
        "tol": tol,
        "tol_rule": rule,
        "gap_threshold": float(gap_threshold),
        "noise_band": NOISE_BAND,
        "sigma_1": sigma_1,
        "sigma_next": sigma_next,
        "n_blocks": len(blocks),
        "largest_block": max((b[3] for b in blocks), key=lambda t: t[0] * t[1],
                             default=(0, 0)),
        "min_block_gap": float(min(block_gaps)) if block_gaps else None,
    }
    result = RankResult(rank, n, n - rank, method, time.perf_counter() - t0, gap, relative,
                        ambiguous, details)
    return result, block_ranks


def numeric_rank(
    a: Any,
    *,
    tol: float | None = None,
    rtol: float | None = None,
    gap_threshold: float = DEFAULT_GAP_THRESHOLD,
    method: Literal["svd", "qr"] = "svd",
    split: bool | None = None,
) -> RankResult:
    """Numerical rank of a dense or sparse float matrix.

    Parameters
    ----------
    a : ndarray or scipy.sparse matrix, shape (m, n)
        Columns are the unknowns.
    tol : float, optional
        Absolute threshold on singular values; default ``sigma_1 * max(m, n) * eps``
        (:func:`default_tolerance`).
    rtol : float, optional
        Instead of ``tol``: the threshold relative to the largest singular value,
        ``tol = rtol * sigma_1`` (a singular value below ``rtol sigma_1`` counts as zero).
    gap_threshold : float
        ``ambiguous`` is set when ``sigma_r < gap_threshold * tol`` (see module docstring).
    method : {"svd", "qr"}
        ``"svd"`` (default, reliable) or column-pivoted QR, whose ``|R_kk|`` stand in for
        the singular values (faster, but rank-revealing only in practice, not in theory).
    split : bool, optional
        Decompose into :func:`connected_blocks` first. Default: yes for sparse input, no
        for dense input. The result does not depend on it.

    Returns
    -------
    RankResult
        ``gap = sigma_r / sigma_(r+1)`` (``inf`` if there is none or it is exactly zero),
        ``relative_sigma = sigma_r / sigma_1``; ``details`` holds ``tol``, ``sigma_1``,
        ``sigma_next``, the block count and ``min_block_gap`` (the smallest per-block gap,
        always ``>=`` the reported global gap).

    Raises
    ------
    ValueError
        For non-2-D input, NaN/inf entries, a negative ``tol`` or an unknown method.

    Examples
    --------
    >>> r = numeric_rank(np.array([[1.0, 2.0], [2.0, 4.0]]))
    >>> r.rank, r.nullity, r.ambiguous, r.gap > 1e15
    (1, 1, False, True)
    >>> numeric_rank(np.array([[1.0, 1.0], [0.0, 1e-13]])).ambiguous
    True
    >>> numeric_rank(sp.eye(3, format="csr")).details["n_blocks"]
    3
    >>> numeric_rank(np.diag([1.0, 1e-4])).rank, numeric_rank(np.diag([1.0, 1e-4]), rtol=1e-3).rank
    (2, 1)
    """
    t0 = time.perf_counter()
    shape, blocks = _spectra(a, method, split, want_v=False)
    return _summarize(shape, blocks, tol, gap_threshold, method, t0, rtol)[0]


def null_space(
    a: Any,
    *,
    tol: float | None = None,
    gap_threshold: float = DEFAULT_GAP_THRESHOLD,
    split: bool | None = None,
) -> tuple[NDArray[np.float64], RankResult]:
    """Orthonormal basis of the (numerical) null space, from the SVD's right vectors.

    Same tolerance, ambiguity rule and block splitting as :func:`numeric_rank` (method
    ``"svd"``). Each block contributes the right singular vectors of its discarded
    singular values; a column without entries contributes its unit vector. Vectors of
    different blocks have disjoint supports, so the basis stays orthonormal.

    Returns
    -------
    G : ndarray, shape (n, nullity)
        ``A @ G ~ 0`` and ``G.T @ G = I``. Columns are grouped by block.
    result : RankResult

    Examples
    --------
    >>> g, r = null_space(np.array([[1.0, 1.0, 0.0]]))
    >>> g.shape, r.nullity
    ((3, 2), 2)
    >>> bool(np.allclose(np.array([[1.0, 1.0, 0.0]]) @ g, 0))
    True
    """
    t0 = time.perf_counter()
    shape, blocks = _spectra(a, "svd", split, want_v=True)
    result, block_ranks = _summarize(shape, blocks, tol, gap_threshold, "svd", t0)
    n = int(shape[1])
    g = np.zeros((n, result.nullity))
    covered = np.zeros(n, dtype=bool)
    k = 0
    for (cols, _, vh, _), rb in zip(blocks, block_ranks, strict=True):
        covered[cols] = True
        vecs = vh[rb:].T
        g[cols, k:k + vecs.shape[1]] = vecs
        k += vecs.shape[1]
    for c in np.flatnonzero(~covered):
        g[c, k] = 1.0
        k += 1
    assert k == result.nullity
    return g, replace(result, seconds=time.perf_counter() - t0)
