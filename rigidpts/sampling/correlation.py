"""The PTS correlation function over a sweep of sizes: ``<<C(R)>>_g``, ``C - q0``, ``eta_bar^2``
and the counting model, with propagated errors.

For every packing ``g`` and centre ``c`` and every size ``R`` of the sweep, the region's
ensemble is sampled (:class:`~rigidpts.sampling.sampler.Sampler`) and gives

- ``C(R) = <f0^ . f^>`` and ``eta^2(R) = <|f - f0|^2>`` with their standard errors;
- ``eta_bar^2 = eta^2 / [f]^2``, with ``[f]`` the mean spring force of the packing's network
  (the paper's force scale of the MS);
- the model ``C_model = (1 + m/n) / 2`` with **m = rank A(R)** (the number of independent
  equations, from the exact rank of :mod:`rigidpts.nullity`) and **n = n(R)** (the number of
  variable contacts, the unknowns). Since ``rank = n - dn`` this is ``1 - dn / (2 n)``:
  the paper's ``eta^2 ~ dn [f]^2`` and ``|f|^2 ~ n [f]^2`` inserted into
  ``C ~ 1 - eta^2 / (2 |f|^2)``. ``C_model_nominal`` uses the mean-field counts instead,
  ``m -> min(2 m(R), n)`` (twice the constraint grains, capped at ``n``).

**With friction** (:class:`~rigidpts.grains.FrictionalDisks`) each region's ensemble is
``{A f = b, |ft| <= mu fn}`` (:meth:`~rigidpts.sampling.sampler.Sampler.from_system`), ``C``
and ``eta`` are the overlap and distance of the contact forces ``(fn, ft / mu)``
(:func:`~rigidpts.sampling.lift.coulomb_lift`; exactly the paper's ``C`` when every contact
slides), ``[f]`` is the mean normal force, and the model counts unknowns: ``n`` is the
region's unknowns (two per sticking contact, one per sliding one), ``dn`` its true nullity,
and ``C_model_nominal`` takes the model's nominal count ``2 n_stick + n_slide - 3 m``. The
warm starts carry every unknown.

Sizes with ``dn = 0`` have ``C = 1`` and ``eta = 0`` exactly, without sampling. A region
that wraps around the periodic box (not the whole system) is checked for boundedness (one
LP); if its ensemble is unbounded (compressive self-stresses round the torus) ``C(R)`` is
not defined: its record has ``bounded = False`` and NaN estimates, and the summary row
counts it in ``unbounded`` and leaves it out of the averages.
``q0 = C(whole system)`` is sampled once per packing; the connected function is
``C(R) - q0`` per packing. ``q0`` enters every connected value of its packing, so with a
time budget it gets more: a whole-system run that is not reliable at ``seconds`` continues
until it is, up to :data:`Q0_EXTENSION` (10) times ``seconds`` in all (its entry's
``extended`` says so). A ``q0`` still unreliable then, or any unreliable region, raises a
:class:`~rigidpts.sampling.budget.ReliabilityWarning` naming it. Every
q0 entry carries ``reliable`` (that whole-system run's error bar is trustworthy), and a
summary row's ``connected_reliable`` is its ``all_reliable`` and the reliability of every
q0 it used: an unreliable q0 (e.g. a run whose set-up ate its budget) never feeds a
connected value marked reliable.

Before any sampling, every region of the sweep is listed with its exact counts (bad sizes
and centres raise then) and its set-up cost is estimated (:mod:`rigidpts.sampling.budget`):
a region whose set-up alone would exceed the per-region time budget stops the sweep with a
``ParameterError`` before it starts, unless ``force=True``.

**Errors of the averages.** A quantity shared by several estimates is counted once: the
``q0`` of a packing enters every connected value of that packing, and the whole system is
one run per packing (every centre's whole-system size and ``q0`` are that run, so there
``C - q0 = 0`` exactly). Each region's value is a sum of runs, ``x_i = sum_r c_ir X_r``
(``C_i``: its own run; ``C_i - q0_g``: its run minus the packing's whole-system run), and
the average over the ``G`` regions of a size (``n_g`` of packing ``g``, ``P`` packings)
carries two errors:

- ``se_sampling`` (the MCMC error of this average, propagated):
  ``se_sampling^2 = sum_r (sum_i c_ir / G)^2 se_r^2``. For the connected function away
  from the whole system this is ``(sum_i se_Ci^2 + sum_g n_g^2 se_q0g^2) / G^2``: ``q0``'s
  error is fully correlated over the regions of its packing, not averaged down.
- ``se_total`` (the error as an estimate of the ensemble average over centres and
  packings, geometric spread included). Regions of one packing share its geometry and its
  ``q0``, so they are clustered by packing. With ``P >= 2``: the spread of the per-packing
  means ``m_g`` (weights ``w_g = n_g / G``), ``se_total^2 = P / (P - 1) sum_g w_g^2
  (m_g - mean)^2`` (``var(m_g) / P`` for equal ``n_g``). With one packing: the spread over
  its centres plus the sampling error of the runs the centres share, counted once,
  ``se_total^2 = var_i(x_i) / G + sum_{r shared} (sum_i c_ir / G)^2 se_r^2`` (for the
  connected function, ``+ se_q0^2``); ``nan`` for a single region.

``C``, ``eta_bar2`` and the model ``C_model`` (no sampling error) use the same rules.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import ParameterError, UnboundedEnsembleError
from rigidpts.network import ContactNetwork
from rigidpts.nullity import resolve_centers, sweep_nullity
from rigidpts.sampling.bias import Bias, parse_bias
from rigidpts.sampling.blas import resolve_blas_threads
from rigidpts.sampling.budget import Budget, ReliabilityWarning, check_budget, estimate_setup
from rigidpts.sampling.engines import check_method, engine_for, method_rounds
from rigidpts.sampling.random_walk import DEFAULT_STEP
from rigidpts.sampling.sampler import Sampler, SampleResult, check_options
from rigidpts.system import build_system

__all__ = ["Q0_EXTENSION", "RegionSample", "CorrelationSweep", "correlate", "model_C",
           "run_region"]

Q0_EXTENSION = 10.0
"""With a time budget ``seconds`` per region, a ``q0`` run not reliable at ``seconds`` goes
on, stopping as soon as it is reliable, up to ``Q0_EXTENSION * seconds`` in all."""


def model_C(n_contacts: ArrayLike, nullity: ArrayLike) -> NDArray[np.float64]:
    """``(1 + rank / n) / 2 = 1 - dn / (2 n)`` (1 where ``n = 0``).

    Examples
    --------
    >>> model_C([10, 40], [0, 8]).tolist()
    [1.0, 0.9]
    """
    n = np.asarray(n_contacts, dtype=float)
    dn = np.asarray(nullity, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, 1.0 - dn / (2.0 * n), 1.0)


@dataclass(frozen=True)
class RegionSample:
    """One (packing, centre, size): counts, estimates with errors, costs."""

    packing: int
    center: tuple[float, float]
    size: float
    n_contacts: int
    n_grains: int
    nullity: int
    nullity_sampled: int
    C: float
    C_se: float
    eta: float
    eta_se: float
    eta2: float
    eta2_se: float
    eta_bar2: float
    eta_bar2_se: float
    C_model: float
    C_model_nominal: float
    ess: float
    rhat: float
    reliable: bool
    samples: int
    seconds: float
    exact: bool
    method: str = ""  # the walk that ran ("auto" resolves per region)
    bounded: bool = True  # False: a wrapped region with an unbounded ensemble (C is NaN)
    whole: bool = False  # the whole system: the packing's one run, shared with its q0
    steps: int = 0  # main-run steps per chain of this region's run
    setup_seconds: float = 0.0  # of ``seconds``: the region, its null space and rounding
    sampling_seconds: float = 0.0  # of ``seconds``: the walk (burn-in included)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record."""
        d = asdict(self)
        d["center"] = list(self.center)
        return d


_SAMPLE_FIELDS = tuple(f.name for f in fields(RegionSample))
"""The fields of a :class:`RegionSample`: the columns of :meth:`CorrelationSweep.column`."""


@dataclass
class CorrelationSweep:
    """Per-region records, per-packing ``q0`` and the averages per size."""

    sizes: NDArray[np.float64]
    records: list[RegionSample]
    q0: list[dict]
    method: str
    seconds: float
    summary: list[dict] = field(default_factory=list)
    bias: str = "flat"

    def __repr__(self) -> str:
        packings = len({q["packing"] for q in self.q0} | {r.packing for r in self.records})
        centres = len({(r.packing, r.center) for r in self.records})
        return (f"CorrelationSweep(sizes={len(self.sizes)}, packings={packings},"
                f" centers={centres}, records={len(self.records)}, method={self.method!r},"
                f" bias={self.bias!r}, {self.seconds:.3g} s)")

    def column(self, name: str) -> NDArray:
        """One field of every record as an array (one value per record), e.g.
        ``sweep.column("C")``; ``"center"`` has one row per record, ``"center_x"`` and
        ``"center_y"`` its coordinates (the columns of :meth:`to_frame`).

        Raises
        ------
        ParameterError
            An unknown column.
        """
        if name in ("center_x", "center_y"):
            return np.array([r.center["xy".index(name[-1])] for r in self.records], float)
        if name not in _SAMPLE_FIELDS:
            raise ParameterError(f"no column {name!r}; the columns are"
                                 f" {', '.join(_SAMPLE_FIELDS)}, center_x, center_y")
        if name == "center":
            return np.array([r.center for r in self.records], float).reshape(-1, 2)
        return np.array([getattr(r, name) for r in self.records])

    def to_frame(self):
        """The records as a ``pandas.DataFrame``: one row per (packing, centre, size), the
        :class:`RegionSample` fields as columns, the centre as ``center_x``, ``center_y``."""
        import pandas as pd

        names = [n for n in _SAMPLE_FIELDS if n != "center"]
        frame = pd.DataFrame({n: self.column(n) for n in names}, columns=names)
        at = names.index("packing") + 1
        frame.insert(at, "center_x", self.column("center_x"))
        frame.insert(at + 1, "center_y", self.column("center_y"))
        return frame

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``summary`` (one row per size), ``q0``, ``records``."""
        return {"method": self.method, "bias": self.bias, "sizes": self.sizes.tolist(),
                "seconds": self.seconds,
                "q0": self.q0, "summary": self.summary,
                "records": [r.to_dict() for r in self.records]}


def _mean_se(values: NDArray, terms: list[dict[Any, float]], ses: dict[Any, float],
             packings: NDArray) -> tuple[float, float, float]:
    """Mean of ``values`` over the regions with ``se_sampling`` and ``se_total`` (module
    docstring): ``terms[i]`` maps each run of region ``i`` to its coefficient, ``ses`` each
    run to its standard error, ``packings[i]`` is the region's packing.

    Examples
    --------
    Two regions of one packing minus its q0 (se 0.3): the q0 error is counted once.

    >>> terms = [{"a": 1.0, "q": -1.0}, {"b": 1.0, "q": -1.0}]
    >>> ses = {"a": 0.4, "b": 0.4, "q": 0.3}
    >>> m, se_s, se_t = _mean_se(np.array([0.1, 0.3]), terms, ses, np.array([0, 0]))
    >>> bool(np.isclose(se_s**2, (0.4**2 + 0.4**2 + 2**2 * 0.3**2) / 2**2))
    True
    >>> bool(np.isclose(se_t**2, np.var([0.1, 0.3], ddof=1) / 2 + 0.3**2))
    True
    """
    g = len(values)
    mean = float(np.mean(values))
    coef: dict[Any, float] = {}
    uses: dict[Any, int] = {}
    for t in terms:
        for run, c in t.items():
            coef[run] = coef.get(run, 0.0) + c / g
            uses[run] = uses.get(run, 0) + 1
    se_s = float(np.sqrt(sum(c * c * ses[r] ** 2 for r, c in coef.items())))
    groups = np.unique(packings)
    if len(groups) >= 2:
        w = np.array([np.mean(packings == p) for p in groups])
        m = np.array([np.mean(values[packings == p]) for p in groups])
        P = len(groups)
        se_t = float(np.sqrt(P / (P - 1) * np.sum(w**2 * (m - mean) ** 2)))
    elif g > 1:
        shared = sum(c * c * ses[r] ** 2 for r, c in coef.items() if uses[r] > 1)
        se_t = float(np.sqrt(np.var(values, ddof=1) / g + shared))
    else:
        se_t = float("nan")
    return mean, se_s, se_t


def _summarize(sizes: NDArray, records: list[RegionSample], q0: list[dict]) -> list[dict]:
    """One row per size; ``connected_reliable`` needs every region of the row and every q0
    it subtracts to be reliable (an unreliable q0 never feeds a value marked reliable).
    Errors: the module docstring (a packing's q0 and whole-system run counted once)."""
    q0_of = {q["packing"]: q for q in q0}
    rows = []
    for R in sizes:
        at_size = [r for r in records if r.size == R]
        recs = [r for r in at_size if r.bounded]
        if not at_size:
            continue
        if not recs:  # every region of this size wraps with an unbounded ensemble
            row = _nan_row(float(R), len(at_size), rows[-1] if rows else None)
            row["n_contacts"] = float(np.mean([r.n_contacts for r in at_size]))
            row["nullity"] = float(np.mean([r.nullity for r in at_size]))
            rows.append(row)
            continue
        # a run: the region's own, or its packing's whole system (shared with q0)
        runs = [("whole", r.packing) if r.whole else ("region", i)
                for i, r in enumerate(recs)]
        own = [{run: 1.0} for run in runs]
        conn_terms = []
        for run, r in zip(runs, recs, strict=True):
            t = {run: 1.0}
            q0_run = ("whole", r.packing)
            t[q0_run] = t.get(q0_run, 0.0) - 1.0
            conn_terms.append({k: v for k, v in t.items() if v != 0.0})
        C_ses = {("whole", g): q["C_se"] for g, q in q0_of.items()}
        C_ses |= {run: r.C_se for run, r in zip(runs, recs, strict=True)}
        eb_ses = {run: r.eta_bar2_se for run, r in zip(runs, recs, strict=True)}
        packs = np.array([r.packing for r in recs])
        C = np.array([r.C for r in recs])
        conn = np.array([0.0 if r.whole and np.isfinite(q0_of[r.packing]["C"])
                         else r.C - q0_of[r.packing]["C"] for r in recs])
        eb = np.array([r.eta_bar2 for r in recs])
        c_mean, c_ses, c_set = _mean_se(C, own, C_ses, packs)
        k_mean, k_ses, k_set = _mean_se(conn, conn_terms, C_ses, packs)
        e_mean, e_ses, e_set = _mean_se(eb, own, eb_ses, packs)
        model = np.array([r.C_model for r in recs])
        _, _, m_set = _mean_se(model, [{} for _ in recs], {}, packs)
        rows.append({
            "size": float(R), "regions": len(recs), "unbounded": len(at_size) - len(recs),
            "n_contacts": float(np.mean([r.n_contacts for r in recs])),
            "nullity": float(np.mean([r.nullity for r in recs])),
            "C": c_mean, "C_se_sampling": c_ses, "C_se_total": c_set,
            "connected": k_mean, "connected_se_sampling": k_ses, "connected_se_total": k_set,
            "eta_bar2": e_mean, "eta_bar2_se_sampling": e_ses, "eta_bar2_se_total": e_set,
            "C_model": float(model.mean()),
            "C_model_se_total": m_set,
            "C_model_nominal": float(np.mean([r.C_model_nominal for r in recs])),
            "samples": int(sum(r.samples for r in recs)),
            "seconds": float(sum(r.seconds for r in recs)),
            "all_reliable": bool(all(r.reliable for r in recs)),
            "connected_reliable": bool(all(r.reliable and q0_of[r.packing]["reliable"]
                                           for r in recs)),
        })
    return rows


def _nan_row(size: float, unbounded: int, like: dict | None) -> dict:
    """A summary row of a size whose every region has an unbounded ensemble."""
    keys = like.keys() if like else ("C", "C_se_sampling", "C_se_total", "connected")
    row = {k: float("nan") for k in keys}
    row.update(size=size, regions=0, unbounded=unbounded, samples=0, seconds=0.0,
               all_reliable=False, connected_reliable=False)
    return row


def _record(g: int, center, size: float, counts, result: SampleResult, fscale: float,
            seconds: float, whole: bool = False, frictional: bool = False) -> RegionSample:
    n, m, dn = int(counts.n_contacts), int(counts.n_grains), int(counts.nullity)
    # the counting model on the unknowns: two per sticking contact with friction, and the
    # model's own nominal count (3 rows per grain)
    n_model = int(result.n_contacts) if frictional else n
    dn_nominal = max(int(counts.nominal_nullity), 0) if frictional else max(n - min(2 * m, n), 0)
    eta2, eta2_se = result.estimates["eta2"].mean, result.estimates["eta2"].se
    return RegionSample(
        packing=g, center=(float(center[0]), float(center[1])), size=float(size),
        n_contacts=n, n_grains=m, nullity=dn, nullity_sampled=result.nullity,
        C=result.C.mean, C_se=result.C.se, eta=result.eta.mean, eta_se=result.eta.se,
        eta2=eta2, eta2_se=eta2_se, eta_bar2=eta2 / fscale**2, eta_bar2_se=eta2_se / fscale**2,
        C_model=float(model_C(n_model, dn)),
        C_model_nominal=float(model_C(n_model, min(dn_nominal, n_model))),
        ess=result.C.ess, rhat=result.C.rhat, reliable=result.reliable,
        samples=result.samples, seconds=seconds, exact=result.exact, method=result.method,
        whole=whole, steps=result.steps, setup_seconds=result.setup_seconds,
        sampling_seconds=result.sampling_seconds)


@dataclass
class _Region:
    """One sampler run of the sweep: packing ``g``, centre, counts, seed (``task``)."""

    g: int
    net: ContactNetwork
    center: NDArray[np.float64]
    counts: Any
    task: int
    whole: bool = False


def _plan(nets: list[ContactNetwork], sizes: NDArray, center: ArrayLike | None,
          centers: ArrayLike | None, centers_random: int | None, seed: int,
          q0: bool) -> list[_Region]:
    """Every region to sample (per packing its whole system for q0 first), with its exact
    counts. Builds no polytope: bad sizes or centres raise here, before any sampling."""
    rng = np.random.default_rng(seed)
    regions: list[_Region] = []
    task = 0  # numbers every (packing, centre, size) in order: it seeds that region's chains
    for g, net in enumerate(nets):
        if net.n_contacts == 0:
            continue
        box = net.packing.box
        cs = resolve_centers(net, center, centers, centers_random, rng)
        if q0:
            task += 1
            whole = sweep_nullity(net, [float(box.max())], box / 2).records[0]
            regions.append(_Region(g, net, box / 2, whole, task, whole=True))
        records = [(c, r) for c in cs for r in sweep_nullity(net, sizes, c).records]
        regions += [_Region(g, net, c, r, task + k + 1)
                    for k, (c, r) in enumerate(records) if r.n_interior > 0]
        task += len(records)
    return regions


def _check_costs(regions: list[_Region], limit: float | None, method: str,
                 force: bool, order: int = 0, chains: int = 0) -> None:
    """Refuse the sweep before any sampling when a region's set-up is estimated above the
    per-region time budget (:mod:`rigidpts.sampling.budget`); ``force``: the samplers warn."""
    if limit is None or force:
        return
    rounding = method_rounds(method)
    over = []
    for r in regions:
        gram = engine_for(method, int(r.counts.nullity), order).gram_matrix
        est = estimate_setup(r.counts.n_contacts, r.counts.nullity, rounding=rounding,
                             sparse=True, gram=gram, chains=chains,
                             dim=r.net.packing.dim).total
        if est > limit:
            over.append((est, r))
    if over:
        est, r = max(over, key=lambda x: x[0])
        where = ("the whole system" if r.whole else
                 f"R = {float(r.counts.size):g} at ({float(r.center[0]):.4g},"
                 f" {float(r.center[1]):.4g})")
        raise ParameterError(
            f"correlate: the set-up of {len(over)} of {len(regions)} regions is estimated"
            f" above the time budget of {limit:g} s per region; the worst, {where} of packing"
            f" {r.g} (n = {int(r.counts.n_contacts)}, dn = {int(r.counts.nullity)}), at"
            f" {est:.3g} s. Give seconds >= {1.5 * est:.2g}, a budget in steps, smaller"
            " sizes, or force=True to run anyway")


def run_region(sampler: Sampler, seconds: float | None, target_se: float | None,
               steps: int | None, *, whole: bool) -> SampleResult:
    """One region's run under its budget; the whole system (q0, which enters every connected
    value of its packing) goes on if it is not reliable at ``seconds``, stopping as soon as
    it is, up to :data:`Q0_EXTENSION` times ``seconds`` in all (``extended = True``). A budget
    in steps is a contract and is never extended."""
    res = sampler.run(seconds=seconds, target_se=target_se, steps=steps)
    if whole and not res.reliable and not res.exact and seconds is not None and steps is None:
        res = sampler.run(seconds=Q0_EXTENSION * seconds, target_se=target_se,
                          until_reliable=True)
        res.extended = True
    return res


def _sample(r: _Region, options: dict[str, Any], seed: int, budget: Budget,
            warm: NDArray | None = None) -> tuple[SampleResult, float, NDArray | None]:
    """One region's run; also its chains' last networks on every contact of the packing
    (``f0`` outside the region), the warm start of the next nested size."""
    t0 = time.perf_counter()
    size = float(r.net.packing.box.max()) if r.whole else float(r.counts.size)
    system = build_system(r.net, size, r.center)
    start = None
    columns = r.net.unknowns(system.contacts)  # the contacts themselves without friction
    if warm is not None and not system.is_whole:  # the whole system also fixes the stress
        start = warm[:, columns]
    sampler = Sampler.from_system(system, seed=seed + 1000003 * r.task, start=start,
                                  **options)
    t0 += sampler.load_kernels()  # a cold cache compiles here: not the region's time
    # building the region is set-up too: it counts against the region's time budget
    sampler.setup_seconds += time.perf_counter() - t0
    res = run_region(sampler, budget.seconds, budget.target_se, budget.steps, whole=r.whole)
    last = None
    if sampler.engine is not None:
        last = np.tile(r.net.unknown_forces, (sampler.K, 1))
        last[:, columns] = sampler.current_networks()
    elif warm is not None:
        last = warm  # dn = 0: the region's forces are f0, the earlier states still hold
    return res, time.perf_counter() - t0, last


def _run_regions(regions: list[_Region], options: dict[str, Any], seed: int, budget: Budget,
                 progress: bool, warm_start: bool = True,
                 replayed: dict[tuple, int] | None = None
                 ) -> tuple[list[RegionSample], list[dict]]:
    """Sample every region in order (``options``: the Sampler's keywords): the sub-region
    records and the q0 rows.

    With ``warm_start``, each size of a (packing, centre) starts its chains from the last
    states of the previous, smaller size, extended by ``f0`` (a point of the larger
    polytope: a null vector of a nested smaller region, padded with zeros, is one of the
    larger region's). ``replayed``: per region (:func:`_region_key`), the steps to run
    instead of ``budget``."""
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(regions), desc="correlate", unit="region", leave=False)
    records: list[RegionSample] = []
    q0_rows: list[dict] = []
    whole_run: dict[int, tuple[SampleResult, float]] = {}  # per packing: its whole system
    warm, warm_key = None, None
    try:
        for r in regions:
            key = (r.g, tuple(np.asarray(r.center, dtype=float).tolist()))
            if not warm_start or r.whole or key != warm_key:
                warm, warm_key = None, key
            is_whole = r.whole or bool(r.counts.whole)
            if is_whole and r.g in whole_run:
                # the whole system does not depend on the centre: sampled once per packing
                # (q0 and every whole-system size share it, so there connected = 0 exactly)
                res, secs = whole_run[r.g]
            else:
                if replayed is not None:  # the steps an earlier sweep ran here
                    key_r = _region_key(r.g, r.center, None if r.whole else r.counts.size)
                    budget = Budget(steps=max(replayed[key_r], 1))
                try:
                    res, secs, last = _sample(r, options, seed, budget, warm)
                except UnboundedEnsembleError:  # a wrapped region: C(R) is not defined
                    records.append(_unbounded_record(r))
                    if bar is not None:
                        bar.update()
                    continue
                if not r.whole:
                    warm = last
                if is_whole:
                    whole_run[r.g] = (res, secs)
            if r.whole:
                q0_rows.append({"packing": r.g, "C": res.C.mean, "C_se": res.C.se,
                                "nullity": res.nullity, "samples": res.samples,
                                "steps": res.steps,
                                "seconds": secs, "setup_seconds": res.setup_seconds,
                                "sampling_seconds": res.sampling_seconds,
                                "reliable": bool(res.reliable),
                                "method": res.method,
                                "extended": res.extended})
            else:
                records.append(_checked_record(r, res, secs))
            if bar is not None:
                bar.update()
                bar.set_postfix(R="whole" if r.whole else f"{r.counts.size:g}",
                                C=f"{res.C.mean:.4f}")
    finally:
        if bar is not None:
            bar.close()
    return records, q0_rows


def _unbounded_record(r: _Region) -> RegionSample:
    """A wrapped region whose ensemble is unbounded: counts, and NaN for every estimate."""
    nan = float("nan")
    c = r.counts
    return RegionSample(
        packing=r.g, center=(float(r.center[0]), float(r.center[1])), size=float(c.size),
        n_contacts=int(c.n_contacts), n_grains=int(c.n_grains), nullity=int(c.nullity),
        nullity_sampled=0, C=nan, C_se=nan, eta=nan, eta_se=nan, eta2=nan, eta2_se=nan,
        eta_bar2=nan, eta_bar2_se=nan, C_model=nan, C_model_nominal=nan, ess=nan, rhat=nan,
        reliable=False, samples=0, seconds=0.0, exact=False, method="", bounded=False)


def _checked_record(r: _Region, res: SampleResult, seconds: float) -> RegionSample:
    # a frictional region's contacts tied to their cone (res.tied) each take one dimension
    if not r.counts.nullity - res.tied <= res.nullity <= r.counts.nullity:
        warnings.warn(f"R = {r.counts.size:g}: the numeric null space has dimension"
                      f" {res.nullity}, the exact rank says {r.counts.nullity}",
                      RuntimeWarning, stacklevel=4)
    return _record(r.g, r.center, r.counts.size, r.counts, res, float(r.net.force.mean()),
                   seconds, whole=bool(r.counts.whole),
                   frictional=not r.net.grains.nonnegative_unknowns)


def correlate(
    networks: ContactNetwork | Sequence[ContactNetwork],
    sizes: ArrayLike,
    centers: ArrayLike | None = None,
    *,
    center: ArrayLike | None = None,
    centers_random: int | None = None,
    method: str = "auto",
    chains: int = 4,
    seconds: float | None = None,
    target_se: float | None = None,
    steps: int | None = None,
    seed: int = 0,
    progress: bool = False,
    q0: bool = True,
    force: bool = False,
    warm_start: bool = True,
    parallel: bool = False,
    bias: str | Bias | None = None,
    replay: CorrelationSweep | dict[str, Any] | None = None,
    blas_threads: int | None = None,
) -> CorrelationSweep:
    """Sample ``C(R)`` and ``eta(R)`` for every size, centre and packing, and average.

    Parameters
    ----------
    networks : ContactNetwork or sequence of them
        The packings (MS) to average over.
    sizes : array_like
        Sizes ``R``; a size ``>= max(L)`` is the whole system.
    centers : array_like (K, 2), optional
        Centres used on every packing (default: the box centre); a count ``k`` is
        ``centers_random=k``.
    center : array_like (2,), optional
        Instead: one centre (the name :func:`~rigidpts.nullity.sweep_nullity` has).
    centers_random : int, optional
        Instead: this many (``>= 1``) uniformly random centres per packing (seeded by
        ``seed``): the first packing's are the centres
        ``sweep_nullity(..., centers_random=k, seed=seed)`` uses
        (:func:`~rigidpts.nullity.resolve_centers`, one generator for all packings).
    method, chains : sampler settings.
    seconds, target_se, steps : budget of *each* region's run, validated by
        :func:`~rigidpts.sampling.check_budget` (see :meth:`Sampler.run`;
        ``seconds`` and ``target_se`` together: whichever comes first).
    seed : int
        Seeds the centres and every region's chains.
    progress : bool
        A tqdm bar on stderr.
    q0 : bool
        Sample the whole system of each packing for ``q0`` and the connected function.
    force : bool
        Sample even regions whose set-up is estimated above the time budget (each warns
        with a :class:`~rigidpts.sampling.budget.BudgetWarning`).
    warm_start : bool
        Start each size's chains from the last states of the previous size at the same
        centre, extended by ``f0`` (the paper continued its walk as ``R`` grew); the
        burn-in is still discarded and the convergence diagnosed. ``False``: every size
        starts at its analytic centre.
    parallel : bool
        Run each region's chains in numba threads (see :class:`Sampler`).
    blas_threads : int, optional
        BLAS threads of every region's set-up (see :class:`Sampler` and
        :mod:`rigidpts.sampling.blas`; default: the environment's policy, one thread).
    bias : str or Bias, optional
        The measure of every region's ensemble (:mod:`rigidpts.sampling.bias`), built on
        each region (``fbar`` and, for ``shear``, ``Sxy`` and ``V`` are the region's own);
        default flat. ``q0`` is sampled under the same measure.
    replay : CorrelationSweep or dict, optional
        An earlier sweep (or its :meth:`CorrelationSweep.to_dict`, e.g. read back from
        ``rigidpts correlate --json``): every region, and q0, runs the steps that sweep
        recorded for it, so that the same arguments and ``seed`` reproduce a time-budgeted
        sweep exactly. No ``seconds``, ``steps`` or ``target_se`` then.

    Returns
    -------
    CorrelationSweep
        ``q0`` entries carry ``reliable`` (the whole-system run's reliability; ``False``
        when ``q0=False``), ``extended`` (with a time budget, a whole-system run not
        reliable at ``seconds`` goes on until it is, up to :data:`Q0_EXTENSION` times
        ``seconds``) and ``steps``; summary rows carry ``all_reliable`` (every region of
        the row) and ``connected_reliable`` (``all_reliable`` and every q0 the row used),
        and errors with each packing's q0 counted once (module docstring).

    Warns
    -----
    ReliabilityWarning
        A q0 still not reliable at the end of its (extended) budget, one per packing; and
        one for the regions that are not reliable, with their count and an example.

    Raises
    ------
    ParameterError
        A bad budget, method, chain or centre count, more than one of ``center``,
        ``centers`` and ``centers_random``, or (unless ``force``) a region whose
        set-up is estimated above the time budget: all before any sampling.
    RegionError
        A size or centre that cannot be built (before any sampling).

    Examples
    --------
    >>> from rigidpts.packing import Packing
    >>> p = Packing([[0.5, 0.5], [1.4, 0.5], [0.9, 1.3]], [0.5, 0.5, 0.5], [6.0, 6.0])
    >>> net = ContactNetwork.from_packing(p)   # three rattlers: nothing to sample
    >>> correlate(net, [2.0], q0=False, steps=100).records
    []
    """
    budget = check_budget(seconds, steps, target_se, required=replay is None)
    if replay is not None and budget != Budget():
        raise ParameterError("replay runs the steps the earlier sweep recorded: give no"
                             " seconds, steps or target_se with it")
    check_options(method, chains, DEFAULT_STEP, "dikin", 0.1, "sokal", "C")
    bias = parse_bias(bias)
    check_method(method, bias.order)  # the walk takes the measure: before any work
    nets = [networks] if isinstance(networks, ContactNetwork) else list(networks)
    for net in nets[:1]:  # the centre arguments, checked before any packing is planned
        resolve_centers(net, center, centers, centers_random, np.random.default_rng(seed))
    sizes = np.asarray(sizes, dtype=float).ravel()
    regions = _plan(nets, sizes, center, centers, centers_random, seed, q0)
    _check_costs(regions, budget.time_limit, method, force, bias.order, chains)
    t_start = time.perf_counter()
    resolve_blas_threads(blas_threads)  # a bad value before any work
    options = {"method": method, "chains": chains, "force": force, "parallel": parallel,
               "bias": None if bias.is_flat else str(bias), "blas_threads": blas_threads}
    replayed = None if replay is None else _replayed_steps(replay, regions)
    records, q0_rows = _run_regions(regions, options, seed, budget, progress, warm_start,
                                    replayed)
    if not q0:  # no whole-system run: no q0, and so no reliable connected value
        q0_rows = [{"packing": g, "C": float("nan"), "C_se": float("nan"), "reliable": False}
                   for g, net in enumerate(nets) if net.n_contacts]
    out = CorrelationSweep(sizes, records, q0_rows, method, time.perf_counter() - t_start,
                           bias=str(bias))
    out.summary = _summarize(sizes, records, q0_rows)
    _warn_unreliable(out, budget if replay is None else Budget(steps=1), q0)
    return out


def _region_key(g: int, center: ArrayLike, size: float | None) -> tuple:
    """A region of a sweep: packing, centre (to 1e-9, as JSON round-trips it) and size
    (``None``: the packing's whole system, q0)."""
    c = tuple(round(float(x), 9) for x in np.asarray(center, dtype=float).ravel())
    return (int(g), None if size is None else round(float(size), 9), c if size else ())


def _replayed_steps(replay: CorrelationSweep | dict[str, Any], regions: list[_Region]
                    ) -> dict[tuple, int]:
    """Per region of this sweep, the steps per chain the replayed sweep ran there."""
    d = replay.to_dict() if isinstance(replay, CorrelationSweep) else replay
    try:
        steps = {_region_key(r["packing"], r["center"], r["size"]): int(r["steps"])
                 for r in d["records"] if r.get("bounded", True)}
        steps |= {_region_key(q["packing"], (), None): int(q["steps"]) for q in d["q0"]
                  if "steps" in q}
    except (KeyError, TypeError, ValueError) as err:
        raise ParameterError(f"replay: not a correlation sweep with recorded steps ({err!r})"
                             ) from None
    out = {}
    for r in regions:
        key = _region_key(r.g, r.center, None if r.whole else r.counts.size)
        if key not in steps:
            what = ("q0" if r.whole else f"R = {r.counts.size:g} at"
                    f" ({r.center[0]:.6g}, {r.center[1]:.6g})")
            raise ParameterError(f"replay: the earlier sweep has no {what} of packing {r.g}:"
                                 " give the same files, sizes, centres and seed")
        out[key] = steps[key]
    return out


def _warn_unreliable(sweep: CorrelationSweep, budget: Budget, q0: bool) -> None:
    """One :class:`ReliabilityWarning` per unreliable q0 and one for the unreliable regions."""
    how = ("give a larger seconds or a target_se" if budget.steps is None
           else "give more steps")
    for q in sweep.q0 if q0 else ():
        if not q["reliable"]:
            after = (f" after its extended budget ({Q0_EXTENSION:g} x {budget.seconds:g} s)"
                     if q.get("extended") else "")
            warnings.warn(
                f"q0 of packing {q['packing']} is not reliable{after}: {q['samples']} states"
                f" in {q['seconds']:.3g} s, C = {q['C']:.6f} +- {q['C_se']:.1e} (its error"
                f" bar cannot be trusted, nor the connected values of that packing); {how}",
                ReliabilityWarning, stacklevel=3)
    bad = [r for r in sweep.records if r.bounded and not r.reliable]
    if bad:
        worst = max(bad, key=lambda r: r.nullity)
        warnings.warn(
            f"{len(bad)} of {sum(r.bounded for r in sweep.records)} regions are not reliable"
            f" (e.g. R = {worst.size:g} at ({worst.center[0]:.4g}, {worst.center[1]:.4g}) of"
            f" packing {worst.packing}, dn = {worst.nullity}, {worst.samples} states):"
            f" their error bars cannot be trusted (rows with all_reliable = False); {how}",
            ReliabilityWarning, stacklevel=3)
