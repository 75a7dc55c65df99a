"""Exact nullities of nested squares at one centre, in one frontal pass (see ``frontal``).

Columns are the exact contact separations: float64 coordinates are dyadic rationals, so
``D = 2^K (x_j + shift L - x_i)`` is an integer for a common ``K``. Scaling column ``c`` by
``|d_c|`` and every force row by ``2^K`` (stress rows by ``2^2K``) leaves the rank unchanged
and removes square roots: force rows get ``-D`` at ``i`` and ``+D`` at ``j``, stress rows
``D^a D^b``. The rank of this integer matrix is the rank of ``A(R)`` for the configuration
exactly as stored.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import flint
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.network import ContactNetwork
from rigidpts.rank.exact import DEFAULT_SEED, exact_integer_state, random_primes
from rigidpts.rank.frontal import (
    DEFAULT_PRIME,
    EVENT_CLOSE,
    EVENT_INSERT,
    EVENT_RECORD,
    run_frontal,
)
from rigidpts.region import contact_entry_sizes, entry_sizes

__all__ = ["exact_separations", "random_separations", "IncrementalRanks", "incremental_ranks"]


def exact_separations(network: ContactNetwork) -> tuple[NDArray[np.object_], int]:
    """Integer separations ``D = 2^K (x_j + shift L - x_i)`` as Python ints, shape (n, 2).

    Returns ``(D, K)``. Exact: no rounding happens anywhere.

    Examples
    --------
    >>> from rigidpts.packing import Packing
    >>> p = Packing([[0.25, 1.0], [1.0, 1.0], [2.5, 1.0]], [0.5] * 3, [3.0, 3.0])
    >>> D, K = exact_separations(ContactNetwork.from_packing(p))
    >>> D.shape, K
    ((0, 2), 2)
    """
    X, L, K = exact_integer_state(network.packing)
    D = X[network.j] + network.shift.astype(object) * L - X[network.i]
    return D.reshape(-1, 2), K


def random_separations(network: ContactNetwork, p: int, seed: int | None = 0) -> NDArray:
    """Separations ``P_j + shift * Lambda - P_i`` for random positions ``P`` and a random
    lattice ``Lambda`` in ``F_p``: the same combinatorics and periodic shifts, generic
    geometry. The rank of these columns is the generic rank with probability at least
    ``1 - (r + 3) / p`` (Schwartz-Zippel; an ``r x r`` minor has degree at most ``r + 3``).
    """
    rng = np.random.default_rng(seed)
    P = rng.integers(0, p, size=(network.packing.n, 2)).astype(object)
    lam = rng.integers(0, p, size=2).astype(object)
    D = P[network.j] + network.shift.astype(object) * lam - P[network.i]
    return D.reshape(-1, 2)


def _columns_mod_p(
    network: ContactNetwork, stress_rows: bool, p: int, D: NDArray | None = None
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """CSC arrays (ptr, rows, values mod p) of the integer columns on global rows 2g, 2g+1
    (stress rows at 2N, 2N+1, 2N+2), from separations ``D`` (exact ones by default)."""
    if D is None:
        D, _ = exact_separations(network)
    n = network.n_contacts
    dx = np.array([int(v) % p for v in D[:, 0]], dtype=np.int64) if n else np.zeros(0, np.int64)
    dy = np.array([int(v) % p for v in D[:, 1]], dtype=np.int64) if n else np.zeros(0, np.int64)
    neg = lambda v: (p - v) % p  # noqa: E731
    i, j = network.i, network.j
    rows = [2 * i, 2 * i + 1, 2 * j, 2 * j + 1]
    vals = [neg(dx), neg(dy), dx, dy]
    if stress_rows:
        N2 = 2 * network.packing.n
        sxx = np.array([(int(a) * int(a)) % p for a in D[:, 0]], dtype=np.int64)
        sxy = np.array([(int(a) * int(b)) % p for a, b in D], dtype=np.int64)
        syy = np.array([(int(b) * int(b)) % p for b in D[:, 1]], dtype=np.int64)
        rows += [np.full(n, N2 + k, np.int64) for k in range(3)]
        vals += [sxx.reshape(n), sxy.reshape(n), syy.reshape(n)]
    per = len(rows)
    col_rows = np.stack(rows, axis=1).reshape(-1).astype(np.int64)
    col_vals = np.stack(vals, axis=1).reshape(-1).astype(np.int64)
    col_ptr = np.arange(0, per * n + 1, per, dtype=np.int64)
    return col_ptr, col_rows, col_vals


@dataclass(frozen=True)
class IncrementalRanks:
    """Exact ranks of ``A(R)`` for nested squares at one centre.

    ``sizes[k]`` gives ``n_contacts[k]`` variable contacts and ``rank[k]``;
    ``independent[c]`` says whether contact ``c`` (network index) was independent of the
    contacts inserted before it (``False`` for contacts never inserted).
    """

    sizes: NDArray[np.float64]
    n_contacts: NDArray[np.int64]
    rank: NDArray[np.int64]
    independent: NDArray[np.bool_]
    peak_front: int
    prime: int
    seconds: float
    details: dict = field(default_factory=dict)

    @property
    def nullity(self) -> NDArray[np.int64]:
        """``n(R) - rank A(R)`` per size."""
        return self.n_contacts - self.rank


def incremental_ranks(
    network: ContactNetwork,
    center: ArrayLike,
    sizes: ArrayLike,
    *,
    stress_rows: bool = False,
    prime: int | None = None,
    seed: int | None = None,
    generic: bool = False,
) -> IncrementalRanks:
    """Exact (mod ``prime``) ranks of ``A(R)`` for every size, in one pass.

    With ``stress_rows`` the three stress rows are attached to every column; that is the
    whole-system matrix once every contact is in (pass a size above ``max(L)``, which
    inserts every contact). The prime is drawn uniformly from the primes in
    ``[2^49, 2^50)`` with ``seed`` (reproducible by default), unless given. With
    ``generic`` the columns use :func:`random_separations` (same seed): the generic rank.

    Examples
    --------
    >>> import numpy as np
    >>> from rigidpts.packing import Packing
    >>> rng = np.random.default_rng(2)
    >>> net = ContactNetwork.from_packing(
    ...     Packing(rng.uniform(0, 6, (60, 2)), np.full(60, 0.6), [6.0, 6.0]))
    >>> res = incremental_ranks(net, (3.0, 3.0), [2.0, 4.0, 5.9])
    >>> bool(np.all(np.diff(res.nullity) >= 0))   # nullity never decreases with R
    True
    """
    t0 = time.perf_counter()
    if prime is None:
        prime = random_primes(1, seed, bits=50)[0]
    if not (2 < prime <= DEFAULT_PRIME and flint.fmpz(prime).is_prime()):
        raise ValueError(f"the frontal pass needs a prime below 2^50, got {prime}")
    sizes = np.asarray(sizes, dtype=float)
    if sizes.ndim != 1:
        raise ValueError("sizes must be a 1-d sequence")
    order_sizes = np.argsort(sizes, kind="stable")
    # a size >= max(L) is the whole system: its record comes after every contact is in
    whole = sizes >= network.packing.box.max()
    if stress_rows and not whole.all():
        raise ValueError("stress rows belong to the whole system only: every size must be"
                         " >= max(L) when stress_rows=True")
    limit = np.inf if whole.any() else (sizes.max() if len(sizes) else 0.0)
    g_entry = entry_sizes(network, center)
    c_entry = contact_entry_sizes(network, center)
    ins = np.flatnonzero(c_entry < limit)
    closing = np.flatnonzero(g_entry < limit)
    rec_thr = np.where(whole, np.inf, sizes)[order_sizes]
    # records first, then inserts, then closes at equal thresholds (regions use R > entry);
    # records are emitted in ascending size, record k belonging to sizes[order_sizes[k]]
    thr = np.concatenate([rec_thr, c_entry[ins], g_entry[closing], g_entry[closing]])
    kind = np.concatenate([
        np.full(len(sizes), EVENT_RECORD), np.full(len(ins), EVENT_INSERT),
        np.full(2 * len(closing), EVENT_CLOSE),
    ]).astype(np.int64)
    index = np.concatenate([np.arange(len(sizes)), ins, 2 * closing, 2 * closing + 1])
    order = np.lexsort((kind, thr))
    ev_type, ev_index = kind[order], index[order]
    n_rows = 2 * network.packing.n + (3 if stress_rows else 0)
    D = random_separations(network, prime, DEFAULT_SEED if seed is None else seed) \
        if generic else None
    col_ptr, col_rows, col_vals = _columns_mod_p(network, stress_rows, prime, D)
    capacity = _front_capacity(network, ev_type, ev_index) + (3 if stress_rows else 0) + 2
    rec_n, rec_rank, independent, peak = run_frontal(
        col_ptr, col_rows, col_vals, n_rows, ev_type, ev_index, np.int64(prime), capacity
    )
    n_out = np.empty(len(sizes), np.int64)
    r_out = np.empty(len(sizes), np.int64)
    n_out[order_sizes] = rec_n
    r_out[order_sizes] = rec_rank
    return IncrementalRanks(sizes, n_out, r_out, independent, int(peak), int(prime),
                            time.perf_counter() - t0)


def _front_capacity(network: ContactNetwork, ev_type: NDArray, ev_index: NDArray) -> int:
    """Peak number of simultaneously open rows (a row opens with its grain's first column
    and closes when the grain becomes interior)."""
    n = network.packing.n
    pos = np.arange(len(ev_type))
    big = len(ev_type) + 1
    first = np.full(n, big)
    ins = ev_type == EVENT_INSERT
    c, at = ev_index[ins], pos[ins]
    np.minimum.at(first, network.i[c], at)
    np.minimum.at(first, network.j[c], at)
    close = np.full(n, big)
    cl = ev_type == EVENT_CLOSE
    close[ev_index[cl] // 2] = pos[cl]
    opened = first < big
    delta = np.zeros(big + 1, np.int64)
    np.add.at(delta, first[opened], 2)
    np.add.at(delta, close[opened], -2)
    return int(np.cumsum(delta).max()) if opened.any() else 0
