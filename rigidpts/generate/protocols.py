"""Preparation protocols: the jamming point re-found after a jump, and a per-dphi report.

- :func:`refind_jamming`: the jamming point of a given jammed packing, found by a gentle
  decompression from it closed by bisection (the jammed/unjammed rule of
  :func:`~rigidpts.generate.jamming.find_jamming`). ``generate_trajectory(...,
  protocol="decompress")`` calls it on its top state ``phi_J + max(dphis)``.
- :func:`branch_source`: the state of that decompression a trajectory state is made from.
- :func:`protocol_report`: for a set of trajectories (several seeds), per nominal dphi, the
  mean pressure, its coefficient of variation and the number of unjammed states;
  :func:`format_report` prints it as a Markdown table.

Both protocols, the tolerance and measured numbers are in ``docs/generation.md``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from rigidpts.errors import ConvergenceError, show
from rigidpts.generate.fire import minimize
from rigidpts.generate.jamming import (
    GenerateParameterError,
    JammingResult,
    TrialCallback,
    _is_jammed,
    _polished,
    report_trial,
)
from rigidpts.network import ContactNetwork
from rigidpts.packing.model import Packing

__all__ = ["branch_source", "format_report", "protocol_report", "refind_jamming"]

#: ``P / dphi`` near jamming (2D: 0.29 for one third large grains, 0.25 for one half; 3D,
#: half large: 0.18-0.19 at dphi <= 1e-3): the distance estimate ``P / P_SLOPE`` that sets
#: the decompression step of refind_jamming.
P_SLOPE = 0.3
P_SLOPES = {2: P_SLOPE, 3: 0.18}


def refind_jamming(
    packing: Packing,
    *,
    tol: float = 1e-7,
    step_fraction: float = 0.5,
    decision_tol: float = 1e-6,
    energy_floor: float = 1e-20,
    final_tol: float = 1e-12,
    max_steps: int = 1_000_000,
    max_trials: int = 500,
    on_trial: TrialCallback | None = None,
) -> JammingResult:
    """Jamming point of a jammed ``packing`` under gentle decompression and bisection.

    ``packing`` (e.g. a minimised state at ``phi_J + 0.1``) is minimised to
    ``decision_tol`` and must come out jammed; it is the first upper state, ``phi_hi =
    packing.phi``. Each trial rescales the current jammed state affinely (positions and
    box, radii fixed) to a lower phi and minimises it to ``decision_tol``. The trial is
    jammed, by the rule of :func:`~rigidpts.generate.jamming.find_jamming`, if it is
    force-balanced (residual ``<= decision_tol`` or the float64 floor) with
    ``U/N > energy_floor``; a jammed trial becomes the new upper state. The trial density
    is ``phi_hi - max(step_fraction * P / c, tol)`` (``P / c`` estimates the distance
    to jamming, since ``P ~ c dphi``; ``c = 0.3`` for disks, 0.18 for spheres), and once
    an unjammed trial has set ``phi_lo``, the larger of that and the midpoint
    ``(phi_lo + phi_hi) / 2``. So no jump removes more than
    about half of the remaining distance while the state is far from jamming, and the
    bracket still halves near it. Stops when ``phi_hi - phi_lo <= tol``.

    ``on_trial`` (default None) is called after every trial as in
    :func:`~rigidpts.generate.jamming.find_jamming`, with ``stage`` ``"rebisection"``; it
    does not change the result.

    Returns
    -------
    JammingResult
        ``phi_J = (phi_lo + phi_hi) / 2``, the state at ``phi_hi`` polished to
        ``final_tol``, and ``chain``: ``packing`` and every jammed trial state, phi
        decreasing (the decompression the trajectory states branch off).

    Raises
    ------
    GenerateParameterError
        ``tol`` outside (0, 0.1), ``step_fraction`` outside (0, 1], ``max_trials < 1``.
    ConvergenceError
        ``packing`` is not jammed, it is still jammed at phi = 0.3, or ``max_trials``
        trials did not close the bracket.

    Examples
    --------
    >>> from rigidpts.generate import find_jamming, minimize
    >>> jam = find_jamming(16, seed=3, tol=1e-4)
    >>> top = minimize(jam.packing.scaled_to_phi(jam.phi_J + 0.05)).packing
    >>> again = refind_jamming(top, tol=1e-4)
    >>> again.phi_hi - again.phi_lo <= 1e-4, again.chain[0].phi == top.phi
    (True, True)
    """
    if not (math.isfinite(tol) and 0.0 < tol < 0.1):
        raise GenerateParameterError(f"tol must lie in (0, 0.1), got {show(tol)}")
    if not (math.isfinite(step_fraction) and 0.0 < step_fraction <= 1.0):
        raise GenerateParameterError(
            f"step_fraction must lie in (0, 1], got {show(step_fraction)}")
    if isinstance(max_trials, bool) or not isinstance(max_trials, int) or max_trials < 1:
        raise GenerateParameterError(
            f"max_trials must be a positive integer, got {show(max_trials)}")
    start = time.perf_counter()
    opts = {"max_steps": max_steps, "energy_floor": energy_floor}
    check = minimize(packing, tol=decision_tol, **opts)
    phi_hi = packing.phi
    if not _is_jammed(check, decision_tol):
        raise ConvergenceError(
            f"the start state at phi = {phi_hi:.7f} is not jammed ({check.status}, residual "
            f"{check.residual:.2g}); cannot re-find its jamming point")
    state = check.packing
    chain = [state]
    steps, trials = check.steps, 0
    phi_lo: float | None = None
    slope = P_SLOPES[packing.dim]
    distance = ContactNetwork.from_packing(state).pressure / slope
    while phi_lo is None or phi_hi - phi_lo > tol:
        phi = phi_hi - max(step_fraction * distance, tol)
        if phi_lo is not None:
            phi = max(phi, 0.5 * (phi_lo + phi_hi))
        if phi < 0.3:
            raise ConvergenceError(f"still jammed at phi = {phi_hi:.3f} (re-bisection)")
        if trials == max_trials:
            raise ConvergenceError(
                f"re-bisection: bracket [{phi_lo}, {phi_hi}] still wider than {tol:g} after "
                f"{max_trials} trials")
        trial = minimize(state.scaled_to_phi(phi), tol=decision_tol, **opts)
        steps += trial.steps
        trials += 1
        jammed = _is_jammed(trial, decision_tol)
        if jammed:
            state, phi_hi = trial.packing, phi
            chain.append(state)
            distance = ContactNetwork.from_packing(state).pressure / slope
        else:
            phi_lo = phi
        report_trial(on_trial, "rebisection", phi, jammed, phi_lo, phi_hi, tol,
                     trial.steps, steps, trials, start)
    return _polished(state, phi_lo, phi_hi, final_tol, opts, start, steps, trials,
                     tuple(chain))


def branch_source(chain: Sequence[Packing], phi: float) -> Packing:
    """The state of a decompression ``chain`` from which the state at ``phi`` is made:
    the one with the lowest phi at or above ``phi`` (the first one if none is).

    Examples
    --------
    >>> from rigidpts.generate import random_packing
    >>> chain = [random_packing(8, f, seed=0) for f in (0.9, 0.85, 0.8)]
    >>> [round(branch_source(chain, f).phi, 2) for f in (0.95, 0.86, 0.85, 0.81, 0.7)]
    [0.9, 0.9, 0.85, 0.85, 0.8]
    """
    above = [p for p in chain if p.phi >= phi]
    return min(above, key=lambda p: p.phi) if above else chain[0]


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
