"""True nullity ``dn(R) = n(R) - rank A(R)`` by four methods, sweeps over sizes, and R0.

Methods (``method=``, a registry: :data:`METHODS`):

- ``"numeric"``: SVD of ``A(R)`` (block by block) with a documented tolerance; reports the
  singular-value gap and flags ambiguous ranks.
- ``"exact"``: rank of the exact integer matrix of the stored configuration, over two random
  63-bit primes with python-flint.
- ``"generic"``: the nullity of *generic* positions with the same contacts
  (:func:`rigidpts.rank.generic.generic_rank`: the (2,3) pebble game when the region does
  not wrap, random integer positions mod p for wrapped regions and the whole periodic
  system). A lower bound on the true nullity: special geometry (a crystal) can have more.
- ``"auto"`` (default): the exact frontal pass of :mod:`rigidpts.rank.incremental`, which
  gives every size of a nested sweep in one elimination over F_p (p ~ 2^50). Exact like
  ``"exact"`` and much faster on sweeps.

Sizes. ``sizes="all"`` (the default) is every integer below ``min(L)`` and then the whole
system ``max(L)``; ``sizes="events"`` is every *entry size* (the sizes at which a grain
centre enters the square: ``A(R)`` is constant between them, so this sweep is exact and has
no grid), then the whole system; or give any sizes. A size at or above ``max(L)`` is the
whole periodic system (its record says ``whole``).

``R0`` is the smallest size in a sweep with ``dn > 0``, ``R0_nominal`` likewise from the
nominal count ``n - 2m``; a sweep in which ``dn`` never turns positive reports the system
size ``max(L)`` and ``saturated = True``. On an events sweep ``R0`` is exact: ``dn(R) > 0``
exactly for ``R > R0``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import ParameterError, RegionError
from rigidpts.network import ContactNetwork
from rigidpts.region import (
    Boundary,
    RegionCounts,
    region_counts,
    require_network,
    resolve_sizes,
)
from rigidpts.system import ForceBalanceSystem, build_system

__all__ = [
    "METHODS",
    "RECORD_KEYS",
    "NullityRecord",
    "NullitySweep",
    "NullitySweeps",
    "nullity",
    "sweep_nullity",
    "validate_sizes",
]

#: the contract keys of one record of the ``nullity`` CLI JSON, in order
RECORD_KEYS = ("size", "n_contacts", "n_grains", "n_interior", "nominal_nullity", "nullity",
               "gap", "ambiguous", "wraps", "seconds")


@dataclass(frozen=True)
class NullityRecord:
    """One size of a sweep. ``gap`` is ``sigma_r / sigma_(r+1)`` (numeric only); ``whole``
    says the size was at or above ``max(L)``: the record is the whole periodic system."""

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
    whole: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The JSON record of the ``nullity`` CLI contract (its keys exactly, in order).

        ``gap`` is a number, or null where there is none: exact and generic methods, or a
        numeric rank with no ``sigma_(r+1)`` (full column rank).
        """
        d = asdict(self)
        if d["gap"] is not None and not np.isfinite(d["gap"]):
            d["gap"] = None
        return {k: d[k] for k in RECORD_KEYS}


@dataclass(frozen=True)
class NullitySweep:
    """Nullities of nested squares at one centre, with ``R0`` and ``R0_nominal``."""

    center: tuple[float, ...]
    method: str
    records: list[NullityRecord]
    system_size: float
    seconds: float
    details: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        sat = " (saturated)" if self.saturated else ""
        return (f"NullitySweep(method={self.method!r}, center={list(self.center)},"
                f" sizes={len(self.records)}, R0={self.R0:.6g}{sat},"
                f" R0_nominal={self.R0_nominal:.6g}, seconds={self.seconds:.3g})")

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
        # a size past the box is the whole system: its threshold is the box side itself
        sizes = np.minimum(self.sizes, self.system_size)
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
        """Smallest size with ``dn > 0`` (the system size if saturated, or if only sizes at or
        past the box have it: those are the whole system)."""
        hit = self._first_positive(self.nullities)
        return self.system_size if hit is None else hit

    @property
    def R0_nominal(self) -> float:
        """Smallest size with ``n - 2m > 0`` (the system size if it never does)."""
        hit = self._first_positive(self.nominal_nullities)
        return self.system_size if hit is None else hit

    def to_frame(self):
        """The records as a ``pandas.DataFrame`` (one row per size, the record fields as
        columns, plus ``center_x``, ``center_y`` (``center_z``) and ``method``)."""
        import pandas as pd

        frame = pd.DataFrame([asdict(r) for r in self.records],
                             columns=[*RECORD_KEYS, "whole"])
        for axis, x in zip("xyz", self.center, strict=False):
            frame[f"center_{axis}"] = x
        frame["method"] = self.method
        return frame


@dataclass(frozen=True)
class NullitySweeps:
    """Sweeps of the same sizes at several centres (``sweep_nullity(..., centers=...)``),
    with the centre averages of ``R0`` and ``R0_nominal`` and their standard errors."""

    sweeps: list[NullitySweep]

    def __len__(self) -> int:
        return len(self.sweeps)

    def __iter__(self) -> Iterator[NullitySweep]:
        return iter(self.sweeps)

    def __getitem__(self, k: int) -> NullitySweep:
        return self.sweeps[k]

    def __repr__(self) -> str:
        return (f"NullitySweeps({len(self)} centres, R0={self.R0:.6g} +- {self.R0_se:.2g},"
                f" R0_nominal={self.R0_nominal:.6g} +- {self.R0_nominal_se:.2g},"
                f" saturated {self.n_saturated}/{len(self)})")

    @staticmethod
    def _se(x: NDArray) -> float:
        return float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else float("nan")

    @property
    def R0(self) -> float:
        """Mean ``R0`` over the centres (saturated sweeps count as the system size)."""
        return float(np.mean([s.R0 for s in self.sweeps]))

    @property
    def R0_se(self) -> float:
        """Standard error of the mean ``R0`` (NaN for one centre)."""
        return self._se(np.array([s.R0 for s in self.sweeps]))

    @property
    def R0_nominal(self) -> float:
        """Mean ``R0_nominal`` over the centres."""
        return float(np.mean([s.R0_nominal for s in self.sweeps]))

    @property
    def R0_nominal_se(self) -> float:
        """Standard error of the mean ``R0_nominal``."""
        return self._se(np.array([s.R0_nominal for s in self.sweeps]))

    @property
    def n_saturated(self) -> int:
        """Centres whose sweep never has ``dn > 0``."""
        return sum(s.saturated for s in self.sweeps)

    def to_frame(self):
        """Every record of every centre as one ``pandas.DataFrame``."""
        import pandas as pd

        return pd.concat([s.to_frame() for s in self.sweeps], ignore_index=True)


def _rank_numeric(system: ForceBalanceSystem, tol: float | None = None
                  ) -> tuple[int, float | None, bool]:
    from rigidpts.rank.numeric import numeric_rank

    res = numeric_rank(system.A, rtol=tol)
    return res.rank, res.gap, res.ambiguous


def _rank_exact(system: ForceBalanceSystem) -> tuple[int, float | None, bool]:
    from rigidpts.rank.exact import exact_rank
    from rigidpts.rank.integer import keeps_equilibrium_stress

    contacts, net = system.contacts, system.network
    if (not system.is_whole and len(contacts) == net.n_contacts
            and keeps_equilibrium_stress(net)):
        contacts = contacts[:-1]  # f0 > 0 makes any column dependent: rigidpts.rank.integer
    res = exact_rank(net, contacts, system.grains, stress_rows=system.is_whole)
    return res.rank, None, False


def _rank_generic(system: ForceBalanceSystem) -> tuple[int, float | None, bool]:
    from rigidpts.rank.generic import generic_rank

    rank = generic_rank(system.network, system.contacts, system.grains,
                        stress_rows=system.is_whole, wraps=system.wraps,
                        center=system.region.boundary.center)
    return rank, None, False


def _rank_auto(system: ForceBalanceSystem) -> tuple[int, float | None, bool]:
    from rigidpts.rank.incremental import incremental_ranks

    boundary = system.region.boundary
    res = incremental_ranks(system.network, boundary.center, [boundary.size],
                            stress_rows=system.is_whole)
    if int(res.n_contacts[0]) != system.n_contacts:  # both derive from the same thresholds
        raise AssertionError("incremental pass and region disagree on the variable contacts")
    return int(res.rank[0]), None, False


_RANKERS: dict[str, Callable[[ForceBalanceSystem], tuple[int, float | None, bool]]] = {
    "auto": _rank_auto,
    "numeric": _rank_numeric,
    "exact": _rank_exact,
    "generic": _rank_generic,
}
"""Rank back-end per method: ``system -> (rank, gap, ambiguous)``."""

METHODS = tuple(_RANKERS)
"""The nullity methods, the default first."""


def _check_method(method: str) -> None:
    if method not in _RANKERS:
        raise ParameterError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")


def _check_tol(method: str, tol: float | None) -> None:
    if tol is None:
        return
    if method != "numeric":
        raise ParameterError(f"tol applies to method='numeric' only (not {method!r})")
    if isinstance(tol, bool) or not isinstance(tol, int | float) or not (0 < tol < 1):
        raise ParameterError(f"tol must be a number in (0, 1), got {tol!r}")


def nullity(system: ForceBalanceSystem, method: str = "auto", *,
            tol: float | None = None) -> NullityRecord:
    """True nullity of one system by ``method`` (see the module docstring).

    ``tol`` (``method="numeric"`` only): a singular value below ``tol * sigma_1`` counts as
    zero; default ``max(m, n) eps`` relative, LAPACK's (see :mod:`rigidpts.rank.numeric`).

    Examples
    --------
    >>> net = overlapping_network(60, 6, seed=4)
    >>> s = build_system(net, 4.0, (3.0, 3.0), check=False)
    >>> len({nullity(s, m).nullity for m in METHODS})   # four methods, one answer
    1
    """
    _check_method(method)
    _check_tol(method, tol)
    t0 = time.perf_counter()
    rank, gap, ambiguous = (_rank_numeric(system, tol) if tol is not None
                            else _RANKERS[method](system))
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
        whole=system.is_whole,
    )


def validate_sizes(network: ContactNetwork, sizes: NDArray) -> None:
    """Raise RegionError for sizes <= 0, non-finite, or in ``[min(L), max(L))``."""
    box = network.packing.box
    for R in sizes:
        Boundary(float(R), (0.0,) * network.dim)  # RegionError for R <= 0 or non-finite
        if box.min() <= R < box.max():
            raise RegionError(
                f"size {R:g} covers the short side of the box {box.tolist()} but not the long one"
            )


def sweep_nullity(
    network: ContactNetwork,
    sizes: str | ArrayLike = "all",
    center: ArrayLike | None = None,
    method: str = "auto",
    *,
    centers: int | ArrayLike | None = None,
    seed: int = 0,
    tol: float | None = None,
) -> NullitySweep | NullitySweeps:
    """Nullity for every size at one centre (or at several).

    Parameters
    ----------
    network : ContactNetwork
    sizes : "all", "events" or array_like of float
        ``"all"`` (default): every integer below ``min(L)``, then the whole system;
        ``"events"``: every entry size (exact ``R0``, no grid), then the whole system; or
        the sizes to use (a size ``>= max(L)`` is the whole system).
    center : array_like, optional
        Centre of the squares (default: the box centre).
    method : str
        One of :data:`METHODS`.
    centers : int or array_like, optional
        Instead of ``center``: ``k`` uniformly random centres (seeded by ``seed``), or an
        array of centres (one per row). Then a :class:`NullitySweeps` is returned.
    seed : int
        Seed of the random centres.
    tol : float, optional
        ``method="numeric"`` only: the relative tolerance of the rank, a singular value
        below ``tol * sigma_1`` counts as zero (default ``max(m, n) eps``, LAPACK's). A
        looser tolerance finds more (near-)dependencies, so a larger ``dn`` and a smaller
        ``R0``.

    ``auto`` does one exact frontal pass for all sizes below ``max(L)`` plus one with stress
    rows for the whole system; per-record ``seconds`` is then that pass's time shared out
    in proportion to the columns each size added. The other methods build and rank each
    size separately (their per-record seconds are measured). Sizes whose square holds no
    grain give zero counts; a sweep in which no size holds a grain is a ``RegionError``.

    Raises
    ------
    AllRattlersError
        (a ``RegionError``) Every grain is a rattler: the packing has no contact network
        (checked first, before sizes and centres).
    RegionError
        A bad size or centre, or no size that holds a grain centre.
    ParameterError
        An unknown ``method``, a ``tol`` outside (0, 1), ``center`` with ``centers``.

    Examples
    --------
    >>> net = overlapping_network(60, 6, seed=5)
    >>> sw = sweep_nullity(net, [1, 2, 3, 4, 5, 6], (3.0, 3.0))
    >>> sw.R0 <= sw.R0_nominal
    True
    >>> ev = sweep_nullity(net, "events", (3.0, 3.0))   # exact: dn > 0 for R > ev.R0
    >>> ev.R0 <= sw.R0 and len(sweep_nullity(net, centers=3)) == 3
    True
    """
    _check_method(method)
    _check_tol(method, tol)
    require_network(network)
    if centers is not None:
        if center is not None:
            raise ParameterError("give center or centers, not both")
        return NullitySweeps([sweep_nullity(network, sizes, c, method, tol=tol)
                              for c in _centers(network, centers, seed)])
    t0 = time.perf_counter()
    center = network.packing.box / 2 if center is None else np.asarray(center, dtype=float)
    Boundary(1.0, tuple(np.ravel(center)))  # validates the centre
    sizes, at = resolve_sizes(network, sizes, center)
    if len(sizes) == 0:
        raise RegionError("no sizes given")
    validate_sizes(network, sizes)
    at = sizes if at is None else at
    counts = region_counts(network, center, at)
    if not np.any(counts.n_interior > 0):
        raise RegionError("no size in the sweep contains a grain centre around"
                          f" {[float(x) for x in center]}")
    if method == "auto":
        records = _sweep_auto(network, sizes, at, center, counts)
    else:
        records = []
        for k, R in enumerate(sizes):
            if counts.n_interior[k] == 0:
                records.append(_empty_record(R))
                continue
            rec = nullity(build_system(network, float(at[k]), center), method, tol=tol)
            records.append(_replace_size(rec, float(R)))
    return NullitySweep(tuple(float(x) for x in center), method, records,
                        float(network.packing.box.max()), time.perf_counter() - t0)


def _centers(network: ContactNetwork, centers: int | ArrayLike, seed: int) -> NDArray:
    box = network.packing.box
    if np.ndim(centers) == 0:
        k = int(centers)
        if k < 1 or k != centers:
            raise ParameterError(f"centers must be a count >= 1 or an array, got {centers!r}")
        return np.random.default_rng(seed).uniform(0, 1, (k, network.dim)) * box
    out = np.atleast_2d(np.asarray(centers, dtype=float))
    if out.shape[1] != network.dim or len(out) == 0:
        raise ParameterError(f"centers must have shape (k, {network.dim}), got {out.shape}")
    return out


def _replace_size(rec: NullityRecord, size: float) -> NullityRecord:
    return rec if rec.size == size else NullityRecord(**{**asdict(rec), "size": size})


def _empty_record(R: float) -> NullityRecord:
    return NullityRecord(float(R), 0, 0, 0, 0, 0, None, False, False, 0.0)


def _sweep_auto(network: ContactNetwork, sizes: NDArray, at: NDArray, center: NDArray,
                counts: RegionCounts) -> list[NullityRecord]:
    from rigidpts.rank.incremental import incremental_ranks

    whole = counts.whole
    rank = np.zeros(len(sizes), np.int64)
    secs = np.zeros(len(sizes))
    if (~whole).any():
        part = incremental_ranks(network, center, at[~whole])
        if not np.array_equal(part.n_contacts, counts.n_contacts[~whole]):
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
    return [NullityRecord(
        size=float(R),
        n_contacts=int(counts.n_contacts[k]),
        n_grains=int(counts.n_grains[k]),
        n_interior=int(counts.n_interior[k]),
        nominal_nullity=int(counts.nominal_nullity[k]),
        nullity=int(counts.n_contacts[k] - rank[k]),
        gap=None,
        ambiguous=False,
        wraps=bool(counts.wraps[k]),
        seconds=float(secs[k]),
        whole=bool(whole[k]),
    ) for k, R in enumerate(sizes)]
