"""Generic rank of a plane body-bar framework by the (3,3) pebble game.

A body-bar framework is a multigraph: bodies ``0 .. n_bodies-1`` (each with three degrees of
freedom in the plane, two translations and a rotation) and bars ``(u[e], v[e])``; parallel bars
are allowed. Frictional disks are one: every grain is a body, a sticking contact two bars
(its normal and tangential force, which meet at the contact point: a pin) and a sliding
contact one. For bars in generic position the rank of the framework's matrix (``A(R)``: three
rows per body, one column per bar) is the size of a largest (3,3)-sparse bar set, a set in
which every ``k >= 1`` bodies span at most ``3k - 3`` bars (Tay 1984; in the plane a pin is
generically two bars, Whiteley 1988).

The pebble game (Lee & Streinu 2008) finds such a set greedily in the given bar order: every
body holds three pebbles; a bar is accepted when four pebbles (``l + 1``) can be gathered on
its two ends, and one of them then covers it. The search is the (2,3) game's
(:mod:`rigidpts.rank.pebble`) with three pebbles per joint.

:func:`body_bar_rank_bruteforce` is the plain reference for tests: the matroid greedy with
the sparsity of every body subset counted.

Walls. Fixed grains (walls: :attr:`rigidpts.network.ContactNetwork.fixed`) have no rows;
:func:`framework_bars` takes them together as one *ground* body. That leaves the rank
unchanged: the rigid motions of the framework move the ground arbitrarily, so pinning it
(deleting its three columns of the rigidity matrix) lowers the kernel by exactly three and
keeps the rank. A bar between two fixed grains is a loop on the ground and carries no rank.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from rigidpts.rank.pebble import _as_bars, _components, _search

__all__ = ["BodyBarResult", "body_bar_game", "body_bar_rank_bruteforce", "framework_bars"]

PEBBLES = 3
"""Degrees of freedom of a plane body: pebbles per body (``k`` of the (k, l) game)."""
TRIVIAL = 3
"""Rigid motions of a plane body framework (``l``)."""


@njit(cache=True)
def _play_body_bar(n, u, v):
    """Insert every bar in order; return the accepted mask and the pebble state."""
    m = u.shape[0]
    out_v = np.full((n, PEBBLES), -1, np.int64)
    out_e = np.full((n, PEBBLES), -1, np.int64)
    nout = np.zeros(n, np.int64)
    independent = np.zeros(m, np.bool_)
    seen = np.zeros(n, np.int64)
    parent = np.empty(n, np.int64)
    pslot = np.empty(n, np.int64)
    queue = np.empty(n, np.int64)
    stamp = 0
    for e in range(m):
        a, b = u[e], v[e]
        # gather as many pebbles as reachable on a, then on b; accept with l + 1 = 4
        for w in (a, b):
            ok = True
            while ok and nout[w] > 0:
                stamp += 1
                ok = _search(w, a, b, out_v, out_e, nout, seen, stamp, parent, pslot, queue,
                             PEBBLES)[0]
        if (PEBBLES - nout[a]) + (PEBBLES - nout[b]) >= TRIVIAL + 1:
            out_v[a, nout[a]] = b
            out_e[a, nout[a]] = e
            nout[a] += 1
            independent[e] = True
    return independent, out_v, out_e, nout, stamp


@dataclass(frozen=True, eq=False)
class BodyBarResult:
    """Outcome of the (3,3) pebble game on ``n_bodies`` bodies and ``len(independent)`` bars.

    Attributes
    ----------
    generic_rank : int
        Independent bars: the rank of the framework's matrix for bars in generic position.
    independent : ndarray of bool
        Bars accepted, in the given order, into a basis of the (3,3) sparsity matroid.
    n_bodies : int
        Number of bodies.
    seconds : float
        Wall time of the game (the first call in a process also loads the numba kernel).
    """

    generic_rank: int
    independent: NDArray[np.bool_]
    n_bodies: int
    seconds: float
    rigid_components: NDArray[np.int64] | None = None
    """Rigid cluster of every bar (``-1``: a bar between two clusters), or None if not
    asked for."""
    body_clusters: NDArray[np.int64] | None = None
    """Rigid cluster of every body, ``0 .. n_clusters-1``; a body rigid with no other is a
    cluster of its own. The clusters partition the bodies."""

    @property
    def n_clusters(self) -> int | None:
        """Number of rigid clusters (bodies on their own included), or None."""
        return None if self.body_clusters is None else int(self.body_clusters.max(initial=-1)
                                                            + 1)

    @property
    def n_bars(self) -> int:
        """Number of bars."""
        return int(self.independent.shape[0])

    @property
    def n_redundant(self) -> int:
        """Rejected bars: ``n_bars - generic_rank``, the generic self-stresses."""
        return self.n_bars - self.generic_rank

    @property
    def dof(self) -> int:
        """Motions left, ``3 n_bodies - generic_rank``, the 3 rigid ones included (for a
        connected framework)."""
        return PEBBLES * self.n_bodies - self.generic_rank


def body_bar_game(n_bodies: int, u: ArrayLike, v: ArrayLike, *,
                  components: bool = False) -> BodyBarResult:
    """Run the (3,3) pebble game on the bars ``(u[e], v[e])`` between plane bodies.

    Parameters
    ----------
    n_bodies : int
        Number of bodies; endpoints lie in ``0 .. n_bodies-1``.
    u, v : array_like of int
        Bar endpoints; parallel bars allowed (three between two bodies make them one rigid
        body, a fourth is redundant).
    components : bool
        Also find the rigid clusters (maximal sets of mutually rigid bodies; Lee & Streinu's
        component detection with three pebbles pinned on a body).

    Returns
    -------
    BodyBarResult

    Raises
    ------
    ValueError
        Non-integer or mismatched arrays, endpoints out of range, or a self-loop.

    Examples
    --------
    Two bodies and four parallel bars: three are independent (the pair is rigid).

    >>> r = body_bar_game(2, [0, 0, 0, 0], [1, 1, 1, 1])
    >>> r.generic_rank, r.n_redundant, r.dof
    (3, 1, 3)

    A triangle of frictional disks, each contact two bars: 6 bars, isostatic.

    >>> body_bar_game(3, [0, 0, 0, 0, 1, 1], [1, 1, 2, 2, 2, 2]).generic_rank
    6

    A rigid pair and a third body on one bar: two clusters, the bar in neither.

    >>> r = body_bar_game(3, [0, 0, 0, 1], [1, 1, 1, 2], components=True)
    >>> r.body_clusters.tolist(), r.rigid_components.tolist()
    ([0, 0, 1], [0, 0, 0, -1])
    """
    uu, vv = _as_bars(n_bodies, u, v)
    n = int(n_bodies)
    t0 = time.perf_counter()
    independent, out_v, out_e, nout, stamp = _play_body_bar(n, uu, vv)
    bars = bodies = None
    if components:
        bars, bodies = _components(n, uu, vv, out_v, out_e, nout, stamp, PEBBLES)
        alone = bodies < 0  # no bar: a cluster of its own
        bodies[alone] = bodies.max(initial=-1) + 1 + np.arange(int(alone.sum()))
        _, bodies = np.unique(bodies, return_inverse=True)  # 0 .. k-1 by first label
        bars = np.where(bars >= 0, bodies[uu], -1)
    seconds = time.perf_counter() - t0
    for arr in (independent, bars, bodies):
        if arr is not None:
            arr.setflags(write=False)
    return BodyBarResult(int(np.count_nonzero(independent)), independent, n, seconds,
                         bars, bodies)


def framework_bars(network: Any, contacts: ArrayLike, grains: ArrayLike
                   ) -> tuple[int, NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """The body-bar framework of the unknowns of ``contacts`` on ``grains``.

    Returns ``(n_bodies, u, v, body_of)``: the free grains of ``grains`` are bodies ``0 ..
    k-1`` in order, every fixed grain among them is the one ground body ``k``; one bar per
    unknown (``network.unknown_counts``), loops on the ground dropped; ``body_of`` maps
    every grain of the packing to its body (``-1`` outside ``grains``).

    Examples
    --------
    >>> import numpy as np
    >>> from rigidpts.grains import FrictionalDisks
    >>> from rigidpts.network import ContactNetwork
    >>> from rigidpts.packing import ContactForces, Packing
    >>> t = ContactForces([0, 1, 0], [1, 2, 2], np.ones(3), np.zeros(3), 0.5, fixed=[1, 2])
    >>> net = ContactNetwork(Packing([[2, 2], [3, 2], [2.5, 2.9]], [0.5] * 3, [9, 9],
    ...                              grain_model=FrictionalDisks(), contact_forces=t))
    >>> n, u, v, _ = framework_bars(net, np.arange(3), np.arange(3))
    >>> n, u.tolist(), v.tolist()
    (2, [0, 0, 0, 0], [1, 1, 1, 1])
    """
    contacts = np.asarray(contacts, dtype=np.int64).ravel()
    grains = np.asarray(grains, dtype=np.int64).ravel()
    fixed = network.fixed[grains]
    free = grains[~fixed]
    body_of = np.full(network.packing.n, -1, np.int64)
    body_of[free] = np.arange(len(free))
    body_of[grains[fixed]] = len(free)
    per = network.unknown_counts[contacts]
    u = np.repeat(body_of[network.i[contacts]], per)
    v = np.repeat(body_of[network.j[contacts]], per)
    real = u != v
    return len(free) + int(fixed.any()), u[real], v[real], body_of


def body_bar_rank_bruteforce(n_bodies: int, u: ArrayLike, v: ArrayLike) -> int:
    """Rank of the (3,3) sparsity matroid by the greedy algorithm, checking every body
    subset (exponential: a reference for tests on a handful of bodies).

    Examples
    --------
    >>> body_bar_rank_bruteforce(2, [0, 0, 0, 0], [1, 1, 1, 1])
    3
    """
    uu, vv = _as_bars(n_bodies, u, v)
    subsets = [np.isin(np.arange(n_bodies), s) for k in range(2, n_bodies + 1)
               for s in combinations(range(n_bodies), k)]
    chosen: list[int] = []
    for e in range(len(uu)):
        trial = np.array(chosen + [e], dtype=np.int64)
        if all(np.count_nonzero(inside[uu[trial]] & inside[vv[trial]])
               <= TRIVIAL * (int(inside.sum()) - 1) for inside in subsets):
            chosen.append(e)
    return len(chosen)
