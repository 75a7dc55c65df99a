"""Square (cubic) boundaries in a periodic box: interior grains, variable contacts, constraint
grains.

A boundary is a square of side ``R`` centred at ``c`` (a cube in 3D), compared with grain
centres by minimum image. The paper's rule, made exact:

- interior grains: non-rattlers with ``|dx| < R/2`` along every axis (``dx`` the minimum-image
  offset of the centre from ``c``);
- variable contacts: every network contact with at least one interior end;
- constraint grains: the interior grains plus the other ends of variable contacts (the
  boundary grains).

Equivalently a grain is interior for every ``R > 2 max_a |dx_a|`` (its *entry size*), and a
contact is variable for ``R`` above the smaller entry size of its ends. Sweeps use these
thresholds directly.

When ``R >= max(L)`` the region is the whole periodic system; ``min(L) <= R < max(L)``
(only possible in a rectangular box) is an error, because the square would cover the short
axis fully but not the long one.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import AllRattlersError, ParameterError, RegionError, show
from rigidpts.indexing import inverse_index
from rigidpts.network import ContactNetwork

__all__ = [
    "Boundary",
    "Region",
    "entry_sizes",
    "grid_sizes",
    "integer_sizes",
    "resolve_sizes",
    "contact_entry_sizes",
    "contacts_wrap",
    "wrap_index",
    "wrap_index_reference",
    "minimum_image_offsets",
    "RegionCounts",
    "region_counts",
    "require_network",
]


@dataclass(frozen=True)
class Boundary:
    """A square of side ``size`` centred at ``center`` (box coordinates; a cube when
    ``center`` has three coordinates).

    Examples
    --------
    >>> Boundary(4.0, (1.0, 2.0)).size
    4.0
    >>> Boundary(-1.0, (0, 0))
    Traceback (most recent call last):
    ...
    rigidpts.errors.RegionError: boundary size must be a positive finite number, got -1.0
    """

    size: float
    center: tuple[float, ...]

    def __post_init__(self) -> None:
        size = float(self.size)
        if not (np.isfinite(size) and size > 0):
            raise RegionError(f"boundary size must be a positive finite number, got {self.size!r}")
        center = np.asarray(self.center, dtype=float)
        if center.shape not in ((2,), (3,)):
            raise RegionError(f"centre must be two numbers (x, y) or three (x, y, z), got"
                              f" {show(self.center)}")
        if not np.all(np.isfinite(center)):
            raise RegionError(f"centre must be finite, got {show(self.center)}")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "center", tuple(float(x) for x in center))

    @property
    def dim(self) -> int:
        """Space dimension of the centre."""
        return len(self.center)




def minimum_image_offsets(network: ContactNetwork, center: ArrayLike) -> NDArray[np.float64]:
    """Minimum-image offsets of every grain centre from ``center``, in ``[-L/2, L/2)``.

    The centre is first reduced into the box (exactly, by ``np.mod``), so that a centre
    far outside it does not cost precision.
    """
    box = network.packing.box
    d = network.packing.positions - np.mod(np.asarray(center, dtype=float), box)
    return d - box * np.floor(d / box + 0.5)


def entry_sizes(network: ContactNetwork, center: ArrayLike) -> NDArray[np.float64]:
    """Per grain: ``2 max_a |dx_a|``; the grain is interior for ``R`` above it.

    Rattlers and fixed grains (walls) get ``inf``: they are never interior.
    """
    d = minimum_image_offsets(network, center)
    sizes = 2.0 * np.max(np.abs(d), axis=1)
    sizes[network.rattler | network.fixed] = np.inf
    return sizes


def contact_entry_sizes(network: ContactNetwork, center: ArrayLike) -> NDArray[np.float64]:
    """Per contact: the smaller entry size of its two ends (variable for ``R`` above it)."""
    g = entry_sizes(network, center)
    return np.minimum(g[network.i], g[network.j])


def _find(parent: list[int], pot: list[list[int]], a: int) -> tuple[int, list[int]]:
    """Root of ``a`` and the image shift of ``a`` relative to it; compresses the path (every
    node on it then points at the root, with its shift relative to the root)."""
    path = []
    while parent[a] != a:
        path.append(a)
        a = parent[a]
    acc = None
    for x in reversed(path):  # nearest the root first
        acc = pot[x] if acc is None else [u + v for u, v in zip(pot[x], acc, strict=True)]
        pot[x] = acc
        parent[x] = a
    return a, (pot[path[0]] if path else [0] * len(pot[a]))


def wrap_index(network: ContactNetwork, contacts: NDArray[np.int64]) -> int | None:
    """Position in ``contacts`` of the first contact that closes a cycle with a non-zero net
    image shift, or None: the graph of ``contacts[:k]`` wraps around the torus exactly for
    ``k > wrap_index``. A weighted union-find (union by size, path compression) keeps every
    grain's image relative to its root; the loop is a numba kernel
    (:func:`wrap_index_reference` is the same pass in plain Python).

    Examples
    --------
    A strip of two offset rows closes around a box of side 5:

    >>> from rigidpts.packing import Packing
    >>> pts = [[k + 0.5, 0.5] for k in range(5)] + [[k + 1.0, 0.5 + 3**0.5 / 2]
    ...                                            for k in range(5)]
    >>> net = ContactNetwork.from_packing(Packing(pts, [0.55] * 10, [5.0, 5.0]))
    >>> wrap_index(net, np.arange(net.n_contacts)) is not None
    True
    >>> wrap_index(net, np.flatnonzero((net.i < 3) & (net.j < 3))) is None
    True
    """
    contacts = np.asarray(contacts, dtype=np.int64)
    k = _wrap_index_kernel(network.i[contacts].astype(np.int64),
                           network.j[contacts].astype(np.int64),
                           np.ascontiguousarray(network.shift[contacts], dtype=np.int64),
                           network.packing.n)
    return None if k < 0 else int(k)


@njit(cache=True)
def _find_root(parent: NDArray[np.int64], pot: NDArray[np.int64], path: NDArray[np.int64],
               acc: NDArray[np.int64], a: int) -> int:
    """Root of ``a``; ``acc`` = image of ``a`` minus that of the root. Compresses the path."""
    n_path = 0
    while parent[a] != a:
        path[n_path] = a
        n_path += 1
        a = parent[a]
    acc[:] = 0
    for q in range(n_path - 1, -1, -1):  # nearest the root first
        x = path[q]
        acc += pot[x]
        pot[x] = acc
        parent[x] = a
    return a


@njit(cache=True)
def _wrap_index_kernel(ci: NDArray[np.int64], cj: NDArray[np.int64], shift: NDArray[np.int64],
                       n: int) -> int:
    """:func:`wrap_index` on the contacts' ends and shifts, in order; -1 for None."""
    d = shift.shape[1]
    parent = np.arange(n)
    size = np.ones(n, np.int64)
    pot = np.zeros((n, d), np.int64)  # image of a grain minus that of its parent
    path = np.empty(n, np.int64)
    sa = np.zeros(d, np.int64)
    sb = np.zeros(d, np.int64)
    for k in range(len(ci)):
        ra = _find_root(parent, pot, path, sa, ci[k])
        rb = _find_root(parent, pot, path, sb, cj[k])
        # the contact wants image(b) = image(a) + shift
        if ra == rb:
            for a in range(d):
                if sb[a] - sa[a] != shift[k, a]:
                    return k
        elif size[ra] >= size[rb]:
            parent[rb] = ra
            size[ra] += size[rb]
            pot[rb] = sa + shift[k] - sb  # image(rb) - image(ra)
        else:
            parent[ra] = rb
            size[rb] += size[ra]
            pot[ra] = sb - sa - shift[k]
    return -1


def wrap_index_reference(network: ContactNetwork, contacts: NDArray[np.int64]
                         ) -> int | None:
    """Plain-Python :func:`wrap_index` (weighted union-find with path compression, no
    union by size), kept as the reference the numba kernel is tested against."""
    parent = list(range(network.packing.n))
    pot = [[0] * network.dim for _ in parent]  # image of a grain minus that of its parent
    ci, cj = network.i[contacts].tolist(), network.j[contacts].tolist()
    for k, (a, b, s) in enumerate(zip(ci, cj, network.shift[contacts].tolist(), strict=True)):
        ra, sa = _find(parent, pot, a)
        rb, sb = _find(parent, pot, b)
        # the contact wants image(b) = image(a) + shift
        if ra == rb:
            if any(y - x != z for x, y, z in zip(sa, sb, s, strict=True)):
                return k
        else:
            parent[rb] = ra
            pot[rb] = [x + z - y for x, y, z in zip(sa, sb, s, strict=True)]
    return None


def contacts_wrap(network: ContactNetwork, contacts: ArrayLike) -> bool:
    """Does the graph of these contacts wrap around the torus (a periodic framework)?

    Exact and independent of any centre: it wraps iff some cycle of contacts has a non-zero
    net image shift, i.e. iff no choice of periodic images of its grains makes every
    contact's minimum-image vector the difference of the chosen positions.
    """
    return wrap_index(network, np.asarray(contacts, dtype=np.int64)) is not None


def require_network(network: ContactNetwork) -> ContactNetwork:
    """``network`` if it has a non-rattler grain, else :class:`~rigidpts.errors.AllRattlersError`.

    The check every region, sweep and system builder makes first, so that a packing with
    no contact network (every grain a rattler: fewer than ``d + 1`` contacts, removed
    recursively, as in a packing below jamming) is refused with its cause rather than as
    an empty region at some size.

    Raises
    ------
    AllRattlersError
        (a :class:`~rigidpts.errors.RegionError`) Every grain is a rattler.

    Examples
    --------
    >>> from rigidpts.packing import Packing
    >>> p = Packing([[0.5, 0.5], [1.4, 0.5], [3.0, 3.0]], [0.5, 0.5, 0.5], [6.0, 6.0])
    >>> require_network(ContactNetwork.from_packing(p))  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    rigidpts.errors.AllRattlersError: every grain is a rattler (3 grains, 0 with at least 3
    contacts): the packing has no contact network, so nothing can be analysed; is it jammed?
    (`rigidpts info FILE` shows its contacts z and pressure)
    """
    if network.n_nonrattlers == 0:
        n = network.packing.n
        raise AllRattlersError(
            f"every grain is a rattler ({n} grains, 0 with at least {network.dim + 1}"
            " contacts): the packing has no contact network, so nothing can be analysed;"
            " is it jammed? (`rigidpts info FILE` shows its contacts z and pressure)")
    return network


@dataclass(frozen=True, eq=False)
class Region:
    """The grains and contacts selected by a boundary on a contact network.

    Attributes are index arrays into the packing (grains) and into the network's contact
    arrays (contacts), sorted ascending; nothing is renumbered.

    Examples
    --------
    >>> p = overlapping_packing(60, 6, seed=0)
    >>> region = Region(ContactNetwork.from_packing(p), Boundary(3.0, (3.0, 3.0)))
    >>> bool(np.all(np.isin(region.interior, region.grains)))
    True
    """

    network: ContactNetwork
    boundary: Boundary

    def __post_init__(self) -> None:
        require_network(self.network)
        box = self.network.packing.box
        size = self.boundary.size
        if self.boundary.dim != self.network.dim:
            raise RegionError(f"centre {show(self.boundary.center)} has"
                              f" {self.boundary.dim} coordinates; the packing is"
                              f" {self.network.dim}D")
        if box.min() <= size < box.max():
            raise RegionError(
                f"size {size:g} covers the short side of the box {box.tolist()} but not the"
                " long one; use R < min(L) for a region or R >= max(L) for the whole system"
            )
        if size >= box.max() and self.network.fixed.any():
            raise RegionError(
                f"size {size:g} is the whole periodic system, but the packing has walls"
                f" ({int(np.count_nonzero(self.network.fixed))} fixed grains) and is not"
                f" periodic: use R < min(L) = {box.min():g}")

    def __repr__(self) -> str:
        kind = " whole" if self.is_whole else ""
        return (f"Region(R={self.boundary.size:g}, center={list(self.boundary.center)}{kind},"
                f" n={self.n_contacts}, m={self.n_grains}, interior={self.n_interior})")

    @property
    def dim(self) -> int:
        """Space dimension d: ``d`` force rows per constraint grain."""
        return self.network.dim

    @property
    def rows_per_grain(self) -> int:
        """Rows of ``A`` per constraint grain: ``d``, or 3 for ellipses (force and torque)."""
        return self.network.rows_per_grain

    @property
    def is_whole(self) -> bool:
        """True when ``R >= max(L)``: every non-rattler interior, plus stress rows."""
        return bool(self.boundary.size >= self.network.packing.box.max())

    @property
    def unknowns_per_contact(self) -> int:
        """Columns of ``A`` per variable contact (1: the normal force)."""
        return self.network.unknowns_per_contact

    @property
    def n_stress_rows(self) -> int:
        """Stress rows of ``A``: ``d (d + 1) / 2`` for the whole system (3 in 2D), else 0."""
        return self.network.grains.n_stress_rows if self.is_whole else 0

    @cached_property
    def row_of(self) -> NDArray[np.int64]:
        """Per grain of the packing: its position among :attr:`grains` (the row block
        ``d k .. d k + d - 1`` of ``A``), or -1."""
        return inverse_index(self.grains, self.network.packing.n)

    @cached_property
    def col_of(self) -> NDArray[np.int64]:
        """Per network contact: its column among :attr:`contacts`, or -1."""
        return inverse_index(self.contacts, self.network.n_contacts)

    @cached_property
    def interior(self) -> NDArray[np.int64]:
        """Interior grains (non-rattlers inside the square)."""
        if self.is_whole:
            return np.flatnonzero(~self.network.rattler)  # walls refuse the whole system
        sizes = entry_sizes(self.network, self.boundary.center)
        return np.flatnonzero(sizes < self.boundary.size)

    @cached_property
    def contacts(self) -> NDArray[np.int64]:
        """Variable contacts: at least one interior end."""
        inside = np.zeros(self.network.packing.n, dtype=bool)
        inside[self.interior] = True
        return np.flatnonzero(inside[self.network.i] | inside[self.network.j])

    @cached_property
    def grains(self) -> NDArray[np.int64]:
        """Constraint grains: interior grains and the other ends of variable contacts."""
        ends = np.concatenate([self.network.i[self.contacts], self.network.j[self.contacts]])
        return np.union1d(self.interior, ends)

    @cached_property
    def boundary_grains(self) -> NDArray[np.int64]:
        """Constraint grains that are not interior."""
        return np.setdiff1d(self.grains, self.interior, assume_unique=True)

    @cached_property
    def wraps(self) -> bool:
        """True for a periodic framework: the whole system, or a region whose contacts close
        a cycle around the torus (no periodic images of its grains are consistent with every
        variable contact). Unwrapping around the centre is a sufficient test only: a grain
        just past ``c +- L/2`` reached from one side alone does not make a region periodic."""
        return self.is_whole or contacts_wrap(self.network, self.contacts)

    @property
    def n_contacts(self) -> int:
        """n(R), the number of variable contacts."""
        return int(len(self.contacts))

    @property
    def n_unknowns(self) -> int:
        """Columns of ``A``: ``unknowns_per_contact * n(R)``, or the variable contacts' own
        counts (:attr:`ContactNetwork.unknown_counts`)."""
        if self.network.uniform_unknowns:
            return self.unknowns_per_contact * self.n_contacts
        return int(self.network.unknown_counts[self.contacts].sum())

    @cached_property
    def unknowns(self) -> NDArray[np.int64]:
        """Network unknown indices of the columns (:meth:`ContactNetwork.unknowns`)."""
        return self.network.unknowns(self.contacts)

    @property
    def n_grains(self) -> int:
        """m(R), the number of constraint grains (walls included: their rows are zero)."""
        return int(len(self.grains))

    @property
    def n_walls(self) -> int:
        """Constraint grains that are walls (fixed grains): rows of zeros, not counted in
        the nominal nullity."""
        return int(np.count_nonzero(self.network.fixed[self.grains]))

    @property
    def n_interior(self) -> int:
        """Number of interior grains."""
        return int(len(self.interior))

    @property
    def nominal_nullity(self) -> int:
        """Unknowns minus rows, ``u n - k m`` (whole system: less ``d(d+1)/2``): ``n - 2m``
        and ``n - 2m - 3`` for disks, ``n - 3m`` for ellipses
        (:meth:`rigidpts.grains.GrainModel.nominal_nullity`)."""
        return int(self.network.grains.nominal_nullity(
            self.n_contacts, self.n_grains - self.n_walls, self.is_whole, self.n_unknowns))


@dataclass(frozen=True)
class RegionCounts:
    """Counts of the squares of a sweep, one entry per size (arrays)."""

    n_contacts: NDArray[np.int64]
    """n(R): variable contacts."""
    n_grains: NDArray[np.int64]
    """m(R): constraint grains."""
    n_interior: NDArray[np.int64]
    """Interior grains."""
    nominal_nullity: NDArray[np.int64]
    """``u n - k m`` (whole system less ``d(d+1)/2``): ``n - d m`` for central forces."""
    wraps: NDArray[np.bool_]
    """The region is a periodic framework (wraps around the torus, or the whole system)."""
    whole: NDArray[np.bool_]
    """The size is at or above ``max(L)``: the whole periodic system."""
    n_unknowns: NDArray[np.int64]
    """Columns of ``A``: the unknowns of the variable contacts (``u n``)."""


def region_counts(network: ContactNetwork, center: ArrayLike, sizes: ArrayLike
                  ) -> RegionCounts:
    """n(R), m(R), interior count and wraps for many sizes from entry thresholds, O(N + n)
    per call plus O(log) per size.

    Examples
    --------
    >>> net = overlapping_network(60, 6, seed=5)
    >>> counts = region_counts(net, (3.0, 3.0), [2.0, 6.0])
    >>> counts.whole.tolist(), int(counts.n_interior[1]) == net.n_nonrattlers
    ([False, True], True)
    """
    sizes = np.asarray(sizes, dtype=float)
    box = network.packing.box
    if network.fixed.any() and np.any(sizes >= box.max()):
        raise RegionError(f"sizes >= max(L) = {box.max():g} are the whole periodic system;"
                          " a packing with walls (fixed grains) is not periodic")
    g_entry = entry_sizes(network, center)
    c_entry = contact_entry_sizes(network, center)
    touch = np.full(network.packing.n, np.inf)
    np.minimum.at(touch, network.i, c_entry)
    np.minimum.at(touch, network.j, c_entry)
    order = np.argsort(c_entry, kind="stable")
    k = wrap_index(network, order)  # wrapping is monotone in R: find where it starts
    first_wrap = c_entry[order[k]] if k is not None else np.inf
    srt = {k: np.sort(v[np.isfinite(v)]) for k, v in
           (("g", g_entry), ("c", c_entry), ("t", touch))}
    whole = sizes >= box.max()
    n_int = np.where(whole, np.count_nonzero(~network.rattler),
                     np.searchsorted(srt["g"], sizes, side="left"))
    n_c = np.where(whole, network.n_contacts, np.searchsorted(srt["c"], sizes, side="left"))
    n_g = np.where(whole, np.count_nonzero(np.isfinite(touch)),
                   np.searchsorted(srt["t"], sizes, side="left"))
    if network.uniform_unknowns:
        n_u = network.unknowns_per_contact * n_c
    else:  # unknowns of the contacts in order of entry
        ranked = np.argsort(c_entry, kind="stable")
        cum = np.concatenate([[0], np.cumsum(network.unknown_counts[ranked])])
        n_u = cum[n_c]
    n_w = 0
    if network.fixed.any():  # walls have zero rows: not in the nominal count
        n_w = np.searchsorted(np.sort(touch[network.fixed & np.isfinite(touch)]), sizes,
                              side="left")
    nominal = network.grains.nominal_nullity(n_c, n_g - n_w, whole, n_u)
    wraps = whole | (sizes > first_wrap)
    return RegionCounts(n_c, n_g, n_int, nominal, wraps, whole, np.asarray(n_u, np.int64))


def integer_sizes(box: ArrayLike, start: int = 1) -> NDArray[np.float64]:
    """Every integer size from ``start`` below ``min(L)``, then the whole system ``max(L)``.

    ``box`` may hold the sides of several boxes (a trajectory): the grid then stops below the
    smallest side and the last size is the largest, the whole system of every box.

    Examples
    --------
    >>> integer_sizes([4.5, 4.5]).tolist(), integer_sizes([4.5, 4.5, 5.2, 5.2], 2).tolist()
    ([1.0, 2.0, 3.0, 4.0, 4.5], [2.0, 3.0, 4.0, 5.2])
    """
    box = np.asarray(box, dtype=float).ravel()
    grid = np.arange(float(start), np.ceil(box.min()))
    return np.append(grid, box.max())


def grid_sizes(box: ArrayLike, step: float = 1.0) -> NDArray[np.float64]:
    """Every multiple of ``step`` below ``min(L)``, then the whole system ``max(L)``
    (``step = 1``: :func:`integer_sizes`). Multiples are ``k * step`` (no accumulated sums).

    Examples
    --------
    >>> grid_sizes([2.2, 2.2], 0.5).tolist()
    [0.5, 1.0, 1.5, 2.0, 2.2]
    """
    box = np.asarray(box, dtype=float).ravel()
    if not (np.isfinite(step) and step > 0):
        raise ParameterError(f"step must be a finite number > 0, got {show(step)}")
    k = np.arange(1, int(np.ceil(box.min() / step)) + 1)
    grid = k * float(step)
    return np.append(grid[grid < box.min()], box.max())


def resolve_sizes(network: ContactNetwork, sizes: str | ArrayLike, center: ArrayLike
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """The sizes of a sweep, and for ``"events"`` the sizes at which each is evaluated.

    ``"all"``: every integer ``1 .. ceil(min(L)) - 1``, then ``max(L)``. ``"events"``: the
    distinct entry sizes below ``min(L)`` (each record is the region just above its size,
    evaluated at the next float up), then ``max(L)``. An array is used as given. A packing
    with walls (fixed grains) is not periodic: its sweeps stop below ``min(L)``.

    Examples
    --------
    >>> from rigidpts.packing import Packing
    >>> net = ContactNetwork(Packing([[1.0, 1.0], [2.5, 3.0]], [0.5] * 2, [5.0, 5.0]))
    >>> resolve_sizes(net, "all", (1.0, 1.0))[0].tolist()
    [1.0, 2.0, 3.0, 4.0, 5.0]
    """
    box = network.packing.box
    periodic = not network.fixed.any()
    if isinstance(sizes, str):
        if sizes == "all":
            grid = integer_sizes(box)
            return (grid if periodic else grid[:-1]), None
        if sizes == "events":
            g = entry_sizes(network, center)
            ev = np.unique(g[np.isfinite(g) & (g < box.min())])
            ev = ev[np.nextafter(ev, np.inf) < box.min()]
            if not periodic:
                return ev, np.nextafter(ev, np.inf)
            return (np.append(ev, box.max()),
                    np.append(np.nextafter(ev, np.inf), box.max()))
        raise ParameterError(f"sizes must be 'all', 'events' or numbers, got {sizes!r}")
    try:
        arr = np.asarray(sizes, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ParameterError(f"sizes must be 'all', 'events' or numbers, got {sizes!r}"
                             ) from None
    return arr, None
