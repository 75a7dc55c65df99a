"""Generic rank of ``A(R)`` by random integer positions modulo a large prime.

The pebble game counts (2,3)-sparsity, which is the generic rank of a *finite* plane
framework only. A region that wraps around the periodic box, or the whole periodic system,
is a periodic framework: its rigidity matrix has entries ``d = x_j + shift * L - x_i`` that
depend on the lattice through the shifts, and its generic rank is not a (2,3) count of the
orbit graph (a fixed lattice leaves two trivial motions, not three).

:func:`generic_rank_randomized` keeps the combinatorics (which contacts, which grains, which
periodic shifts) and draws the grain positions and the lattice at random from the field
``F_p``, ``p`` a random 62-bit prime. The matrix is then built over ``F_p`` and its rank
computed with python-flint, block by block over the connected components of its
row/column graph. Rank can only drop at special positions, so the result never exceeds the
generic rank, and by Schwartz-Zippel it is smaller with probability at most
``(r + 3) / (p - 1) < 2**-48`` for ``r < 10**4`` (``r`` the generic rank; force-row entries
have degree 1 and stress-row entries degree 2 in the coordinates, so an ``r x r`` minor has
degree at most ``r + 3``).

The module also keeps two plain references for tests: a float rigidity matrix at random
real positions (SVD rank) and a brute-force Laman count.
"""

from __future__ import annotations

from itertools import combinations

import flint
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.rank.exact import random_primes, rank_mod_p

__all__ = ["generic_rank_randomized", "generic_rank_float", "laman_rank_bruteforce"]

_PRIME_BITS = 62  # python-flint nmod_mat takes word-size moduli; ranks at 62 bits cost ~31's


def _index(sel: ArrayLike | None, size: int, name: str) -> NDArray[np.int64]:
    """Indices from None (all), a boolean mask of length ``size``, or an index array."""
    if sel is None:
        return np.arange(size, dtype=np.int64)
    arr = np.asarray(sel)
    if arr.dtype == bool:
        if arr.shape != (size,):
            raise ValueError(f"{name} mask has shape {arr.shape}, expected ({size},)")
        return np.flatnonzero(arr).astype(np.int64)
    if arr.size == 0:
        return np.zeros(0, np.int64)
    if arr.ndim != 1 or arr.dtype.kind not in "iu":
        raise ValueError(f"{name} must be a boolean mask or a 1-D integer index array")
    if arr.min() < 0 or arr.max() >= size:
        raise ValueError(f"{name} indices must lie in 0..{size - 1}")
    return np.unique(arr.astype(np.int64))


def _combinatorics(i, j, shift, n_grains, box, contacts, grains):
    """Validate the inputs; return ``i, j, shift`` of the chosen contacts and the row map."""
    i, j = np.asarray(i, np.int64).reshape(-1), np.asarray(j, np.int64).reshape(-1)
    shift = np.asarray(shift, np.int64).reshape(-1, 2)
    if not (i.shape == j.shape and shift.shape[0] == i.shape[0]):
        raise ValueError("i, j and shift must describe the same number of contacts")
    if i.size and (min(i.min(), j.min()) < 0 or max(i.max(), j.max()) >= n_grains):
        raise ValueError(f"grain indices must lie in 0..{n_grains - 1}")
    box = np.asarray(box, np.float64)
    if box.shape != (2,) or not np.all(box > 0):
        raise ValueError(f"box must be two positive lengths, got {box.tolist()}")
    cols = _index(contacts, i.shape[0], "contacts")
    rows = _index(grains, n_grains, "grains")
    row_of = np.full(n_grains, -1, np.int64)
    row_of[rows] = np.arange(rows.shape[0])
    return i[cols], j[cols], shift[cols], row_of, rows.shape[0]


def _triplets(d: NDArray, i: NDArray, j: NDArray, row_of: NDArray, n_joint: int,
              stress_rows: bool) -> tuple[NDArray, NDArray, NDArray]:
    """Nonzero pattern of the matrix with columns ``d`` (``-d`` at i's rows, ``+d`` at j's).

    ``d`` may hold Python ints (object dtype) or floats; the values keep that dtype. Stress
    rows ``2 n_joint + (0, 1, 2)`` hold ``d_x d_x, d_x d_y, d_y d_y``.
    """
    col = np.arange(i.shape[0], dtype=np.int64)
    rows, cols, vals = [], [], []
    force = i != j  # a grain touching its own image gets -d + d = 0 in its force rows
    for end, sign in ((i, -1), (j, 1)):
        has = (row_of[end] >= 0) & force
        for axis in (0, 1):
            rows.append(2 * row_of[end[has]] + axis)
            cols.append(col[has])
            vals.append(sign * d[has, axis])
    if stress_rows:
        for k, (a, b) in enumerate(((0, 0), (0, 1), (1, 1))):
            rows.append(np.full(col.shape[0], 2 * n_joint + k, np.int64))
            cols.append(col)
            vals.append(d[:, a] * d[:, b])
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)


def generic_rank_randomized(
    i: ArrayLike, j: ArrayLike, shift: ArrayLike, n_grains: int, box: ArrayLike,
    contacts: ArrayLike | None = None, grains: ArrayLike | None = None,
    stress_rows: bool = False, *, seed: int | np.random.Generator | None = None,
    prime: int | None = None,
) -> int:
    """Generic rank of ``A(R)`` for the given combinatorics, periodic shifts included.

    Columns are the ``contacts`` (indices into ``i, j, shift`` or a mask), rows two per grain
    of ``grains`` (constraint grains) plus, if ``stress_rows``, three lattice rows (xx, xy,
    yy). Positions and the (rectangular) lattice are drawn uniformly from ``F_p`` and
    ``d = x_j + shift * L - x_i`` is used unnormalised (column scaling keeps the rank).

    Parameters
    ----------
    i, j : array_like of int
        Contact endpoints (grain indices), for all contacts of the network.
    shift : array_like of int, shape (n, 2)
        Periodic image offsets, as in :class:`~rigidpts.network.ContactNetwork`.
    n_grains : int
        Number of grains N.
    box : array_like, shape (2,)
        The box, validated only: the rank is invariant under an affine map of positions and
        lattice together, so any non-singular lattice gives the same generic rank, and a
        random one is used.
    contacts, grains : array_like of int or bool, optional
        Variable contacts and constraint grains; None means all.
    stress_rows : bool
        Append the three stress rows (the whole system with lattice degrees of freedom).
    seed : int or Generator, optional
        Seeds the positions and the prime.
    prime : int, optional
        A prime below ``2**63`` to use instead of a random 62-bit one.

    Returns
    -------
    int
        The rank; never above the generic rank, below it with probability
        ``<= (rank + 3) / (p - 1)``.

    Examples
    --------
    A 3 x 3 triangular lattice on a torus: the plane (2,3) count of its orbit graph is
    ``2*9 - 3 = 15``, but a fixed periodic lattice leaves only two trivial motions, and with
    lattice freedom three more stress rows are independent.

    >>> from rigidpts.rank.pebble import generic_rank_pebble
    >>> k = 3; a, b = np.divmod(np.arange(k * k), k)
    >>> steps = [(1, 0), (0, 1), (1, -1)]
    >>> i = np.tile(np.arange(k * k), 3)
    >>> j = np.concatenate([((a + s) % k) * k + (b + t) % k for s, t in steps])
    >>> shift = np.concatenate([np.stack([(a + s) // k, (b + t) // k], 1) for s, t in steps])
    >>> generic_rank_pebble(9, i, j)
    15
    >>> generic_rank_randomized(i, j, shift, 9, [3.0, 3.0], seed=1)
    16
    >>> generic_rank_randomized(i, j, shift, 9, [3.0, 3.0], stress_rows=True, seed=1)
    19
    """
    n_grains = int(n_grains)
    i, j, shift, row_of, n_joint = _combinatorics(i, j, shift, n_grains, box, contacts, grains)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    if prime is None:
        p = random_primes(1, seed=int(rng.integers(2**62)), bits=_PRIME_BITS)[0]
    else:
        p = int(prime)
        if not (2 < p < 2**63 and flint.fmpz(p).is_prime()):
            raise ValueError(f"prime must be an odd prime below 2**63, got {prime!r}")
    pos = rng.integers(0, p, size=(n_grains, 2)).astype(object)
    lattice = rng.integers(1, p, size=2).astype(object)
    # Exact Python-int arithmetic (object arrays): products of 62-bit numbers overflow int64.
    d = (pos[j] - pos[i] + shift.astype(object) * lattice) % p
    rows, cols, vals = _triplets(d, i, j, row_of, n_joint, stress_rows)
    n_rows = 2 * n_joint + (3 if stress_rows else 0)
    return rank_mod_p(rows, cols, list(vals), (n_rows, i.shape[0]), p)


# -- references for tests ---------------------------------------------------------------------


def generic_rank_float(
    i: ArrayLike, j: ArrayLike, shift: ArrayLike, n_grains: int, box: ArrayLike,
    contacts: ArrayLike | None = None, grains: ArrayLike | None = None,
    stress_rows: bool = False, *, seed: int | None = None,
) -> int:
    """Reference: SVD rank of the float matrix at uniformly random positions in ``box``.

    Same matrix as :func:`generic_rank_randomized`, but real: unit normals in force rows and
    ``n_a n_b |d|`` in stress rows, as in ``A(R)`` (up to the constant 1/V). Small systems.

    Examples
    --------
    >>> generic_rank_float([0, 1, 2], [1, 2, 0], np.zeros((3, 2), int), 3, [5.0, 5.0])
    3
    """
    n_grains = int(n_grains)
    i, j, shift, row_of, n_joint = _combinatorics(i, j, shift, n_grains, box, contacts, grains)
    rng = np.random.default_rng(seed)
    box = np.asarray(box, np.float64)
    pos = rng.uniform(0.0, 1.0, size=(n_grains, 2)) * box
    d = pos[j] - pos[i] + shift * box
    rows, cols, vals = _triplets(d, i, j, row_of, n_joint, stress_rows)
    dense = np.zeros((2 * n_joint + (3 if stress_rows else 0), i.shape[0]))
    dense[rows, cols] = vals / np.hypot(d[:, 0], d[:, 1])[cols]  # d/|d| = n, d d/|d| = n n r
    return int(np.linalg.matrix_rank(dense)) if dense.size else 0


def laman_rank_bruteforce(n_joints: int, u: ArrayLike, v: ArrayLike) -> int:
    """Reference: greedy largest (2,3)-sparse bar set, checking every joint subset.

    By Laman's theorem this is the generic rank of a plane framework. Exponential in the
    number of joints; for tests on graphs with about ten joints.

    Examples
    --------
    >>> laman_rank_bruteforce(4, [0, 1, 2, 3, 0, 1], [1, 2, 3, 0, 2, 3])  # K4
    5
    """
    accepted: list[tuple[int, int]] = []
    for a, b in zip(np.asarray(u).tolist(), np.asarray(v).tolist(), strict=True):
        if a == b:
            raise ValueError("self-loop bar")
        others = [x for x in range(n_joints) if x not in (a, b)]
        trial = accepted + [(a, b)]
        # Only joint sets holding both ends of the new bar can become overfull.
        ok = all(
            sum(x in s and y in s for x, y in trial) <= 2 * len(s) - 3
            for k in range(len(others) + 1)
            for s in (set(c) | {a, b} for c in combinations(others, k))
        )
        if ok:
            accepted.append((a, b))
    return len(accepted)
