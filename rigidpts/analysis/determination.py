"""Which contact forces of a region are fixed: recursive local determination and the exact
determined set.

A variable contact is *determined* when its force is the same in every solution of
``A(R) f = b(R)``: every null vector of ``A(R)`` vanishes on it, i.e. its column is a coloop
of the column matroid. :func:`determined_set` computes this exactly (mod a ~50-bit prime,
see :mod:`rigidpts.analysis.matroid`), block by block.

:func:`local_determination` is the paper's recursive algorithm (the red regions): repeatedly
take a constraint grain with at most two still-unknown forces, determine them from its two
equations and mark it consumed, until nothing changes. It is purely combinatorial plus one
exact test: two unknowns along parallel directions cannot both be found (only their sum or
difference is), which is decided from the exact cross product of the integer separations,
never from a float threshold. It is sound: the forces it determines are determined (each is
a function of known forces), so ``D_red`` is a subset of the exact determined set.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rigidpts.analysis.matroid import (
    default_primes,
    echelon_mod_p,
    fundamental_circuits,
    integer_separations,
    region_integer_matrix,
    sweep_order,
)
from rigidpts.rank.numeric import connected_blocks
from rigidpts.region import Region

__all__ = [
    "LocalDetermination",
    "DeterminedSet",
    "local_determination",
    "determined_set",
]

# -- recursive local determination --------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LocalDetermination:
    """Outcome of recursive local determination on one region.

    Attributes
    ----------
    determined : ndarray of bool
        Per variable contact (region column order): determined locally (``D_red``).
    consumed : ndarray of bool
        Per constraint grain (region row order): consumed (``G_red``).
    round : ndarray of int64
        Per variable contact: the generation in which it was determined (1 = from a grain
        that had at most two unknowns from the start), ``0`` if never.
    values : ndarray of float64
        The forces the local solves produced (NaN where not determined); they reproduce
        ``f0`` up to the packing's residual amplified by the 2x2 conditioning.
    max_residual : float
        Largest leftover-equation residual of a consumed grain over ``mean(f0)`` (the
        consistency check of an over-determined grain; ~ the packing residual).
    n_parallel : int
        Grains that were left with exactly two parallel unknowns at the end.
    seconds : float
    """

    determined: NDArray[np.bool_]
    consumed: NDArray[np.bool_]
    round: NDArray[np.int64]
    values: NDArray[np.float64]
    max_residual: float
    n_parallel: int
    seconds: float

    @property
    def n_determined(self) -> int:
        """``|D_red|``."""
        return int(np.count_nonzero(self.determined))

    @property
    def n_consumed(self) -> int:
        """``|G_red|``."""
        return int(np.count_nonzero(self.consumed))

    @property
    def dn_local(self) -> int:
        """``2 |G_red| - |D_red|``: equations of consumed grains minus forces they fixed."""
        return 2 * self.n_consumed - self.n_determined


def _csr(n: int, ends: NDArray, items: NDArray) -> tuple[NDArray, NDArray]:
    order = np.argsort(ends, kind="stable")
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.add.at(ptr, ends + 1, 1)
    return np.cumsum(ptr), items[order]


def local_determination(region: Region) -> LocalDetermination:
    """The paper's recursive local determination (red contacts and grains).

    A grain is consumed when it has at most two unknown variable contacts, except exactly
    two along parallel lines (exact integer cross product zero). Its unknowns become known
    and their other ends are re-examined; the closure does not depend on the order.

    Examples
    --------
    >>> import numpy as np
    >>> from rigidpts.network import ContactNetwork
    >>> from rigidpts.packing import Packing
    >>> from rigidpts.region import Boundary
    >>> rng = np.random.default_rng(3)
    >>> net = ContactNetwork.from_packing(
    ...     Packing(rng.uniform(0, 7, (70, 2)), np.full(70, 0.6), [7.0, 7.0]))
    >>> loc = local_determination(Region(net, Boundary(3.0, (3.5, 3.5))))
    >>> loc.dn_local == 2 * loc.n_consumed - loc.n_determined
    True
    """
    t0 = time.perf_counter()
    net = region.network
    N = net.packing.n
    cols = region.contacts
    grains = region.grains
    n_cols = len(cols)
    col_of = np.full(net.n_contacts, -1, dtype=np.int64)
    col_of[cols] = np.arange(n_cols)
    row_of = np.full(N, -1, dtype=np.int64)
    row_of[grains] = np.arange(len(grains))
    # every network contact of every grain (fixed ones feed the right-hand side)
    all_c = np.arange(net.n_contacts, dtype=np.int64)
    ptr, adj = _csr(N, np.concatenate([net.i, net.j]), np.concatenate([all_c, all_c]))
    ptr, adj = ptr.tolist(), adj.tolist()
    col_list = col_of.tolist()
    ci, cj = net.i.tolist(), net.j.tolist()
    normal = net.normal.tolist()
    f0 = net.force.tolist()
    D = integer_separations(net) if n_cols else None

    known = [False] * n_cols
    gen = [0] * n_cols
    values = [float("nan")] * n_cols
    consumed = [False] * len(grains)
    level = [0] * len(grains)  # generation at which a grain was queued
    unknown = [0] * len(grains)
    for g_row, g in enumerate(grains.tolist()):
        unknown[g_row] = sum(1 for c in adj[ptr[g]:ptr[g + 1]] if col_list[c] >= 0)
    queue = deque(r for r in range(len(grains)) if unknown[r] <= 2)
    for r in queue:
        level[r] = 1
    scale = float(np.mean(net.force)) if net.n_contacts else 1.0
    max_res = 0.0
    while queue:
        r = queue.popleft()
        if consumed[r] or unknown[r] > 2:
            continue
        g = int(grains[r])
        unk = [c for c in adj[ptr[g]:ptr[g + 1]] if col_list[c] >= 0 and not known[col_list[c]]]
        if len(unk) == 2:
            (ax, ay), (bx, by) = D[unk[0]], D[unk[1]]
            if ax * by - ay * bx == 0:
                continue  # parallel: only one combination is fixed; re-queued if one drops
        consumed[r] = True
        # local solve: sum over g's contacts of sign * n * f = 0, unknowns on the left
        rhs_x = rhs_y = 0.0
        for c in adj[ptr[g]:ptr[g + 1]]:
            k = col_list[c]
            if k >= 0 and not known[k]:
                continue
            f = values[k] if k >= 0 else f0[c]
            s = -1.0 if ci[c] == g else 1.0
            rhs_x -= s * f * normal[c][0]
            rhs_y -= s * f * normal[c][1]
        vec = [((-1.0 if ci[c] == g else 1.0) * normal[c][0],
                (-1.0 if ci[c] == g else 1.0) * normal[c][1]) for c in unk]
        if len(unk) == 2:
            (a, c_), (b, d) = vec
            det = a * d - b * c_
            sol = [(rhs_x * d - b * rhs_y) / det, (a * rhs_y - c_ * rhs_x) / det]
            res = 0.0
        elif len(unk) == 1:
            sol = [vec[0][0] * rhs_x + vec[0][1] * rhs_y]
            res = float(np.hypot(rhs_x - sol[0] * vec[0][0], rhs_y - sol[0] * vec[0][1]))
        else:
            sol = []
            res = float(np.hypot(rhs_x, rhs_y))
        max_res = max(max_res, res / scale)
        for c, f in zip(unk, sol, strict=True):
            k = col_list[c]
            known[k] = True
            gen[k] = level[r]
            values[k] = f
            h = cj[c] if ci[c] == g else ci[c]
            hr = int(row_of[h])
            unknown[hr] -= 1
            if not consumed[hr] and unknown[hr] <= 2:
                level[hr] = level[r] + 1
                queue.append(hr)
    n_parallel = sum(1 for r in range(len(grains)) if not consumed[r] and unknown[r] == 2)
    return LocalDetermination(
        determined=np.array(known, dtype=bool),
        consumed=np.array(consumed, dtype=bool),
        round=np.array(gen, dtype=np.int64),
        values=np.array(values, dtype=np.float64),
        max_residual=max_res,
        n_parallel=int(n_parallel),
        seconds=time.perf_counter() - t0,
    )


# -- the exact determined set -------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class DeterminedSet:
    """Exact coloops of ``A(R)`` and the fundamental circuits that certify the others.

    Attributes
    ----------
    determined : ndarray of bool
        Per variable contact (region column order): every null vector vanishes on it.
    circuit_free, circuit_member : ndarray of int64
        Region column indices: ``circuit_member`` lies in the fundamental circuit of the
        non-basis column ``circuit_free`` (with respect to the greedy basis in sweep order
        inside each block). Only undetermined columns appear.
    rank : int
        Rank of ``A(R)`` over ``F_p`` (``|D_red|`` plus the rank of the reduced system).
    prime : int
    n_blocks, largest_block : int, (int, int)
        Independent blocks of the reduced system and the biggest one's shape.
    seconds : float
    """

    determined: NDArray[np.bool_]
    circuit_free: NDArray[np.int64]
    circuit_member: NDArray[np.int64]
    rank: int
    prime: int
    n_blocks: int
    largest_block: tuple[int, int]
    seconds: float
    details: dict = field(default_factory=dict)

    @property
    def nullity(self) -> int:
        """``n - rank``: the number of fundamental circuits."""
        return int(len(self.determined) - self.rank)


def determined_set(region: Region, local: LocalDetermination | None = None,
                   prime: int | None = None) -> DeterminedSet:
    """Exact determined contacts of a region (the coloops of its column matroid).

    Null vectors vanish on the locally determined contacts, and consumed grains have no
    other variable contact, so only the reduced system (unconsumed grains x contacts not
    locally determined; plus the stress rows for the whole system) is eliminated, block by
    connected block, in reduced echelon form mod ``prime``.

    Examples
    --------
    >>> import numpy as np
    >>> from rigidpts.network import ContactNetwork
    >>> from rigidpts.packing import Packing
    >>> from rigidpts.region import Boundary
    >>> rng = np.random.default_rng(3)
    >>> net = ContactNetwork.from_packing(
    ...     Packing(rng.uniform(0, 7, (70, 2)), np.full(70, 0.6), [7.0, 7.0]))
    >>> region = Region(net, Boundary(4.0, (3.5, 3.5)))
    >>> ds = determined_set(region)
    >>> ds.nullity == region.n_contacts - ds.rank
    True
    """
    t0 = time.perf_counter()
    net = region.network
    local = local_determination(region) if local is None else local
    prime = default_primes()[0] if prime is None else int(prime)
    n_cols = region.n_contacts
    keep_cols = np.flatnonzero(~local.determined)
    keep_rows = np.flatnonzero(~local.consumed)
    determined = local.determined.copy()
    free_all: list[NDArray] = []
    member_all: list[NDArray] = []
    rank = local.n_determined
    n_blocks, largest = 0, (0, 0)
    if len(keep_cols):
        contacts = region.contacts[keep_cols]
        rows, cols, vals, shape = region_integer_matrix(
            net, contacts, region.grains[keep_rows], stress_rows=region.is_whole)
        order = sweep_order(net, contacts, region.boundary.center)
        rank_pos = np.empty(len(order), dtype=np.int64)
        rank_pos[order] = np.arange(len(order))
        blocks = connected_blocks(rows, cols, shape)
        n_blocks = len(blocks)
        for b in blocks:
            if len(b.rows) * len(b.cols) > largest[0] * largest[1]:
                largest = (len(b.rows), len(b.cols))
            bvals = [vals[e] for e in b.entries.tolist()]
            local_order = np.argsort(rank_pos[b.cols], kind="stable")
            ech = echelon_mod_p(b.local_rows, b.local_cols, bvals, (len(b.rows), len(b.cols)),
                                prime, local_order)
            free, member, coloop = fundamental_circuits(ech)
            rank += ech.rank
            determined[keep_cols[b.cols[ech.cols[coloop]]]] = True
            free_all.append(keep_cols[b.cols[free]])
            member_all.append(keep_cols[b.cols[member]])
        # columns with no entry cannot occur (every contact has a non-zero separation)
    cat = (lambda xs: np.concatenate(xs) if xs else np.zeros(0, np.int64))  # noqa: E731
    return DeterminedSet(determined, cat(free_all), cat(member_all), int(rank), prime,
                         n_blocks, largest, time.perf_counter() - t0,
                         {"n_reduced_columns": int(len(keep_cols)),
                          "n_reduced_grains": int(len(keep_rows)), "n_columns": n_cols})
