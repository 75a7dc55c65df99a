"""Isostatic (yellow in pictures) and underdetermined (green) clusters of a region.

Given the locally determined contacts ``D_red`` and consumed grains ``G_red`` and the exact
determined set ``D``:

- *yellow grains* are constraint grains all of whose variable contacts are determined but
  which local determination did not consume; ``D_yel = D - D_red``. An isostatic cluster is
  a connected component of the graph on yellow grains and ``D_yel`` contacts in which a
  contact is joined to its yellow ends. A ``D_yel`` contact between two green grains (the
  paper's "isolated yellow bonds") is a cluster of its own with no grain. Each cluster
  counts ``d |G_c| - |D_c|`` (``2 |G_c| - |D_c|`` in 2D); their sum is ``dn_isostatic``.
- *underdetermined clusters* (green in pictures) are the connected components of the
  undetermined contacts ``U``, two contacts being connected when they share a grain; ``G_k``
  are the ends of ``U_k``. An undetermined grain belongs to exactly one cluster, and ``A``
  restricted to ``U`` is block diagonal over the clusters.

Clusters are numbered by decreasing number of contacts (ties: smallest contact first).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components

from rigidpts.indexing import inverse_index
from rigidpts.rank.echelon import matroid_components
from rigidpts.region import Region, contacts_wrap

__all__ = [
    "Cluster",
    "StressedBlock",
    "isostatic_clusters",
    "underdetermined_clusters",
    "stressed_blocks",
    "grain_groups",
    "contacts_wrap",
    "grain_classes",
]


@dataclass(frozen=True, eq=False)
class Cluster:
    """One cluster: grains (packing indices) and contacts (network indices), sorted.

    ``count`` is ``k |grains| - |contacts|`` with ``k`` rows per grain (``d``; 3 for
    ellipses): an isostatic cluster's share of ``dn_isostatic``.
    """

    grains: NDArray[np.int64]
    contacts: NDArray[np.int64]
    rows_per_grain: int = 2

    @property
    def n_grains(self) -> int:
        """``|G|``."""
        return int(len(self.grains))

    @property
    def n_contacts(self) -> int:
        """``|D|`` or ``|U|``."""
        return int(len(self.contacts))

    @property
    def count(self) -> int:
        """``k |G| - |contacts|`` (``2 |G| - |contacts|`` for disks)."""
        return self.rows_per_grain * self.n_grains - self.n_contacts


def _components(n_nodes: int, u: NDArray, v: NDArray) -> NDArray[np.int64]:
    g = sp.coo_matrix((np.ones(len(u)), (u, v)), shape=(n_nodes, n_nodes))
    return connected_components(g, directed=False)[1]


def _ordered(groups: list[tuple[NDArray, NDArray]], rows_per_grain: int) -> list[Cluster]:
    groups.sort(key=lambda gc: (-len(gc[1]), int(gc[1][0]) if len(gc[1]) else -1,
                                int(gc[0][0]) if len(gc[0]) else -1))
    return [Cluster(np.sort(g), np.sort(c), rows_per_grain) for g, c in groups]


def grain_classes(region: Region, consumed: NDArray[np.bool_], determined: NDArray[np.bool_]
                  ) -> NDArray[np.int64]:
    """Per constraint grain (region row order): 0 local (consumed), 1 isostatic (all
    variable contacts determined, not consumed), 2 undetermined (some contact is not)."""
    net = region.network
    row_of = region.row_of
    open_count = np.zeros(region.n_grains, dtype=np.int64)
    und = region.contacts[~determined]
    np.add.at(open_count, row_of[net.i[und]], 1)
    np.add.at(open_count, row_of[net.j[und]], 1)
    color = np.where(open_count > 0, 2, 1)
    color[consumed] = 0
    return color


def isostatic_clusters(region: Region, consumed: NDArray[np.bool_],
                       local: NDArray[np.bool_], determined: NDArray[np.bool_]
                       ) -> list[Cluster]:
    """Yellow clusters: yellow grains joined through ``D_yel`` contacts.

    Parameters
    ----------
    region : Region
    consumed : ndarray of bool
        Per constraint grain: consumed by local determination.
    local, determined : ndarray of bool
        Per variable contact: locally determined; exactly determined (a superset).

    Examples
    --------
    >>> from rigidpts.region import Boundary
    >>> from rigidpts.analysis.determination import determined_set, local_determination
    >>> net = overlapping_network(70, 7, seed=3)
    >>> region = Region(net, Boundary(3.0, (3.5, 3.5)))
    >>> loc = local_determination(region)
    >>> det = determined_set(region, loc).determined
    >>> iso = isostatic_clusters(region, loc.consumed, loc.determined, det)
    >>> sum(c.n_contacts for c in iso) == int((det & ~loc.determined).sum())
    True
    """
    net = region.network
    yellow = np.flatnonzero(grain_classes(region, consumed, determined) == 1)
    yel_cols = np.flatnonzero(determined & ~local)
    n_y, n_c = len(yellow), len(yel_cols)
    if n_y + n_c == 0:
        return []
    node_of = inverse_index(region.grains[yellow], net.packing.n)
    contacts = region.contacts[yel_cols]
    u, v = [], []
    for ends in (net.i[contacts], net.j[contacts]):
        nodes = node_of[ends]
        on = nodes >= 0
        u.append(nodes[on])
        v.append(n_y + np.flatnonzero(on))
    labels = _components(n_y + n_c, np.concatenate(u), np.concatenate(v))
    groups = []
    for lab in np.unique(labels):
        members = np.flatnonzero(labels == lab)
        g = region.grains[yellow[members[members < n_y]]]
        c = contacts[members[members >= n_y] - n_y]
        groups.append((g, c))
    return _ordered(groups, region.rows_per_grain)


def underdetermined_clusters(region: Region, determined: NDArray[np.bool_]) -> list[Cluster]:
    """Underdetermined (green) clusters: connected components of the undetermined contacts
    through shared grains.

    Examples
    --------
    >>> from rigidpts.region import Boundary
    >>> from rigidpts.analysis.determination import determined_set
    >>> net = overlapping_network(70, 7, seed=3)
    >>> region = Region(net, Boundary(5.0, (3.5, 3.5)))
    >>> det = determined_set(region).determined
    >>> sum(c.n_contacts for c in underdetermined_clusters(region, det)) == int((~det).sum())
    True
    """
    net = region.network
    und = region.contacts[~determined]
    if len(und) == 0:
        return []
    N = net.packing.n
    # bipartite graph: grains 0..N-1, contacts N..N+len(und)-1
    k = np.arange(len(und))
    labels = _components(N + len(und), np.concatenate([net.i[und], net.j[und]]),
                         np.concatenate([N + k, N + k]))
    clab = labels[N:]
    groups = []
    for lab in np.unique(clab):
        c = und[clab == lab]
        groups.append((np.union1d(net.i[c], net.j[c]), c))
    return _ordered(groups, region.rows_per_grain)


@dataclass(frozen=True, eq=False)
class StressedBlock:
    """A connected component of the column matroid restricted to the undetermined contacts.

    Attributes
    ----------
    contacts, grains : ndarray of int64
        Network contact indices and their end grains.
    cluster : int
        The underdetermined cluster containing it.
    group : int
        Its *grain cluster*: undetermined grains joined by any variable contact (determined or
        not). This is the paper's cluster detection, which stops only at determined grains;
        it merges underdetermined clusters that touch through determined contacts.
    main : bool
        The largest block of its group (most contacts; ties: smallest contact index).
    """

    contacts: NDArray[np.int64]
    grains: NDArray[np.int64]
    cluster: int
    group: int
    main: bool

    @property
    def n_contacts(self) -> int:
        """Number of contacts."""
        return int(len(self.contacts))

    @property
    def wheel(self) -> bool:
        """A wheel-move block: a smaller stressed block not separated from a bigger one by
        determined grains, i.e. hinged to it at a shared grain (same underdetermined cluster) or
        touching it only through determined contacts (same group, different cluster)."""
        return not self.main


def grain_groups(region: Region, clusters: list[Cluster]) -> NDArray[np.int64]:
    """Per underdetermined cluster: its group, the component of undetermined grains joined
    by any variable contact with two such ends (numbered by the first cluster in it)."""
    net = region.network
    if not clusters:
        return np.zeros(0, dtype=np.int64)
    node = np.full(net.packing.n, -1, dtype=np.int64)
    for k, cl in enumerate(clusters):
        node[cl.grains] = k
    a, b = node[net.i[region.contacts]], node[net.j[region.contacts]]
    both = (a >= 0) & (b >= 0)
    labels = _components(len(clusters), a[both], b[both])
    _, first = np.unique(labels, return_index=True)
    rank_of = {int(labels[f]): r for r, f in enumerate(np.sort(first))}
    return np.array([rank_of[int(x)] for x in labels], dtype=np.int64)


def stressed_blocks(region: Region, clusters: list[Cluster], circuit_free: NDArray,
                    circuit_member: NDArray) -> list[StressedBlock]:
    """Matroid components of the undetermined contacts, grouped by underdetermined cluster.

    ``circuit_free`` / ``circuit_member`` are region column indices of the fundamental
    circuits (:class:`~rigidpts.analysis.determination.DeterminedSet`). Every circuit is
    connected through shared grains (a grain-disconnected dependency would split into two),
    so each block lies in one underdetermined cluster; a cluster with several blocks has them hinged
    at shared grains. Blocks are listed cluster by cluster, largest first.

    Examples
    --------
    >>> from rigidpts.region import Boundary
    >>> from rigidpts.analysis.determination import determined_set
    >>> net = overlapping_network(70, 7, seed=3)
    >>> region = Region(net, Boundary(5.0, (3.5, 3.5)))
    >>> ds = determined_set(region)
    >>> clusters = underdetermined_clusters(region, ds.determined)
    >>> blocks = stressed_blocks(region, clusters, ds.circuit_free, ds.circuit_member)
    >>> sum(b.n_contacts for b in blocks) == int((~ds.determined).sum())
    True
    """
    net = region.network
    n = region.n_contacts
    col_of = region.col_of
    und_cols = np.sort(np.concatenate([col_of[c.contacts] for c in clusters])) if clusters \
        else np.zeros(0, np.int64)
    labels = matroid_components(n, circuit_free, circuit_member, und_cols)
    groups = grain_groups(region, clusters)
    parts: list[tuple[NDArray, int]] = []
    for k, cl in enumerate(clusters):
        labs = labels[col_of[cl.contacts]]
        if np.any(labs < 0):
            raise AssertionError("an undetermined contact lies in no fundamental circuit")
        mine = [cl.contacts[labs == lab] for lab in np.unique(labs)]
        mine.sort(key=lambda c: (-len(c), int(c[0])))
        parts += [(c, k) for c in mine]
    best: dict[int, tuple[int, int]] = {}
    for c, k in parts:
        key = (-len(c), int(c[0]))
        g = int(groups[k])
        if g not in best or key < best[g]:
            best[g] = key
    return [StressedBlock(c, np.union1d(net.i[c], net.j[c]), k, int(groups[k]),
                          best[int(groups[k])] == (-len(c), int(c[0])))
            for c, k in parts]
