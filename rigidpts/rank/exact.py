"""Exact rank of ``A(R)`` for the configuration exactly as stored.

Every float64 is a dyadic rational ``M * 2**E``. With ``K`` the largest number of binary
fraction digits among the coordinates and box lengths, ``X = 2**K x`` and ``B = 2**K L`` are
integers, and so is every contact separation ``D = X_j + shift * B - X_i = 2**K d``, computed
exactly (never from the rounded float ``vector``). Column ``c`` of ``A`` is ``1/|d_c|`` times
the column with force entries ``-/+ d_c`` and stress entries ``d^a d^b``; scaling columns by
``2**K |d_c|`` and the stress rows by ``2**K`` does not change the rank, and gives the
integer matrix

    force rows of ``i``: ``-D``,  force rows of ``j``: ``+D``,  stress rows: ``D^a D^b``

(:func:`integer_matrix`), free of square roots. Its rank over ``Q`` is computed

- ``method="modp"`` (default): modulo two random 63-bit primes with flint's ``nmod_mat``,
  taking the larger rank. A rank mod ``p`` never exceeds the rank over ``Q`` and equals it
  unless ``p`` divides a fixed nonzero maximal minor; see :func:`rank_of_integer_matrix` for
  the probability bound, computed per matrix and reported in ``details``;
- ``method="fmpz"``: fraction-free elimination over the integers (``fmpz_mat.rank``),
  deterministic, practical up to a few hundred unknowns.

Both first split the matrix into independent blocks
(:func:`rigidpts.rank.numeric.connected_blocks`); the rank is the sum of the block ranks.
"""

from __future__ import annotations

import math
import operator
import random
import time
from collections.abc import Callable, Sequence
from typing import Any, Literal

import flint
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.network import ContactNetwork
from rigidpts.packing.model import Packing
from rigidpts.rank.numeric import Block, connected_blocks
from rigidpts.rank.result import RankResult

__all__ = [
    "DEFAULT_PRIME_BITS",
    "DEFAULT_SEED",
    "exact_integer_state",
    "exact_rank",
    "failure_bound",
    "integer_matrix",
    "integer_matrix_from_geometry",
    "random_primes",
    "rank_mod_p",
    "rank_of_integer_matrix",
]

DEFAULT_PRIME_BITS = 63
"""Primes are drawn uniformly from ``[2**62, 2**63)`` (they fit an ``nmod_mat`` word)."""
DEFAULT_SEED = 1_729
"""Seed used when ``seed=None``, so that exact ranks are reproducible."""

IntegerMatrix = tuple[NDArray[np.int64], NDArray[np.int64], list[int], tuple[int, int]]


def random_primes(count: int = 2, seed: int | None = None,
                  bits: int = DEFAULT_PRIME_BITS) -> list[int]:
    """``count`` distinct primes drawn uniformly from ``[2**(bits-1), 2**bits)``.

    Rejection sampling: random odd ``bits``-bit numbers are tested with flint's
    ``is_prime`` (a proof for numbers below ``2**64``) until ``count`` primes are found,
    so each accepted prime is uniform among the primes of the range.

    Examples
    --------
    >>> ps = random_primes(2, seed=0)
    >>> len(ps), all(2**62 <= p < 2**63 for p in ps), ps == random_primes(2, seed=0)
    (2, True, True)
    """
    if not 3 <= bits <= 64:
        raise ValueError(f"bits must be in [3, 64] (a word-size modulus), got {bits}")
    rng = random.Random(DEFAULT_SEED if seed is None else seed)
    out: list[int] = []
    while len(out) < count:
        cand = rng.getrandbits(bits - 1) | (1 << (bits - 1)) | 1
        if cand not in out and flint.fmpz(cand).is_prime():
            out.append(cand)
    return out


def _float_to_ratio(v: float) -> tuple[int, int]:
    num, den = float(v).as_integer_ratio()
    return num, den.bit_length() - 1  # den is a power of two


def exact_integer_state(packing: Packing) -> tuple[NDArray[np.object_], NDArray[np.object_], int]:
    """Positions and box as exact integers in units of ``2**-K``.

    Returns
    -------
    pos_int : ndarray of Python int, shape (N, 2)
        ``2**K * positions``, exactly.
    box_int : ndarray of Python int, shape (2,)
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
    box = np.empty(2, dtype=object)
    box[:] = [num << (k - e) for num, e in boxr]
    return pos.reshape(-1, 2), box, k


def _as_int_list(name: str, value: Any, ndim: int) -> list:
    """Exact Python ints from an int or object array: (N, 2) rows if ndim == 2, else (2,)."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuO":
        raise TypeError(f"{name} must hold exact integers, got dtype {arr.dtype}")
    want = "(N, 2)" if ndim == 2 else "(2,)"
    if (arr.ndim != 2 or arr.shape[1] != 2) if ndim == 2 else arr.shape != (2,):
        raise ValueError(f"{name} has shape {arr.shape}, expected {want}")
    flat = arr.ravel().tolist()
    for x in flat:
        if isinstance(x, bool) or not isinstance(x, int | np.integer):
            raise TypeError(f"{name} must hold exact integers, found {x!r}")
    flat = [int(x) for x in flat]
    return flat if ndim == 1 else [flat[k:k + 2] for k in range(0, len(flat), 2)]


def integer_matrix_from_geometry(
    i: ArrayLike, j: ArrayLike, shift: ArrayLike, pos_int: Any, box_int: Any,
    contacts: ArrayLike, grains: ArrayLike, stress_rows: bool = False,
) -> IntegerMatrix:
    """The integer (``|d|``-scaled) ``A(R)`` from integer positions and box.

    Parameters
    ----------
    i, j : array_like of int, shape (n,)
        Contact end grains (the network's arrays).
    shift : array_like of int, shape (n, 2)
        Image shifts: ``D = X_j + shift * B - X_i``.
    pos_int : array_like of int, shape (N, 2)
        Exact integer positions (int64 or Python ints; any scale, e.g. random integers
        for a generic rank).
    box_int : array_like of int, shape (2,)
        Exact integer box lengths in the same units.
    contacts : array_like of int
        Contact indices; column ``k`` is ``contacts[k]``.
    grains : array_like of int
        Distinct constraint grains; rows ``2k``, ``2k+1`` (x, y) belong to ``grains[k]``.
    stress_rows : bool
        Append three rows ``D^x D^x``, ``D^x D^y``, ``D^y D^y`` (xx, xy, yy).

    Returns
    -------
    rows, cols : ndarray of int64
        Coordinates of the nonzero entries (no duplicates).
    values : list of int
        The entries, exact Python integers.
    shape : (int, int)
        ``(2 * len(grains) + 3 * stress_rows, len(contacts))``.

    Examples
    --------
    A unit-spaced triangle of three grains, all rows kept:

    >>> r, c, v, shape = integer_matrix_from_geometry(
    ...     [0, 0, 1], [1, 2, 2], [[0, 0]] * 3, [[0, 0], [2, 0], [1, 2]], [10, 10],
    ...     [0, 1, 2], [0, 1, 2])
    >>> shape, len(v), v[:4]
    ((6, 3), 10, [-2, 2, -1, -2])
    """
    ii = np.asarray(i, dtype=np.int64).ravel().tolist()
    jj = np.asarray(j, dtype=np.int64).ravel().tolist()
    ss = np.asarray(shift, dtype=np.int64).reshape(-1, 2).tolist()
    if not len(ii) == len(jj) == len(ss):
        raise ValueError("i, j and shift must describe the same number of contacts")
    pos = _as_int_list("pos_int", pos_int, 2)
    bx, by = _as_int_list("box_int", box_int, 1)
    n_grains = len(pos)
    contacts = np.asarray(contacts, dtype=np.int64).ravel()
    grains = np.asarray(grains, dtype=np.int64).ravel()
    if len(contacts) and (contacts.min() < 0 or contacts.max() >= len(ii)):
        raise ValueError(f"contact index out of range [0, {len(ii)})")
    if len(grains) and (grains.min() < 0 or grains.max() >= n_grains):
        raise ValueError(f"grain index out of range [0, {n_grains})")
    if len(np.unique(grains)) != len(grains):
        raise ValueError("grains must be distinct")
    row_of = np.full(n_grains, -1, dtype=np.int64)
    row_of[grains] = np.arange(len(grains))
    row_of = row_of.tolist()
    s0 = 2 * len(grains)
    rows: list[int] = []
    cols: list[int] = []
    vals: list[int] = []

    def put(r: int, col: int, v: int) -> None:
        if v:
            rows.append(r)
            cols.append(col)
            vals.append(v)

    for col, c in enumerate(contacts.tolist()):
        a, b = ii[c], jj[c]
        dx = pos[b][0] + ss[c][0] * bx - pos[a][0]
        dy = pos[b][1] + ss[c][1] * by - pos[a][1]
        if a != b:  # a self-image contact exerts no net force on its grain
            for g, sign in ((a, -1), (b, 1)):
                k = row_of[g]
                if k >= 0:
                    put(2 * k, col, sign * dx)
                    put(2 * k + 1, col, sign * dy)
        if stress_rows:
            put(s0, col, dx * dx)
            put(s0 + 1, col, dx * dy)
            put(s0 + 2, col, dy * dy)
    shape = (s0 + 3 * bool(stress_rows), len(contacts))
    return np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64), vals, shape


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
    positions_override : array of int (N, 2), or callable, optional
        Replace the positions: an integer array (then ``box_override`` is required, in the
        same units), or ``f(pos_int, box_int) -> pos_int'`` receiving the exact integer
        state of :func:`exact_integer_state` and returning integer positions in its units.
    box_override : array of int (2,), optional
        Integer box to use with ``positions_override``.

    Returns
    -------
    rows, cols, values, shape
        As in :func:`integer_matrix_from_geometry`.
    """
    if positions_override is None:
        if box_override is not None:
            raise ValueError("box_override needs positions_override")
        pos, box, _ = exact_integer_state(network.packing)
    elif callable(positions_override):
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


def _check_prime(p: int) -> int:
    p = int(p)
    if not 2 <= p < 2**64 or not flint.fmpz(p).is_prime():
        raise ValueError(f"modulus must be a prime below 2**64, got {p}")
    return p


def rank_mod_p(rows: ArrayLike, cols: ArrayLike, values: Sequence[int],
               shape: tuple[int, int], p: int) -> int:
    """Rank over ``F_p`` of the integer matrix given by its nonzero entries.

    Each value is reduced with Python's ``int % p``; the matrix is split into
    :func:`~rigidpts.rank.numeric.connected_blocks`, and each block is a dense
    ``flint.nmod_mat``. The result is ``<=`` the rank over ``Q``.

    Examples
    --------
    >>> rank_mod_p([0, 0, 1, 1], [0, 1, 0, 1], [1, 2, 3, 6], (2, 2), 7)
    1
    >>> rank_mod_p([0, 0, 1, 1], [0, 1, 0, 1], [1, 2, 3, 13], (2, 2), 7)
    1
    """
    p = _check_prime(p)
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


def failure_bound(log2_minor: float, n_primes: int, bits: int = DEFAULT_PRIME_BITS) -> float:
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
    method: Literal["modp", "fmpz"] = "modp",
    primes: Sequence[int] | None = None,
    seed: int | None = None,
) -> RankResult:
    """Exact rank over ``Q`` of an integer matrix given by its nonzero entries.

    Parameters
    ----------
    rows, cols, values, shape
        As returned by :func:`integer_matrix` (values are Python ints of any size).
    method : {"modp", "fmpz"}
        ``"modp"``: the largest rank over ``F_p`` for the given ``primes`` (default: two
        primes from :func:`random_primes` with ``seed``). ``"fmpz"``: deterministic rank
        over the integers.
    primes : sequence of int, optional
        Primes below ``2**64`` to use with ``"modp"``.
    seed : int, optional
        Seed for the random primes (``None``: :data:`DEFAULT_SEED`, reproducible).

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
    elif method == "modp":
        random_choice = primes is None
        if random_choice:
            primes = random_primes(2, seed)
        primes = [_check_prime(p) for p in primes]
        if not primes:
            raise ValueError("need at least one prime")
        ranks = [sum(_block_rank(b, values, p) for b in blocks) for p in primes]
        rank = max(ranks)
        log2_h = _log2_hadamard(np.asarray(rows, np.int64).ravel(),
                                np.asarray(cols, np.int64).ravel(), values)
        details.update(primes=primes, ranks_mod_p=ranks, log2_hadamard=log2_h,
                       ranks_disagree=len(set(ranks)) > 1)
        if random_choice:
            details["failure_probability_bound"] = failure_bound(log2_h, len(primes))
    else:
        raise ValueError(f"method must be 'modp' or 'fmpz', got {method!r}")
    return RankResult(rank, n, n - rank, method, time.perf_counter() - t0, details=details)


def exact_rank(
    network: ContactNetwork, contacts: ArrayLike, grains: ArrayLike,
    stress_rows: bool = False, *,
    method: Literal["modp", "fmpz"] = "modp",
    primes: Sequence[int] | None = None,
    seed: int | None = None,
    positions_override: Any | Callable[[NDArray, NDArray], Any] | None = None,
    box_override: Any | None = None,
) -> RankResult:
    """Exact rank of ``A(R)`` (columns ``contacts``, rows of ``grains``) as stored.

    Builds :func:`integer_matrix` (``contacts``, ``grains``, ``stress_rows`` and the
    overrides as there) and ranks it with :func:`rank_of_integer_matrix` (``method``,
    ``primes``, ``seed`` as there). ``seconds`` includes the build;
    ``details["build_seconds"]`` is the build alone.

    Examples
    --------
    Thirty overlapping disks; the whole periodic system with its stress rows:

    >>> rng = np.random.default_rng(0)
    >>> net = ContactNetwork.from_packing(Packing(rng.uniform(0, 5, (30, 2)),
    ...                                           np.full(30, 0.6), [5.0, 5.0]))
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
                                 seed=seed)
    details = {**res.details, "build_seconds": t_build, "stress_rows": bool(stress_rows)}
    return RankResult(res.rank, res.n_columns, res.nullity, res.method,
                      time.perf_counter() - t0, details=details)
