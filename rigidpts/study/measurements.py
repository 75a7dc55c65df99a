"""The measurement registry: one plain function per measurement, imported on first use.

Each entry names the function that takes one sweep (one packing, one centre, a list of
sizes) and returns one row per size, the parameters it accepts with their defaults, the
columns of its rows, and a ``schema`` number that enters the task ids (bump it when the
rows of a measurement change meaning). The functions import their back-end
(:mod:`rigidpts.nullity`, :mod:`rigidpts.analysis`, :mod:`rigidpts.sampling`) only when they
run, so a study that does not ask for a measurement never needs its module.

Measurement functions have the signature ``fn(network, sizes, center, params, seed) ->
list[dict]``; every row holds ``size``, ``method``, ``seconds`` (this row's share of the
work), ``error`` (the standard error of the row's primary value: 0 for exact counts) and the
registry's columns.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from importlib import import_module
from typing import Any

from rigidpts.errors import StudyError, show
from rigidpts.sampling.budget import METHODS

__all__ = ["MEASUREMENTS", "Measurement", "available", "measurement_params", "resolve",
           "measure_nullity", "measure_terms", "measure_correlation", "grid_from_events"]


@dataclass(frozen=True)
class Measurement:
    """A registry entry (see the module docstring)."""

    name: str
    target: str
    requires: str
    defaults: dict[str, Any]
    choices: dict[str, tuple[str, ...]]
    columns: tuple[tuple[str, str], ...]
    schema: int
    description: str


_NULLITY_COLS = (("n_contacts", "int"), ("n_grains", "int"), ("n_interior", "int"),
                 ("nominal_nullity", "int"), ("nullity", "int"), ("wraps", "bool"),
                 ("whole", "bool"), ("gap", "float"), ("ambiguous", "bool"),
                 ("R0_exact", "float"), ("R0_exact_at_system", "bool"),
                 ("R0_nominal_exact", "float"), ("R0_nominal_exact_at_system", "bool"))
_TERM_COLS = (("n_contacts", "int"), ("n_grains", "int"), ("nominal_nullity", "int"),
              ("nullity", "int"), ("local", "int"), ("isostatic", "int"), ("clusters", "int"),
              ("glue", "int"), ("special", "int"), ("k", "int"), ("n_isostatic", "int"),
              ("n_wheel_blocks", "int"), ("wraps", "bool"))
_CORR_COLS = (("n_contacts", "int"), ("n_grains", "int"), ("nullity", "int"),
              ("f0_mean", "float"), ("C", "float"), ("C_se", "float"), ("C_se_batch", "float"),
              ("C_ess", "float"), ("C_rhat", "float"), ("eta", "float"), ("eta_se", "float"),
              ("eta2", "float"), ("eta2_se", "float"), ("mean_force", "float"),
              ("mean_force_se", "float"), ("eta_bar2", "float"), ("eta_bar2_se", "float"),
              ("samples", "int"), ("converged", "bool"), ("reliable", "bool"),
              ("exact", "bool"), ("setup_seconds", "float"))

MEASUREMENTS: dict[str, Measurement] = {
    "nullity": Measurement(
        "nullity", "rigidpts.study.measurements:measure_nullity",
        "rigidpts.nullity:sweep_nullity", {"method": "auto", "tol": None},
        {"method": ("auto", "numeric", "exact", "generic")}, _NULLITY_COLS, 2,
        "true nullity dn(R), nominal n - 2m, counts, and R0 exact from entry events"),
    "terms": Measurement(
        "terms", "rigidpts.study.measurements:measure_terms",
        "rigidpts.analysis.sweep:sweep_terms", {"check": True}, {}, _TERM_COLS, 1,
        "correction terms dn_local, dn_iso, 3k, glue, special (rigidpts.analysis)"),
    "correlation": Measurement(
        "correlation", "rigidpts.study.measurements:measure_correlation",
        "rigidpts.sampling.sampler:Sampler",
        {"method": "auto", "seconds": 5.0, "target_se": None, "steps": None, "chains": 4,
         "step": 0.05},
        {"method": METHODS}, _CORR_COLS, 1,
        "C(R), eta(R), eta_bar^2 by force network ensemble sampling (rigidpts.sampling)"),
}
"""Every measurement a study can take, by name."""


def _lookup(name: str) -> Measurement:
    try:
        return MEASUREMENTS[name]
    except KeyError:
        raise StudyError(f"study: unknown measurement {name!r}; known: "
                         f"{', '.join(MEASUREMENTS)}") from None


def resolve(target: str) -> Any:
    """The object ``module:attr`` names (imported now)."""
    module, attr = target.split(":")
    return getattr(import_module(module), attr)


def available(name: str) -> tuple[bool, str]:
    """Whether the back-end of measurement ``name`` can be imported, and why not.

    Examples
    --------
    >>> available("nullity")
    (True, '')
    """
    entry = _lookup(name)
    try:
        obj = resolve(entry.requires)
    except (ImportError, AttributeError) as exc:
        return False, f"{entry.requires} is not importable ({exc})"
    if obj is None:
        return False, f"{entry.requires} is a placeholder (not implemented yet)"
    return True, ""


def measurement_params(name: str, given: dict[str, Any]) -> dict[str, Any]:
    """The full parameter dict of ``name``: defaults updated by ``given``, validated.

    Examples
    --------
    >>> measurement_params("correlation", {"target_se": 0.002})["target_se"]
    0.002
    >>> measurement_params("nullity", {"method": "svd"})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rigidpts.errors.StudyError: study: measure.nullity.method: expected one of auto, numeric, ...
    """
    entry = _lookup(name)
    out = dict(entry.defaults)
    for key, value in given.items():
        where = f"study: measure.{name}.{key}"
        if key not in entry.defaults:
            allowed = ", ".join([*entry.defaults, "sizes", "centers", "n", "dphi",
                                 "pressure", "friction"])
            raise StudyError(f"{where}: unknown key; allowed: {allowed}")
        if key in entry.choices:
            if value not in entry.choices[key]:
                raise StudyError(f"{where}: expected one of {', '.join(entry.choices[key])}")
        elif isinstance(entry.defaults[key], bool):
            if not isinstance(value, bool):
                raise StudyError(f"{where}: expected true or false, got {show(value)}")
        elif isinstance(value, bool) or not isinstance(value, int | float) \
                or not (math.isfinite(value) and value > 0):
            raise StudyError(f"{where}: expected a positive number, got {show(value)}")
        out[key] = value
    if name == "correlation":
        out |= _correlation_budget(name, out)
    if name == "nullity" and out["tol"] is not None:
        if out["method"] != "numeric" or not out["tol"] < 1:
            raise StudyError(f"study: measure.nullity.tol: a relative tolerance in (0, 1) for"
                             f" method = \"numeric\" only, got tol = {show(out['tol'])} with"
                             f" method = {out['method']!r}")
    return out


def _correlation_budget(name: str, params: dict[str, Any]) -> dict[str, Any]:
    """Check the sampler budget of a correlation measurement with
    :func:`rigidpts.sampling.check_budget` (the one budget rule, with its limits:
    ``seconds <= MAX_SECONDS``, ``steps <= MAX_STEPS``, ``target_se >= TARGET_SE_FLOOR``);
    the integer ``chains`` (at most ``MAX_CHAINS``) and ``steps``.

    Examples
    --------
    >>> _correlation_budget("correlation", {"seconds": 1e12, "steps": None,
    ...                                     "target_se": None, "chains": 4})
    Traceback (most recent call last):
    ...
    rigidpts.errors.StudyError: study: measure.correlation: seconds must be at most 86400 ...
    """
    from rigidpts.errors import ParameterError
    from rigidpts.sampling.budget import check_budget

    try:
        b = check_budget(params["seconds"], params["steps"], params["target_se"],
                         required=True)
    except ParameterError as exc:
        raise StudyError(f"study: measure.{name}: {exc}") from None
    from rigidpts.sampling.budget import MAX_CHAINS

    chains = params["chains"]
    if float(chains) != int(chains):
        raise StudyError(f"study: measure.{name}.chains: expected an integer >= 1, got {chains}")
    if int(chains) > MAX_CHAINS:
        raise StudyError(f"study: measure.{name}.chains: at most {MAX_CHAINS}, got {chains}")
    # the given values enter the task ids unchanged (1 and 1.0 would give different ids)
    return {"chains": int(chains), "steps": b.steps}


# -- the measurement functions ---------------------------------------------------------------

def measure_nullity(network: Any, sizes: Any, center: Any, params: dict[str, Any],
                    seed: int) -> list[dict[str, Any]]:
    """One nullity sweep: a row per size (exact methods have ``error = 0``), and the exact
    ``R0`` of the centre.

    ``R0_exact`` and ``R0_nominal_exact`` come from a frontal pass over every *entry size*
    (:func:`rigidpts.nullity.sweep_nullity` with ``sizes="events"``): the thresholds
    themselves, floats with no grid, whatever sizes the rows use. With ``method = "auto"``
    the rows are read off that same pass (:func:`grid_from_events`, exact), so the sweep
    costs one pass, not two. ``*_at_system`` says that
    the region just above the threshold already wraps around the box, or that ``dn`` never
    turns positive below the whole system (``R0`` set by ``L``). They repeat on every row of
    the sweep. With ``method = "numeric"`` or ``"generic"`` they are NaN (not exact: R0
    comes from the rows). With ``sizes = "events"`` the rows themselves are the entry sizes
    (the region of a row is the one just above its size), and the thresholds come from that
    same pass.

    Examples
    --------
    >>> import numpy as np
    >>> from rigidpts.network import ContactNetwork
    >>> from rigidpts.packing import Packing
    >>> rng = np.random.default_rng(5)
    >>> net = ContactNetwork.from_packing(
    ...     Packing(rng.uniform(0, 6, (60, 2)), np.full(60, 0.6), [6.0, 6.0]))
    >>> rows = measure_nullity(net, [2.0, 4.0, 6.0], (3.0, 3.0), {"method": "auto"}, 0)
    >>> [r["size"] for r in rows], rows[-1]["whole"], rows[0]["error"]
    ([2.0, 4.0, 6.0], True, 0.0)
    >>> bool(rows[0]["R0_exact"] <= min(r["size"] for r in rows if r["nullity"] > 0))
    True
    """
    from rigidpts.nullity import sweep_nullity

    method = params["method"]
    events = isinstance(sizes, str) and sizes == "events"
    box_max = float(network.packing.box.max())
    if method == "auto" and not events:
        # one frontal pass over the entry sizes gives both the thresholds and the grid
        ev = sweep_nullity(network, "events", center, "auto")
        records = grid_from_events(network, sizes, center, ev)
        exact = _exact_thresholds(network, center, ev)
    else:
        sweep = sweep_nullity(network, sizes, center, method, tol=params.get("tol"))
        records = sweep.records
        if method not in ("auto", "exact"):
            exact = dict.fromkeys(("R0_exact", "R0_nominal_exact"), float("nan")) | \
                dict.fromkeys(("R0_exact_at_system", "R0_nominal_exact_at_system"), False)
        else:  # an events sweep is its own exact pass
            exact = _exact_thresholds(network, center, sweep if events else None)
    rows = []
    for r in records:
        # exact arithmetic: no error; an ambiguous numeric rank has no honest point error
        error = float("nan") if r.ambiguous else 0.0
        rows.append({"size": r.size, "method": method, "seconds": r.seconds, "error": error,
                     "n_contacts": r.n_contacts, "n_grains": r.n_grains,
                     "n_interior": r.n_interior, "nominal_nullity": r.nominal_nullity,
                     "nullity": r.nullity, "wraps": r.wraps, "whole": r.size >= box_max,
                     "gap": r.gap, "ambiguous": r.ambiguous, **exact})
    return rows


def grid_from_events(network: Any, sizes: Any, center: Any, ev: Any) -> list[Any]:
    """The records of the ``"auto"`` sweep over ``sizes``, read off the events sweep ``ev``
    of the same centre: exact, and one frontal pass instead of two.

    The region of a size ``R`` holds the contacts whose entry size is below ``R``: a prefix
    of the entry order, which changes only where a grain enters. So every region of the grid
    is the region of some event (or empty), and its rank is that event's. The counts come
    from :func:`~rigidpts.region.region_counts`, as in the sweep itself; the pass's time is
    shared out evenly over the rows.

    Examples
    --------
    >>> from rigidpts.data import jammed_network
    >>> from rigidpts.nullity import sweep_nullity
    >>> net = jammed_network(100, 0.01, 1)
    >>> sizes = [2.0, 5.0, 8.0, 11.0, float(net.packing.box.max())]
    >>> ev = sweep_nullity(net, "events", net.packing.box / 2)
    >>> grid = sweep_nullity(net, sizes, net.packing.box / 2)
    >>> [r.nullity for r in grid_from_events(net, sizes, net.packing.box / 2, ev)]
    [0, 0, 0, 18, 15]
    >>> [r.nullity for r in grid.records]
    [0, 0, 0, 18, 15]
    """
    from rigidpts.nullity import NullityRecord, validate_sizes
    from rigidpts.region import region_counts, resolve_sizes

    sizes, _ = resolve_sizes(network, sizes, center)  # "all" or numbers: evaluated as given
    validate_sizes(network, sizes)
    counts = region_counts(network, center, sizes)
    rank_of = {0: 0} | {r.n_contacts: r.n_contacts - r.nullity for r in ev.records
                        if not r.whole}
    whole_rank = [r.n_contacts - r.nullity for r in ev.records if r.whole]
    share = ev.seconds / max(len(sizes), 1)
    out = []
    for k, R in enumerate(sizes):
        n_c = int(counts.n_contacts[k])
        if counts.whole[k]:
            rank = whole_rank[0]
        elif n_c in rank_of:
            rank = rank_of[n_c]
        else:
            raise AssertionError(f"no event region has the {n_c} contacts of size {R}")
        out.append(NullityRecord(
            size=float(R), n_contacts=n_c, n_grains=int(counts.n_grains[k]),
            n_interior=int(counts.n_interior[k]),
            nominal_nullity=int(counts.nominal_nullity[k]), nullity=n_c - rank, gap=None,
            ambiguous=False, wraps=bool(counts.wraps[k]), seconds=share,
            whole=bool(counts.whole[k])))
    return out


def _exact_thresholds(network: Any, center: Any, ev: Any = None) -> dict[str, Any]:
    """``R0`` and ``R0_nominal`` of one centre from an events sweep (run here unless given),
    and whether each is set by the system size (saturated, or the region just above it
    wraps)."""
    from rigidpts.nullity import sweep_nullity

    if ev is None:
        ev = sweep_nullity(network, "events", center, "auto")
    out: dict[str, Any] = {}
    for col, name in (("nullity", "R0_exact"), ("nominal_nullity", "R0_nominal_exact")):
        first = next((r for r in ev.records if getattr(r, col) > 0), None)
        out[name] = float(first.size) if first is not None else float(ev.system_size)
        out[name + "_at_system"] = bool(first is None or first.wraps)
    return out


def measure_terms(network: Any, sizes: Any, center: Any, params: dict[str, Any],
                  seed: int) -> list[dict[str, Any]]:
    """Every correction term per size (:func:`rigidpts.analysis.sweep.sweep_terms`); the
    sweep's time is shared out evenly over its rows."""
    from rigidpts.analysis.sweep import TERM_COLUMNS, sweep_terms

    sweep = sweep_terms(network, sizes, center, check=bool(params["check"]))
    share = sweep.seconds / max(len(sweep.records), 1)
    cols = [c for c, _ in _TERM_COLS]
    rows = []
    for rec in sweep.records:
        row = {c: rec[c] for c in cols if c in TERM_COLUMNS}
        rows.append({"size": float(rec["size"]), "method": "exact", "seconds": share,
                     "error": 0.0, **row})
    return rows


def measure_correlation(network: Any, sizes: Any, center: Any, params: dict[str, Any],
                        seed: int) -> list[dict[str, Any]]:
    """One sampler run per size: ``C``, ``eta``, ``eta^2`` with their standard errors.

    ``eta_bar2 = eta^2 / [f0]^2`` uses the mean reference force ``[f0]`` of the region's
    contacts (the normal force; with friction ``C`` and ``eta`` are those of
    :func:`~rigidpts.sampling.correlate`: of the vector ``(fn, ft / mu)``). A size with no
    grain, and a region that wraps around the periodic box without being the whole system
    (its polytope is unbounded), give rows of NaN. The
    whole system has the three stress rows, so it is sampled; as in
    :func:`~rigidpts.sampling.correlate` its run goes on, up to ``Q0_EXTENSION`` times
    ``seconds``, until it is reliable (its ``seconds`` column shows it). With a time budget
    (``seconds``) the number of samples depends on the machine, so rows are reproducible only
    with ``steps``.
    A study never refuses a region for its set-up cost (``force=True``): a region whose
    set-up alone exceeds ``seconds`` runs past the budget, as its ``setup_seconds`` shows.
    ``params["bias"]`` (absent: flat) is the measure (``[measure.correlation] bias``; the
    tables get it as a column from the task inputs, see
    :func:`rigidpts.scaling.data.load_tables`).
    """
    import warnings

    import numpy as np

    from rigidpts.region import region_counts
    from rigidpts.sampling.budget import BudgetWarning
    from rigidpts.sampling.correlation import run_region
    from rigidpts.sampling.sampler import Sampler
    from rigidpts.system import build_system

    sizes = np.asarray(sizes, dtype=float)
    counts = region_counts(network, center, sizes)
    rows = []
    nan = float("nan")
    for k, R in enumerate(sizes):
        t0 = time.perf_counter()
        row: dict[str, Any] = {"size": float(R), "method": params["method"]}
        if counts.n_interior[k] == 0:
            rows.append(row | {c: (0 if t == "int" else False if t == "bool" else nan)
                               for c, t in _CORR_COLS} | {"seconds": 0.0, "error": nan})
            continue
        system = build_system(network, float(R), center)
        if system.wraps and not system.is_whole:
            # a region wrapped around the torus admits positive self-stresses (loops round
            # the box): its force polytope is unbounded and C(R) is not defined
            rows.append(row | {c: (0 if t == "int" else False if t == "bool" else nan)
                               for c, t in _CORR_COLS}
                        | {"n_contacts": system.n_contacts, "n_grains": system.n_grains,
                           "seconds": time.perf_counter() - t0, "error": nan})
            continue
        # force: a study never refuses a region; one whose set-up exceeds ``seconds`` runs
        # past its budget and its ``setup_seconds`` and ``seconds`` columns say so
        sampler = Sampler.from_system(system, params["method"], chains=params["chains"],
                                      seed=seed + k, step=params["step"], force=True,
                                      bias=params.get("bias"))
        t0 += sampler.load_kernels()  # a cold cache compiles here: not the region's time
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BudgetWarning)
            # the whole system (q0) gets up to Q0_EXTENSION x seconds to become reliable
            res = run_region(sampler, params["seconds"], params["target_se"],
                             params["steps"], whole=system.is_whole)
        # [f0] is the mean normal force (a frictional region's f0 also holds ft)
        f0 = float(np.mean(network.force[system.contacts])) if system.n_contacts else nan
        est = res.estimates
        row.update({
            "n_contacts": system.n_contacts, "n_grains": system.n_grains,
            "nullity": res.nullity, "f0_mean": f0,
            "C": est["C"].mean, "C_se": est["C"].se, "C_se_batch": est["C"].se_batch,
            "C_ess": est["C"].ess, "C_rhat": est["C"].rhat,
            "eta": est["eta"].mean, "eta_se": est["eta"].se,
            "eta2": est["eta2"].mean, "eta2_se": est["eta2"].se,
            "mean_force": est["mean_force"].mean, "mean_force_se": est["mean_force"].se,
            "eta_bar2": est["eta2"].mean / f0**2, "eta_bar2_se": est["eta2"].se / f0**2,
            "samples": res.samples, "converged": res.converged, "reliable": res.reliable,
            "exact": res.exact, "setup_seconds": res.setup_seconds,
            "seconds": time.perf_counter() - t0, "error": est["C"].se})
        rows.append(row)
    return rows
