"""True nullity ``dn(R) = n(R) - rank A(R)`` by four methods, sweeps over sizes, and R0.

Methods (``method=``):

- ``"numeric"``: SVD of ``A(R)`` (block by block) with a documented tolerance; reports the
  singular-value gap and flags ambiguous ranks.
- ``"exact"``: rank of the exact integer matrix of the stored configuration, over two random
  ~62-bit primes with python-flint.
- ``"generic"``: the (2,3) pebble game on the framework (joints = constraint grains, bars =
  variable contacts) when the region does not wrap; a randomised generic rank (random integer
  positions, rank mod p) for wrapped regions and the whole periodic system.
- ``"auto"`` (default): the exact frontal pass of :mod:`rigidpts.rank.incremental`, which
  gives every size of a nested sweep in one elimination over F_p (p ~ 2^50). Exact like
  ``"exact"`` and much faster on sweeps.

``R0`` is the smallest size in a sweep with ``dn > 0``, ``R0_nominal`` likewise from the
nominal count ``n - 2m``; a sweep in which ``dn`` never turns positive reports the system
size ``max(L)`` and ``saturated = True``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import RegionError
from rigidpts.network import ContactNetwork
from rigidpts.region import Boundary, contact_entry_sizes, entry_sizes, wrap_index
from rigidpts.system import ForceBalanceSystem, build_system

__all__ = [
    "METHODS",
    "NullityRecord",
    "NullitySweep",
    "nullity",
    "sweep_nullity",
    "sweep_nullity_centers",
    "region_counts",
    "validate_sizes",
]

METHODS = ("auto", "numeric", "exact", "generic")


@dataclass(frozen=True)
class NullityRecord:
    """One size of a sweep. ``gap`` is ``sigma_r / sigma_(r+1)`` (numeric only)."""

    size: float
    n_contacts: int
    n_grains: int
    n_interior: int
    nominal_nullity: int
    nullity: int
    gap: float | None
    ambiguous: bool
    wraps: bool
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        """The JSON record of the ``nullity`` CLI contract.

        ``gap`` is a number, or null where there is none: exact and generic methods, or a
        numeric rank with no ``sigma_(r+1)`` (full column rank).
        """
        d = asdict(self)
        if d["gap"] is not None and not np.isfinite(d["gap"]):
            d["gap"] = None
        return d


@dataclass(frozen=True)
class NullitySweep:
    """Nullities of nested squares at one centre, with ``R0`` and ``R0_nominal``."""

    center: tuple[float, float]
    method: str
    records: list[NullityRecord]
    system_size: float
    seconds: float
    details: dict = field(default_factory=dict)

    @property
    def sizes(self) -> NDArray[np.float64]:
        """Sizes in the order given."""
        return np.array([r.size for r in self.records])

    @property
    def nullities(self) -> NDArray[np.int64]:
        """True nullities per size."""
        return np.array([r.nullity for r in self.records], dtype=np.int64)

    @property
    def nominal_nullities(self) -> NDArray[np.int64]:
        """Nominal nullities ``n - 2m`` per size."""
        return np.array([r.nominal_nullity for r in self.records], dtype=np.int64)

    def _first_positive(self, values: NDArray) -> float | None:
        sizes = self.sizes
        hits = sizes[values > 0]
        return float(hits.min()) if len(hits) else None

    @property
    def saturated(self) -> bool:
        """True when ``dn`` never turns positive: ``R0`` is then the system size."""
        return self._first_positive(self.nullities) is None

    @property
    def saturated_nominal(self) -> bool:
        """True when ``n - 2m`` never turns positive."""
        return self._first_positive(self.nominal_nullities) is None

    @property
    def R0(self) -> float:
        """Smallest size with ``dn > 0`` (the system size if saturated)."""
        hit = self._first_positive(self.nullities)
        return self.system_size if hit is None else hit

    @property
    def R0_nominal(self) -> float:
        """Smallest size with ``n - 2m > 0`` (the system size if it never does)."""
        hit = self._first_positive(self.nominal_nullities)
        return self.system_size if hit is None else hit


def nullity(system: ForceBalanceSystem, method: str = "auto") -> NullityRecord:
    """True nullity of one system by ``method`` (see the module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> from rigidpts.packing import Packing
    >>> rng = np.random.default_rng(4)
    >>> net = ContactNetwork.from_packing(
    ...     Packing(rng.uniform(0, 6, (60, 2)), np.full(60, 0.6), [6.0, 6.0]))
    >>> s = build_system(net, 4.0, (3.0, 3.0), check=False)
    >>> len({nullity(s, m).nullity for m in METHODS})   # four methods, one answer
    1
    """
    _check_method(method)
    t0 = time.perf_counter()
    rank, gap, ambiguous = _rank(system, method)
    return NullityRecord(
        size=system.region.boundary.size,
        n_contacts=system.n_contacts,
        n_grains=system.n_grains,
        n_interior=system.n_interior,
        nominal_nullity=system.nominal_nullity,
        nullity=system.n_contacts - rank,
        gap=gap,
        ambiguous=ambiguous,
        wraps=system.wraps,
        seconds=time.perf_counter() - t0,
    )


def _check_method(method: str) -> None:
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")


def _rank(system: ForceBalanceSystem, method: str) -> tuple[int, float | None, bool]:
    net, whole = system.network, system.is_whole
    if method == "numeric":
        from rigidpts.rank.numeric import numeric_rank

        res = numeric_rank(system.A)
        return res.rank, res.gap, res.ambiguous
    if method == "exact":
        from rigidpts.rank.exact import exact_rank

        res = exact_rank(net, system.contacts, system.grains, stress_rows=whole)
        return res.rank, None, False
    if method == "generic":
        return _generic_rank(system), None, False
    from rigidpts.rank.incremental import incremental_ranks

    res = incremental_ranks(net, system.region.boundary.center, [system.region.boundary.size],
                            stress_rows=whole)
    if int(res.n_contacts[0]) != system.n_contacts:  # both derive from the same thresholds
        raise AssertionError("incremental pass and region disagree on the variable contacts")
    return int(res.rank[0]), None, False


def _generic_rank(system: ForceBalanceSystem) -> int:
    """Pebble game for a planar region; the frontal pass on random integer positions (same
    contacts and periodic shifts) for a wrapped region or the whole periodic system."""
    net = system.network
    if not system.wraps:
        from rigidpts.rank.pebble import pebble_game

        row_of = np.full(net.packing.n, -1, dtype=np.int64)
        row_of[system.grains] = np.arange(system.n_grains)
        u, v = row_of[net.i[system.contacts]], row_of[net.j[system.contacts]]
        return int(pebble_game(system.n_grains, u, v).generic_rank)
    from rigidpts.rank.incremental import incremental_ranks

    boundary = system.region.boundary
    res = incremental_ranks(net, boundary.center, [boundary.size], stress_rows=system.is_whole,
                            generic=True)
    return int(res.rank[0])


def region_counts(network: ContactNetwork, center: ArrayLike, sizes: ArrayLike) -> dict:
    """n(R), m(R), interior count and wraps for many sizes from entry thresholds, O(N + n)
    per call plus O(log) per size."""
    sizes = np.asarray(sizes, dtype=float)
    box = network.packing.box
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
    nominal = n_c - 2 * n_g - np.where(whole, 3, 0)
    wraps = whole | (sizes > first_wrap)
    return {"n_contacts": n_c, "n_grains": n_g, "n_interior": n_int,
            "nominal_nullity": nominal, "wraps": wraps, "whole": whole}


def validate_sizes(network: ContactNetwork, sizes: NDArray) -> None:
    """Raise RegionError for sizes <= 0, non-finite, or in ``[min(L), max(L))``."""
    box = network.packing.box
    for R in sizes:
        Boundary(float(R), (0.0, 0.0))  # raises RegionError for R <= 0 or non-finite
        if box.min() <= R < box.max():
            raise RegionError(
                f"size {R:g} covers the short side of the box {box.tolist()} but not the long one"
            )


def sweep_nullity(
    network: ContactNetwork,
    sizes: ArrayLike,
    center: ArrayLike,
    method: str = "auto",
) -> NullitySweep:
    """Nullity for every size at one centre.

    ``auto`` does one exact frontal pass for all sizes below ``max(L)`` plus one with stress
    rows for the whole system; per-record ``seconds`` is then that pass's time shared out
    in proportion to the columns each size added. The other methods build and rank each
    size separately (their per-record seconds are measured). Sizes whose square holds no
    grain give zero counts; a sweep in which no size holds a grain is a ``RegionError``.

    Examples
    --------
    >>> import numpy as np
    >>> from rigidpts.packing import Packing
    >>> rng = np.random.default_rng(5)
    >>> net = ContactNetwork.from_packing(
    ...     Packing(rng.uniform(0, 6, (60, 2)), np.full(60, 0.6), [6.0, 6.0]))
    >>> sw = sweep_nullity(net, [1, 2, 3, 4, 5, 6], (3.0, 3.0))
    >>> sw.R0 <= sw.R0_nominal
    True
    """
    _check_method(method)
    t0 = time.perf_counter()
    sizes = np.asarray(sizes, dtype=float).ravel()
    if len(sizes) == 0:
        raise RegionError("no sizes given")
    center = np.asarray(center, dtype=float)
    Boundary(1.0, tuple(center))  # validates the centre
    validate_sizes(network, sizes)
    counts = region_counts(network, center, sizes)
    if not np.any(counts["n_interior"] > 0):
        raise RegionError(f"no size in the sweep contains a grain centre around {center.tolist()}")
    if method == "auto":
        records = _sweep_auto(network, sizes, center, counts)
    else:
        records = []
        for k, R in enumerate(sizes):
            if counts["n_interior"][k] == 0:
                records.append(_empty_record(R))
                continue
            system = build_system(network, float(R), center)
            records.append(nullity(system, method))
    return NullitySweep((float(center[0]), float(center[1])), method, records,
                        float(network.packing.box.max()), time.perf_counter() - t0)


def _empty_record(R: float) -> NullityRecord:
    return NullityRecord(float(R), 0, 0, 0, 0, 0, None, False, False, 0.0)


def _sweep_auto(network: ContactNetwork, sizes: NDArray, center: NDArray, counts: dict):
    from rigidpts.rank.incremental import incremental_ranks

    whole = counts["whole"]
    rank = np.zeros(len(sizes), np.int64)
    secs = np.zeros(len(sizes))
    if (~whole).any():
        part = incremental_ranks(network, center, sizes[~whole])
        if not np.array_equal(part.n_contacts, counts["n_contacts"][~whole]):
            raise AssertionError("frontal pass and threshold counts disagree")
        rank[~whole] = part.rank
        added = np.diff(np.concatenate([[0], np.sort(part.n_contacts)]))
        share = np.empty(len(added))
        share[np.argsort(part.n_contacts, kind="stable")] = added / max(added.sum(), 1)
        secs[~whole] = part.seconds * share
    if whole.any():
        full = incremental_ranks(network, center, [network.packing.box.max()], stress_rows=True)
        rank[whole] = full.rank[0]
        secs[whole] = full.seconds / whole.sum()
    records = []
    for k, R in enumerate(sizes):
        records.append(NullityRecord(
            size=float(R),
            n_contacts=int(counts["n_contacts"][k]),
            n_grains=int(counts["n_grains"][k]),
            n_interior=int(counts["n_interior"][k]),
            nominal_nullity=int(counts["nominal_nullity"][k]),
            nullity=int(counts["n_contacts"][k] - rank[k]),
            gap=None,
            ambiguous=False,
            wraps=bool(counts["wraps"][k]),
            seconds=float(secs[k]),
        ))
    return records


def sweep_nullity_centers(
    network: ContactNetwork,
    sizes: ArrayLike,
    centers: ArrayLike,
    method: str = "auto",
) -> list[NullitySweep]:
    """:func:`sweep_nullity` at each centre (rows of ``centers``)."""
    return [sweep_nullity(network, sizes, c, method) for c in np.atleast_2d(centers)]
