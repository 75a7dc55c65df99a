"""Generic rank of a plane bar framework by the (2,3) pebble game.

A framework here is a multigraph: joints ``0 .. n_joints-1`` and bars ``(u[e], v[e])``. For
joints in generic position in the plane the rank of its rigidity matrix (equivalently of the
force-balance matrix ``A(R)``, its transpose) is the size of a largest (2,3)-sparse bar set
(Laman 1970): a set in which every ``k >= 2`` joints span at most ``2k - 3`` bars.

The pebble game (Jacobs & Hendrickson 1997; Lee & Streinu 2008) finds such a set greedily in
the given bar order. Every joint starts with two pebbles; a bar is accepted when four pebbles
can be gathered on its two ends, and is then covered by one of them (oriented away from the
joint whose pebble covers it). Pebbles move by reversing directed paths. Each search is an
explicit-queue BFS (no recursion), so a bar costs O(n) and the game O(n m) at worst.

When a bar ``(a, b)`` is rejected, the failed search has visited a closed vertex set S
holding exactly three free pebbles (those on ``a`` and ``b``). A closed set with three free
pebbles is tight and every tight set containing ``a, b`` is closed, so S is the *smallest*
rigid set containing ``a`` and ``b``: the accepted bars inside S plus the new bar form the
fundamental circuit of the new bar. A bar lies in some circuit (is *redundant*, carries a
generic self-stress) iff it lies in the fundamental circuit of some rejected bar, so marking
those circuits gives exactly the bars ``e`` with ``rank(E - e) == rank(E)``.

Rigid components (maximal mutually rigid joint sets) are found afterwards as in Jacobs &
Hendrickson: pin three pebbles on a bar's ends; a joint is in the bar's component iff no free
pebble can be reached from it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

__all__ = ["PebbleResult", "pebble_game", "generic_rank_pebble"]


# -- numba kernels ----------------------------------------------------------------------------
# The pebble state is the orientation: ``nout[x]`` bars are covered by pebbles of joint x
# (x -> out_v[x, k] through bar out_e[x, k]); x holds ``2 - nout[x]`` free pebbles. Because a
# joint has only two pebbles, two slots per joint suffice, so the state is three flat arrays.


@njit(cache=True)
def _search(w, a, b, out_v, out_e, nout, seen, stamp, parent, pslot, queue, pebbles=2):
    """BFS from ``w`` to a free pebble on a joint other than ``a``, ``b``; bring it to ``w``.
    Every joint has ``pebbles`` pebbles (2 for bar joints, 3 for the bodies of
    :mod:`rigidpts.rank.body_bar`).

    Returns ``(found, size)``: on failure ``queue[:size]`` is the set reached from ``w``.
    """
    seen[w] = stamp
    queue[0] = w
    head, tail = 0, 1
    while head < tail:
        x = queue[head]
        head += 1
        for k in range(nout[x]):
            y = out_v[x, k]
            if seen[y] == stamp:
                continue
            seen[y] = stamp
            parent[y] = x
            pslot[y] = k
            if y != a and y != b and nout[y] < pebbles:
                # Reverse the path w -> ... -> y: y's free pebble covers the last bar, which
                # frees the previous joint's pebble, and so on back to w. Each step edits only
                # the two joints of its own bar, so the slots of joints further up are intact.
                while y != w:
                    x = parent[y]
                    s = pslot[y]
                    e = out_e[x, s]
                    last = nout[x] - 1
                    out_v[x, s] = out_v[x, last]
                    out_e[x, s] = out_e[x, last]
                    nout[x] = last
                    out_v[y, nout[y]] = x
                    out_e[y, nout[y]] = e
                    nout[y] += 1
                    y = x
                return True, tail
            queue[tail] = y
            tail += 1
    return False, tail


@njit(cache=True)
def _play(n, u, v):
    """Insert every bar in order; return the orientation and the masks."""
    m = u.shape[0]
    out_v = np.full((n, 2), -1, np.int64)
    out_e = np.full((n, 2), -1, np.int64)
    nout = np.zeros(n, np.int64)
    independent = np.zeros(m, np.bool_)
    redundant = np.zeros(m, np.bool_)
    seen = np.zeros(n, np.int64)
    parent = np.empty(n, np.int64)
    pslot = np.empty(n, np.int64)
    queue = np.empty(n, np.int64)
    # block[x] = k > 0: x lies in the k-th recorded circuit's rigid set, whose accepted bars
    # are all marked. That set stays tight, so a later bar inside it is dependent and its
    # circuit lies inside it: reject and mark it in O(1). Overwriting keeps label k only on
    # members of set k, so equal labels still mean "both ends in one recorded set".
    block = np.zeros(n, np.int64)
    n_block = 0
    stamp = 0
    for e in range(m):
        a, b = u[e], v[e]
        if block[a] != 0 and block[a] == block[b]:
            redundant[e] = True
            continue
        ok = True
        size = 0
        for w in (a, b):
            while ok and nout[w] > 0:
                stamp += 1
                ok, size = _search(w, a, b, out_v, out_e, nout, seen, stamp, parent, pslot,
                                   queue)
            if not ok:
                break
        if ok:
            out_v[a, nout[a]] = b
            out_e[a, nout[a]] = e
            nout[a] += 1
            independent[e] = True
        else:
            # The reached set is the smallest rigid set holding a and b; its accepted bars
            # (all out-bars of its joints, as the set is closed) plus e form a circuit.
            redundant[e] = True
            n_block += 1
            for t in range(size):
                x = queue[t]
                block[x] = n_block
                for k in range(nout[x]):
                    redundant[out_e[x, k]] = True
    return out_v, out_e, nout, independent, redundant, stamp


@njit(cache=True)
def _components(n, u, v, out_v, out_e, nout, stamp, pebbles=2):
    """Label every bar with its rigid component (0, 1, ... in order of first bar), and every
    joint with the component it was found in (-1: none).

    ``pebbles`` per joint: 2 for the (2,3) game, where three pebbles are pinned on a bar's
    ends (two on ``a``, one on ``b``) and both ends are in its component; 3 for plane bodies
    (the (3,3) game), where the three are pinned on ``a`` alone and ``b`` is tested like any
    other body (one bar does not make two bodies rigid)."""
    m = u.shape[0]
    # Undirected adjacency (CSR) of all bars: a component is connected through its bars.
    start = np.zeros(n + 1, np.int64)
    for e in range(m):
        start[u[e] + 1] += 1
        start[v[e] + 1] += 1
    for x in range(n):
        start[x + 1] += start[x]
    fill = start[:-1].copy()
    nbr = np.empty(2 * m, np.int64)
    bar = np.empty(2 * m, np.int64)
    for e in range(m):
        for x, y in ((u[e], v[e]), (v[e], u[e])):
            nbr[fill[x]] = y
            bar[fill[x]] = e
            fill[x] += 1

    label = np.full(m, -1, np.int64)
    seen = np.zeros(n, np.int64)
    parent = np.empty(n, np.int64)
    pslot = np.empty(n, np.int64)
    queue = np.empty(n, np.int64)
    rigid = np.zeros(n, np.int64)  # == cid: in component cid
    body = np.full(n, -1, np.int64)
    floppy = np.zeros(n, np.int64)  # == cid: can reach a free pebble while cid's are pinned
    members = np.empty(n, np.int64)
    cid = 0
    for e in range(m):
        if label[e] >= 0:
            continue
        a, b = u[e], v[e]
        # Pin three pebbles (two on a, one on b): always possible for two joints. a may take
        # b's pebbles (b = a below), else a search could fail when b holds the last ones.
        # (The failure breaks only guard against looping; a (2,3)-sparse state never fails.)
        if pebbles == 3:  # bodies' components partition them: seed an unlabelled one
            if body[a] >= 0 and body[b] >= 0:
                if body[a] == body[b]:
                    label[e] = body[a]
                continue  # else a bar between two clusters: in none
            if body[a] >= 0:
                a, b = b, a
        while nout[a] > 0:
            stamp += 1
            if not _search(a, a, a, out_v, out_e, nout, seen, stamp, parent, pslot, queue,
                           pebbles)[0]:
                break
        while nout[b] > 2 * pebbles - 3:  # the pinned pebbles beyond a's own
            stamp += 1
            if not _search(b, a, b, out_v, out_e, nout, seen, stamp, parent, pslot, queue,
                           pebbles)[0]:
                break
        cid += 1
        rigid[a] = cid
        members[0] = a
        n_mem, head = 1, 0
        if pebbles == 2:
            rigid[b] = cid
            members[1] = b
            n_mem = 2
        while head < n_mem:
            x = members[head]
            head += 1
            for t in range(start[x], start[x + 1]):
                y = nbr[t]
                if rigid[y] == cid or floppy[y] == cid:
                    continue
                # Is a free pebble (or a joint known to reach one) reachable from y? Known
                # rigid joints are not expanded: nothing free is reachable from them.
                stamp += 1
                seen[y] = stamp
                queue[0] = y
                qh, qt = 0, 1
                pinned = y == a or (pebbles == 2 and y == b)
                free = not pinned and nout[y] < pebbles
                while qh < qt and not free:
                    z = queue[qh]
                    qh += 1
                    for k in range(nout[z]):
                        w = out_v[z, k]
                        if seen[w] == stamp or rigid[w] == cid:
                            continue
                        seen[w] = stamp
                        parent[w] = z
                        pinned = w == a or (pebbles == 2 and w == b)
                        if floppy[w] == cid or (not pinned and nout[w] < pebbles):
                            free = True
                            break
                        queue[qt] = w
                        qt += 1
                if free:
                    # Only the joints on the path to the pebble are known to reach it.
                    floppy[y] = cid
                    if qh > 0:
                        z = queue[qh - 1]
                        while z != y:
                            floppy[z] = cid
                            z = parent[z]
                else:
                    # Nothing free is reachable from any joint reached from y.
                    for q in range(qt):
                        rigid[queue[q]] = cid
                        members[n_mem] = queue[q]
                        n_mem += 1
        for q in range(n_mem):
            x = members[q]
            if pebbles == 3 or body[x] < 0:
                body[x] = cid - 1
            for t in range(start[x], start[x + 1]):
                if rigid[nbr[t]] == cid and label[bar[t]] < 0:
                    label[bar[t]] = cid - 1
    return label, body


# -- public API -------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PebbleResult:
    """Outcome of the (2,3) pebble game on ``n_joints`` joints and ``len(independent)`` bars.

    Attributes
    ----------
    generic_rank : int
        Number of independent bars: the rank of the rigidity matrix at generic positions.
    independent : ndarray of bool
        Bars accepted, in the given order, into a basis of the generic rigidity matroid.
    redundant : ndarray of bool
        Bars in some generic circuit (stressed bars): removing one leaves the rank unchanged.
        Rejected bars are redundant; accepted bars may be too.
    n_joints : int
        Number of joints.
    seconds : float
        Wall time of the game; the first call in a process also loads (or compiles) the
        numba kernels.
    rigid_components : ndarray of int64 or None
        Rigid component label of every bar (``0, 1, ...`` by first bar), or None if not
        requested. Two bars share a label iff their four ends are mutually rigid.
    """

    generic_rank: int
    independent: NDArray[np.bool_]
    redundant: NDArray[np.bool_]
    n_joints: int
    seconds: float
    rigid_components: NDArray[np.int64] | None = None

    @property
    def n_bars(self) -> int:
        """Number of bars."""
        return int(self.independent.shape[0])

    @property
    def n_redundant(self) -> int:
        """Number of stressed bars (redundant mask count), not the number of rejected bars."""
        return int(np.count_nonzero(self.redundant))

    @property
    def dof(self) -> int:
        """Free pebbles left, ``2 n_joints - generic_rank``: motions, the 3 trivial included."""
        return 2 * self.n_joints - self.generic_rank

    @property
    def n_rigid_components(self) -> int | None:
        """Number of rigid components with at least one bar (None if not computed)."""
        if self.rigid_components is None:
            return None
        return int(self.rigid_components.max(initial=-1) + 1)


def _as_bars(n_joints: int, u: ArrayLike, v: ArrayLike) -> tuple[NDArray, NDArray]:
    """Validate bar endpoints: integer 1-D arrays of equal length, in range, no self-loops."""
    if int(n_joints) != n_joints or n_joints < 0:
        raise ValueError(f"n_joints must be a non-negative integer, got {n_joints!r}")
    arrays = []
    for name, x in (("u", u), ("v", v)):
        arr = np.asarray(x)
        if arr.size == 0:
            arr = arr.astype(np.int64).reshape(0)
        if arr.ndim != 1 or arr.dtype.kind not in "iu":
            raise ValueError(f"{name} must be a 1-D integer array, got {arr.dtype} {arr.shape}")
        arrays.append(np.ascontiguousarray(arr, dtype=np.int64))
    uu, vv = arrays
    if uu.shape != vv.shape:
        raise ValueError(f"u and v differ in length: {uu.shape[0]} != {vv.shape[0]}")
    if uu.size and (min(uu.min(), vv.min()) < 0 or max(uu.max(), vv.max()) >= n_joints):
        raise ValueError(f"bar endpoints must lie in 0..{int(n_joints) - 1}")
    loops = np.flatnonzero(uu == vv)
    if loops.size:
        raise ValueError(f"{loops.size} self-loop bar(s), e.g. bar {loops[0]} at joint "
                         f"{uu[loops[0]]}: a bar needs two distinct joints")
    return uu, vv


def pebble_game(
    n_joints: int, u: ArrayLike, v: ArrayLike, *, components: bool = True
) -> PebbleResult:
    """Run the (2,3) pebble game on the bars ``(u[e], v[e])``.

    Parameters
    ----------
    n_joints : int
        Number of joints; endpoints lie in ``0 .. n_joints-1``.
    u, v : array_like of int
        Bar endpoints. Parallel bars are allowed (the second of a pair is redundant).
    components : bool
        Also label bars by rigid component (costs about one more game).

    Returns
    -------
    PebbleResult

    Raises
    ------
    ValueError
        Non-integer or mismatched arrays, endpoints out of range, or a self-loop.

    Examples
    --------
    K4 (a square with both diagonals): 5 independent bars of 6, all six stressed, one rigid
    component.

    >>> r = pebble_game(4, [0, 1, 2, 3, 0, 1], [1, 2, 3, 0, 2, 3])
    >>> r.generic_rank, r.independent.tolist(), int(r.redundant.sum()), r.n_rigid_components
    (5, [True, True, True, True, True, False], 6, 1)

    Two triangles sharing a joint: rigid each, free to hinge, nothing stressed.

    >>> r = pebble_game(5, [0, 1, 2, 2, 3, 4], [1, 2, 0, 3, 4, 2])
    >>> r.generic_rank, r.n_redundant, r.rigid_components.tolist()
    (6, 0, [0, 0, 0, 1, 1, 1])
    """
    uu, vv = _as_bars(n_joints, u, v)
    n = int(n_joints)
    t0 = time.perf_counter()
    out_v, out_e, nout, independent, redundant, stamp = _play(n, uu, vv)
    labels = _components(n, uu, vv, out_v, out_e, nout, stamp)[0] if components else None
    seconds = time.perf_counter() - t0
    for arr in (independent, redundant, labels):
        if arr is not None:
            arr.setflags(write=False)
    return PebbleResult(int(np.count_nonzero(independent)), independent, redundant, n,
                        seconds, labels)


def generic_rank_pebble(n_joints: int, u: ArrayLike, v: ArrayLike) -> int:
    """Generic rank of the plane framework with bars ``(u[e], v[e])`` (pebble game).

    Only for frameworks that do not wrap around the torus: on a periodic orbit graph the
    (2,3) count is wrong; use :func:`rigidpts.rank.generic_rank_randomized` there.

    Examples
    --------
    >>> generic_rank_pebble(3, [0, 1, 2], [1, 2, 0])  # a triangle
    3
    >>> generic_rank_pebble(2, [0, 0], [1, 1])  # a double bar
    1
    """
    uu, vv = _as_bars(n_joints, u, v)
    return int(np.count_nonzero(_play(int(n_joints), uu, vv)[3]))
