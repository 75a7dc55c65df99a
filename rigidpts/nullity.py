"""True nullity ``dn(R) = n(R) - rank A(R)`` by four methods, sweeps over sizes, and R0.

Methods (``method=``, a registry: :data:`METHODS`):

- ``"numeric"``: SVD of ``A(R)`` (block by block) with a documented tolerance; reports the
  singular-value gap and flags ambiguous ranks.
- ``"exact"``: rank of the exact integer matrix of the stored configuration, over two random
  63-bit primes with python-flint.
- ``"generic"``: the nullity of *generic* positions with the same contacts
  (:func:`rigidpts.rank.generic_rank`: the (2,3) pebble game when the region does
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

Centres. One centre (``center``, default the box centre) or several (``centers``, or
``centers_random=k`` seeded by ``seed``: :func:`resolve_centers`, shared with
:func:`rigidpts.sampling.correlate`, so that both draw the same centres); either way the
result is one :class:`NullitySweep`, whose records carry their centre (``center_index``) and
whose ``R0`` is the mean over its centres.
"""

from __future__ import annotations

import numbers
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import ParameterError, RegionError, show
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
    "rank_methods",
    "register_rank_method",
    "unregister_rank_method",
    "resolve_centers",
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


_RECORD_FIELDS = (*RECORD_KEYS, "whole")
"""The fields of a :class:`NullityRecord`: the columns of :meth:`NullitySweep.to_frame`."""


@dataclass(frozen=True, repr=False)
class NullitySweep:
    """Nullities of nested squares at one centre or at several, with ``R0`` and
    ``R0_nominal``.

    A sweep over several centres is the same type: its ``records`` are every centre's
    records in turn, ``center_index`` gives each record's row of ``centers`` (the centre
    column), and ``R0``, ``R0_nominal`` are the means over the centres with their standard
    errors ``R0_se``, ``R0_nominal_se`` (NaN for one centre). ``len(sweep)`` is the number of
    centres; iterating (or indexing) gives the one-centre sweep of each centre.

    Parameters
    ----------
    centers : tuple of centres
        One centre per row (a single centre is accepted too: one row).
    method : str
    records : list of NullityRecord
    system_size : float
        ``max(L)``: the ``R0`` of a saturated sweep.
    seconds : float
    details : dict
    center_index : tuple of int, optional
        Per record, its centre (default: every record at ``centers[0]``).
    center_seconds : tuple of float, optional
        Per centre, the seconds of its sweep (default: ``seconds`` shared out evenly).

    Examples
    --------
    >>> net = overlapping_network(60, 6, seed=5)
    >>> many = sweep_nullity(net, [2, 4, 6], centers_random=3, seed=1)
    >>> len(many), len(many.records), bool(many.R0 == np.mean([s.R0 for s in many]))
    (3, 9, True)
    >>> one = sweep_nullity(net, [2, 4, 6], many.centers[1])   # the same as centre 1
    >>> many[1].nullities.tolist() == one.nullities.tolist() and many[1].R0 == one.R0
    True
    """

    centers: tuple[tuple[float, ...], ...]
    method: str
    records: list[NullityRecord]
    system_size: float
    seconds: float
    details: dict = field(default_factory=dict)
    center_index: tuple[int, ...] = ()
    center_seconds: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        centers = np.asarray(self.centers, dtype=float)
        if centers.ndim == 1:  # one centre, the form of a one-centre sweep
            centers = centers[None, :]
        if centers.ndim != 2 or len(centers) == 0:
            raise ParameterError(f"centers must have shape (k, d), got {centers.shape}")
        set_ = object.__setattr__
        set_(self, "centers", tuple(tuple(float(x) for x in c) for c in centers))
        index = tuple(int(k) for k in self.center_index) or (0,) * len(self.records)
        if len(index) != len(self.records) or not all(0 <= k < len(centers) for k in index):
            raise ParameterError("center_index must give one centre per record")
        set_(self, "center_index", index)
        secs = tuple(float(s) for s in self.center_seconds)
        set_(self, "center_seconds", secs or (self.seconds / len(centers),) * len(centers))

    @classmethod
    def combine(cls, sweeps: Sequence[NullitySweep]) -> NullitySweep:
        """One sweep of the centres of ``sweeps`` (each one or several centres), in order.

        Raises
        ------
        ParameterError
            No sweeps, or sweeps of different methods or systems.
        """
        if not sweeps:
            raise ParameterError("combine needs at least one sweep")
        first = sweeps[0]
        if any(s.method != first.method or s.system_size != first.system_size
               for s in sweeps):
            raise ParameterError("combine sweeps of one method on one system only")
        parts = [p for s in sweeps for p in s]
        return cls(tuple(p.center for p in parts), first.method,
                   [r for p in parts for r in p.records], first.system_size,
                   float(sum(s.seconds for s in sweeps)), dict(first.details),
                   tuple(k for k, p in enumerate(parts) for _ in p.records),
                   tuple(p.seconds for p in parts))

    # -- centres --------------------------------------------------------------------------
    @property
    def center(self) -> tuple[float, ...] | tuple[tuple[float, ...], ...]:
        """The centre; with several, the tuple of centres (as the CLI JSON's ``center``)."""
        return self.centers[0] if len(self.centers) == 1 else self.centers

    def __len__(self) -> int:
        """The number of centres."""
        return len(self.centers)

    def __getitem__(self, k: int) -> NullitySweep:
        """The one-centre sweep of centre ``k``."""
        if len(self.centers) == 1 and k in (0, -1):
            return self
        center = self.centers[k]  # IndexError past the end, as a sequence
        k = k % len(self.centers)
        return NullitySweep(center, self.method,
                            [r for r, i in zip(self.records, self.center_index, strict=True)
                             if i == k],
                            self.system_size, self.center_seconds[k], dict(self.details))

    def __iter__(self) -> Iterator[NullitySweep]:
        return (self[k] for k in range(len(self.centers)))

    # -- records --------------------------------------------------------------------------
    def __repr__(self) -> str:
        method = f"method={self.method!r}, {self.seconds:.3g} s)"
        if len(self.centers) == 1:
            sat = " (saturated)" if self.saturated else ""
            center = ", ".join(f"{x:.4g}" for x in self.center)
            return (f"NullitySweep(sizes={len(self.records)}, center=({center}),"
                    f" R0={self.R0:.6g}{sat}, R0_nominal={self.R0_nominal:.6g}, {method}")
        return (f"NullitySweep(centers={len(self.centers)}, records={len(self.records)},"
                f" R0={self.R0:.6g} +- {self.R0_se:.2g}, R0_nominal={self.R0_nominal:.6g}"
                f" +- {self.R0_nominal_se:.2g}, saturated={self.n_saturated}/{len(self)},"
                f" {method}")

    @property
    def sizes(self) -> NDArray[np.float64]:
        """Sizes in the order given; with several centres, those of the first centre when
        every centre has the same (a grid), else every size of any centre, sorted (an
        events sweep)."""
        sizes = self.column("size").astype(float)
        if len(self.centers) == 1:
            return sizes
        index = np.asarray(self.center_index)
        first = sizes[index == 0]
        if all(np.array_equal(sizes[index == k], first) for k in range(1, len(self))):
            return first
        return np.unique(sizes)

    @property
    def nullities(self) -> NDArray[np.int64]:
        """True nullities per record."""
        return self.column("nullity").astype(np.int64)

    @property
    def nominal_nullities(self) -> NDArray[np.int64]:
        """Nominal nullities ``n - 2m`` per record."""
        return self.column("nominal_nullity").astype(np.int64)

    def column(self, name: str) -> NDArray:
        """One column of :meth:`to_frame` as an array, one value per record: a record field
        (e.g. ``"nullity"``), ``"center"`` (one row per record), ``"center_x"``,
        ``"center_y"`` (``"center_z"``), ``"center_index"`` or ``"method"``.

        Raises
        ------
        ParameterError
            An unknown column.
        """
        if name in _RECORD_FIELDS:
            return np.array([getattr(r, name) for r in self.records])
        centers = np.asarray(self.centers)[list(self.center_index)].reshape(
            len(self.records), len(self.centers[0]))
        if name == "center":
            return centers
        if name == "center_index":
            return np.array(self.center_index, dtype=np.int64)
        axes = [f"center_{a}" for a in "xyz"[:centers.shape[1]]]
        if name in axes:
            return centers[:, axes.index(name)]
        if name == "method":
            return np.array([self.method] * len(self.records))
        raise ParameterError(f"no column {name!r}; the columns are"
                             f" {', '.join([*_RECORD_FIELDS, 'center', *axes, 'method'])}")

    # -- R0 -------------------------------------------------------------------------------
    def _first_positive(self, values: NDArray) -> float | None:
        # a size past the box is the whole system: its threshold is the box side itself
        sizes = np.minimum(self.column("size").astype(float), self.system_size)
        hits = sizes[values > 0]
        return float(hits.min()) if len(hits) else None

    def _per_center(self, name: str) -> NDArray:
        if len(self.centers) == 1:
            return np.array([getattr(self, name)])
        return np.array([getattr(s, name) for s in self])

    @property
    def saturated(self) -> bool:
        """True when ``dn`` never turns positive (at any centre): ``R0`` is then the system
        size."""
        if len(self.centers) > 1:
            return bool(self.saturated_per_center.all())
        return self._first_positive(self.nullities) is None

    @property
    def saturated_nominal(self) -> bool:
        """True when ``n - 2m`` never turns positive (at any centre)."""
        if len(self.centers) > 1:
            return bool(self._per_center("saturated_nominal").all())
        return self._first_positive(self.nominal_nullities) is None

    @property
    def saturated_per_center(self) -> NDArray[np.bool_]:
        """Per centre: its sweep never has ``dn > 0``."""
        return self._per_center("saturated").astype(bool)

    @property
    def n_saturated(self) -> int:
        """Centres whose sweep never has ``dn > 0``."""
        return int(self.saturated_per_center.sum())

    @property
    def R0_per_center(self) -> NDArray[np.float64]:
        """``R0`` of each centre's sweep."""
        return self._per_center("R0").astype(float)

    @property
    def R0_nominal_per_center(self) -> NDArray[np.float64]:
        """``R0_nominal`` of each centre's sweep."""
        return self._per_center("R0_nominal").astype(float)

    @property
    def R0(self) -> float:
        """Smallest size with ``dn > 0`` (the system size if saturated, or if only sizes at or
        past the box have it: those are the whole system); with several centres, the mean
        over them (a saturated centre counts as the system size)."""
        if len(self.centers) > 1:
            return float(np.mean(self.R0_per_center))
        hit = self._first_positive(self.nullities)
        return self.system_size if hit is None else hit

    @property
    def R0_nominal(self) -> float:
        """Smallest size with ``n - 2m > 0`` (the system size if it never does); with
        several centres, the mean over them."""
        if len(self.centers) > 1:
            return float(np.mean(self.R0_nominal_per_center))
        hit = self._first_positive(self.nominal_nullities)
        return self.system_size if hit is None else hit

    @property
    def R0_se(self) -> float:
        """Standard error of the mean ``R0`` over the centres (NaN for one centre)."""
        return _mean_se(self.R0_per_center)

    @property
    def R0_nominal_se(self) -> float:
        """Standard error of the mean ``R0_nominal`` (NaN for one centre)."""
        return _mean_se(self.R0_nominal_per_center)

    # -- export ---------------------------------------------------------------------------
    def to_frame(self):
        """The records as a ``pandas.DataFrame`` (one row per record, the record fields as
        columns, plus ``center_x``, ``center_y`` (``center_z``) and ``method``)."""
        import pandas as pd

        frame = pd.DataFrame([asdict(r) for r in self.records], columns=list(_RECORD_FIELDS))
        for axis in "xyz"[:len(self.centers[0])]:
            frame[f"center_{axis}"] = self.column(f"center_{axis}")
        frame["method"] = self.method
        return frame

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the keys of one sweep of the ``nullity`` CLI (``center``, ``R0``,
        ``R0_nominal``, ``saturated``, ``saturated_nominal``, ``records`` with exactly
        :data:`RECORD_KEYS`, ``system_size``, ``whole``) plus ``method`` and ``seconds``;
        with several centres also ``R0_se``, ``R0_nominal_se``, ``n_saturated``, every
        record's ``center_index`` and ``per_center`` (each centre's own dict)."""
        out = {"method": self.method,
               "center": ([list(c) for c in self.centers] if len(self.centers) > 1
                          else list(self.centers[0])),
               "R0": self.R0, "R0_nominal": self.R0_nominal, "saturated": self.saturated,
               "saturated_nominal": self.saturated_nominal,
               "records": [r.to_dict() for r in self.records],
               "system_size": float(self.system_size),
               "whole": [bool(r.whole) for r in self.records], "seconds": self.seconds}
        if len(self.centers) > 1:
            out |= {"R0_se": self.R0_se, "R0_nominal_se": self.R0_nominal_se,
                    "n_saturated": self.n_saturated, "center_index": list(self.center_index),
                    "per_center": [s.to_dict() for s in self]}
        return out


NullitySweeps = NullitySweep
"""The former name of a sweep over several centres (documented in docs/nullity.md): it is
a :class:`NullitySweep` now, so the name is kept only so that imports of it keep working."""


def _mean_se(x: NDArray) -> float:
    """Standard error of the mean of ``x`` (NaN for one value)."""
    return float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else float("nan")


def _rank_numeric(system: ForceBalanceSystem, tol: float | None = None
                  ) -> tuple[int, float | None, bool]:
    from rigidpts.rank.numeric import numeric_rank

    res = numeric_rank(system.A, rtol=tol)
    return res.rank, res.gap, res.ambiguous


def _rank_exact(system: ForceBalanceSystem) -> tuple[int, float | None, bool]:
    from rigidpts.rank.exact import exact_rank
    from rigidpts.rank.integer import equilibrium_column, keeps_equilibrium_stress

    contacts, net = system.contacts, system.network
    if (not system.is_whole and len(contacts) == net.n_contacts
            and keeps_equilibrium_stress(net)):
        # f0 makes every column where it is not zero dependent (rigidpts.rank.integer): drop
        # one such unknown column, of the network with one column per unknown
        net = net.unknown_network
        contacts = np.delete(np.arange(net.n_contacts), equilibrium_column(system.network))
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
    if int(res.n_contacts[0]) != system.n_unknowns:  # both derive from the same thresholds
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
"""The built-in nullity methods, the default first (:func:`register_rank_method` adds more)."""

RankBackend = Callable[[ForceBalanceSystem], tuple[int, float | None, bool]]
"""A rank back-end: ``system -> (rank of system.A, singular-value gap or None, ambiguous)``."""


def register_rank_method(name: str, backend: RankBackend) -> None:
    """Make ``method=name`` compute the rank with ``backend`` in :func:`nullity` and
    :func:`sweep_nullity` (a sweep builds one system per size for it).

    A back-end must agree with ``"exact"`` wherever the rank is unambiguous; the tests
    ``tests/grains/test_every_model.py`` run every registered method on every grain model
    (``docs/extending.md``).

    Raises
    ------
    ParameterError
        ``name`` is a built-in method, or registered to another back-end.

    Examples
    --------
    >>> def dense(system):
    ...     return int(np.linalg.matrix_rank(system.A.toarray())), None, False
    >>> register_rank_method("dense-lapack", dense)
    >>> net = overlapping_network(60, 6, seed=4)
    >>> s = build_system(net, 4.0, (3.0, 3.0), check=False)
    >>> nullity(s, "dense-lapack").nullity == nullity(s, "exact").nullity
    True
    >>> unregister_rank_method("dense-lapack")
    """
    if name in METHODS or (name in _RANKERS and _RANKERS[name] is not backend):
        raise ParameterError(f"rank method {name!r} exists already")
    _RANKERS[name] = backend


def unregister_rank_method(name: str) -> None:
    """Remove a method added by :func:`register_rank_method` (built-ins stay)."""
    if name in METHODS:
        raise ParameterError(f"{name!r} is a built-in rank method")
    _RANKERS.pop(name, None)


def rank_methods() -> tuple[str, ...]:
    """Every method :func:`nullity` accepts: the built-ins, then the registered ones."""
    return tuple(_RANKERS)


def _check_method(method: str) -> None:
    if method not in _RANKERS:
        raise ParameterError(f"unknown method {method!r}; choose one of"
                             f" {', '.join(_RANKERS)}")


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
        nullity=system.n_unknowns - rank,
        gap=gap,
        ambiguous=ambiguous,
        wraps=system.wraps,
        seconds=time.perf_counter() - t0,
        whole=system.is_whole,
    )


def validate_sizes(network: ContactNetwork, sizes: NDArray) -> None:
    """Raise RegionError for sizes <= 0, non-finite, or in ``[min(L), max(L))``."""
    box = network.packing.box
    sizes = np.asarray(sizes, dtype=float).ravel()
    # vectorised (a sweep of every entry size has ~N sizes); the first bad size raises, as
    # a loop over the sizes would
    bad = ~(np.isfinite(sizes) & (sizes > 0)) | ((box.min() <= sizes) & (sizes < box.max()))
    for R in sizes[bad][:1]:
        Boundary(float(R), (0.0,) * network.dim)  # RegionError for R <= 0 or non-finite
        raise RegionError(
            f"size {R:g} covers the short side of the box {box.tolist()} but not the long one"
        )


def resolve_centers(network: ContactNetwork, center: ArrayLike | None = None,
                    centers: int | ArrayLike | None = None, centers_random: int | None = None,
                    seed: int | np.random.Generator = 0) -> NDArray[np.float64]:
    """The centres of a sweep, shape ``(k, d)``, from the centre arguments that
    :func:`sweep_nullity` and :func:`rigidpts.sampling.correlate` share.

    Parameters
    ----------
    network : ContactNetwork
    center : array_like (d,), optional
        One centre.
    centers : array_like (k, d) or (d,), optional
        Given centres (one per row; a single centre is one row). A count ``k`` is the
        older form of ``centers_random=k``.
    centers_random : int, optional
        ``k >= 1`` centres drawn uniformly in the box, ``uniform(0, 1, (k, d)) * L`` from
        ``seed``.
    seed : int or numpy.random.Generator
        Seed of the random centres, or the generator to draw them from (a correlation
        sweep draws every packing's centres from one generator, in turn).

    With none of ``center``, ``centers`` and ``centers_random``: the box centre.

    Raises
    ------
    ParameterError
        More than one of them, a count that is not an integer ``>= 1``, or centres that
        are not of shape ``(k, d)``. (A non-finite centre is a ``RegionError`` where the
        region is built.)

    Examples
    --------
    >>> net = overlapping_network(60, 6, seed=5)
    >>> resolve_centers(net).tolist(), resolve_centers(net, centers=[1, 2]).tolist()
    ([[3.0, 3.0]], [[1.0, 2.0]])
    >>> bool(np.all(resolve_centers(net, centers_random=2, seed=4)
    ...             == np.random.default_rng(4).uniform(0, 1, (2, 2)) * 6))
    True
    """
    given = [name for name, v in (("center", center), ("centers", centers),
                                  ("centers_random", centers_random)) if v is not None]
    if len(given) > 1:
        raise ParameterError(f"give one of center, centers and centers_random, not"
                             f" {' and '.join(given)}")
    if centers is not None and np.ndim(centers) == 0:
        k = centers
        if isinstance(k, bool) or not isinstance(k, numbers.Real) or k < 1 or k != int(k):
            raise ParameterError(f"centers must be a count >= 1 or an array, got {show(k)}")
        centers, centers_random = None, int(k)
    box = network.packing.box
    if centers_random is not None:
        if (isinstance(centers_random, bool) or not isinstance(centers_random, numbers.Integral)
                or centers_random < 1):
            raise ParameterError(f"centers_random must be an integer >= 1, got"
                                 f" {show(centers_random)}")
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        return rng.uniform(0.0, 1.0, (int(centers_random), network.dim)) * box
    if center is not None:
        centers = np.asarray(center, dtype=float)
        if centers.ndim != 1:
            raise ParameterError(f"center must be one point of {network.dim} coordinates,"
                                 f" got shape {centers.shape}: several are centers=")
    if centers is None:
        return (box / 2)[None, :]
    out = np.atleast_2d(np.asarray(centers, dtype=float))
    if out.ndim != 2 or out.shape[1] != network.dim or len(out) == 0:
        raise ParameterError(f"centers must have shape (k, {network.dim}), got {out.shape}")
    return out


def sweep_nullity(
    network: ContactNetwork,
    sizes: str | ArrayLike = "all",
    center: ArrayLike | None = None,
    method: str = "auto",
    *,
    centers: int | ArrayLike | None = None,
    centers_random: int | None = None,
    seed: int = 0,
    tol: float | None = None,
) -> NullitySweep:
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
    centers : array_like, optional
        Instead of ``center``: given centres, one per row (as in
        :func:`~rigidpts.sampling.correlate`); a count ``k`` is ``centers_random=k``.
    centers_random : int, optional
        Instead: ``k`` uniformly random centres, seeded by ``seed``; the same centres as
        ``correlate(..., centers_random=k, seed=seed)`` picks (:func:`resolve_centers`).
    seed : int
        Seed of the random centres.
    tol : float, optional
        ``method="numeric"`` only: the relative tolerance of the rank, a singular value
        below ``tol * sigma_1`` counts as zero (default ``max(m, n) eps``, LAPACK's). A
        looser tolerance finds more (near-)dependencies, so a larger ``dn`` and a smaller
        ``R0``.

    Returns
    -------
    NullitySweep
        One type at one centre or several (then ``R0`` is the mean over the centres, with
        ``R0_se``; iterating gives each centre's sweep).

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
        An unknown ``method``, a ``tol`` outside (0, 1), more than one of ``center``,
        ``centers`` and ``centers_random``, or a bad count of centres.

    Examples
    --------
    >>> net = overlapping_network(60, 6, seed=5)
    >>> sw = sweep_nullity(net, [1, 2, 3, 4, 5, 6], (3.0, 3.0))
    >>> sw.R0 <= sw.R0_nominal
    True
    >>> ev = sweep_nullity(net, "events", (3.0, 3.0))   # exact: dn > 0 for R > ev.R0
    >>> ev.R0 <= sw.R0 and len(sweep_nullity(net, centers_random=3)) == 3
    True
    """
    _check_method(method)
    _check_tol(method, tol)
    require_network(network)
    if centers is not None or centers_random is not None:
        return NullitySweep.combine([
            _sweep_at(network, sizes, c, method, tol)
            for c in resolve_centers(network, center, centers, centers_random, seed)])
    return _sweep_at(network, sizes, center, method, tol)


def _sweep_at(network: ContactNetwork, sizes: str | ArrayLike, center: ArrayLike | None,
              method: str, tol: float | None) -> NullitySweep:
    """The sweep at one centre (arguments checked by :func:`sweep_nullity`)."""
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
        if not np.array_equal(part.n_contacts, counts.n_unknowns[~whole]):  # columns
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
    # plain Python lists: per-element numpy scalar conversions cost more than the pass at
    # ~N sizes ("events")
    columns = zip(np.asarray(sizes, dtype=float).tolist(), counts.n_contacts.tolist(),
                  counts.n_grains.tolist(), counts.n_interior.tolist(),
                  counts.nominal_nullity.tolist(), (counts.n_unknowns - rank).tolist(),
                  counts.wraps.tolist(), secs.tolist(), whole.tolist(), strict=True)
    return [NullityRecord(
        size=R, n_contacts=int(n_c), n_grains=int(n_g), n_interior=int(n_i),
        nominal_nullity=int(nom), nullity=int(dn), gap=None, ambiguous=False,
        wraps=bool(wr), seconds=float(sec), whole=bool(wh),
    ) for R, n_c, n_g, n_i, nom, dn, wr, sec, wh in columns]
