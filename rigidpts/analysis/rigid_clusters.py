"""Rigid clusters of a frictional packing: the (3,3) pebble game's decomposition.

Every non-rattler grain is a plane body; every unknown of a contact a bar (a sticking
contact two, a sliding contact one). The (3,3) pebble game (:mod:`rigidpts.rank.body_bar`)
splits the bodies into *rigid clusters*, maximal sets of mutually rigid bodies, and counts
the generic degrees of freedom (floppy modes) and the redundant bars (generic
self-stresses). This is the decomposition of Henkes, Quint, Fily and Schwarz (PRL 116,
028301, 2016) for frictional packings. The contact network is taken as a plane framework,
its periodic images identified (the orbit graph); :func:`rigid_clusters` says so in its
result (``periodic_identified``).

Examples
--------
A 3 x 3 square piece of sticking disks is one rigid cluster of 9 (generically isostatic);
with every contact sliding each disk is a cluster of its own.

>>> import numpy as np
>>> from rigidpts.grains import FrictionalDisks
>>> from rigidpts.network import ContactNetwork
>>> from rigidpts.packing import ContactForces, Packing
>>> pos = [[4.0 + a, 4.0 + b] for b in range(3) for a in range(3)]
>>> pairs = [(3 * b + a, 3 * b + a + 1) for b in range(3) for a in range(2)] + \\
...         [(3 * b + a, 3 * b + a + 3) for b in range(2) for a in range(3)]
>>> i, j = np.array(pairs).T
>>> def piece(sliding):
...     t = ContactForces(i, j, np.ones(12), np.zeros(12), 0.5, sliding=sliding)
...     return ContactNetwork(Packing(pos, [0.5] * 9, [20.0, 20.0],
...                                   grain_model=FrictionalDisks(), contact_forces=t))
>>> r = rigid_clusters(piece(None))
>>> r.sizes.tolist(), r.floppy_modes, r.redundant_bars
([9], 0, 0)
>>> r = rigid_clusters(piece([True] * 12))
>>> r.sizes.tolist(), r.floppy_modes
([1, 1, 1, 1, 1, 1, 1, 1, 1], 12)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rigidpts.errors import InvalidPackingError
from rigidpts.network import ContactNetwork
from rigidpts.rank.body_bar import body_bar_game, framework_bars

__all__ = ["RigidClusters", "rigid_clusters"]


@dataclass(frozen=True, eq=False)
class RigidClusters:
    """The rigid cluster decomposition of a frictional contact network.

    Attributes
    ----------
    grain_cluster : ndarray of int64, shape (N,)
        Cluster of every grain (``-1`` for rattlers), clusters numbered by size, largest
        first.
    contact_cluster : ndarray of int64, shape (n,)
        Cluster of every network contact whose two grains lie in one cluster, else ``-1``.
    sizes : ndarray of int64
        Grains per cluster, largest first (clusters of one grain included).
    n_bodies, n_bars : int
        Bodies (non-rattler grains; all fixed grains together one ground body), and bars
        (unknowns: 2 per sticking, 1 per sliding contact).
    generic_rank : int
        Independent bars.
    floppy_modes : int
        ``3 n_bodies - generic_rank - 3``: generic motions beyond the rigid ones of the
        plane.
    redundant_bars : int
        ``n_bars - generic_rank``: generic self-stresses.
    seconds : float
        Wall time of the pebble game.
    periodic_identified : bool
        Always True: periodic images are identified (the orbit graph), as a plane framework.
    ground_cluster : int
        The cluster of the walls (fixed grains, one ground body), or -1 without walls: the
        grains held rigidly by the apparatus.
    n_fixed : int
        Fixed grains (walls), all in the one ground body.
    """

    grain_cluster: NDArray[np.int64]
    contact_cluster: NDArray[np.int64]
    sizes: NDArray[np.int64]
    n_bodies: int
    n_bars: int
    generic_rank: int
    seconds: float
    periodic_identified: bool = True
    ground_cluster: int = -1
    n_fixed: int = 0

    @property
    def floppy_modes(self) -> int:
        """Generic motions beyond the three rigid motions of the plane."""
        return 3 * self.n_bodies - self.generic_rank - 3

    @property
    def redundant_bars(self) -> int:
        """Bars beyond the independent ones: generic self-stresses."""
        return self.n_bars - self.generic_rank

    @property
    def n_clusters(self) -> int:
        """Rigid clusters, clusters of one grain included."""
        return int(len(self.sizes))

    @property
    def largest_fraction(self) -> float:
        """Grains of the largest cluster over the non-rattlers."""
        return float(self.sizes[0] / self.n_bodies) if self.n_bodies else 0.0


def rigid_clusters(network: ContactNetwork) -> RigidClusters:
    """Rigid clusters, floppy modes and redundant bars of a frictional contact network.

    Raises
    ------
    InvalidPackingError
        The packing's grain model is not a body-bar one (frictional disks).
    """
    if not network.grains.body_bar_game:
        raise InvalidPackingError(f"rigid clusters by the (3,3) pebble game need frictional"
                                  f" disks; this packing has {network.shape} grains")
    grains = np.flatnonzero(~network.rattler)
    every = np.arange(network.n_contacts, dtype=np.int64)
    n_bodies, u, v, body_of = framework_bars(network, every, grains)  # walls: one ground
    game = body_bar_game(n_bodies, u, v, components=True)
    grain_cluster = np.full(network.packing.n, -1, np.int64)
    grain_cluster[grains] = game.body_clusters[body_of[grains]]
    sizes = np.bincount(grain_cluster[grains], minlength=game.n_clusters or 0)  # in grains
    order = np.argsort(-sizes, kind="stable")  # largest first
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    grain_cluster[grains] = rank[grain_cluster[grains]]
    ci, cj = grain_cluster[network.i], grain_cluster[network.j]
    contact_cluster = np.where(ci == cj, ci, -1)
    fixed = network.fixed[grains]
    ground = int(grain_cluster[grains[fixed][0]]) if fixed.any() else -1
    return RigidClusters(grain_cluster, contact_cluster, sizes[order].astype(np.int64),
                         n_bodies, int(len(u)), game.generic_rank, game.seconds,
                         ground_cluster=ground, n_fixed=int(fixed.sum()))
