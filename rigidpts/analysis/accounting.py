"""Why the true nullity departs from counting: the analysis object and the identity.

For one region ``A(R)`` (``n`` variable contacts, ``m`` constraint grains) the correction to
the nominal count splits into five terms, each computed by its own algorithm (written for
2D; in ``d`` dimensions every ``2`` below is ``d`` and every ``3`` is ``d(d+1)/2``; for
ellipses every ``2`` is 3, the rows per grain, and the 3 rigid motions stay):

    dn - dn_nom = dn_local + dn_isostatic + 3 k + dn_glue + dn_special

- ``dn_local = 2 |G_red| - |D_red|`` (recursive local determination, no linear algebra);
- ``dn_isostatic = 2 |G_yel| - |D_yel|`` (exact determined set, isostatic clusters);
- ``3 k`` (``k`` underdetermined clusters, each with its own three stress-tensor
  dependencies);
- ``dn_glue = sum_k (2 |G_k| - 3 - grank_k)`` (generic rank: pebble game, or randomized for a
  wrapped cluster, where it can be ``-1``): floppy hinges between stressed blocks;
- ``dn_special = sum_k (grank_k - rank_k)`` (exact rank of each cluster): dependencies
  that exist only because of special positions (zero for generic geometry).

Why it holds: every null vector vanishes on the determined set ``D``, so
``rank A = |D| + rank A_U``; ``A_U`` is block diagonal over the underdetermined clusters
(they share no grain), and the grains split into consumed, isostatic and undetermined ones:
``2m - rank A = (2|G_red| - |D_red|) + (2|G_yel| - |D_yel|) + sum_k (2|G_k| - rank_k)``.
The true nullity ``dn`` comes from yet another computation (the exact frontal pass of
:mod:`rigidpts.rank.incremental`), so the identity is a test of all of them.

Whole system (``R >= max(L)``). The three stress rows couple every underdetermined cluster,
so ``A_U`` is no longer block diagonal. There the stress rows are counted with the clusters
as a whole: ``dn_glue = 2 sum_k |G_k| + 3 - 3k - grank_U`` and ``dn_special = grank_U - rank_U``,
with ``grank_U`` / ``rank_U`` the generic / actual rank of all undetermined columns on the
undetermined grains' rows plus the three stress rows (and ``nominal = n - 2m - 3``). The identity
then holds in the same form; with no undetermined contact ``dn_glue = 3`` (the stress rows
are implied by the determined forces).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import cached_property
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.analysis.clusters import (
    Cluster,
    StressedBlock,
    contacts_wrap,
    grain_classes,
    isostatic_clusters,
    stressed_blocks,
    underdetermined_clusters,
)
from rigidpts.analysis.determination import (
    DeterminedSet,
    LocalDetermination,
    determined_set,
    local_determination,
)
from rigidpts.errors import ConsistencyError, RegionError
from rigidpts.network import ContactNetwork
from rigidpts.rank.echelon import sweep_order
from rigidpts.rank.exact import exact_rank
from rigidpts.rank.generic import generic_rank
from rigidpts.rank.incremental import incremental_ranks
from rigidpts.rank.integer import keeps_equilibrium_stress
from rigidpts.rank.primes import kernel_primes
from rigidpts.region import Boundary, Region

__all__ = ["RegionAnalysis", "CONTACT_CLASSES", "STEPS"]

CONTACT_CLASSES = ("local", "isostatic", "undetermined")
"""Contact and grain classes (index = the value of :attr:`RegionAnalysis.contact_class`
and :attr:`RegionAnalysis.grain_class`)."""
STEPS = ("local determination", "exact determined set", "clusters", "matroid blocks",
         "generic ranks", "actual ranks", "nullity")
"""Keys of :attr:`RegionAnalysis.timings`."""

T = TypeVar("T")


def unknown_names(network: ContactNetwork) -> list[str]:
    """What each unknown of ``network`` is, in column order: ``"normal"`` and
    ``"tangential"`` for a contact with both, ``"sliding"`` for a frictional contact with
    one (its normal force; the tangential one is tied to it)."""
    u = network.unknowns_per_contact
    full = ["normal", "tangential"] if u == 2 else [f"unknown {a}" for a in range(u)]
    names: list[str] = []
    for count in network.unknown_counts.tolist():
        names += full if count == u else (["sliding"] if count == 1 else full[:count])
    return names


class RegionAnalysis:
    """Classification of every contact and grain of one region, the clusters and the terms.

    Every attribute is computed on first use and only as far as needed: ``dn_local`` runs
    local determination only; the classes need the exact determined set; ``dn_glue`` and
    ``dn_special`` need cluster ranks; ``nullity`` runs the independent exact rank pass.

    Parameters
    ----------
    network : ContactNetwork
    size : float
        Side ``R`` of the square (``R >= max(L)``: the whole system).
    center : (float, float)
    prime : int, optional
        Prime (< 2^50) for the echelon forms (default: the second of
        :func:`~rigidpts.rank.kernel_primes`); the true nullity and the cluster ranks
        use another one (the first), so that :meth:`check` compares independent
        computations.
    seed : int
        Seed of the random embeddings for generic ranks of wrapped clusters.

    Examples
    --------
    >>> net = overlapping_network(70, 7, seed=3)
    >>> a = RegionAnalysis(net, 4.0, (3.5, 3.5))
    >>> a.dn_local == 2 * a.local.n_consumed - a.local.n_determined
    True
    >>> sorted(a.timings)          # nothing but local determination has run
    ['local determination']
    >>> a.nullity - a.nominal_nullity == sum(a.terms.values())
    True
    """

    def __init__(self, network: ContactNetwork, size: float, center: ArrayLike, *,
                 prime: int | None = None, seed: int = 0) -> None:
        # the classes and clusters are of the columns of A: with several unknowns per
        # contact each unknown is a column of its own (ContactNetwork.unknown_network)
        self.network = network.unknown_network
        self.contact_network = network
        """The network as given (contacts, not unknowns)."""
        self.boundary = Boundary(size, tuple(np.asarray(center, dtype=float)))
        # the nullity pass (rigidpts.rank.incremental) uses the first kernel prime; the echelon
        # forms use the second, so that the check of their rank against it is independent
        p, q = kernel_primes()
        self.prime = q if prime is None else int(prime)
        self.check_prime = p if self.prime != p else q
        self.seed = int(seed)
        self.timings: dict[str, float] = {}

    def _timed(self, step: str, fn: Callable[[], T]) -> T:
        t0 = time.perf_counter()
        out = fn()
        self.timings[step] = self.timings.get(step, 0.0) + time.perf_counter() - t0
        return out

    def __repr__(self) -> str:
        c = self.boundary.center
        head = f"RegionAnalysis(R={self.size:g}, center=({', '.join(f'{x:g}' for x in c)})"
        if "region" not in self.__dict__:
            return head + ", not computed yet)"
        region = self.region
        out = f"{head}, n={region.n_contacts}, m={region.n_grains}"
        if "nullity" in self.__dict__:
            out += f", dn={self.nullity}, dn_nom={self.nominal_nullity}"
        done = [k for k in ("local determination", "exact determined set", "clusters")
                if k in self.timings]
        return out + f", computed: {', '.join(done) or 'region only'})"

    # -- the region -----------------------------------------------------------------------
    @cached_property
    def region(self) -> Region:
        """The grains and contacts inside the boundary (raises on an empty region)."""
        region = Region(self.network, self.boundary)
        if region.n_interior == 0:
            shape = "square" if len(self.boundary.center) == 2 else "cube"
            raise RegionError(f"the {shape} of side {self.boundary.size:g} at"
                              f" {self.boundary.center} contains no non-rattler grain centre")
        if region.n_walls:
            raise RegionError(
                f"the square of side {self.boundary.size:g} reaches {region.n_walls} wall"
                " grain(s) (fixed, no rows); the cluster terms count rows per grain and do not"
                " take walls yet: analyse squares away from the walls (the nullity methods"
                " and rigid_clusters take walls)")
        if (not region.is_whole and region.n_contacts == self.network.n_contacts
                and keeps_equilibrium_stress(self.network)):
            raise RegionError(
                f"the square of side {self.boundary.size:g} holds every contact of this"
                f" force-balanced {self.contact_network.shape} packing and has no boundary:"
                " its one free force scale is the equilibrium self-stress, which the exact"
                " cluster algorithms cannot see in the stored geometry (docs/ellipses.md,"
                " docs/friction.md \"Counts\"); its nullity is nullity(build_system(...));"
                " analyse a smaller R or the whole system (R >= max(L))")
        return region

    @property
    def size(self) -> float:
        """``R``."""
        return self.boundary.size

    @property
    def center(self) -> tuple[float, float]:
        """Centre of the square."""
        return self.boundary.center

    @property
    def is_whole(self) -> bool:
        """Whole periodic system (stress rows)."""
        return self.region.is_whole

    @property
    def nominal_nullity(self) -> int:
        """``n - 2m`` (whole system ``n - 2m - 3``; ``n - d m`` and ``- d(d+1)/2`` in d)."""
        return self.region.nominal_nullity

    @property
    def dim(self) -> int:
        """Space dimension d."""
        return self.network.dim

    @property
    def n_trivial(self) -> int:
        """Rigid motions of a cluster (``d(d+1)/2``: 3 in 2D), which are also its number of
        stress-tensor dependencies (:attr:`rigidpts.grains.GrainModel.n_rigid_motions`)."""
        return self.network.grains.n_rigid_motions

    # -- local determination (red) ---------------------------------------------------------
    @cached_property
    def local(self) -> LocalDetermination:
        """Recursive local determination (no linear algebra)."""
        region = self.region
        return self._timed("local determination", lambda: local_determination(region))

    @property
    def dn_local(self) -> int:
        """``2 |G_red| - |D_red|`` (``d |G_red| - |D_red|``)."""
        return self.local.dn_local

    # -- the exact determined set -----------------------------------------------------------
    @cached_property
    def determination(self) -> DeterminedSet:
        """Exact coloops and fundamental circuits of ``A(R)``."""
        local = self.local
        return self._timed("exact determined set",
                           lambda: determined_set(self.region, local, self.prime))

    @property
    def determined(self) -> NDArray[np.bool_]:
        """Per variable contact (region order): determined exactly."""
        return self.determination.determined

    @cached_property
    def contact_class(self) -> NDArray[np.int64]:
        """Per variable contact: 0 local, 1 isostatic, 2 undetermined."""
        out = np.where(self.determined, 1, 2)
        out[self.local.determined] = 0
        return out

    @cached_property
    def grain_class(self) -> NDArray[np.int64]:
        """Per constraint grain (region order): 0 local, 1 isostatic, 2 undetermined."""
        return grain_classes(self.region, self.local.consumed, self.determined)

    # -- isostatic (yellow) and underdetermined (green) clusters -----------------------------
    @cached_property
    def isostatic_clusters(self) -> list[Cluster]:
        """Isostatic clusters (yellow in pictures), largest first."""
        det = self.determined
        return self._timed("clusters", lambda: isostatic_clusters(
            self.region, self.local.consumed, self.local.determined, det))

    @property
    def dn_isostatic(self) -> int:
        """``2 |G_yel| - |D_yel|`` (the sum of the isostatic clusters' counts)."""
        return int(sum(c.count for c in self.isostatic_clusters))

    @cached_property
    def underdetermined_clusters(self) -> list[Cluster]:
        """Underdetermined clusters (green in pictures), largest first."""
        det = self.determined
        return self._timed("clusters", lambda: underdetermined_clusters(self.region, det))

    @property
    def k(self) -> int:
        """Number of underdetermined clusters."""
        return len(self.underdetermined_clusters)

    @cached_property
    def contact_cluster(self) -> NDArray[np.int64]:
        """Per variable contact: index of its isostatic or underdetermined cluster (-1 for
        local)."""
        return self._labels(self.region.contacts, "contacts")

    @cached_property
    def grain_cluster(self) -> NDArray[np.int64]:
        """Per constraint grain: index of its isostatic or underdetermined cluster (-1 for
        local)."""
        return self._labels(self.region.grains, "grains")

    def _labels(self, items: NDArray, attr: str) -> NDArray[np.int64]:
        pos = {int(x): k for k, x in enumerate(items.tolist())}
        out = np.full(len(items), -1, dtype=np.int64)
        for clusters in (self.isostatic_clusters, self.underdetermined_clusters):
            for lab, cl in enumerate(clusters):
                out[[pos[int(x)] for x in getattr(cl, attr).tolist()]] = lab
        return out

    # -- stressed blocks --------------------------------------------------------------------
    @cached_property
    def blocks(self) -> list[StressedBlock]:
        """Matroid components of the undetermined contacts (cluster by cluster)."""
        ds, green = self.determination, self.underdetermined_clusters
        return self._timed("matroid blocks", lambda: stressed_blocks(
            self.region, green, ds.circuit_free, ds.circuit_member))

    @property
    def wheel_blocks(self) -> list[StressedBlock]:
        """Blocks hinged to a bigger block of their cluster (the wheel moves)."""
        return [b for b in self.blocks if b.wheel]

    # -- ranks ------------------------------------------------------------------------------
    @cached_property
    def cluster_wraps(self) -> list[bool]:
        """Per underdetermined cluster: does its contact graph wrap around the torus?"""
        green = self.underdetermined_clusters
        return self._timed("generic ranks",
                           lambda: [contacts_wrap(self.network, c.contacts) for c in green])

    @cached_property
    def generic_ranks(self) -> list[int]:
        """Per underdetermined cluster: generic rank (pebble game, or randomized if it
        wraps)."""
        green, wraps = self.underdetermined_clusters, self.cluster_wraps
        return self._timed("generic ranks", lambda: [
            generic_rank(self.network, c.contacts, c.grains, wraps=w, center=self.center,
                         seed=self.seed, prime=self.check_prime)
            for c, w in zip(green, wraps, strict=True)])

    def _actual_rank(self, contacts: NDArray, grains: NDArray, stress_rows: bool) -> int:
        """Exact rank (the frontal kernel, the check prime) of ``A`` on these columns/rows."""
        return exact_rank(self.network, contacts, grains, stress_rows, method="frontal",
                          primes=[self.check_prime],
                          order=sweep_order(self.network, contacts, self.center)).rank

    @cached_property
    def actual_ranks(self) -> list[int]:
        """Per underdetermined cluster: exact rank of its block of ``A`` (force rows only)."""
        green = self.underdetermined_clusters
        return self._timed("actual ranks", lambda: [
            self._actual_rank(c.contacts, c.grains, False) for c in green])

    def _union(self) -> tuple[NDArray, NDArray]:
        green = self.underdetermined_clusters
        if not green:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        return (np.concatenate([c.contacts for c in green]),
                np.concatenate([c.grains for c in green]))

    @cached_property
    def stress_generic_rank(self) -> int:
        """Whole system: generic rank of all undetermined columns with the stress rows."""
        contacts, grains = self._union()
        return self._timed("generic ranks", lambda: generic_rank(
            self.network, contacts, grains, wraps=True, center=self.center, stress_rows=True,
            seed=self.seed, prime=self.check_prime))

    @cached_property
    def stress_rank(self) -> int:
        """Whole system: exact rank of all undetermined columns with the stress rows."""
        contacts, grains = self._union()
        return self._timed("actual ranks", lambda: self._actual_rank(contacts, grains, True))

    @property
    def dn_clusters(self) -> int:
        """``3 k`` (``d(d+1)/2 k``)."""
        return self.n_trivial * self.k

    @property
    def dn_glue(self) -> int:
        """``sum_k (2 |G_k| - 3 - grank_k)`` (whole system: see the module docstring)."""
        d, s, green = self.region.rows_per_grain, self.n_trivial, self.underdetermined_clusters
        if self.is_whole:
            n_g = sum(c.n_grains for c in green)
            return d * n_g + s - s * self.k - self.stress_generic_rank
        return int(sum(d * c.n_grains - s - g
                       for c, g in zip(green, self.generic_ranks, strict=True)))

    @property
    def dn_special(self) -> int:
        """``sum_k (grank_k - rank_k)`` (whole system: see the module docstring)."""
        if self.is_whole:
            return self.stress_generic_rank - self.stress_rank
        return int(sum(g - r for g, r in zip(self.generic_ranks, self.actual_ranks,
                                              strict=True)))

    @property
    def terms(self) -> dict[str, int]:
        """The five terms: local, isostatic, clusters (``3k``), glue, special."""
        return {"local": self.dn_local, "isostatic": self.dn_isostatic,
                "clusters": self.dn_clusters, "glue": self.dn_glue,
                "special": self.dn_special}

    # -- the independent nullity and the identity -------------------------------------------
    @cached_property
    def nullity(self) -> int:
        """True nullity ``n - rank A(R)`` from the exact frontal pass (independent)."""
        region = self.region

        def run() -> int:
            res = incremental_ranks(self.network, self.center, [self.size],
                                    stress_rows=region.is_whole)
            return int(res.n_contacts[0] - res.rank[0])

        return self._timed("nullity", run)

    @property
    def identity_residual(self) -> int:
        """``(dn - dn_nom) - sum(terms)``; zero when the accounting closes."""
        return (self.nullity - self.nominal_nullity) - sum(self.terms.values())

    def check(self) -> None:
        """Raise :class:`~rigidpts.errors.ConsistencyError` unless the identity holds and the
        echelon rank matches the independent nullity."""
        if self.determination.rank != self.region.n_contacts - self.nullity:
            raise ConsistencyError(
                f"echelon rank {self.determination.rank} != n - dn ="
                f" {self.region.n_contacts - self.nullity}")
        if self.identity_residual != 0:
            raise ConsistencyError(f"accounting identity off by {self.identity_residual}:"
                                   f" dn={self.nullity}, nominal={self.nominal_nullity},"
                                   f" terms={self.terms}")

    # -- export -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The ``rigidpts clusters --json`` record."""
        net, region = self.network, self.region
        interior = np.isin(region.grains, region.interior)
        cls = self.contact_class
        lab = self.contact_cluster
        contacts = [{"i": int(net.i[c]), "j": int(net.j[c]), "class": CONTACT_CLASSES[k],
                     "cluster": None if k == 0 else int(lb)}
                    for c, k, lb in zip(region.contacts.tolist(), cls.tolist(), lab.tolist(),
                                        strict=True)]
        base = self.contact_network
        if base is not net:  # several unknowns per contact: say which one each entry is
            names = unknown_names(base)
            for entry, c in zip(contacts, region.contacts.tolist(), strict=True):
                entry["unknown"] = names[c]
        glab = self.grain_cluster
        grains = [{"index": int(g), "class": ("interior " if inside else "boundary ")
                   + CONTACT_CLASSES[col], "cluster": None if col == 0 else int(lb)}
                  for g, inside, col, lb in zip(region.grains.tolist(), interior.tolist(),
                                                self.grain_class.tolist(), glab.tolist(),
                                                strict=True)]
        green = []
        for k, c in enumerate(self.underdetermined_clusters):
            row = {"grains": c.n_grains, "contacts": c.n_contacts,
                   "blocks": sum(1 for b in self.blocks if b.cluster == k)}
            if not self.is_whole:
                row.update(wraps=self.cluster_wraps[k], generic_rank=self.generic_ranks[k],
                           rank=self.actual_ranks[k])
            green.append(row)
        n_contacts = region.n_contacts
        if base is not net:  # contacts, not columns; n_unknowns is added below
            n_contacts = int(np.count_nonzero(Region(base, self.boundary).col_of >= 0))
        out = {
            "size": self.size, "center": list(self.center),
            "n_contacts": n_contacts, "n_grains": region.n_grains,
            "nullity": self.nullity, "nominal_nullity": self.nominal_nullity,
            "terms": self.terms, "contacts": contacts, "grains": grains,
            "whole": self.is_whole, "wraps": region.wraps,
            "isostatic_clusters": [{"grains": c.n_grains, "contacts": c.n_contacts,
                                    "count": c.count} for c in self.isostatic_clusters],
            "green_clusters": green,
            "wheel_blocks": [{"cluster": b.cluster, "contacts": b.n_contacts,
                              "grains": int(len(b.grains))} for b in self.wheel_blocks],
            "identity_residual": self.identity_residual,
        }
        if base is not net:
            out["n_unknowns"] = region.n_contacts
        return out
