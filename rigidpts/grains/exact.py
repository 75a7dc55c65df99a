"""Exact (dyadic) integers for float64 geometry: the arithmetic every exact column is built on.

Every float64 is a dyadic rational ``M * 2**E``; scaled by ``2**K`` with ``K`` the largest
number of binary fraction digits among the values, all of them are integers, exactly
(:mod:`rigidpts.rank.integer` explains how the columns of ``A`` are scaled to integers).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["float_to_ratio", "exact_ints", "exact_integer_state", "separations_from_positions",
           "cross2"]


def float_to_ratio(v: float) -> tuple[int, int]:
    """``(M, E)`` with ``v = M / 2**E`` exactly.

    Examples
    --------
    >>> float_to_ratio(0.375)
    (3, 3)
    """
    num, den = float(v).as_integer_ratio()
    return num, den.bit_length() - 1  # den is a power of two


def exact_ints(values: ArrayLike, k: int | None = None) -> tuple[NDArray[np.object_], int]:
    """Floats as exact integers ``2**K v`` (``K`` the smallest that works, or at least ``k``).

    Examples
    --------
    >>> X, K = exact_ints([0.5, 0.25, 3.0])
    >>> X.tolist(), K
    ([2, 1, 12], 2)
    """
    flat = [float_to_ratio(v) for v in np.asarray(values, float).ravel().tolist()]
    K = max([e for _, e in flat] + [0 if k is None else k])
    out = np.empty(len(flat), dtype=object)
    out[:] = [num << (K - e) for num, e in flat]
    return out.reshape(np.shape(values)), K


def exact_integer_state(packing: Any) -> tuple[NDArray[np.object_], NDArray[np.object_], int]:
    """Positions and box of a packing as exact integers in units of ``2**-K``.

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
    >>> from rigidpts.packing import Packing
    >>> p = Packing([[0.5, 0.25], [1.5, 0.75]], [0.5, 0.5], [3.0, 3.0])
    >>> pos, box, k = exact_integer_state(p)
    >>> pos.tolist(), box.tolist(), k
    ([[2, 1], [6, 3]], [12, 12], 2)
    """
    _, K = exact_ints(np.concatenate([packing.positions.ravel(), packing.box]))
    pos, _ = exact_ints(packing.positions, K)
    box, _ = exact_ints(packing.box, K)
    return pos, box, K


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


def cross2(a: NDArray, b: NDArray) -> NDArray:
    """Row-wise 2D cross product ``a_x b_y - a_y b_x`` (exact for object arrays).

    Examples
    --------
    >>> cross2(np.array([[1, 0]], dtype=object), np.array([[0, 1]], dtype=object)).tolist()
    [1]
    """
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
