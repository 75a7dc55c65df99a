"""The per-dphi report of the two preparation protocols (compress, decompress).

- :func:`protocol_report`: for a set of trajectories (several seeds), per nominal dphi, the
  mean pressure, its coefficient of variation and the number of unjammed states;
  :func:`format_report` prints it as a Markdown table.

The decompression protocol's own jamming point
(:func:`~rigidpts.generate.jamming.refind_jamming`) and the chain state a trajectory state
is made from (:func:`~rigidpts.generate.jamming.branch_source`) live with the other phi_J
search in :mod:`rigidpts.generate.jamming`, whose ``generate_trajectory`` calls them; they
stay importable from here. Both protocols, the tolerance and measured numbers are in
``docs/generation.md``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from rigidpts.errors import show
from rigidpts.generate.jamming import branch_source, refind_jamming
from rigidpts.generate.starts import GenerateParameterError
from rigidpts.network import ContactNetwork
from rigidpts.packing.model import Packing

# branch_source and refind_jamming: defined in rigidpts.generate.jamming, documented here first
__all__ = ["branch_source", "format_report", "protocol_report", "refind_jamming"]


def _packings(trajectories: Any, out: dict[int, Packing] | None = None) -> list[Packing]:
    """Flatten Trajectory objects, sequences of Packings and Packings into one list; a
    packing object met twice (a duplicated dphi of one trajectory) is kept once."""
    out = {} if out is None else out
    if isinstance(trajectories, Packing) or hasattr(trajectories, "packings"):
        trajectories = [trajectories]
    if not isinstance(trajectories, Iterable) or isinstance(trajectories, str | bytes):
        raise GenerateParameterError(
            f"protocol_report needs Trajectory objects or Packings, got {show(trajectories)}")
    for item in trajectories:
        if isinstance(item, Packing):
            out.setdefault(id(item), item)
        elif hasattr(item, "packings"):
            _packings(list(item.packings), out)
        elif isinstance(item, Iterable) and not isinstance(item, str | bytes):
            _packings(item, out)
        else:
            raise GenerateParameterError(
                f"protocol_report needs Trajectory objects or Packings, got {show(item)}")
    return list(out.values())


def _pressure_and_jammed(p: Packing) -> tuple[float, bool]:
    meta = p.metadata
    if "pressure" in meta and "jammed" in meta:
        return float(meta["pressure"]), bool(meta["jammed"])
    net = ContactNetwork.from_packing(p)
    pressure = float(net.pressure)
    return pressure, bool(pressure > 0 and net.n_contacts >= net.n_contacts_isostatic)


def protocol_report(trajectories: Any) -> list[dict[str, Any]]:
    """Per nominal dphi over a set of trajectories: mean P, its spread, unjammed count.

    A pure function of the packings (nothing is minimised). ``trajectories`` is a list of
    :class:`~rigidpts.generate.jamming.Trajectory` objects, of lists of Packings, or of
    Packings (nested freely), typically several seeds of one protocol. Every packing needs
    ``metadata["dphi"]`` (as :func:`generate_trajectory` writes it); ``pressure`` and
    ``jammed`` are read from the metadata when present, else computed from the
    :class:`~rigidpts.network.ContactNetwork` (jammed: ``P > 0`` and
    ``n_contacts >= d(N'-1)+1``).

    Returns
    -------
    list of dict
        One row per distinct nominal dphi, in increasing order, with ``dphi``,
        ``n_states``, ``n_unjammed``, ``pressure_mean``, ``pressure_std`` (sample std,
        ``ddof=1``; NaN for a single state), ``pressure_cv`` (``std / mean``; NaN if the mean
        is not positive), ``p_over_dphi`` (``pressure_mean / dphi``), ``phi_J_shift_mean``
        (mean ``phi_J - phi_J_first_quench``; NaN when that metadata is missing),
        ``phi_J_shift_abs_mean`` (mean of its absolute value) and
        ``protocols`` (sorted list of the ``protocol`` metadata values seen). Unjammed
        states (``P = 0``) are included in the pressure statistics. A packing object that
        appears twice (a duplicated dphi of one trajectory) is counted once.

    Raises
    ------
    GenerateParameterError
        No packings, an item that is neither a Trajectory nor a Packing, or a packing
        without ``metadata["dphi"]``.

    Examples
    --------
    >>> from rigidpts.generate import generate_trajectory
    >>> ts = [generate_trajectory(16, [0.01, 0.1], seed=s, jamming_tol=1e-4) for s in (1, 2)]
    >>> [(r["dphi"], r["n_states"], r["n_unjammed"]) for r in protocol_report(ts)]
    [(0.01, 2, 0), (0.1, 2, 0)]
    """
    packings = _packings(trajectories)
    if not packings:
        raise GenerateParameterError("protocol_report needs at least one packing")
    groups: dict[float, list[Packing]] = {}
    for p in packings:
        if "dphi" not in p.metadata:
            raise GenerateParameterError(
                "protocol_report needs packings with metadata['dphi'] (from "
                "generate_trajectory)")
        groups.setdefault(float(p.metadata["dphi"]), []).append(p)
    rows = []
    for d in sorted(groups):
        group = groups[d]
        pj = [_pressure_and_jammed(p) for p in group]
        pressure = np.array([x[0] for x in pj])
        mean = float(pressure.mean())
        std = float(pressure.std(ddof=1)) if len(group) > 1 else math.nan
        shifts = [p.metadata["phi_J"] - p.metadata["phi_J_first_quench"] for p in group
                  if "phi_J" in p.metadata and "phi_J_first_quench" in p.metadata]
        rows.append({
            "dphi": d, "n_states": len(group),
            "n_unjammed": sum(1 for x in pj if not x[1]),
            "pressure_mean": mean, "pressure_std": std,
            "pressure_cv": std / mean if mean > 0 else math.nan,
            "p_over_dphi": mean / d,
            "phi_J_shift_mean": float(np.mean(shifts)) if shifts else math.nan,
            "phi_J_shift_abs_mean": float(np.mean(np.abs(shifts))) if shifts else math.nan,
            "protocols": sorted({str(p.metadata.get("protocol", "")) for p in group}),
        })
    return rows


def format_report(rows: Sequence[dict[str, Any]]) -> str:
    """The rows of :func:`protocol_report` as a Markdown table (one line per dphi).

    Examples
    --------
    >>> print(format_report([{"dphi": 1e-3, "n_states": 10, "n_unjammed": 0,
    ...                       "pressure_mean": 3.1e-4, "pressure_cv": 0.05,
    ...                       "p_over_dphi": 0.31, "phi_J_shift_mean": 2e-4}]))
    | dphi | states | unjammed | mean P | P/dphi | CV of P | mean phi_J shift |
    |---|---|---|---|---|---|---|
    | 0.001 | 10 | 0 | 0.00031 | 0.310 | 0.050 | +2.0e-04 |
    """
    def num(x: float, fmt: str) -> str:
        return "-" if math.isnan(x) else format(x, fmt)

    lines = ["| dphi | states | unjammed | mean P | P/dphi | CV of P | mean phi_J shift |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['dphi']:g} | {r['n_states']} | {r['n_unjammed']} | "
                     f"{num(r['pressure_mean'], '.3g')} | {num(r['p_over_dphi'], '.3f')} | "
                     f"{num(r['pressure_cv'], '.3f')} | {num(r['phi_J_shift_mean'], '+.1e')} |")
    return "\n".join(lines)
