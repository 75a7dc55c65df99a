"""Exact nullities of nested squares at one centre, in one frontal pass (see ``frontal``).

The columns are those of the integer matrix of :mod:`rigidpts.rank.integer` (exact
separations of the configuration as stored, so the rank is that of ``A(R)``), on global
rows: grain ``g`` owns rows ``k g .. k g + k - 1`` (``k = d``, or 3 for ellipses), the stress
rows follow all grains.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.network import ContactNetwork
from rigidpts.rank.frontal import (
    EVENT_CLOSE,
    EVENT_INSERT,
    EVENT_RECORD,
    columns_mod_p,
    run_frontal,
)
from rigidpts.rank.integer import (
    equilibrium_column,
    keeps_equilibrium_stress,
    network_integer_matrix,
)
from rigidpts.rank.primes import (
    DEFAULT_SEED,
    KERNEL_BITS,
    KERNEL_PRIME_LIMIT,
    check_prime,
    random_primes,
)
from rigidpts.region import contact_entry_sizes, entry_sizes

__all__ = ["IncrementalRanks", "incremental_ranks"]


def _global_columns(network: ContactNetwork, stress_rows: bool, p: int, generic_seed: int | None
                    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """CSC arrays (ptr, rows, values mod p) of every contact's column on global rows: the
    exact integer columns, or random ones (``generic_seed``, modulo ``p``)."""
    N = network.packing.n
    rows, cols, vals, _ = network_integer_matrix(
        network, np.arange(network.n_contacts), np.arange(N), stress_rows,
        generic_prime=None if generic_seed is None else p, seed=generic_seed)
    return columns_mod_p(rows, cols, vals, network.n_unknowns, p)


@dataclass(frozen=True)
class IncrementalRanks:
    """Exact ranks of ``A(R)`` for nested squares at one centre.

    ``sizes[k]`` gives ``n_contacts[k]`` variable columns and ``rank[k]``;
    ``independent[c]`` says whether column ``c`` (network index) was independent of the
    columns inserted before it (``False`` for those never inserted). The columns are the
    contacts, or with several unknowns per contact the unknowns
    (:attr:`rigidpts.network.ContactNetwork.unknown_network`).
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

    With ``stress_rows`` the ``d(d+1)/2`` stress rows are attached to every column; that is the
    whole-system matrix once every contact is in (pass a size above ``max(L)``, which
    inserts every contact). The prime is drawn uniformly from the primes in
    ``[2^49, 2^50)`` with ``seed`` (reproducible by default), unless given. With
    ``generic`` the columns use random geometry
    (:func:`~rigidpts.rank.integer.integer_columns`, same seed): the generic rank.

    Examples
    --------
    >>> net = overlapping_network(60, 6, seed=2)
    >>> res = incremental_ranks(net, (3.0, 3.0), [2.0, 4.0, 5.9])
    >>> bool(np.all(np.diff(res.nullity) >= 0))   # nullity never decreases with R
    True
    """
    t0 = time.perf_counter()
    network = network.unknown_network  # one column per contact, or per unknown
    if prime is None:
        prime = random_primes(1, seed, bits=KERNEL_BITS)[0]
    prime = check_prime(prime, KERNEL_PRIME_LIMIT, "the frontal pass's prime")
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
    k = network.rows_per_grain
    thr = np.concatenate([rec_thr, c_entry[ins]] + [g_entry[closing]] * k)
    kind = np.concatenate([
        np.full(len(sizes), EVENT_RECORD), np.full(len(ins), EVENT_INSERT),
        np.full(k * len(closing), EVENT_CLOSE),
    ]).astype(np.int64)
    index = np.concatenate([np.arange(len(sizes)), ins]
                           + [k * closing + a for a in range(k)])
    order = np.lexsort((kind, thr))
    ev_type, ev_index = kind[order], index[order]
    n_stress = network.grains.n_stress_rows if stress_rows else 0
    n_rows = k * network.packing.n + n_stress
    generic_seed = (DEFAULT_SEED if seed is None else seed) if generic else None
    col_ptr, col_rows, col_vals = _global_columns(network, stress_rows, prime, generic_seed)
    capacity = _front_capacity(network, ev_type, ev_index) + n_stress + 2
    rec_n, rec_rank, independent, peak, _ = run_frontal(
        col_ptr, col_rows, col_vals, n_rows, ev_type, ev_index, np.int64(prime), capacity
    )
    n_out = np.empty(len(sizes), np.int64)
    r_out = np.empty(len(sizes), np.int64)
    details = {}
    full = rec_n == network.n_contacts
    if not generic and not stress_rows and full.any() and keeps_equilibrium_stress(network):
        # a region with no boundary: f0 is a null vector that rounding may lose (see
        # rigidpts.rank.integer); rank A = rank A without a column where f0 is not zero
        inserted = ev_index[ev_type == EVENT_INSERT]
        last = int(inserted[-1])
        if network.force[last] != 0:  # that column: the rank before it was inserted
            if independent[last]:
                rec_rank = np.where(full, rec_rank - 1, rec_rank)
                independent = independent.copy()
                independent[last] = False
                details["equilibrium_stress"] = int(np.count_nonzero(full))
        else:  # f0 is zero there (a tangential force, an unloaded contact): rank once
            from rigidpts.rank.exact import exact_rank

            keep = np.delete(np.arange(network.n_contacts), equilibrium_column(network))
            grains = np.unique(np.concatenate([network.i, network.j]))
            rank = exact_rank(network, keep, grains[~network.fixed[grains]]).rank
            if rank < rec_rank[full][0]:
                rec_rank = np.where(full, rank, rec_rank)
                details["equilibrium_stress"] = int(np.count_nonzero(full))
    n_out[order_sizes] = rec_n
    r_out[order_sizes] = rec_rank
    return IncrementalRanks(sizes, n_out, r_out, independent, int(peak), int(prime),
                            time.perf_counter() - t0, details)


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
    d = network.rows_per_grain
    close = np.full(n, big)
    cl = ev_type == EVENT_CLOSE
    close[ev_index[cl] // d] = pos[cl]
    opened = first < big
    delta = np.zeros(big + 1, np.int64)
    np.add.at(delta, first[opened], d)
    np.add.at(delta, close[opened], -d)
    return int(np.cumsum(delta).max()) if opened.any() else 0
