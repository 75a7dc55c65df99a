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

What the kinds of grain differ in (which pairs touch, the normal, the spring force, the
lever arms, the entries of ``A``, the rattler rule) the network asks the packing's grain
model (:mod:`rigidpts.grains`, ``packing.grains``): ellipses touch where the Perram-Wertheim
contact function is below 1, their normal need not be along the centre line, and each
contact has lever arms that give the torque rows of ``A`` (:attr:`ContactNetwork.lever_arms`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import networkx as nx
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from rigidpts.grains import GrainModel, stress_components, unknown_columns
from rigidpts.packing.model import Packing

__all__ = ["ContactNetwork", "find_contacts", "find_rattlers", "minimum_image_pairs",
           "stress_components", "summarize"]
# stress_components lives in rigidpts.grains (the stress rows are the models'); re-exported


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
    touching = packing.grains.touching(packing, i, j, vector)  # bounding spheres overlap
    i, j, shift, vector = i[touching], j[touching], shift[touching], vector[touching]
    order = np.lexsort((j, i))
    return i[order], j[order], shift[order], vector[order]


def minimum_image_pairs(packing: Packing, i: NDArray, j: NDArray
                        ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """``(i, j, shift, vector)`` of listed pairs, with the minimum-image shift and separation
    (as :func:`find_contacts` gives them for detected pairs).

    Examples
    --------
    >>> p = Packing([[0.1, 1.0], [2.9, 1.0], [1.5, 2.0]], [0.5, 0.5, 0.5], [3.0, 3.0])
    >>> _, _, shift, vector = minimum_image_pairs(p, np.array([0]), np.array([1]))
    >>> shift.tolist(), vector.round(6).tolist()
    ([[-1, 0]], [[-0.2, 0.0]])
    """
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    pos, box = packing.positions, packing.box
    shift = -np.round((pos[j] - pos[i]) / box).astype(np.int64).reshape(len(i), packing.dim)
    vector = pos[j] + shift * box - pos[i]
    return i, j, shift, vector


def find_rattlers(n: int, i: NDArray, j: NDArray, min_contacts: int = 3,
                  held: NDArray[np.bool_] | None = None) -> NDArray[np.bool_]:
    """Grains with fewer than ``min_contacts`` contacts, removed recursively.

    ``held`` grains (fixed boundary bodies: the apparatus holds them) stay while they have
    a contact at all.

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
        if held is not None:
            new &= ~(held & (degree > 0))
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
    def grains(self) -> GrainModel:
        """The packing's grain model (:mod:`rigidpts.grains`)."""
        return self.packing.grains

    @property
    def shape(self) -> str:
        """Grain shape of the packing: ``"disk"``, ``"sphere"`` or ``"ellipse"``."""
        return self.packing.shape

    @property
    def rows_per_grain(self) -> int:
        """Force-balance rows per grain: ``d`` for central forces, 3 for ellipses."""
        return self.packing.rows_per_grain

    @property
    def unknowns_per_contact(self) -> int:
        """Force unknowns (columns of ``A``) per contact: 1 for normal forces."""
        return self.grains.unknowns_per_contact

    # -- per-contact geometry -------------------------------------------------------------
    @property
    def n_contacts(self) -> int:
        """Number of contacts in the network."""
        return int(len(self.i))

    @cached_property
    def unknown_counts(self) -> NDArray[np.int64]:
        """Force unknowns of each contact, shape (n,): ``unknowns_per_contact`` each, or
        (frictional packings) 2 for a sticking and 1 for a sliding contact."""
        counts = np.asarray(self.grains.unknown_counts(self), dtype=np.int64)
        counts.setflags(write=False)
        return counts

    @cached_property
    def uniform_unknowns(self) -> bool:
        """Every contact has ``unknowns_per_contact`` unknowns (unknown ``a`` of contact
        ``c`` is then column ``u c + a``)."""
        return bool(np.all(self.unknown_counts == self.unknowns_per_contact))

    @cached_property
    def unknown_offsets(self) -> NDArray[np.int64]:
        """Contact ``c`` owns unknowns ``offsets[c]`` to ``offsets[c + 1] - 1``; shape (n + 1,)."""
        return np.concatenate([[0], np.cumsum(self.unknown_counts)]).astype(np.int64)

    @property
    def n_unknowns(self) -> int:
        """Force unknowns of the network: ``unknowns_per_contact * n_contacts``, or the sum
        of :attr:`unknown_counts`."""
        return int(self.unknown_offsets[-1])

    def unknowns(self, contacts: NDArray[np.int64] | None = None) -> NDArray[np.int64]:
        """Column indices of the unknowns of ``contacts`` (all by default), contact-major."""
        sel = np.arange(self.n_contacts, dtype=np.int64) if contacts is None else contacts
        if self.uniform_unknowns:
            return unknown_columns(sel, self.unknowns_per_contact)
        return unknown_columns(sel, self.unknowns_per_contact, self.unknown_offsets)

    @cached_property
    def unknown_ends(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Grains ``i`` and ``j`` of every unknown (the contact's, repeated per unknown)."""
        if self.unknowns_per_contact == 1:
            return self.i, self.j
        c = self.unknown_counts
        return np.repeat(self.i, c), np.repeat(self.j, c)

    @cached_property
    def distance(self) -> NDArray[np.float64]:
        """Centre-to-centre distance ``r`` of each contact."""
        return _norms(self.vector)

    @cached_property
    def grain_geometry(self):  # noqa: ANN201  # the model's own type (None for most)
        """The grain model's per-contact geometry, computed once (e.g. the Perram-Wertheim
        contact function, contact points and normals of ellipses; None for round grains)."""
        return self.grains.contact_geometry(self)

    @property
    def ellipse_geometry(self):  # noqa: ANN201
        """Alias of :attr:`grain_geometry` (the name earlier releases documented)."""
        return self.grain_geometry

    @cached_property
    def normal(self) -> NDArray[np.float64]:
        """Unit normal from ``i`` to ``j``, shape (n, d): along the centre line for disks
        and spheres, the common normal of the scaled ellipses at their contact point for
        ellipses."""
        return self.grains.normal(self)

    @cached_property
    def lever_arms(self) -> NDArray[np.float64]:
        """Torque per unit normal force at each end, shape (n, 2) (2D): zero for round
        grains, whose normal forces pass through the centres; for ellipses the lever arms of
        the line of action (:meth:`rigidpts.grains.Ellipses.lever_arms`)."""
        if self.dim != 2:
            raise AttributeError("lever arms are defined for 2D grains")
        return self.grains.lever_arms(self)

    @cached_property
    def contact_distance(self) -> NDArray[np.float64]:
        """``s = R_i + R_j``; for ellipses ``r / sqrt(F)``, the centre distance at which
        the pair would touch with its orientations and direction kept."""
        return self.grains.contact_distance(self)

    @cached_property
    def overlap(self) -> NDArray[np.float64]:
        """``s - r > 0``."""
        return self.contact_distance - self.distance

    @cached_property
    def force(self) -> NDArray[np.float64]:
        """Spring force magnitudes ``f0 = (k/s)(1 - r/s)``; for ellipses
        ``k (1 - sqrt(F)) lam (1 - lam) |u| / sqrt(F)`` (:mod:`rigidpts.grains.perram_wertheim`)."""
        return self.grains.force(self)

    @cached_property
    def unknown_forces(self) -> NDArray[np.float64]:
        """The packing's value of every unknown, shape (n_unknowns,): :attr:`force` for one
        unknown per contact (a frictionless packing's tangential forces are zero)."""
        return self.grains.unknown_forces(self)

    def row_entries(self, contacts: NDArray[np.int64] | None = None
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The entries of the columns of ``contacts``' unknowns of ``A`` on the rows of end
        ``i`` and of end ``j``, shape (u len(contacts), rows_per_grain) each: ``-n`` and
        ``+n``, followed for ellipses by the torque entries ``-(p - x_i) x n`` and
        ``+(p - x_j) x n``."""
        sel = np.arange(self.n_contacts, dtype=np.int64) if contacts is None else contacts
        return self.grains.column_entries(self, sel)

    def stress_entries(self, contacts: NDArray[np.int64] | None = None) -> NDArray[np.float64]:
        """Entries of the columns of ``contacts``' unknowns on the stress rows, shape
        (u len(contacts), d(d+1)/2) (:func:`stress_components` order)."""
        sel = np.arange(self.n_contacts, dtype=np.int64) if contacts is None else contacts
        return self.grains.stress_entries(self, sel)

    @cached_property
    def unknown_network(self) -> ContactNetwork:
        """This network with each force unknown as a contact of its own (one unknown each):
        the ground set of the column matroid of ``A``, on which the contact-indexed analyses
        (determination, clusters, accounting, incremental sweeps) run unchanged. Itself when
        there is one unknown per contact.

        Its contact ``u c + a`` is unknown ``a`` of contact ``c`` (same ends, shift and
        separation); its columns of ``A`` (exact and float) are those of this network's
        unknowns, so every rank and count agrees with ``A(R)`` built here.
        """
        if self.unknowns_per_contact == 1:
            return self
        view = UnknownColumns(self)
        p = self.packing
        packing = Packing(p.positions, p.radii, p.box, p.k, p.metadata, p.aspect_ratios,
                          p.angles, grain_model=view)
        u = self.unknown_counts
        return ContactNetwork(packing, np.repeat(self.i, u), np.repeat(self.j, u),
                              np.repeat(self.shift, u, axis=0),
                              np.repeat(self.vector, u, axis=0), self.rattler,
                              self.n_all_contacts)

    # -- per-grain structure --------------------------------------------------------------
    @cached_property
    def fixed(self) -> NDArray[np.bool_]:
        """Per grain: a fixed boundary body (a wall; :class:`~rigidpts.packing.ContactForces`
        ``fixed``). Fixed grains have no balance rows, are never interior and do not count
        among a region's constraint grains."""
        mask = np.asarray(self.grains.fixed_mask(self.packing), dtype=bool)
        mask.setflags(write=False)
        return mask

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
        """Sum of network contact forces on each grain, shape (N, d) (with tangential
        unknowns, normal and tangential forces: the force rows of the grain loads)."""
        if self.unknowns_per_contact != 1:
            return self.grains.grain_loads(self)[:, :self.dim]
        push = self.force[:, None] * self.normal
        out = np.zeros((self.packing.n, self.dim))
        np.add.at(out, self.j, push)
        np.add.at(out, self.i, -push)
        return out

    @cached_property
    def net_torque(self) -> NDArray[np.float64]:
        """Sum of the torques of the network's forces on each grain, shape (N,) (2D; zero
        for frictionless disks; with tangential unknowns the torque row of the grain
        loads)."""
        if self.unknowns_per_contact != 1:
            return self.grains.grain_loads(self)[:, 2]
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
        return self.grains.stress_tensor(self)

    @property
    def pressure(self) -> float:
        """``P = tr(sigma) / d``."""
        return float(np.trace(self.stress) / self.dim)

    @property
    def z(self) -> float:
        """Mean contact number of non-rattlers, ``2 n / N'`` (0 if all rattle); with walls
        (:attr:`fixed`) the mean over the other grains, a wall contact counting for its
        grain."""
        if self.fixed.any():
            free = ~self.rattler & ~self.fixed
            return float(self.degree[free].sum() / free.sum()) if free.any() else 0.0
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
        return self.grains.n_isostatic_contacts(self.n_nonrattlers)

    @property
    def z_iso(self) -> float:
        """``2 (d(N'-1)+1) / N'``: ``4 - 2/N'`` in 2D (``6 - 2/N'`` for ellipses)."""
        return 2.0 * self.n_contacts_isostatic / self.n_nonrattlers if self.n_nonrattlers else 0.0

    @property
    def residual(self) -> float:
        """Force-balance residual ``max_i |sum_j f_ij n_ij| / mean(f)`` over non-rattlers;
        for ellipses ``max_i |(F_i, tau_i / a_i)| / mean(f)``, the torque over the
        semi-major axis ``a_i`` counting as a force. Walls (:attr:`fixed`) are held by the
        apparatus and left out."""
        if self.n_contacts == 0:
            return 0.0
        load = self.grains.grain_loads(self) / self.grains.residual_scale(self.packing)
        held = ~self.rattler & ~self.fixed
        if not held.any():
            return 0.0
        return float(np.max(_norms(load[held])) / np.mean(self.force))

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


class UnknownColumns(GrainModel):
    """The grain model of :attr:`ContactNetwork.unknown_network`: every unknown of
    ``base``'s model a contact of its own, with that unknown's column of ``A``.

    Its arrays are ``base``'s, computed once: normals, contact distances and lever arms
    repeated per unknown, the unknowns' packing values as forces, the column and stress
    entries and the exact integer columns of the unknowns. It is not a kind of grain: files
    and the generator see ``base``'s model.
    """

    def __init__(self, base: ContactNetwork) -> None:
        super().__init__(base.dim)
        self.base = base
        self.name = f"{base.shape}-unknowns"  # type: ignore[misc]
        self.grain_arrays = base.grains.grain_arrays  # type: ignore[misc]
        self.jams_hypostatic = base.grains.jams_hypostatic  # type: ignore[misc]
        self.body_bar_game = base.grains.body_bar_game  # type: ignore[misc]
        self.angular = base.grains.angular  # type: ignore[misc]
        self.nonnegative_unknowns = base.grains.nonnegative_unknowns  # type: ignore[misc]

    def __eq__(self, other: object) -> bool:
        return isinstance(other, UnknownColumns) and other.base is self.base

    def __hash__(self) -> int:
        return id(self.base)

    @property
    def rows_per_grain(self) -> int:
        return self.base.rows_per_grain

    @property
    def n_stress_rows(self) -> int:
        return self.base.grains.n_stress_rows

    @property
    def min_contacts(self) -> int:
        return self.base.grains.min_contacts

    def _repeat(self, values: NDArray) -> NDArray:
        return np.repeat(values, self.base.unknown_counts, axis=0)

    def fixed_mask(self, packing: Packing) -> NDArray[np.bool_]:
        return self.base.fixed

    def semi_axes(self, packing: Packing) -> NDArray[np.float64]:
        return self.base.grains.semi_axes(self.base.packing)

    def packing_fraction(self, packing: Packing) -> float:
        return self.base.grains.packing_fraction(self.base.packing)

    def normal(self, network: ContactNetwork) -> NDArray[np.float64]:
        return self._repeat(self.base.normal)

    def contact_distance(self, network: ContactNetwork) -> NDArray[np.float64]:
        return self._repeat(self.base.contact_distance)

    def force(self, network: ContactNetwork) -> NDArray[np.float64]:
        return self.base.unknown_forces

    def lever_arms(self, network: ContactNetwork) -> NDArray[np.float64]:
        return self._repeat(self.base.lever_arms)

    def column_entries(self, network: ContactNetwork, contacts: NDArray[np.int64]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        at_i, at_j = self.base.row_entries()
        return at_i[contacts], at_j[contacts]

    def stress_entries(self, network: ContactNetwork, contacts: NDArray[np.int64]
                       ) -> NDArray[np.float64]:
        return self.base.stress_entries()[contacts]

    def integer_columns(self, network: ContactNetwork, generic_prime: int | None,
                        seed: int | None) -> tuple[NDArray, NDArray, NDArray]:
        return self.base.grains.integer_columns(self.base, generic_prime, seed)

    def residual_scale(self, packing: Packing) -> NDArray[np.float64]:
        return self.base.grains.residual_scale(self.base.packing)

    def stress_tensor(self, network: ContactNetwork) -> NDArray[np.float64]:
        return self.base.stress

    def n_isostatic_contacts(self, n_nonrattlers: int) -> int:
        return self.base.unknowns_per_contact * self.base.grains.n_isostatic_contacts(
            n_nonrattlers)

    def unknown_counts(self, network: ContactNetwork) -> NDArray[np.int64]:
        return np.ones(network.n_contacts, dtype=np.int64)


def _detect(packing: Packing) -> tuple:
    """Contacts and rattlers (fewer than ``d + 1`` contacts, recursively) of a packing."""
    listed = packing.grains.listed_contacts(packing)
    i, j, shift, vector = find_contacts(packing) if listed is None else \
        minimum_image_pairs(packing, *listed)
    rattler = find_rattlers(packing.n, i, j, min_contacts=packing.grains.min_contacts,
                            held=packing.grains.fixed_mask(packing))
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
