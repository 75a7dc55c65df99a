"""Generic rank of ``A(R)``: the rule in one place, and its two algorithms.

:func:`generic_rank` is the one entry point. A framework that does not wrap around the
periodic box (and has no stress rows) is a plane bar framework: the (2,3) pebble game gives
its generic rank exactly (Laman; 2D only); frictional disks are a plane body-bar framework,
ranked by the (3,3) pebble game (:mod:`rigidpts.rank.body_bar`; Tay). A wrapped region, or
the whole periodic system with its stress rows, is a periodic framework: its rigidity matrix
has entries ``d = x_j + shift * L - x_i`` that depend on the lattice through the shifts, and
its generic rank is not a (2,3) count of the orbit graph (a fixed lattice leaves ``d``
trivial motions, not ``d(d+1)/2``). There, and in 3D, the combinatorics (which contacts,
which grains, which periodic shifts) are kept and the positions and the lattice are drawn at
random from ``F_p``; the integer matrix (:mod:`rigidpts.rank.integer`) of those separations
is ranked by one frontal pass (:func:`rigidpts.rank.frontal.rank_mod_p_frontal`). Rank can
only drop at special positions, so the result never exceeds the generic rank, and by
Schwartz-Zippel it is smaller with probability at most ``(r + d + 1) / p`` (``r`` the
generic rank; force-row entries have degree 1 and stress-row entries degree 2 in the
coordinates).

:func:`generic_rank_randomized` is the same randomized rank on plain arrays (python-flint,
63-bit primes); the module also keeps two plain references for tests: a float rigidity
matrix at random real positions (SVD rank) and a brute-force Laman count.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.network import ContactNetwork
from rigidpts.rank.echelon import sweep_order
from rigidpts.rank.exact import rank_mod_p
from rigidpts.rank.frontal import rank_mod_p_frontal
from rigidpts.rank.integer import (
    integer_matrix_from_separations,
    network_integer_matrix,
    separations_from_positions,
)
from rigidpts.rank.primes import FLINT_BITS, check_prime, kernel_primes, random_primes
from rigidpts.region import contacts_wrap

__all__ = ["generic_rank", "generic_rank_randomized", "generic_rank_float",
           "laman_rank_bruteforce"]


def generic_rank(network: ContactNetwork, contacts: ArrayLike, grains: ArrayLike, *,
                 stress_rows: bool = False, wraps: bool | None = None,
                 center: ArrayLike | None = None, seed: int = 0,
                 prime: int | None = None) -> int:
    """Generic rank of the framework with joints ``grains`` and bars ``contacts``.

    Parameters
    ----------
    network : ContactNetwork
    contacts, grains : array_like of int
        Variable contacts (network indices) and constraint grains (distinct).
    stress_rows : bool
        Add the ``d(d+1)/2`` stress rows (the whole periodic system).
    wraps : bool, optional
        Whether the contacts wrap around the torus; decided exactly
        (:func:`rigidpts.region.contacts_wrap`) when not given.
    center : array_like, optional
        Centre of the sweep-line elimination order (default the box centre); changes the
        cost, never the rank.
    seed : int
        Seed of the random positions and lattice.
    prime : int, optional
        A prime below ``2^50`` (default: the second of
        :func:`~rigidpts.rank.kernel_primes`).

    Returns
    -------
    int
        Exact for a planar 2D framework; otherwise never above the generic rank, and below
        it with probability ``<= (rank + d + 1) / p``.

    Examples
    --------
    The four-grain K4 has one self-stress, generically and in this embedding:

    >>> p = k4_packing()
    >>> net = ContactNetwork(p)
    >>> generic_rank(net, range(6), range(4), wraps=False)
    5
    >>> generic_rank(net, range(6), range(4), wraps=True)
    5
    """
    contacts = np.asarray(contacts, dtype=np.int64).ravel()
    grains = np.asarray(grains, dtype=np.int64).ravel()
    if wraps is None:
        wraps = contacts_wrap(network, contacts)
    if (network.grains.pebble_game or network.grains.body_bar_game) and not wraps \
            and not stress_rows:
        if network.grains.pebble_game:
            from rigidpts.indexing import inverse_index
            from rigidpts.rank.pebble import pebble_game

            row_of = inverse_index(grains, network.packing.n)
            u, v = row_of[network.i[contacts]], row_of[network.j[contacts]]
            return int(pebble_game(len(grains), u, v, components=False).generic_rank)
        from rigidpts.rank.body_bar import body_bar_game, framework_bars

        n_bodies, u, v, _ = framework_bars(network, contacts, grains)  # walls: one ground
        return int(body_bar_game(n_bodies, u, v).generic_rank)
    prime = kernel_primes()[1] if prime is None else int(prime)
    rows, cols, vals, shape = network_integer_matrix(
        network, contacts, grains, stress_rows, generic_prime=prime, seed=seed)
    center = network.packing.box / 2 if center is None else center
    return rank_mod_p_frontal(rows, cols, vals, shape, prime,
                              sweep_order(network, contacts, center))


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
    """Validate the inputs; return ``i, j, shift``, the chosen columns and rows."""
    box = np.asarray(box, np.float64)
    if box.shape not in ((2,), (3,)) or not np.all(box > 0):
        raise ValueError(f"box must be two (or three) positive lengths, got {box.tolist()}")
    d = len(box)
    i, j = np.asarray(i, np.int64).reshape(-1), np.asarray(j, np.int64).reshape(-1)
    shift = np.asarray(shift, np.int64).reshape(-1, d)
    if not (i.shape == j.shape and shift.shape[0] == i.shape[0]):
        raise ValueError("i, j and shift must describe the same number of contacts")
    if i.size and (min(i.min(), j.min()) < 0 or max(i.max(), j.max()) >= n_grains):
        raise ValueError(f"grain indices must lie in 0..{n_grains - 1}")
    return i, j, shift, _index(contacts, i.shape[0], "contacts"), \
        _index(grains, n_grains, "grains")


def generic_rank_randomized(
    i: ArrayLike, j: ArrayLike, shift: ArrayLike, n_grains: int, box: ArrayLike,
    contacts: ArrayLike | None = None, grains: ArrayLike | None = None,
    stress_rows: bool = False, *, seed: int | np.random.Generator | None = None,
    prime: int | None = None,
) -> int:
    """Generic rank of ``A(R)`` for the given combinatorics, periodic shifts included.

    Columns are the ``contacts`` (indices into ``i, j, shift`` or a mask), rows ``d`` per
    grain of ``grains`` (constraint grains) plus, if ``stress_rows``, the ``d(d+1)/2``
    lattice rows (xx, xy, yy in 2D). Positions and the (rectangular) lattice are drawn
    uniformly from ``F_p`` and ``d = x_j + shift * L - x_i`` is used unnormalised (column
    scaling keeps the rank).

    Parameters
    ----------
    i, j : array_like of int
        Contact endpoints (grain indices), for all contacts of the network.
    shift : array_like of int, shape (n, d)
        Periodic image offsets, as in :class:`~rigidpts.network.ContactNetwork`.
    n_grains : int
        Number of grains N.
    box : array_like, shape (d,)
        The box, validated only: the rank is invariant under an affine map of positions and
        lattice together, so any non-singular lattice gives the same generic rank, and a
        random one is used.
    contacts, grains : array_like of int or bool, optional
        Variable contacts and constraint grains; None means all.
    stress_rows : bool
        Append the stress rows (the whole system with lattice degrees of freedom).
    seed : int or Generator, optional
        Seeds the positions and the prime.
    prime : int, optional
        A prime below ``2**63`` to use instead of a random 63-bit one
        (:data:`~rigidpts.rank.primes.FLINT_BITS`).

    Returns
    -------
    int
        The rank; never above the generic rank, below it with probability
        ``<= (rank + d + 1) / (p - 1)``.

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
    i, j, shift, cols, rows = _combinatorics(i, j, shift, n_grains, box, contacts, grains)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    if prime is None:
        p = random_primes(1, seed=int(rng.integers(2**62)), bits=FLINT_BITS)[0]
    else:
        p = check_prime(prime, 2**63, "prime")
    d = shift.shape[1]
    pos = rng.integers(0, p, size=(n_grains, d)).astype(object)
    lattice = rng.integers(1, p, size=d).astype(object)
    # exact Python-int arithmetic (object arrays): products of 63-bit numbers overflow int64
    D = separations_from_positions(i, j, shift, pos, lattice)
    r, c, vals, shape = integer_matrix_from_separations(D, i, j, cols, rows, n_grains,
                                                        stress_rows)
    return rank_mod_p(r, c, vals, shape, p)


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
    i, j, shift, cols, rows = _combinatorics(i, j, shift, n_grains, box, contacts, grains)
    rng = np.random.default_rng(seed)
    box = np.asarray(box, np.float64)
    pos = rng.uniform(0.0, 1.0, size=(n_grains, len(box))) * box
    D = pos[j] - pos[i] + shift * box
    r, c, vals, shape = integer_matrix_from_separations(D, i, j, cols, rows, n_grains,
                                                        stress_rows)
    dense = np.zeros(shape)
    norms = np.hypot.reduce(D[cols], axis=1) if len(cols) else np.zeros(0)
    dense[r, c] = np.asarray(vals, dtype=float) / norms[c]  # d/|d| = n, d d/|d| = n n r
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
