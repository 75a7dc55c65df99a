"""The contact network of a packing: contacts as arrays, rattlers, observables, networkx export.

A contact is a pair ``i < j`` (the file's grain indices) with an integer image ``shift`` such
that ``vector = x_j + shift * L - x_i`` is the minimum-image separation and
``|vector| < R_i + R_j``. Its unit normal points from ``i`` to ``j``; its spring force is
``f0 = (k/s)(1 - r/s)``. Every array has one column per space dimension ``d = packing.dim``.

Rattlers are grains with fewer than ``d + 1`` contacts (three in 2D, four in 3D), removed
recursively (removing one can turn a neighbour into a rattler). They keep their indices;
only their contacts leave the network, so every network array speaks of the same grains as
the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import networkx as nx
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.spatial import cKDTree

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
    pos, radii, box = packing.positions, packing.radii, packing.box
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
    order = np.lexsort((j, i))
    return i[order], j[order], shift[order], vector[order]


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
    def normal(self) -> NDArray[np.float64]:
        """Unit normal from ``i`` to ``j``, shape (n, d)."""
        return self.vector / self.distance[:, None]

    @cached_property
    def contact_distance(self) -> NDArray[np.float64]:
        """``s = R_i + R_j``."""
        return self.packing.radii[self.i] + self.packing.radii[self.j]

    @cached_property
    def overlap(self) -> NDArray[np.float64]:
        """``s - r > 0``."""
        return self.contact_distance - self.distance

    @cached_property
    def force(self) -> NDArray[np.float64]:
        """Spring force magnitudes ``f0 = (k/s)(1 - r/s)``."""
        s = self.contact_distance
        return (self.packing.k / s) * (1.0 - self.distance / s)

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

    # -- observables ----------------------------------------------------------------------
    @cached_property
    def stress(self) -> NDArray[np.float64]:
        """``sigma_ab = (1/V) sum_c f_c r^a r^b / r``, shape (d, d)."""
        w = (self.force / self.distance)[:, None, None]
        outer = self.vector[:, :, None] * self.vector[:, None, :]
        return np.sum(w * outer, axis=0) / self.packing.volume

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
        pressure needs one contact more (Goodrich, Liu & Nagel 2012).
        """
        return self.dim * (self.n_nonrattlers - 1) + 1

    @property
    def z_iso(self) -> float:
        """``2 (d(N'-1)+1) / N'``: ``4 - 2/N'`` in 2D."""
        return 2.0 * self.n_contacts_isostatic / self.n_nonrattlers if self.n_nonrattlers else 0.0

    @property
    def residual(self) -> float:
        """Force-balance residual ``max_i |sum_j f_ij n_ij| / mean(f)`` over non-rattlers."""
        if self.n_contacts == 0:
            return 0.0
        net = self.net_force[~self.rattler]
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
