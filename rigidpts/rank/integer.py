"""The integer matrix of ``A(R)``: exact separations and the one builder every exact rank uses.

Every float64 is a dyadic rational ``M * 2**E``. With ``K`` the largest number of binary
fraction digits among the coordinates and box lengths, ``X = 2**K x`` and ``B = 2**K L`` are
integers, and so is every contact separation ``D = X_j + shift * B - X_i = 2**K d``, computed
exactly (never from the rounded float ``vector``). Column ``c`` of ``A`` is ``1/|d_c|`` times
the column with force entries ``-/+ d_c`` and stress entries ``d^a d^b``; scaling columns by
``2**K |d_c|`` and the stress rows by ``2**K`` does not change the rank (nor the column
matroid, nor which null-vector entries vanish), and gives the integer matrix

    force rows of ``i``: ``-D``,  force rows of ``j``: ``+D``,  stress rows: ``D^a D^b``

free of square roots (:func:`integer_matrix_from_separations`). Replacing ``D`` by the
separations of random integer positions and a random lattice
(:func:`random_separations`) gives, with the same combinatorics and periodic shifts, the
matrix of generic geometry. Rows come in blocks of ``d`` per constraint grain (grain
``grains[k]`` owns rows ``d k .. d k + d - 1``), then the stress rows in the order of
:func:`rigidpts.network.stress_components`; entries are listed column by column.
"""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.indexing import inverse_index
from rigidpts.network import ContactNetwork, stress_components
from rigidpts.packing.model import Packing

__all__ = [
    "IntegerMatrix",
    "exact_integer_state",
    "exact_separations",
    "random_separations",
    "separations_from_positions",
    "integer_matrix_from_separations",
]

IntegerMatrix = tuple[NDArray[np.int64], NDArray[np.int64], list, tuple[int, int]]
"""``(rows, cols, values, shape)``: the nonzero entries, values exact Python ints."""

_SEPARATIONS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _float_to_ratio(v: float) -> tuple[int, int]:
    num, den = float(v).as_integer_ratio()
    return num, den.bit_length() - 1  # den is a power of two


def exact_integer_state(packing: Packing) -> tuple[NDArray[np.object_], NDArray[np.object_], int]:
    """Positions and box as exact integers in units of ``2**-K``.

    Returns
    -------
    pos_int : ndarray of Python int, shape (N, d)
        ``2**K * positions``, exactly.
    box_int : ndarray of Python int, shape (d,)
        ``2**K * box``, exactly.
    K : int
        The smallest ``K >= 0`` making all of them integers.

    Examples
    --------
    >>> p = Packing([[0.5, 0.25], [1.5, 0.75]], [0.5, 0.5], [3.0, 3.0])
    >>> pos, box, k = exact_integer_state(p)
    >>> pos.tolist(), box.tolist(), k
    ([[2, 1], [6, 3]], [12, 12], 2)
    """
    flat = [_float_to_ratio(v) for v in packing.positions.ravel().tolist()]
    boxr = [_float_to_ratio(v) for v in packing.box.tolist()]
    k = max(e for _, e in flat + boxr)
    pos = np.empty(len(flat), dtype=object)
    pos[:] = [num << (k - e) for num, e in flat]
    box = np.empty(len(boxr), dtype=object)
    box[:] = [num << (k - e) for num, e in boxr]
    return pos.reshape(-1, packing.dim), box, k


def separations_from_positions(i: ArrayLike, j: ArrayLike, shift: ArrayLike, pos_int: Any,
                               box_int: Any) -> NDArray[np.object_]:
    """``D = X_j + shift * B - X_i`` in exact (Python int) arithmetic, shape (n, d).

    Examples
    --------
    >>> separations_from_positions([0], [1], [[-1, 0]], [[1, 4], [9, 4]], [10, 10]).tolist()
    [[-2, 0]]
    """
    X = np.asarray(pos_int, dtype=object)
    B = np.asarray(box_int, dtype=object)
    i = np.asarray(i, dtype=np.int64).ravel()
    j = np.asarray(j, dtype=np.int64).ravel()
    S = np.asarray(shift, dtype=np.int64).reshape(len(i), len(B)).astype(object)
    return (X[j] + S * B - X[i]).reshape(len(i), len(B))


def exact_separations(network: ContactNetwork) -> tuple[NDArray[np.object_], int]:
    """Exact integer separations ``D = 2^K d`` of every contact, and ``K`` (cached per
    network; nothing is rounded anywhere).

    Examples
    --------
    >>> p = k4_packing()
    >>> D, K = exact_separations(ContactNetwork(p))
    >>> D.tolist(), K
    ([[3, 0], [0, 3], [3, 3], [-3, 3], [0, 3], [3, 0]], 2)
    """
    cached = _SEPARATIONS.get(network)
    if cached is None:
        X, L, K = exact_integer_state(network.packing)
        cached = (separations_from_positions(network.i, network.j, network.shift, X, L), K)
        _SEPARATIONS[network] = cached
    return cached


def random_separations(network: ContactNetwork, p: int, seed: int | None = 0
                       ) -> NDArray[np.object_]:
    """Separations ``P_j + shift * Lambda - P_i`` for random positions ``P`` and a random
    lattice ``Lambda`` in ``F_p``: the same combinatorics and periodic shifts, generic
    geometry. The rank of these columns is the generic rank with probability at least
    ``1 - (r + d + 1) / p`` (Schwartz-Zippel: an ``r x r`` minor has degree at most
    ``r + d + 1`` in the coordinates, stress entries being quadratic).

    Examples
    --------
    >>> p = k4_packing()
    >>> random_separations(ContactNetwork(p), 101, seed=1).shape
    (6, 2)
    """
    rng = np.random.default_rng(seed)
    d = network.dim
    P = rng.integers(0, p, size=(network.packing.n, d)).astype(object)
    lam = rng.integers(0, p, size=d).astype(object)
    return separations_from_positions(network.i, network.j, network.shift, P, lam)


def integer_matrix_from_separations(
    D: ArrayLike, i: ArrayLike, j: ArrayLike, contacts: ArrayLike, grains: ArrayLike,
    n_grains: int, stress_rows: bool = False,
) -> IntegerMatrix:
    """The matrix of ``A(R)`` with column ``k`` built from the separation of
    ``contacts[k]``: ``-D`` on the rows of its end ``i``, ``+D`` on those of ``j`` (when
    they are constraint grains), ``D^a D^b`` on the stress rows.

    Parameters
    ----------
    D : array_like, shape (n_all, d)
        Separations of every network contact (exact ints, or floats for references).
    i, j : array_like of int, shape (n_all,)
        End grains of every network contact.
    contacts : array_like of int
        Network indices of the columns, in column order.
    grains : array_like of int
        Distinct constraint grains; ``grains[k]`` owns rows ``d k .. d k + d - 1``.
    n_grains : int
        Number of grains of the packing (the range of ``i``, ``j`` and ``grains``).
    stress_rows : bool
        Append the ``d(d+1)/2`` stress rows (xx, xy, yy in 2D).

    Returns
    -------
    rows, cols : ndarray of int64
        Coordinates of the nonzero entries, column by column (no duplicates).
    values : list
        The entries (exact Python ints for integer ``D``).
    shape : (int, int)
        ``(d len(grains) + d(d+1)/2 stress_rows, len(contacts))``.

    Examples
    --------
    A unit-spaced triangle of three grains, all rows kept:

    >>> D = [[2, 0], [1, 2], [-1, 2]]
    >>> r, c, v, shape = integer_matrix_from_separations(D, [0, 0, 1], [1, 2, 2], [0, 1, 2],
    ...                                                  [0, 1, 2], 3)
    >>> shape, len(v), v[:4]
    ((6, 3), 10, [-2, 2, -1, -2])
    """
    D = np.asarray(D, dtype=object)
    i = np.asarray(i, dtype=np.int64).ravel()
    j = np.asarray(j, dtype=np.int64).ravel()
    if not (D.ndim == 2 and len(D) == len(i) == len(j)):
        raise ValueError("D, i and j must describe the same number of contacts")
    d = D.shape[1]
    contacts = np.asarray(contacts, dtype=np.int64).ravel()
    grains = np.asarray(grains, dtype=np.int64).ravel()
    if len(contacts) and (contacts.min() < 0 or contacts.max() >= len(i)):
        raise ValueError(f"contact index out of range [0, {len(i)})")
    if len(grains) and (grains.min() < 0 or grains.max() >= n_grains):
        raise ValueError(f"grain index out of range [0, {n_grains})")
    if len(np.unique(grains)) != len(grains):
        raise ValueError("grains must be distinct")
    row_of = inverse_index(grains, n_grains)
    Dc, ii, jj = D[contacts], i[contacts], j[contacts]
    col = np.arange(len(contacts), dtype=np.int64)
    force = ii != jj  # a contact with its own image exerts no net force on its grain
    rows, cols, vals = [], [], []
    for end, sign in ((ii, -1), (jj, 1)):
        r = row_of[end]
        has = (r >= 0) & force
        for a in range(d):
            rows.append(d * r[has] + a)
            cols.append(col[has])
            vals.append(sign * Dc[has, a])
    s0 = d * len(grains)
    if stress_rows:
        for k, (a, b) in enumerate(stress_components(d)):
            rows.append(np.full(len(col), s0 + k, dtype=np.int64))
            cols.append(col)
            vals.append(Dc[:, a] * Dc[:, b])
    shape = (s0 + (d * (d + 1) // 2 if stress_rows else 0), len(contacts))
    if not rows:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), [], shape
    rows_a = np.concatenate(rows).astype(np.int64)
    cols_a = np.concatenate(cols).astype(np.int64)
    vals_a = np.concatenate(vals).astype(object)
    keep = np.flatnonzero((vals_a != 0).astype(bool))
    order = keep[np.argsort(cols_a[keep], kind="stable")]  # column by column
    return rows_a[order], cols_a[order], vals_a[order].tolist(), shape
