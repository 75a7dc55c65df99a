"""Exact rank of ``A(R)`` for the configuration exactly as stored.

The matrix is the integer form of ``A(R)`` of :mod:`rigidpts.rank.integer` (exact
separations ``D = 2**K d``, columns scaled by ``2**K |d_c|``: force rows ``-D``/``+D``,
stress rows ``D^a D^b``), which has the rank of ``A(R)``. Its rank over ``Q`` is computed

- ``method="modp"`` (default): modulo two random 63-bit primes
  (:data:`rigidpts.rank.primes.FLINT_BITS`) with flint's ``nmod_mat``, taking the larger
  rank. A rank mod ``p`` never exceeds the rank over ``Q`` and equals it unless ``p``
  divides a fixed nonzero maximal minor; see :func:`rank_of_integer_matrix` for the
  probability bound, computed per matrix and reported in ``details``;
- ``method="fmpz"``: fraction-free elimination over the integers (``fmpz_mat.rank``),
  deterministic, practical up to a few hundred unknowns;
- ``method="frontal"``: one frontal pass of the numba kernel
  (:func:`rigidpts.rank.frontal.rank_mod_p_frontal`) modulo one 50-bit prime
  (:data:`rigidpts.rank.primes.KERNEL_BITS`), in a given column order; memory follows the
  front, so it suits large sparse matrices (whole systems, big clusters).

The first two split the matrix into independent blocks
(:func:`rigidpts.rank.connected_blocks`); the rank is the sum of the block ranks.
"""

from __future__ import annotations

import math
import operator
import time
from collections.abc import Callable, Sequence
from typing import Any, Literal

import flint
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import InvalidPackingError
from rigidpts.grains import CentralForces
from rigidpts.network import ContactNetwork
from rigidpts.rank.echelon import sweep_order
from rigidpts.rank.frontal import basis_pivots_mod_p, rank_mod_p_frontal
from rigidpts.rank.integer import (
    IntegerMatrix,
    exact_integer_state,
    integer_matrix_from_separations,
    network_integer_matrix,
    separations_from_positions,
)
from rigidpts.rank.numeric import Block, connected_blocks
from rigidpts.rank.primes import (
    FLINT_BITS,
    KERNEL_BITS,
    KERNEL_PRIME_LIMIT,
    check_prime,
    random_primes,
)
from rigidpts.rank.result import RankResult

__all__ = [
    "exact_basis",
    "exact_rank",
    "failure_bound",
    "integer_matrix",
    "integer_matrix_from_geometry",
    "rank_mod_p",
    "rank_of_integer_matrix",
]

def _as_int_array(name: str, value: Any, shape_ok: Callable[[tuple], bool], want: str
                  ) -> NDArray[np.object_]:
    """Exact Python ints from an int or object array of an accepted shape."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuO":
        raise TypeError(f"{name} must hold exact integers, got dtype {arr.dtype}")
    if not shape_ok(arr.shape):
        raise ValueError(f"{name} has shape {arr.shape}, expected {want}")
    flat = arr.ravel().tolist()
    for x in flat:
        if isinstance(x, bool) or not isinstance(x, int | np.integer):
            raise TypeError(f"{name} must hold exact integers, found {x!r}")
    out = np.empty(len(flat), dtype=object)
    out[:] = [int(x) for x in flat]
    return out.reshape(arr.shape)


def integer_matrix_from_geometry(
    i: ArrayLike, j: ArrayLike, shift: ArrayLike, pos_int: Any, box_int: Any,
    contacts: ArrayLike, grains: ArrayLike, stress_rows: bool = False,
) -> IntegerMatrix:
    """The integer (``|d|``-scaled) ``A(R)`` from integer positions and box.

    Parameters
    ----------
    i, j : array_like of int, shape (n,)
        Contact end grains (the network's arrays).
    shift : array_like of int, shape (n, d)
        Image shifts: ``D = X_j + shift * B - X_i``.
    pos_int : array_like of int, shape (N, d)
        Exact integer positions (int64 or Python ints; any scale, e.g. random integers
        for a generic rank).
    box_int : array_like of int, shape (d,)
        Exact integer box lengths in the same units.
    contacts : array_like of int
        Contact indices; column ``k`` is ``contacts[k]``.
    grains : array_like of int
        Distinct constraint grains; rows ``d k .. d k + d - 1`` belong to ``grains[k]``.
    stress_rows : bool
        Append the stress rows ``D^a D^b`` (xx, xy, yy in 2D).

    Returns
    -------
    rows, cols, values, shape
        As :func:`rigidpts.rank.integer_matrix_from_separations`.

    Examples
    --------
    A unit-spaced triangle of three grains, all rows kept:

    >>> r, c, v, shape = integer_matrix_from_geometry(
    ...     [0, 0, 1], [1, 2, 2], [[0, 0]] * 3, [[0, 0], [2, 0], [1, 2]], [10, 10],
    ...     [0, 1, 2], [0, 1, 2])
    >>> shape, len(v), v[:4]
    ((6, 3), 10, [-2, 2, -1, -2])
    """
    i = np.asarray(i, dtype=np.int64).ravel()
    j = np.asarray(j, dtype=np.int64).ravel()
    box = _as_int_array("box_int", box_int, lambda s: len(s) == 1 and s[0] in (2, 3),
                        "(2,) or (3,)")
    d = len(box)
    pos = _as_int_array("pos_int", pos_int, lambda s: len(s) == 2 and s[1] == d, f"(N, {d})")
    shift = np.asarray(shift, dtype=np.int64)
    if not (len(i) == len(j) and shift.size == d * len(i)):
        raise ValueError("i, j and shift must describe the same number of contacts")
    D = separations_from_positions(i, j, shift, pos, box)
    return integer_matrix_from_separations(D, i, j, contacts, grains, len(pos), stress_rows)


def integer_matrix(
    network: ContactNetwork, contacts: ArrayLike, grains: ArrayLike,
    stress_rows: bool = False, *,
    positions_override: Any | Callable[[NDArray, NDArray], Any] | None = None,
    box_override: Any | None = None,
) -> IntegerMatrix:
    """The integer ``A(R)`` of a network, its float state converted exactly.

    Parameters
    ----------
    network : ContactNetwork
    contacts, grains, stress_rows
        As in :func:`integer_matrix_from_geometry`.
    positions_override : array of int (N, d), or callable, optional
        Replace the positions: an integer array (then ``box_override`` is required, in the
        same units), or ``f(pos_int, box_int) -> pos_int'`` receiving the exact integer
        state of :func:`~rigidpts.rank.exact_integer_state` and returning integer
        positions in its units.
    box_override : array of int (d,), optional
        Integer box to use with ``positions_override``.

    Returns
    -------
    rows, cols, values, shape
        As in :func:`integer_matrix_from_geometry`.
    """
    if positions_override is None:
        if box_override is not None:
            raise ValueError("box_override needs positions_override")
        return network_integer_matrix(network, contacts, grains, stress_rows)
    if not isinstance(network.grains, CentralForces):  # the columns come from positions alone
        raise InvalidPackingError(f"a positions override needs central-force grains (disk or"
                                  f" sphere); this packing has {network.shape} grains")
    if callable(positions_override):
        pos, box, _ = exact_integer_state(network.packing)
        pos = positions_override(pos, box)
        box = box if box_override is None else box_override
    else:
        if box_override is None:
            raise ValueError("an integer positions_override needs an integer box_override")
        pos, box = positions_override, box_override
    return integer_matrix_from_geometry(network.i, network.j, network.shift, pos, box,
                                        contacts, grains, stress_rows)


def _blocks(rows: ArrayLike, cols: ArrayLike, values: Sequence[int],
            shape: tuple[int, int]) -> tuple[list[int], list[Block]]:
    try:
        values = [operator.index(v) for v in values]
    except TypeError as exc:
        raise TypeError(f"values must be exact integers: {exc}") from None
    rows = np.asarray(rows, dtype=np.int64).ravel()
    cols = np.asarray(cols, dtype=np.int64).ravel()
    if not len(rows) == len(cols) == len(values):
        raise ValueError("rows, cols and values must have the same length")
    if len(set(zip(rows.tolist(), cols.tolist(), strict=True))) != len(rows):
        raise ValueError("duplicate (row, col) entries")
    return values, connected_blocks(rows, cols, shape)


def _block_rank(block: Block, values: list[int], p: int | None) -> int:
    mb, nb = len(block.rows), len(block.cols)
    vals = [values[e] for e in block.entries.tolist()]
    if p is not None:
        vals = [v % p for v in vals]
    if mb == 1 or nb == 1:
        return int(any(vals))
    mat = flint.fmpz_mat(mb, nb) if p is None else flint.nmod_mat(mb, nb, p)
    for r, c, v in zip(block.local_rows.tolist(), block.local_cols.tolist(), vals, strict=True):
        mat[r, c] = v
    return int(mat.rank())


def rank_mod_p(rows: ArrayLike, cols: ArrayLike, values: Sequence[int],
               shape: tuple[int, int], p: int) -> int:
    """Rank over ``F_p`` of the integer matrix given by its nonzero entries.

    Each value is reduced with Python's ``int % p``; the matrix is split into
    :func:`~rigidpts.rank.connected_blocks`, and each block is a dense
    ``flint.nmod_mat``. The result is ``<=`` the rank over ``Q``.

    Examples
    --------
    >>> rank_mod_p([0, 0, 1, 1], [0, 1, 0, 1], [1, 2, 3, 6], (2, 2), 7)
    1
    >>> rank_mod_p([0, 0, 1, 1], [0, 1, 0, 1], [1, 2, 3, 13], (2, 2), 7)
    1
    """
    p = check_prime(p)
    values, blocks = _blocks(rows, cols, values, shape)
    return sum(_block_rank(b, values, p) for b in blocks)


def _log2_hadamard(rows: NDArray, cols: NDArray, values: list[int]) -> float:
    """Upper bound on ``log2 |minor|`` for every minor: Hadamard over rows or columns."""
    row_sq: dict[int, int] = {}
    col_sq: dict[int, int] = {}
    for r, c, v in zip(rows.tolist(), cols.tolist(), values, strict=True):
        row_sq[r] = row_sq.get(r, 0) + v * v
        col_sq[c] = col_sq.get(c, 0) + v * v
    # every nonzero integer row/column has norm >= 1; log2 sqrt(s) <= bit_length(s) / 2
    by_rows = sum(s.bit_length() for s in row_sq.values()) / 2
    by_cols = sum(s.bit_length() for s in col_sq.values()) / 2
    return min(by_rows, by_cols)


def _prime_count_lower(bits: int) -> float:
    """Lower bound on the number of primes in ``[2**(bits-1), 2**bits)``.

    Rosser & Schoenfeld (1962): ``x / ln x < pi(x)`` (x >= 17) and
    ``pi(x) < 1.25506 x / ln x`` (x > 1).
    """
    hi, lo = 2.0**bits, 2.0 ** (bits - 1)
    return max(hi / math.log(hi) - 1.25506 * lo / math.log(lo), 0.0)


def failure_bound(log2_minor: float, n_primes: int, bits: int = FLINT_BITS) -> float:
    """Probability bound that all ``n_primes`` random primes underestimate the rank.

    A prime of the range is ``>= 2**(bits-1)``, so at most ``t = log2_minor / (bits-1)`` of
    them divide the nonzero maximal minor; each draw hits one with probability
    ``<= t / #primes``, independently.
    """
    count = _prime_count_lower(bits)
    if count <= 0:
        return 1.0
    per_prime = min(1.0, math.floor(log2_minor / (bits - 1)) / count)
    return per_prime**n_primes


def rank_of_integer_matrix(
    rows: ArrayLike, cols: ArrayLike, values: Sequence[int], shape: tuple[int, int], *,
    method: Literal["modp", "fmpz", "frontal"] = "modp",
    primes: Sequence[int] | None = None,
    seed: int | None = None,
    order: ArrayLike | None = None,
) -> RankResult:
    """Exact rank over ``Q`` of an integer matrix given by its nonzero entries.

    Parameters
    ----------
    rows, cols, values, shape
        As returned by :func:`integer_matrix` (values are Python ints of any size).
    method : {"modp", "fmpz", "frontal"}
        ``"modp"``: the largest rank over ``F_p`` for the given ``primes`` (default: two
        primes from :func:`~rigidpts.rank.random_primes` with ``seed``).
        ``"fmpz"``: deterministic rank over the integers. ``"frontal"``: the rank over
        ``F_p`` by one frontal pass, ``p`` the first of ``primes`` (below ``2^50``; default
        one random 50-bit prime with ``seed``), columns inserted in ``order``.
    primes : sequence of int, optional
        Primes below ``2**64`` to use with ``"modp"``.
    order : array_like of int, optional
        ``"frontal"`` only: the column insertion order (a sweep line keeps it fast).
    seed : int, optional
        Seed for the random primes (``None``: :data:`rigidpts.rank.primes.DEFAULT_SEED`,
        reproducible).

    Returns
    -------
    RankResult
        ``gap``/``relative_sigma`` are None and ``ambiguous`` False. For ``"modp"``,
        ``details`` has ``primes``, ``ranks_mod_p``, ``log2_hadamard`` and, for random
        primes, ``failure_probability_bound``.

    Notes
    -----
    Why the mod-p rank is right with overwhelming probability. Let ``r`` be the rank over
    ``Q`` and ``Delta != 0`` one of its ``r x r`` minors. All larger minors vanish over
    ``Z``, hence mod ``p``, so ``rank_p <= r``; and ``rank_p = r`` unless ``p | Delta``.
    Hadamard's inequality bounds ``|Delta| <= H``, the product of the norms of the nonzero
    rows (or columns, whichever is smaller). A prime of ``[2**62, 2**63)`` exceeds
    ``2**62``, so at most ``t = log2(H) / 62`` of them divide ``Delta``, out of more than
    ``7.6e16`` primes in that range (Rosser-Schoenfeld bounds on ``pi(x)``). One uniform
    random prime fails with probability ``<= t / 7.6e16``, two independent ones both fail
    with probability ``<= (t / 7.6e16)**2``; the maximum of their ranks is then ``r``.
    The bound is computed for each matrix; for a whole 900-grain box with stress rows
    (``log2 H ~ 1e5``) it is ``~ 5e-28``.

    Examples
    --------
    >>> r = rank_of_integer_matrix([0, 0, 1, 1], [0, 1, 0, 1], [1, 2, 3, 6], (2, 2))
    >>> r.rank, r.nullity, r.method, r.details["failure_probability_bound"] < 1e-27
    (1, 1, 'modp', True)
    >>> rank_of_integer_matrix([0, 0, 1, 1], [0, 1, 0, 1], [1, 2, 3, 6], (2, 2),
    ...                        method="fmpz").rank
    1
    """
    t0 = time.perf_counter()
    m, n = (int(s) for s in shape)
    values, blocks = _blocks(rows, cols, values, (m, n))
    details: dict[str, Any] = {
        "shape": (m, n),
        "n_entries": len(values),
        "n_blocks": len(blocks),
        "largest_block": max(((len(b.rows), len(b.cols)) for b in blocks),
                             key=lambda s: s[0] * s[1], default=(0, 0)),
    }
    if method == "fmpz":
        rank = sum(_block_rank(b, values, None) for b in blocks)
    elif method in ("modp", "frontal"):
        random_choice = primes is None
        if random_choice:
            primes = (random_primes(2, seed) if method == "modp"
                      else random_primes(1, seed, bits=KERNEL_BITS))
        limit = 2**64 if method == "modp" else KERNEL_PRIME_LIMIT
        primes = [check_prime(p, limit) for p in primes]
        if not primes:
            raise ValueError("need at least one prime")
        if method == "modp":
            ranks = [sum(_block_rank(b, values, p) for b in blocks) for p in primes]
        else:
            primes = primes[:1]
            ranks = [rank_mod_p_frontal(rows, cols, values, (m, n), primes[0], order)]
        rank = max(ranks)
        log2_h = _log2_hadamard(np.asarray(rows, np.int64).ravel(),
                                np.asarray(cols, np.int64).ravel(), values)
        details.update(primes=primes, ranks_mod_p=ranks, log2_hadamard=log2_h,
                       ranks_disagree=len(set(ranks)) > 1)
        if random_choice:
            bits = FLINT_BITS if method == "modp" else KERNEL_BITS
            details["failure_probability_bound"] = failure_bound(log2_h, len(primes), bits)
    else:
        raise ValueError(f"method must be 'modp', 'fmpz' or 'frontal', got {method!r}")
    return RankResult(rank, n, n - rank, method, time.perf_counter() - t0, details=details)


def exact_rank(
    network: ContactNetwork, contacts: ArrayLike, grains: ArrayLike,
    stress_rows: bool = False, *,
    method: Literal["modp", "fmpz", "frontal"] = "modp",
    primes: Sequence[int] | None = None,
    seed: int | None = None,
    order: ArrayLike | None = None,
    positions_override: Any | Callable[[NDArray, NDArray], Any] | None = None,
    box_override: Any | None = None,
) -> RankResult:
    """Exact rank of ``A(R)`` (columns ``contacts``, rows of ``grains``) as stored.

    Builds :func:`integer_matrix` (``contacts``, ``grains``, ``stress_rows`` and the
    overrides as there) and ranks it with :func:`rank_of_integer_matrix` (``method``,
    ``primes``, ``seed``, ``order`` as there). ``seconds`` includes the build;
    ``details["build_seconds"]`` is the build alone.

    Examples
    --------
    Thirty overlapping disks; the whole periodic system with its stress rows:

    >>> net = overlapping_network(30, 5, seed=0)
    >>> grains, contacts = np.flatnonzero(~net.rattler), np.arange(net.n_contacts)
    >>> r = exact_rank(net, contacts, grains, stress_rows=True)
    >>> r.n_columns, r.rank, r.details["ranks_mod_p"]
    (68, 43, [43, 43])
    >>> exact_rank(net, contacts, grains, stress_rows=True, method="fmpz").rank
    43
    """
    t0 = time.perf_counter()
    rows, cols, values, shape = integer_matrix(
        network, contacts, grains, stress_rows,
        positions_override=positions_override, box_override=box_override)
    t_build = time.perf_counter() - t0
    res = rank_of_integer_matrix(rows, cols, values, shape, method=method, primes=primes,
                                 seed=seed, order=order)
    details = {**res.details, "build_seconds": t_build, "stress_rows": bool(stress_rows)}
    return RankResult(res.rank, res.n_columns, res.nullity, res.method,
                      time.perf_counter() - t0, details=details)


def exact_basis(
    network: ContactNetwork, contacts: ArrayLike, grains: ArrayLike,
    stress_rows: bool = False, *, center: ArrayLike | None = None, seed: int | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Rows and columns of a non-singular ``r x r`` submatrix of ``A(R)``, ``r`` its exact rank.

    One frontal pass over ``F_p`` (:func:`rigidpts.rank.frontal.basis_pivots_mod_p`, ``p`` a
    random 50-bit prime from ``seed``) on the integer matrix of :func:`integer_matrix`,
    columns inserted along the sweep line of :func:`rigidpts.rank.echelon.sweep_order` about
    ``center`` (default the box centre; the region's centre keeps the front smallest). The
    columns are the greedy basis in that order, the rows a row basis (so ``A`` and ``A``
    restricted to those rows have the same null space: what
    :func:`rigidpts.sampling.null_space.projected_null_space` uses). Wrong only if ``p``
    divides a fixed non-zero minor (the bound of :func:`rank_of_integer_matrix`,
    ``"frontal"``).

    Examples
    --------
    >>> net = overlapping_network(30, 5, seed=0)
    >>> grains, contacts = np.flatnonzero(~net.rattler), np.arange(net.n_contacts)
    >>> rows, cols = exact_basis(net, contacts, grains, stress_rows=True)
    >>> len(rows), len(cols), exact_rank(net, contacts, grains, stress_rows=True).rank
    (43, 43, 43)
    """
    contacts = np.asarray(contacts, dtype=np.int64)
    rows, cols, values, shape = integer_matrix(network, contacts, grains, stress_rows)
    center = network.packing.box / 2 if center is None else center
    (p,) = random_primes(1, seed, bits=KERNEL_BITS)
    return basis_pivots_mod_p(rows, cols, values, shape, p,
                              sweep_order(network, contacts, center))
