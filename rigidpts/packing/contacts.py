"""The contact network of a packing: contacts as arrays, rattlers, observables, networkx export.

Its public home is :mod:`rigidpts.network` (which re-exports everything here); it lives in
:mod:`rigidpts.packing` so that the packing readers can report a file's force-balance
residual (:func:`rigidpts.packing.balance.check_force_balance`) with the very definition
``rigidpts info`` prints.

A contact is a pair ``i < j`` (the file's grain indices) with an integer image ``shift`` such
that ``vector = x_j + shift * L - x_i`` is the minimum-image separation and
``|vector| < R_i + R_j``. Its unit normal points from ``i`` to ``j``; its spring force is
``f0 = (k/s)(1 - r/s)``. Every array has one column per space dimension ``d = packing.dim``.

Rattlers are grains with fewer than ``d + 1`` contacts (three in 2D, four in 3D), removed
recursively (removing one can turn a neighbour into a rattler). They keep their indices;
only their contacts leave the network, so every network array speaks of the same grains as
the file.

Ellipses (``packing.shape == "ellipse"``) touch where the Perram-Wertheim contact function
is below 1 (:mod:`rigidpts.packing.ellipse`); their normal is the common normal of the
touching scaled ellipses, which need not be along the centre line, and each contact has a
contact point whose lever arms give the torque rows of ``A`` (:attr:`ContactNetwork.lever_arms`).
Their rattlers are grains with fewer than 3 contacts, as for disks: three forces can balance
a force and a torque when their lines of action meet in one point, which energy minima of
hypostatic packings do produce.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import networkx as nx
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from rigidpts.packing.ellipse import EllipseContacts, cross, shape_matrices
from rigidpts.packing.model import Packing

__all__ = ["ContactNetwork", "find_contacts", "find_rattlers", "stress_components", "summarize"]


def stress_components(dim: int) -> list[tuple[int, int]]:
    """The independent components ``(a, b)``, ``a <= b``, of a symmetric stress tensor, in
    the order of the stress rows of ``A``: ``xx, xy, yy`` in 2D, ``xx, xy, xz, yy, yz, zz``
    in 3D.

    Examples
    --------
    >>> stress_components(2)
    [(0, 0), (0, 1), (1, 1)]
    >>> len(stress_components(3))
    6
    """
    return [(a, b) for a in range(dim) for b in range(a, dim)]


def _norms(vectors: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row norms; ``np.hypot`` pairwise, so 2D values are exactly ``hypot(x, y)``."""
    return np.hypot.reduce(vectors, axis=1) if len(vectors) else np.zeros(0)

def find_contacts(packing: Packing) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """All touching pairs, O(N) via a periodic k-d tree.

    Returns
    -------
    i, j : ndarray of int64
        Grain indices with ``i < j``, sorted lexicographically.
    shift : ndarray of int64, shape (n, d)
        Image offsets: ``vector = x_j + shift * L - x_i``.
    vector : ndarray of float64, shape (n, d)
        Minimum-image separations from ``i`` to ``j``.

    Examples
    --------
    >>> p = Packing([[0.1, 1.0], [2.9, 1.0], [1.5, 2.0]], [0.5, 0.5, 0.5], [3.0, 3.0])
    >>> i, j, shift, vector = find_contacts(p)
    >>> i.tolist(), j.tolist(), shift.tolist(), vector.round(6).tolist()
    ([0], [1], [[-1, 0]], [[-0.2, 0.0]])
    """
    pos, radii, box = packing.positions, packing.reach, packing.box
    tree = cKDTree(pos, boxsize=box)
    pairs = tree.query_pairs(2.0 * radii.max(), output_type="ndarray")
    if len(pairs) == 0:
        empty = np.zeros(0, np.int64)
        d = packing.dim
        return empty, empty.copy(), np.zeros((0, d), np.int64), np.zeros((0, d))
    pairs = np.sort(pairs, axis=1)
    i, j = pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64)
    raw = pos[j] - pos[i]
    shift = -np.round(raw / box).astype(np.int64)
    vector = pos[j] + shift * box - pos[i]
    touching = _norms(vector) < radii[i] + radii[j]
    i, j, shift, vector = i[touching], j[touching], shift[touching], vector[touching]
    if packing.shape == "ellipse":  # bounding circles overlap; do the ellipses?
        touching = _ellipse_geometry(packing, i, j, vector).F < 1.0
        i, j, shift, vector = i[touching], j[touching], shift[touching], vector[touching]
    order = np.lexsort((j, i))
    return i[order], j[order], shift[order], vector[order]


def _ellipse_geometry(packing: Packing, i: NDArray, j: NDArray,
                      vector: NDArray) -> EllipseContacts:
    m = shape_matrices(*packing.semi_axes.T, packing.angles)
    return EllipseContacts.compute(m[i], m[j], vector)


def find_rattlers(n: int, i: NDArray, j: NDArray, min_contacts: int = 3) -> NDArray[np.bool_]:
    """Grains with fewer than ``min_contacts`` contacts, removed recursively.

    Examples
    --------
    A triangle with a pendant grain: the pendant goes first, then nothing else.

    >>> find_rattlers(4, np.array([0, 0, 1, 2]), np.array([1, 2, 2, 3]), 2).tolist()
    [False, False, False, True]
    """
    rattler = np.zeros(n, dtype=bool)
    while True:
        keep = ~rattler[i] & ~rattler[j]
        degree = np.bincount(i[keep], minlength=n) + np.bincount(j[keep], minlength=n)
        new = ~rattler & (degree < min_contacts)
        if not new.any():
            return rattler
        rattler |= new


@dataclass(frozen=True, eq=False)
class ContactNetwork:
    """Contacts between non-rattlers of a packing, as parallel arrays.

    ``ContactNetwork(packing)`` (or :meth:`from_packing`) detects the contacts and removes
    the rattlers; the other fields are that result and are given together or not at all.
    Arrays are indexed by contact ``c``; grain indices are those of the packing.
    ``n_all_contacts`` counts every touching pair, rattlers included.

    Examples
    --------
    >>> from rigidpts.packing.model import Packing
    >>> p = Packing([[0.5, 0.5], [1.4, 0.5]], [0.5, 0.5], [3.0, 3.0])
    >>> net = ContactNetwork(p)
    >>> net.n_all_contacts, net.n_contacts, net.rattler.tolist()
    (1, 0, [True, True])
    >>> net
    ContactNetwork(N=2, dim=2, contacts=0, rattlers=2, z=0, P=0)
    """

    packing: Packing
    i: NDArray[np.int64] | None = None
    j: NDArray[np.int64] | None = None
    shift: NDArray[np.int64] | None = None
    vector: NDArray[np.float64] | None = None
    rattler: NDArray[np.bool_] | None = None
    n_all_contacts: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.packing, Packing):
            raise TypeError(f"ContactNetwork needs a Packing, got {type(self.packing).__name__}")
        given = [getattr(self, f) is not None for f in _DERIVED]
        if any(given) and not all(given):
            raise TypeError("give ContactNetwork the packing alone (contacts are detected), or"
                            " every field as from_packing returns them")
        if not any(given):
            for name, value in zip(_DERIVED, _detect(self.packing), strict=True):
                object.__setattr__(self, name, value)

    @classmethod
    def from_packing(cls, packing: Packing) -> ContactNetwork:
        """Detect contacts, remove rattlers recursively, keep the rest."""
        return cls(packing)

    def __repr__(self) -> str:
        return (f"ContactNetwork(N={self.packing.n}, dim={self.dim}, contacts={self.n_contacts},"
                f" rattlers={int(np.count_nonzero(self.rattler))}, z={self.z:.4g},"
                f" P={self.pressure:.4g})")

    @property
    def dim(self) -> int:
        """Space dimension d of the packing."""
        return self.packing.dim

    @property
    def shape(self) -> str:
        """Grain shape of the packing: ``"disk"``, ``"sphere"`` or ``"ellipse"``."""
        return self.packing.shape

    @property
    def rows_per_grain(self) -> int:
        """Force-balance rows per grain: ``d`` for central forces, 3 for ellipses."""
        return self.packing.rows_per_grain

    # -- per-contact geometry -------------------------------------------------------------
    @property
    def n_contacts(self) -> int:
        """Number of contacts in the network."""
        return int(len(self.i))

    @cached_property
    def distance(self) -> NDArray[np.float64]:
        """Centre-to-centre distance ``r`` of each contact."""
        return _norms(self.vector)

    @cached_property
    def ellipse_geometry(self) -> EllipseContacts | None:
        """Perram-Wertheim contact function, contact points and normals (ellipses only)."""
        if self.shape != "ellipse":
            return None
        return _ellipse_geometry(self.packing, self.i, self.j, self.vector)

    @cached_property
    def normal(self) -> NDArray[np.float64]:
        """Unit normal from ``i`` to ``j``, shape (n, d): along the centre line for disks
        and spheres, the common normal of the scaled ellipses at their contact point for
        ellipses."""
        central = self.vector / self.distance[:, None]
        if self.ellipse_geometry is None:
            return central
        both = self._round_ends.all(axis=1)[:, None]  # two circles: the disk normal
        return np.where(both, central, self.ellipse_geometry.normal)

    @cached_property
    def _round_ends(self) -> NDArray[np.bool_]:
        """Per contact: is end i, end j a circle (aspect ratio exactly 1)? Shape (n, 2)."""
        round_ = self.packing.aspect_ratios == 1.0
        return np.column_stack([round_[self.i], round_[self.j]])

    @cached_property
    def lever_arms(self) -> NDArray[np.float64]:
        """Torque per unit force at each end, shape (n, 2): ``(a - x_i) x n`` and
        ``(a - x_j) x n`` with ``a`` a point of the line of action (ellipses; zeros for
        disks, whose forces pass through the centres; absent in 3D).

        ``a`` is the centre of a circular end if the contact has one (so its lever arm is
        exactly 0), else the Perram-Wertheim contact point; any point of the line gives the
        same torques, and one point per contact keeps rigid rotations exact
        (:mod:`rigidpts.rank.integer`)."""
        if self.dim != 2:
            raise AttributeError("lever arms are defined for 2D grains")
        if self.ellipse_geometry is None:
            return np.zeros((self.n_contacts, 2))
        anchor = self.ellipse_geometry.point.copy()
        ri, rj = self._round_ends.T
        anchor[rj] = self.vector[rj]
        anchor[ri] = 0.0
        lever = np.column_stack([cross(anchor, self.normal),
                                 cross(anchor - self.vector, self.normal)])
        lever[self._round_ends] = 0.0  # exactly, not to round-off
        return lever

    @cached_property
    def contact_distance(self) -> NDArray[np.float64]:
        """``s = R_i + R_j``; for ellipses ``r / sqrt(F)``, the centre distance at which
        the pair would touch with its orientations and direction kept."""
        s = self.packing.radii[self.i] + self.packing.radii[self.j]
        if self.ellipse_geometry is None:
            return s
        both = self._round_ends.all(axis=1)
        return np.where(both, s, self.distance / np.sqrt(self.ellipse_geometry.F))

    @cached_property
    def overlap(self) -> NDArray[np.float64]:
        """``s - r > 0``."""
        return self.contact_distance - self.distance

    @cached_property
    def force(self) -> NDArray[np.float64]:
        """Spring force magnitudes ``f0 = (k/s)(1 - r/s)``; for ellipses
        ``k (1 - sqrt(F)) lam (1 - lam) |u| / sqrt(F)`` (:mod:`rigidpts.packing.ellipse`)."""
        s = self.packing.radii[self.i] + self.packing.radii[self.j]
        central = (self.packing.k / s) * (1.0 - self.distance / s)
        g = self.ellipse_geometry
        if g is None:
            return central
        both = self._round_ends.all(axis=1)  # two circles: the disk force, bit for bit
        return np.where(both, central, self.packing.k * (1.0 - np.sqrt(g.F)) * g.scale)

    def row_entries(self, contacts: NDArray[np.int64] | None = None
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The entries of each contact's column of ``A`` on the rows of its end ``i`` and
        of its end ``j``, shape (n, rows_per_grain) each: ``-n`` and ``+n``, followed for
        ellipses by the torque entries ``-(p - x_i) x n`` and ``+(p - x_j) x n``."""
        sel = slice(None) if contacts is None else contacts
        nrm = self.normal[sel]
        if self.shape != "ellipse":
            return -nrm, nrm
        lev = self.lever_arms[sel]
        return (np.column_stack([-nrm, -lev[:, 0]]), np.column_stack([nrm, lev[:, 1]]))

    # -- per-grain structure --------------------------------------------------------------
    @property
    def n_nonrattlers(self) -> int:
        """N', the number of grains in the network."""
        return int(np.count_nonzero(~self.rattler))

    @cached_property
    def incidence(self) -> sp.csr_matrix:
        """Signed incidence (N, n): ``-1`` at ``i`` and ``+1`` at ``j`` of every contact."""
        n, c = self.packing.n, self.n_contacts
        rows = np.concatenate([self.i, self.j])
        cols = np.concatenate([np.arange(c), np.arange(c)])
        vals = np.concatenate([-np.ones(c), np.ones(c)])
        return sp.csr_matrix((vals, (rows, cols)), shape=(n, c))

    @cached_property
    def degree(self) -> NDArray[np.int64]:
        """Network contacts per grain (0 for rattlers)."""
        n = self.packing.n
        return np.bincount(self.i, minlength=n) + np.bincount(self.j, minlength=n)

    @cached_property
    def net_force(self) -> NDArray[np.float64]:
        """Sum of network contact forces on each grain, shape (N, d)."""
        push = self.force[:, None] * self.normal
        out = np.zeros((self.packing.n, self.dim))
        np.add.at(out, self.j, push)
        np.add.at(out, self.i, -push)
        return out

    @cached_property
    def net_torque(self) -> NDArray[np.float64]:
        """Sum of network contact torques on each grain, shape (N,) (2D; zero for disks)."""
        out = np.zeros(self.packing.n)
        lev = self.lever_arms
        np.add.at(out, self.j, self.force * lev[:, 1])
        np.add.at(out, self.i, -self.force * lev[:, 0])
        return out

    # -- observables ----------------------------------------------------------------------
    @cached_property
    def stress(self) -> NDArray[np.float64]:
        """``sigma_ab = (1/V) sum_c f_c r^a r^b / r``, shape (d, d); for ellipses the
        symmetric part of ``(1/V) sum_c f_c n^a r^b`` (its antisymmetric part is the sum
        of the torques, zero in equilibrium)."""
        w = (self.force / self.distance)[:, None, None]
        outer = self.vector[:, :, None] * self.vector[:, None, :]
        terms = w * outer
        if self.shape == "ellipse":
            fn = self.force[:, None] * self.normal
            t = fn[:, :, None] * self.vector[:, None, :]
            t = 0.5 * (t + np.swapaxes(t, 1, 2))
            both = self._round_ends.all(axis=1)[:, None, None]  # circles: the disk terms
            terms = np.where(both, terms, t)
        return np.sum(terms, axis=0) / self.packing.volume

    @property
    def pressure(self) -> float:
        """``P = tr(sigma) / d``."""
        return float(np.trace(self.stress) / self.dim)

    @property
    def z(self) -> float:
        """Mean contact number of non-rattlers, ``2 n / N'`` (0 if all rattle)."""
        return 2.0 * self.n_contacts / self.n_nonrattlers if self.n_nonrattlers else 0.0

    @property
    def z_all(self) -> float:
        """Mean contact number over all grains, rattler contacts included."""
        return 2.0 * self.n_all_contacts / self.packing.n

    @property
    def n_contacts_isostatic(self) -> int:
        """Minimal contact count of a stable periodic packing in a fixed box, ``d(N'-1)+1``.

        ``d N'`` force-balance equations lose ``d`` to global translations; a positive
        pressure needs one contact more (Goodrich, Liu & Nagel 2012). For ellipses the
        count is ``3 N' - 2 + 1`` (3 rows per grain, 2 translations): ``z_iso`` near 6, which
        jammed ellipse packings stay below (they are hypostatic).
        """
        return self.rows_per_grain * self.n_nonrattlers - self.dim + 1

    @property
    def z_iso(self) -> float:
        """``2 (d(N'-1)+1) / N'``: ``4 - 2/N'`` in 2D (``6 - 2/N'`` for ellipses)."""
        return 2.0 * self.n_contacts_isostatic / self.n_nonrattlers if self.n_nonrattlers else 0.0

    @property
    def residual(self) -> float:
        """Force-balance residual ``max_i |sum_j f_ij n_ij| / mean(f)`` over non-rattlers;
        for ellipses ``max_i |(F_i, tau_i / a_i)| / mean(f)``, the torque over the
        semi-major axis ``a_i`` counting as a force."""
        if self.n_contacts == 0:
            return 0.0
        net = self.net_force[~self.rattler]
        if self.shape == "ellipse":
            tau = self.net_torque / self.packing.reach
            net = np.column_stack([net, tau[~self.rattler]])
        return float(np.max(_norms(net)) / np.mean(self.force))

    def to_networkx(self) -> nx.Graph:
        """A ``networkx.Graph`` for users' own graph analysis.

        Nodes are the non-rattlers with ``pos`` and ``radius``; edges carry ``force``,
        ``normal`` (tuple, from the smaller to the larger index), ``shift`` and ``overlap``.
        """
        g = nx.Graph()
        for a in np.flatnonzero(~self.rattler):
            g.add_node(int(a), pos=tuple(self.packing.positions[a]),
                       radius=float(self.packing.radii[a]))
        for c in range(self.n_contacts):
            g.add_edge(int(self.i[c]), int(self.j[c]), force=float(self.force[c]),
                       normal=tuple(self.normal[c]), shift=tuple(int(s) for s in self.shift[c]),
                       overlap=float(self.overlap[c]), index=c)
        return g


_DERIVED = ("i", "j", "shift", "vector", "rattler", "n_all_contacts")


def _detect(packing: Packing) -> tuple:
    """Contacts and rattlers (fewer than ``d + 1`` contacts, recursively) of a packing."""
    i, j, shift, vector = find_contacts(packing)
    rattler = find_rattlers(packing.n, i, j, min_contacts=packing.dim + 1)
    keep = ~rattler[i] & ~rattler[j]
    return i[keep], j[keep], shift[keep], vector[keep], rattler, len(i)


def summarize(network: ContactNetwork) -> dict[str, float | int | None]:
    """The per-packing summary the CLI prints: phi_J, phi, P, z, rattlers, residual."""
    p = network.packing
    n_r = int(np.count_nonzero(network.rattler))
    return {
        "n": p.n,
        "phi_J": p.metadata.get("phi_J"),
        "dphi": p.metadata.get("dphi"),
        "phi": p.phi,
        "pressure": network.pressure,
        "z": network.z,
        "z_all": network.z_all,
        "z_iso": network.z_iso,
        "dz": network.z - network.z_iso,
        "n_contacts": network.n_contacts,
        "rattlers": n_r,
        "rattler_fraction": n_r / p.n,
        "residual": network.residual,
    }
