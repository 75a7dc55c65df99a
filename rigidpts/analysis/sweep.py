"""Every term of the accounting identity for every size of a nested sweep.

The paper plots ``dn_1`` (local), ``dn_2`` (isostatic clusters), the number of green
clusters and ``dn - dn_nom`` against ``R`` at each pressure; :func:`sweep_terms` returns all
of them per size, from one :class:`~rigidpts.analysis.accounting.RegionAnalysis` per size.
The true nullities of all sizes come from one exact frontal pass.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.analysis.accounting import STEPS, RegionAnalysis
from rigidpts.errors import RegionError
from rigidpts.network import ContactNetwork
from rigidpts.region import Boundary

__all__ = ["TermsSweep", "sweep_terms", "sweep_terms_centers", "TERM_COLUMNS"]

TERM_COLUMNS = ("size", "n_contacts", "n_grains", "nominal_nullity", "nullity", "local",
                "isostatic", "clusters", "glue", "special", "k", "n_isostatic",
                "n_wheel_blocks", "wraps")
"""Per-size record keys of a :class:`TermsSweep`."""


@dataclass(frozen=True)
class TermsSweep:
    """The terms per size at one centre; ``records`` are dicts with :data:`TERM_COLUMNS`.

    ``timings`` sums the per-step seconds of every size (keys :data:`STEPS`).
    """

    center: tuple[float, float]
    records: list[dict[str, Any]]
    seconds: float
    timings: dict[str, float] = field(default_factory=dict)

    def column(self, key: str) -> NDArray:
        """One column as an array, e.g. ``sweep.column("local")``."""
        return np.array([r[key] for r in self.records])

    @property
    def sizes(self) -> NDArray[np.float64]:
        """Sizes in the order given."""
        return self.column("size").astype(float)

    @property
    def correction(self) -> NDArray[np.int64]:
        """``dn - dn_nom`` per size."""
        return self.column("nullity") - self.column("nominal_nullity")


def _record(a: RegionAnalysis) -> dict[str, Any]:
    t = a.terms
    return {"size": a.size, "n_contacts": a.region.n_contacts, "n_grains": a.region.n_grains,
            "nominal_nullity": a.nominal_nullity, "nullity": a.nullity, **t, "k": a.k,
            "n_isostatic": len(a.isostatic), "n_wheel_blocks": len(a.wheel_blocks),
            "wraps": bool(a.region.wraps)}


def _empty(size: float) -> dict[str, Any]:
    return {k: 0 for k in TERM_COLUMNS} | {"size": float(size), "wraps": False}


def sweep_terms(network: ContactNetwork, sizes: ArrayLike, center: ArrayLike, *,
                check: bool = True, prime: int | None = None) -> TermsSweep:
    """All terms for every size at one centre.

    Parameters
    ----------
    network : ContactNetwork
    sizes : array_like of float
        Sizes ``R``; one ``>= max(L)`` is the whole system. A size whose square holds no
        grain centre gives a record of zeros.
    center : (float, float)
    check : bool
        Verify the identity for every size (:meth:`RegionAnalysis.check`).
    prime : int, optional
        Prime of the echelon forms.

    Examples
    --------
    >>> import numpy as np
    >>> from rigidpts.packing import Packing
    >>> rng = np.random.default_rng(3)
    >>> net = ContactNetwork.from_packing(
    ...     Packing(rng.uniform(0, 7, (70, 2)), np.full(70, 0.6), [7.0, 7.0]))
    >>> sw = sweep_terms(net, [2, 3, 4, 5, 6], (3.5, 3.5))
    >>> bool(np.all(sw.correction == sw.column("local") + sw.column("isostatic")
    ...             + sw.column("clusters") + sw.column("glue") + sw.column("special")))
    True
    """
    from rigidpts.nullity import region_counts, validate_sizes
    from rigidpts.rank.incremental import incremental_ranks

    t0 = time.perf_counter()
    sizes = np.asarray(sizes, dtype=float).ravel()
    if len(sizes) == 0:
        raise RegionError("no sizes given")
    center = np.asarray(center, dtype=float)
    Boundary(1.0, tuple(center))
    validate_sizes(network, sizes)
    counts = region_counts(network, center, sizes)
    whole = counts["whole"]
    t_null = time.perf_counter()
    dn = np.zeros(len(sizes), dtype=np.int64)
    if (~whole).any():
        part = incremental_ranks(network, center, sizes[~whole])
        dn[~whole] = part.n_contacts - part.rank
    if whole.any():
        full = incremental_ranks(network, center, [network.packing.box.max()],
                                 stress_rows=True)
        dn[whole] = full.n_contacts[0] - full.rank[0]
    timings = dict.fromkeys(STEPS, 0.0)
    timings["nullity"] = time.perf_counter() - t_null
    records = []
    for k, R in enumerate(sizes):
        if counts["n_interior"][k] == 0:
            records.append(_empty(R))
            continue
        a = RegionAnalysis(network, float(R), center, prime=prime)
        a.__dict__["nullity"] = int(dn[k])  # from the shared pass above
        records.append(_record(a))
        if check:
            a.check()
        for step, sec in a.timings.items():
            timings[step] += sec
    return TermsSweep((float(center[0]), float(center[1])), records,
                      time.perf_counter() - t0, timings)


def sweep_terms_centers(network: ContactNetwork, sizes: ArrayLike, centers: ArrayLike,
                        **kwargs: Any) -> list[TermsSweep]:
    """:func:`sweep_terms` at each centre (rows of ``centers``)."""
    return [sweep_terms(network, sizes, c, **kwargs) for c in np.atleast_2d(centers)]
