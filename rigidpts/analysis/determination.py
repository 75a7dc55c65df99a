"""Which contact forces of a region are fixed: recursive local determination and the exact
determined set.

A variable contact is *determined* when its force is the same in every solution of
``A(R) f = b(R)``: every null vector of ``A(R)`` vanishes on it, i.e. its column is a coloop
of the column matroid. :func:`determined_set` computes this exactly (mod a ~50-bit prime,
see :mod:`rigidpts.rank.echelon`), block by block.

:func:`local_determination` is the paper's recursive algorithm (the red regions): repeatedly
take a constraint grain with at most ``d`` still-unknown forces (two in 2D), determine them
from its ``d`` equations (:func:`solve_local`) and mark it consumed, until nothing changes.
Ellipses have three equations per grain (force and torque), so up to three unknowns.
It is purely combinatorial plus one exact test: unknowns along linearly dependent
directions (two parallel contacts in 2D) cannot all be found (only a combination is), which
is decided from the exact integer separations (:func:`independent_directions`), never from
a float threshold. It is sound: the forces it determines are determined (each is
a function of known forces), so ``D_red`` is a subset of the exact determined set.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

import flint
import numpy as np
from numpy.typing import NDArray

from rigidpts.rank.echelon import echelon_mod_p, fundamental_circuits, sweep_order
from rigidpts.rank.exact import integer_matrix
from rigidpts.rank.integer import integer_columns
from rigidpts.rank.numeric import connected_blocks
from rigidpts.rank.primes import kernel_primes
from rigidpts.region import Region

__all__ = [
    "LocalDetermination",
    "DeterminedSet",
    "local_determination",
    "determined_set",
    "solve_local",
    "independent_directions",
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
        Grains left at the end with 2 to ``d`` unknowns along dependent directions (two
        parallel unknowns in 2D).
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

    rows_per_grain: int = 2

    @property
    def dn_local(self) -> int:
        """``k |G_red| - |D_red|`` with ``k`` rows per grain (``2 |G_red| - |D_red|`` for
        disks): equations of consumed grains minus forces they fixed."""
        return self.rows_per_grain * self.n_consumed - self.n_determined


def _csr(n: int, ends: NDArray, items: NDArray) -> tuple[NDArray, NDArray]:
    order = np.argsort(ends, kind="stable")
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.add.at(ptr, ends + 1, 1)
    return np.cumsum(ptr), items[order]


def independent_directions(D: list[list[int]]) -> bool:
    """Are these exact integer direction vectors (at most ``d`` of them, ``d`` components
    each) linearly independent?

    Examples
    --------
    >>> independent_directions([[2, 0], [0, 3]]), independent_directions([[2, 1], [-4, -2]])
    (True, False)
    >>> independent_directions([[1, 0, 0], [0, 1, 0], [1, 1, 0]])
    False
    """
    k = len(D)
    if k <= 1:
        return True  # a contact separation is never zero
    if k == 2 and len(D[0]) == 2:
        (ax, ay), (bx, by) = D
        return ax * by - ay * bx != 0
    return int(flint.fmpz_mat([[int(x) for x in row] for row in D]).rank()) == k


def solve_local(directions: list[tuple[float, ...]], rhs: tuple[float, ...]
                ) -> tuple[list[float], float]:
    """The forces of a grain's ``k <= d`` unknown contacts from its ``d`` equations.

    Solves ``sum_u f_u v_u = rhs`` (``v_u`` the signed unit normals of the unknowns as they
    push on the grain, ``rhs`` minus the known forces) for independent ``v_u``: by Cramer's
    rule when ``k = d = 2``, by projection when ``k = 1``, by least squares otherwise. Returns
    the forces and the residual ``|rhs - sum_u f_u v_u|`` of the equations left over (the
    consistency of an over-determined grain; zero when ``k = d``).

    Examples
    --------
    >>> solve_local([(1.0, 0.0), (0.0, 1.0)], (2.0, -1.0))
    ([2.0, -1.0], 0.0)
    >>> f, res = solve_local([(1.0, 0.0)], (2.0, 0.5))
    >>> f, res
    ([2.0], 0.5)
    """
    k, d = len(directions), len(rhs)
    if k == 2 and d == 2:
        (a, c_), (b, dd) = directions
        det = a * dd - b * c_
        return [(rhs[0] * dd - b * rhs[1]) / det, (a * rhs[1] - c_ * rhs[0]) / det], 0.0
    if k == 1 and d == 2:
        v = directions[0]
        f = v[0] * rhs[0] + v[1] * rhs[1]
        return [f], float(np.hypot(rhs[0] - f * v[0], rhs[1] - f * v[1]))
    if k == 0:
        return [], float(np.hypot.reduce(np.asarray(rhs, dtype=float)))
    V = np.asarray(directions, dtype=float).T  # (d, k)
    f = np.linalg.lstsq(V, np.asarray(rhs, dtype=float), rcond=None)[0]
    return f.tolist(), 0.0 if k == d else float(np.hypot.reduce(np.asarray(rhs) - V @ f))


def local_determination(region: Region) -> LocalDetermination:
    """The paper's recursive local determination (red contacts and grains).

    A grain is consumed when it has at most ``d`` unknown variable contacts (two in 2D)
    along independent directions (two parallel ones in 2D are not; exact integer test).
    Its unknowns become known and their other ends are re-examined; the closure does not
    depend on the order.

    Examples
    --------
    >>> from rigidpts.region import Boundary
    >>> net = overlapping_network(70, 7, seed=3)
    >>> loc = local_determination(Region(net, Boundary(3.0, (3.5, 3.5))))
    >>> loc.dn_local == 2 * loc.n_consumed - loc.n_determined
    True
    """
    t0 = time.perf_counter()
    net = region.network
    N, d = net.packing.n, net.rows_per_grain
    grains = region.grains
    n_cols = region.n_contacts
    row_of = region.row_of
    # every network contact of every grain (fixed ones feed the right-hand side)
    all_c = np.arange(net.n_contacts, dtype=np.int64)
    ptr, adj = _csr(N, np.concatenate([net.i, net.j]), np.concatenate([all_c, all_c]))
    ptr, adj = ptr.tolist(), adj.tolist()
    col_list = region.col_of.tolist()
    ci, cj = net.i.tolist(), net.j.tolist()
    at_i, at_j = (e.tolist() for e in net.row_entries())  # as each contact acts on an end
    f0 = net.force.tolist()
    # each row's residual as a force (a torque over the semi-major axis): the network's
    scale_rows = net.grains.residual_scale(net.packing)
    scaled_rows = bool(np.any(scale_rows != 1.0))
    Ei, Ej = integer_columns(net)[:2] if n_cols else (None, None)

    known = [False] * n_cols
    gen = [0] * n_cols
    values = [float("nan")] * n_cols
    consumed = [False] * len(grains)
    level = [0] * len(grains)  # generation at which a grain was queued
    unknown = [0] * len(grains)
    for g_row, g in enumerate(grains.tolist()):
        unknown[g_row] = sum(1 for c in adj[ptr[g]:ptr[g + 1]] if col_list[c] >= 0)
    queue = deque(r for r in range(len(grains)) if unknown[r] <= d)
    for r in queue:
        level[r] = 1
    scale = float(np.mean(net.force)) if net.n_contacts else 1.0
    max_res = 0.0
    while queue:
        r = queue.popleft()
        if consumed[r] or unknown[r] > d:
            continue
        g = int(grains[r])
        unk = [c for c in adj[ptr[g]:ptr[g + 1]] if col_list[c] >= 0 and not known[col_list[c]]]
        if not independent_directions([Ei[c] if ci[c] == g else Ej[c] for c in unk]):
            continue  # only a combination is fixed; re-queued when one of them drops
        consumed[r] = True
        # g's equations: sum over its contacts of sign * n * f = 0, unknowns on the left
        rhs = [0.0] * d
        for c in adj[ptr[g]:ptr[g + 1]]:
            k = col_list[c]
            if k >= 0 and not known[k]:
                continue
            f = values[k] if k >= 0 else f0[c]
            entry = at_i[c] if ci[c] == g else at_j[c]
            for a in range(d):
                rhs[a] -= f * entry[a]
        vec = [tuple(at_i[c] if ci[c] == g else at_j[c]) for c in unk]
        if scaled_rows:
            w = scale_rows[g].tolist()
            rhs = [x / w_a if w_a != 1.0 else x for x, w_a in zip(rhs, w, strict=True)]
            vec = [tuple(x / w_a if w_a != 1.0 else x for x, w_a in zip(v, w, strict=True))
                   for v in vec]
        sol, res = solve_local(vec, tuple(rhs))
        max_res = max(max_res, res / scale)
        for c, f in zip(unk, sol, strict=True):
            k = col_list[c]
            known[k] = True
            gen[k] = level[r]
            values[k] = f
            h = cj[c] if ci[c] == g else ci[c]
            hr = int(row_of[h])
            unknown[hr] -= 1
            if not consumed[hr] and unknown[hr] <= d:
                level[hr] = level[r] + 1
                queue.append(hr)
    n_parallel = sum(1 for r in range(len(grains)) if not consumed[r] and 2 <= unknown[r] <= d)
    return LocalDetermination(
        determined=np.array(known, dtype=bool),
        consumed=np.array(consumed, dtype=bool),
        round=np.array(gen, dtype=np.int64),
        values=np.array(values, dtype=np.float64),
        max_residual=max_res,
        n_parallel=int(n_parallel),
        seconds=time.perf_counter() - t0,
        rows_per_grain=d,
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
    >>> from rigidpts.region import Boundary
    >>> net = overlapping_network(70, 7, seed=3)
    >>> region = Region(net, Boundary(4.0, (3.5, 3.5)))
    >>> ds = determined_set(region)
    >>> ds.nullity == region.n_contacts - ds.rank
    True
    """
    t0 = time.perf_counter()
    net = region.network
    local = local_determination(region) if local is None else local
    prime = kernel_primes()[0] if prime is None else int(prime)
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
        rows, cols, vals, shape = integer_matrix(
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
