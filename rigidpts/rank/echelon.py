"""The linear matroid of the columns of ``A(R)``: exact reduced echelon forms and circuits.

Everything here is exact arithmetic over ``F_p`` for a random prime ``p < 2^50``
(:data:`rigidpts.rank.primes.KERNEL_BITS`: a product of two residues is reduced with the
float trick of :mod:`rigidpts.rank.frontal`) on the integer matrix of
:mod:`rigidpts.rank.integer` (column ``c`` scaled by ``2^K |d_c|``:
force entries ``-/+ D_c``, stress entries ``D^a D^b``). Column scaling changes neither the
matroid nor which null-vector entries vanish.

The kernel :func:`echelon_mod_p` is a Gaussian elimination on a dense block whose columns are
sorted along a sweep line (contact midpoints by ``x``). Rows of ``A`` are grains, so every
row is non-zero only on the contacts of one grain and the sorted matrix is banded; choosing
as pivot the candidate row that ends first keeps the forward fill inside the band. The
optional back substitution produces the reduced row-echelon form ``[I | R_F]`` (up to a
column permutation), whose column ``f`` of ``R_F`` is the fundamental circuit of the free
column ``f`` with respect to the basis of pivot columns:

    C(f) = {f} U {pivot column of row q : R_F[q, f] != 0}.

Those circuits give the two things :mod:`rigidpts.analysis` needs:

- a column is a *coloop* (a determined contact) iff it lies in no fundamental circuit;
- the connected components of the matroid (the *stressed blocks*) are the connected
  components of the graph joining every free column to the members of its circuit
  (Krogdahl 1977; Cunningham 1973). Any other null-space basis would not do: only the
  standard form ``[I | R_F]`` has this property.

Correctness mod p. The rank mod ``p`` never exceeds the rank over ``Q`` and equals it unless
``p`` divides a fixed non-zero minor (bounded by Hadamard's inequality). The classification is
exact when the rank of ``A`` and of every ``A`` minus one column are preserved, which fails
with probability at most ``(n + 1) log2(H) / (49 * 1.5e13)`` for ``n`` columns and Hadamard
bound ``H`` (about ``1e-6`` for the largest systems here, far less for small ones). The
accounting identity of :mod:`rigidpts.analysis.accounting` cross-checks every run against an
independent rank computed with another prime. The pivot columns are the greedy basis in
the elimination order, the same over ``F_p`` as over ``Q`` when the ranks are preserved; an
entry of ``R_F`` (a ratio of two minors) can then only vanish spuriously, which splits a
block, with probability ``<= nnz(R_F) log2(H) / (49 * 1.5e13)`` (at most ``~3e-5`` for a
whole 900-grain system).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numba import njit
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

from rigidpts.grains import unknown_columns
from rigidpts.network import ContactNetwork
from rigidpts.rank.frontal import invmod, mulmod
from rigidpts.rank.primes import KERNEL_PRIME_LIMIT, check_prime
from rigidpts.region import minimum_image_offsets

__all__ = [
    "Echelon",
    "echelon_mod_p",
    "fundamental_circuits",
    "matroid_components",
    "sweep_order",
]


def sweep_order(network: ContactNetwork, contacts: NDArray, center) -> NDArray[np.int64]:
    """Column positions of ``A(contacts)`` sorted by the ``x`` of the contact midpoint
    (grains unwrapped around ``center``): the banded elimination order. Positions
    ``0 .. len(contacts)-1``, or with ``u`` unknowns per contact their ``u`` columns each,
    contact-major."""
    u = minimum_image_offsets(network, center)
    contacts = np.asarray(contacts, dtype=np.int64)
    mid = u[network.i[contacts], 0] + 0.5 * network.vector[contacts, 0]
    order = np.argsort(mid, kind="stable").astype(np.int64)
    if network.uniform_unknowns:
        return unknown_columns(order, network.unknowns_per_contact)
    counts = network.unknown_counts[contacts]  # positions among the columns of A(contacts)
    return unknown_columns(order, 0, np.concatenate([[0], np.cumsum(counts)]))





@njit(cache=True)
def _echelon_kernel(M, p, back):
    """In-place elimination of the dense block ``M`` (entries in ``[0, p)``).

    Returns ``(pivot_rows, pivot_cols)`` in increasing pivot column order. With ``back``
    the pivot rows end in reduced row-echelon form (pivot 1, zeros in the other pivot
    columns); without, only the rank structure is reliable.
    """
    m, n = M.shape
    pinv = 1.0 / p
    lo = np.full(m, n, np.int64)
    hi = np.zeros(m, np.int64)
    for r in range(m):
        for c in range(n):
            if M[r, c] != 0:
                if lo[r] == n:
                    lo[r] = c
                hi[r] = c + 1
    order = np.argsort(lo)
    active = np.empty(m, np.int64)
    n_act = 0
    ptr = 0
    cap = min(m, n)
    prow = np.empty(cap, np.int64)
    pcol = np.empty(cap, np.int64)
    rank = 0
    for j in range(n):
        while ptr < m and lo[order[ptr]] <= j:
            if lo[order[ptr]] < n:
                active[n_act] = order[ptr]
                n_act += 1
            ptr += 1
        # the candidate that ends first keeps the fill inside the band
        best = -1
        best_hi = n + 1
        for t in range(n_act):
            r = active[t]
            if M[r, j] != 0 and hi[r] < best_hi:
                best = r
                best_hi = hi[r]
        if best >= 0:
            inv = invmod(M[best, j], p, pinv)
            for c in range(j, best_hi):
                if M[best, c] != 0:
                    M[best, c] = mulmod(M[best, c], inv, p, pinv)
            prow[rank] = best
            pcol[rank] = j
            rank += 1
        t = 0
        while t < n_act:
            r = active[t]
            if r == best:
                n_act -= 1
                active[t] = active[n_act]
                continue
            if best >= 0:
                f = M[r, j]
                if f != 0:
                    for c in range(j, best_hi):
                        v = M[best, c]
                        if v != 0:
                            w = M[r, c] - mulmod(f, v, p, pinv)
                            M[r, c] = w + p if w < 0 else w
                    if best_hi > hi[r]:
                        hi[r] = best_hi
            # every active row is zero up to column j now: drop it when nothing is left
            if hi[r] <= j + 1:
                n_act -= 1
                active[t] = active[n_act]
                continue
            t += 1
    if back:
        for q in range(rank - 1, -1, -1):
            i = prow[q]
            j = pcol[q]
            for q2 in range(q):
                k = prow[q2]
                if hi[k] <= j:
                    continue
                f = M[k, j]
                if f == 0:
                    continue
                for c in range(j, hi[i]):
                    v = M[i, c]
                    if v != 0:
                        w = M[k, c] - mulmod(f, v, p, pinv)
                        M[k, c] = w + p if w < 0 else w
                if hi[i] > hi[k]:
                    hi[k] = hi[i]
    return prow[:rank].copy(), pcol[:rank].copy()


@dataclass(frozen=True, eq=False)
class Echelon:
    """Reduced row-echelon form of one dense block over ``F_p``.

    ``cols`` are the block's column labels in the elimination order; ``pivot_rows`` and
    ``pivot_cols`` index the dense block (``pivot_cols`` into ``cols``); ``R`` is the
    reduced block (only ``R[pivot_rows]`` is meaningful).
    """

    cols: NDArray[np.int64]
    R: NDArray[np.int64]
    pivot_rows: NDArray[np.int64]
    pivot_cols: NDArray[np.int64]
    prime: int

    @property
    def rank(self) -> int:
        """Rank over ``F_p``."""
        return int(len(self.pivot_cols))

    @property
    def free_cols(self) -> NDArray[np.int64]:
        """Positions (into ``cols``) of the non-pivot columns."""
        mask = np.ones(len(self.cols), dtype=bool)
        mask[self.pivot_cols] = False
        return np.flatnonzero(mask)


def _dense_block(rows: NDArray, cols: NDArray, values: list[int], shape: tuple[int, int],
                 order: NDArray | None, p: int) -> tuple[NDArray, NDArray]:
    """Dense int64 matrix mod p with the columns permuted by ``order`` (a permutation of
    ``range(n)``); returns it and the column labels in that order."""
    m, n = shape
    order = np.arange(n) if order is None else np.asarray(order, dtype=np.int64)
    pos = np.empty(n, dtype=np.int64)
    pos[order] = np.arange(n)
    M = np.zeros((m, n), dtype=np.int64)
    if len(values):
        M[np.asarray(rows, np.int64), pos[np.asarray(cols, np.int64)]] = \
            [int(v) % p for v in values]
    return M, order


def echelon_mod_p(rows: ArrayLike, cols: ArrayLike, values: list[int],
                  shape: tuple[int, int], p: int, order: ArrayLike | None = None) -> Echelon:
    """Reduced row-echelon form mod ``p`` of a matrix given by its non-zero entries.

    Parameters
    ----------
    rows, cols : array_like of int
        Entry coordinates (no duplicates).
    values : list of int
        Exact integer entries (any size); reduced with ``int % p``.
    shape : (int, int)
        Matrix shape.
    p : int
        A prime below ``2^50``.
    order : array_like of int, optional
        Column elimination order (a permutation); a sweep-line order keeps it banded.

    Examples
    --------
    Columns (1, 0), (2, 0), (0, 1): the second is parallel to the first, the third is
    a coloop.

    >>> e = echelon_mod_p([0, 0, 1], [0, 1, 2], [1, 2, 1], (2, 3), 1125899906842597)
    >>> e.rank, e.cols[e.pivot_cols].tolist(), e.cols[e.free_cols].tolist()
    (2, [0, 2], [1])
    """
    p = check_prime(p, KERNEL_PRIME_LIMIT, "the banded kernel's prime")
    M, labels = _dense_block(np.asarray(rows), np.asarray(cols), values, shape,
                             None if order is None else np.asarray(order), p)
    if M.size == 0:
        e = np.zeros(0, np.int64)
        return Echelon(labels, M, e, e.copy(), p)
    prow, pcol = _echelon_kernel(M, np.int64(p), True)
    return Echelon(labels, M, prow, pcol, p)


def fundamental_circuits(e: Echelon) -> tuple[NDArray[np.int64], NDArray[np.int64],
                                              NDArray[np.bool_]]:
    """Circuit incidences and coloops from a reduced echelon form.

    Returns
    -------
    free, member : ndarray of int64
        Column labels: ``member`` lies in the fundamental circuit of the free column
        ``free`` (one pair per non-zero of ``R_F``; the free column itself is implied).
    coloop : ndarray of bool
        Per label in ``e.cols`` order: the column lies in no circuit.

    Examples
    --------
    >>> e = echelon_mod_p([0, 0, 1], [0, 1, 2], [1, 2, 1], (2, 3), 1125899906842597)
    >>> free, member, coloop = fundamental_circuits(e)
    >>> free.tolist(), member.tolist(), coloop.tolist()
    ([1], [0], [False, False, True])
    """
    free = e.free_cols
    coloop = np.zeros(len(e.cols), dtype=bool)
    if e.rank == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), coloop
    RF = e.R[np.ix_(e.pivot_rows, free)] != 0
    q, f = np.nonzero(RF)
    coloop[e.pivot_cols[~RF.any(axis=1)]] = True
    return e.cols[free[f]], e.cols[e.pivot_cols[q]], coloop


def matroid_components(n: int, free: ArrayLike, member: ArrayLike,
                       elements: ArrayLike | None = None) -> NDArray[np.int64]:
    """Connected components of a matroid from its fundamental circuits.

    Parameters
    ----------
    n : int
        Number of elements (labels ``0 .. n-1``).
    free, member : array_like of int
        Circuit incidences from :func:`fundamental_circuits`.
    elements : array_like of int, optional
        The elements to label (default all). Others, and coloops, get ``-1`` unless listed.

    Returns
    -------
    ndarray of int64
        Component label per element (``0, 1, ...`` in order of the smallest member);
        ``-1`` for elements not in ``elements``.

    Examples
    --------
    Two circuits {0, 1, 2} and {3, 4} (free columns 2 and 4):

    >>> matroid_components(5, [2, 2, 4], [0, 1, 3]).tolist()
    [0, 0, 0, 1, 1]
    """
    free = np.asarray(free, dtype=np.int64)
    member = np.asarray(member, dtype=np.int64)
    elements = np.arange(n) if elements is None else np.asarray(elements, dtype=np.int64)
    g = sp.coo_matrix((np.ones(len(free)), (free, member)), shape=(n, n))
    _, raw = connected_components(g, directed=False)
    out = np.full(n, -1, dtype=np.int64)
    if len(elements):
        sub = raw[elements]
        _, first = np.unique(sub, return_index=True)
        # relabel by the smallest element of each component (elements are sorted)
        rank_of = {int(sub[i]): k for k, i in enumerate(np.sort(first))}
        out[elements] = [rank_of[int(s)] for s in sub]
    return out
