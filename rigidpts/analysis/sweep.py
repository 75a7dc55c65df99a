"""Every term of the accounting identity for every size of a nested sweep.

The paper plots ``dn_1`` (local), ``dn_2`` (isostatic clusters), the number of
underdetermined clusters and ``dn - dn_nom`` against ``R`` at each pressure;
:func:`sweep_terms` returns all of them per size, from one
:class:`~rigidpts.analysis.accounting.RegionAnalysis` per size. The true nullities of all
sizes come from one exact frontal pass (:func:`rigidpts.nullity.sweep_nullity`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.analysis.accounting import STEPS, RegionAnalysis
from rigidpts.errors import ParameterError, RegionError
from rigidpts.network import ContactNetwork
from rigidpts.nullity import sweep_nullity

__all__ = ["TermsSweep", "sweep_terms", "TERM_COLUMNS"]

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

    def __repr__(self) -> str:
        center = ", ".join(f"{x:.4g}" for x in self.center)
        def span(x: NDArray) -> str:
            return f"{x.min()}..{x.max()}" if len(x) else "-"

        return (f"TermsSweep(sizes={len(self.records)}, center=({center}),"
                f" dn={span(self.column('nullity'))}, dn-dn_nom={span(self.correction)},"
                f" {self.seconds:.3g} s)")

    def column(self, key: str) -> NDArray:
        """One column as an array, e.g. ``sweep.column("local")`` (keys :data:`TERM_COLUMNS`).

        Raises
        ------
        ParameterError
            An unknown column.
        """
        if key not in TERM_COLUMNS:
            raise ParameterError(f"no column {key!r}; the columns are {', '.join(TERM_COLUMNS)}")
        return np.array([r[key] for r in self.records])

    def to_frame(self):
        """The records as a ``pandas.DataFrame``: one row per size, the columns
        :data:`TERM_COLUMNS` and the centre ``center_x``, ``center_y``."""
        import pandas as pd

        frame = pd.DataFrame({k: self.column(k) for k in TERM_COLUMNS}, columns=TERM_COLUMNS)
        for axis, x in zip("xyz", self.center, strict=False):
            frame[f"center_{axis}"] = float(x)
        return frame

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``center``, ``seconds``, ``timings`` and ``records`` (one dict per
        size with exactly :data:`TERM_COLUMNS`, plain numbers)."""
        def plain(v: Any) -> Any:
            return v.item() if isinstance(v, np.generic) else v

        return {"center": [float(x) for x in self.center], "seconds": float(self.seconds),
                "timings": {k: float(v) for k, v in self.timings.items()},
                "records": [{k: plain(r[k]) for k in TERM_COLUMNS} for r in self.records]}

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
            "n_isostatic": len(a.isostatic_clusters), "n_wheel_blocks": len(a.wheel_blocks),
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
    >>> net = overlapping_network(70, 7, seed=3)
    >>> sw = sweep_terms(net, [2, 3, 4, 5, 6], (3.5, 3.5))
    >>> bool(np.all(sw.correction == sw.column("local") + sw.column("isostatic")
    ...             + sw.column("clusters") + sw.column("glue") + sw.column("special")))
    True
    """
    t0 = time.perf_counter()
    sizes = np.asarray(sizes, dtype=float).ravel()
    if len(sizes) == 0:
        raise RegionError("no sizes given")
    center = np.asarray(center, dtype=float)
    nullities = sweep_nullity(network, sizes, center, "auto")  # one exact frontal pass
    dn = nullities.nullities
    timings = dict.fromkeys(STEPS, 0.0)
    timings["nullity"] = nullities.seconds
    records = []
    for k, R in enumerate(sizes):
        if nullities.records[k].n_interior == 0:
            records.append(_empty(R))
            continue
        a = RegionAnalysis(network, float(R), center, prime=prime)
        a.__dict__["nullity"] = int(dn[k])  # from the shared pass above
        records.append(_record(a))
        if check:
            a.check()
        for step, sec in a.timings.items():
            timings[step] += sec
    return TermsSweep(nullities.center, records, time.perf_counter() - t0, timings)
