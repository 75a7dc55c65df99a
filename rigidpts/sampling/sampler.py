"""The sampler object: preparation, pilot rounding, run to a target SE or a time budget.

A :class:`Sampler` owns ``K`` chains of one method on one prepared polytope. :meth:`run`
advances them in chunks that grow geometrically; after each chunk it discards the burn-in,
estimates every observable with its error (:func:`rigidpts.sampling.diagnostics.summarize`)
and appends ``(seconds, C, se)`` to the trace. It stops at the first of: the time budget,
the target standard error of the chosen observable (only once that error is *reliable*:
``N >= 50 tau`` per chain and split R-hat below ``max_rhat``), or a number of steps.

Clock: ``seconds`` counts everything from the start of the preparation (face LP, null space,
interior point), the pilot and rounding, and all sampling including burn-in.

The budget is the contract (:mod:`rigidpts.sampling.budget`): :meth:`Sampler.run` checks
its budget, then estimates the set-up from the problem size before doing it, and refuses
one estimated above a time budget (``ParameterError``; ``force=True``: a ``BudgetWarning``).
So :meth:`Sampler.from_arrays` only validates the arrays; the first run prepares the
polytope, and that time counts in its ``seconds``.

Burn-in rule: the first ``burn_fraction`` (default 10 %) of every chain's records is
discarded at every evaluation, so the discarded part grows with the run.

Records: block means of ``block_len`` states. When a chain has more than ``max_records``
records, neighbouring pairs are merged and ``block_len`` doubles (memory stays bounded; the
estimators work on block means, and the per-state variance is kept from the sums of
squares, so the ESS is in states whatever the block length).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solve_triangular

from rigidpts.sampling._kernels import OBSERVABLES, Engine
from rigidpts.sampling.budget import (
    METHODS,
    Budget,
    SetupEstimate,
    check_budget,
    check_options,
    check_setup,
    estimate_setup,
)
from rigidpts.sampling.chr import CoordinateHitAndRun
from rigidpts.sampling.diagnostics import Estimate, summarize
from rigidpts.sampling.hit_and_run import HitAndRun
from rigidpts.sampling.polytope import (
    Polytope,
    Rounding,
    analytic_center,
    prepare_polytope,
    rounding_from_hessian,
    rounding_from_samples,
    validate_problem,
)
from rigidpts.sampling.random_walk import DEFAULT_STEP, RandomWalk
from rigidpts.sampling.result import SampleResult

__all__ = [
    "load_kernels", "METHODS", "SampleResult", "Sampler", "check_options"]

ENGINES: dict[str, type[Engine]] = {
    "chr": CoordinateHitAndRun, "hit-and-run": HitAndRun, "random-walk": RandomWalk,
}
DEFAULT_PILOT = (200,)  # sweeps (dn steps each) per chain of each covariance pilot stage
SNAPSHOTS_PER_SWEEP = 8


@dataclass(frozen=True)
class _Problem:
    """``{f >= 0 : A f = b}`` validated but not prepared yet (prepared by the first run)."""

    A: sp.csr_matrix
    b: NDArray[np.float64]
    f0: NDArray[np.float64] | None
    face: str

    @property
    def nullity_bound(self) -> int:
        """``n - m <= dn``: a lower bound on the dimension, known before any factorisation."""
        return max(self.A.shape[1] - self.A.shape[0], 0)


class Sampler:
    """``K`` chains of ``method`` on ``{f >= 0 : A f = b}`` with the flat measure.

    Parameters
    ----------
    polytope : Polytope
        From :func:`~rigidpts.sampling.polytope.prepare_polytope` (or use
        :meth:`from_arrays` / :meth:`from_system`).
    method : {"chr", "hit-and-run", "random-walk"}
    chains : int
    seed : int, optional
        Seeds every chain (``numpy.random.SeedSequence(seed).spawn(chains)``).
    step : float
        ``random-walk`` only: half-width of the coefficient increments, in units of the mean
        contact force (the paper's ``c = 0.05``).
    rounding : {"dikin", "pilot", "none"}
        ``chr`` and ``hit-and-run``: ``"dikin"`` (default) rounds with the Dikin ellipsoid
        at the analytic centre and starts the chains there; ``"pilot"`` then refines it with
        the covariance of pilot runs; ``"none"`` uses the orthonormal basis from ``f0``.
        ``random-walk`` always uses the orthonormal basis and starts at ``f0``.
    pilot : tuple of int
        Sweeps (``dn`` steps) per chain of each covariance pilot stage (``"pilot"``
        rounding); the pilot's states are discarded.
    burn_fraction : float
        Fraction of each chain's records discarded at every evaluation.
    parallel : bool
        Run the chains in numba threads (``prange``); results are identical.
    keep_forces : bool
        Keep snapshots of every force, for per-contact means and errors.
    force : bool
        Default of :meth:`run`'s ``force``: run even when the set-up is estimated above
        the time budget (with a :class:`~rigidpts.sampling.budget.BudgetWarning`).

    Examples
    --------
    The simplex ``{f >= 0 : f1 + f2 + f3 = 1}``: ``E f_i = 1/3``.

    >>> s = Sampler.from_arrays(np.ones((1, 3)), [1.0], method="chr", seed=1, keep_forces=True)
    >>> r = s.run(steps=20000)
    >>> bool(np.all(np.abs(r.forces_mean - 1 / 3) < 5 * r.forces_se))
    True
    """

    def __init__(self, polytope: Polytope | _Problem, method: str = "chr", *, chains: int = 4,
                 seed: int | None = None, step: float = DEFAULT_STEP, rounding: str = "dikin",
                 pilot: tuple[int, ...] = DEFAULT_PILOT, burn_fraction: float = 0.1,
                 refresh: int | None = None, parallel: bool = False, keep_forces: bool = False,
                 window: str = "sokal", max_records: int = 4096, max_rhat: float = 1.05,
                 observable: str = "C", force: bool = False):
        check_options(method, chains, step, rounding, burn_fraction, window, observable)
        prepared = isinstance(polytope, Polytope)
        self._poly: Polytope | None = polytope if prepared else None
        self._problem: _Problem | None = None if prepared else polytope
        self.force = bool(force)
        self.method = method
        self.K = int(chains)
        self.seed = seed
        self.rngs = [np.random.default_rng(s) for s in
                     np.random.SeedSequence(seed).spawn(self.K)]
        self.step = float(step)
        self.rounding_mode = rounding
        self.pilot = tuple(int(p) for p in pilot)
        self.burn_fraction = float(burn_fraction)
        self.refresh = refresh
        self.parallel = parallel
        self.keep_forces = keep_forces
        self.window = window
        self.max_records = max(int(max_records), 64) // 2 * 2
        self.max_rhat = float(max_rhat)
        self.observable = observable
        self.setup_seconds = polytope.setup_seconds if prepared else 0.0
        self.sampling_seconds = 0.0
        self.pilot_samples = 0
        self.engine: Engine | None = None
        self.rounding: Rounding | None = None
        self._mean = self._sq = self._fsnap = None
        self.block_len = 1
        self.trace: list[tuple[float, float, float]] = []

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_arrays(cls, A: Any, b: ArrayLike, f0: ArrayLike | None = None, method: str = "chr",
                    *, face: str = "auto", **kw: Any) -> Sampler:
        """A sampler on ``{f >= 0 : A f = b}``: the arrays are checked now, the polytope is
        prepared (timed, after the budget check) by the first :meth:`run`.

        Raises
        ------
        ValueError
            Shapes that do not match, non-finite entries, a bad keyword (see the class).
        """
        return cls(_Problem(*validate_problem(A, b, f0, face), face), method, **kw)

    @classmethod
    def from_system(cls, system: Any, method: str = "chr", **kw) -> Sampler:
        """A sampler for a :class:`~rigidpts.system.ForceBalanceSystem`: reference ``f0(R)``."""
        return cls.from_arrays(system.A, system.b, system.f0, method, **kw)

    @property
    def seconds(self) -> float:
        """Total time so far: preparation, pilot and sampling."""
        return self.setup_seconds + self.sampling_seconds

    @property
    def poly(self) -> Polytope:
        """The prepared polytope (prepared now, and timed into the set-up, if deferred)."""
        if self._poly is None:
            self._prepare(None)
        return self._poly

    def _prepare(self, before_svd: Any) -> None:
        t0 = time.perf_counter()
        p = self._problem
        try:
            self._poly = prepare_polytope(p.A, p.b, p.f0, face=p.face, before_svd=before_svd)
        finally:
            self.setup_seconds += time.perf_counter() - t0

    def setup_estimate(self) -> SetupEstimate:
        """Estimated seconds of the set-up still to run (:mod:`rigidpts.sampling.budget`).

        Before the preparation the dimension is not known and its lower bound ``n - m`` is
        used; afterwards the exact ``dn``; zero once the chains are started.

        Examples
        --------
        >>> s = Sampler.from_arrays(np.ones((1, 3)), [1.0])
        >>> e = s.setup_estimate()
        >>> e.n_contacts, e.n_rows, e.nullity, e.total < 0.01
        (3, 1, 2, True)
        """
        if self.engine is not None:
            return estimate_setup(0, 0, prepared=True)
        if self._poly is not None:
            return estimate_setup(self._poly.n_free, self._poly.dn, rounding=self._rounds,
                                  prepared=True)
        A = self._problem.A
        return estimate_setup(A.shape[1], self._problem.nullity_bound, A.shape[0],
                              rounding=self._rounds)

    @property
    def _rounds(self) -> bool:
        """Whether the start computes the analytic centre and a rounding."""
        return self.method != "random-walk" and self.rounding_mode != "none"

    def networks(self) -> NDArray[np.float64]:
        """The kept force-network snapshots on all ``n`` contacts, shape (K, S, n).

        Needs ``keep_forces=True``; one snapshot per record (block end), burn-in included.
        """
        if self._fsnap is None:
            raise ValueError("no snapshots: build the sampler with keep_forces=True and run it")
        return self.engine.embed(self._fsnap)

    def estimate(self, observable: str = "C", burn_fraction: float | None = None) -> Estimate:
        """All chains pooled, with another burn-in fraction if given (e.g. 0: no burn-in)."""
        return self._summaries(observable, burn_fraction, pooled=True)[0]

    def chain_estimates(self, observable: str = "C",
                        burn_fraction: float | None = None) -> list[Estimate]:
        """Each chain analysed on its own, as a single walk would be."""
        return self._summaries(observable, burn_fraction, pooled=False)

    def _summaries(self, observable: str, burn_fraction: float | None,
                   pooled: bool) -> list[Estimate]:
        if self._mean is None:
            raise ValueError("run the sampler first")
        j = OBSERVABLES.index(observable)
        frac = self.burn_fraction if burn_fraction is None else float(burn_fraction)
        burn = int(frac * self._mean.shape[1])
        mean, sq = self._mean[:, burn:, j], self._sq[:, burn:, j]
        groups = [(mean, sq)] if pooled else [(mean[k], sq[k]) for k in range(self.K)]
        return [summarize(m, self.block_len, max(float(q.mean() - m.mean() ** 2), 0.0),
                          self.window) for m, q in groups]

    @property
    def steps(self) -> int:
        """Main-run steps per chain so far."""
        return 0 if self.engine is None else int(self.engine.steps)

    # -- pilot and rounding ---------------------------------------------------------------
    def _make_engine(self, rounding: Rounding, y0: NDArray) -> Engine:
        kw: dict[str, Any] = {"refresh": self.refresh, "parallel": self.parallel}
        if self.method == "random-walk":
            kw["step"] = self.step
        return ENGINES[self.method](self.poly, rounding, y0, self.rngs, **kw)

    def _start(self) -> None:
        t0 = time.perf_counter()
        G, dn = self.poly.G, self.poly.dn
        rounding = Rounding.identity(G)
        y = np.zeros((self.K, dn))
        if self.method != "random-walk" and self.rounding_mode != "none":
            c, H, _ = analytic_center(self.poly.x, G)
            rounding = rounding_from_hessian(H, G)
            y = np.tile(solve_triangular(rounding.T, c, lower=True), (self.K, 1))
            every = max(1, dn // SNAPSHOTS_PER_SWEEP)
            for sweeps in self.pilot if self.rounding_mode == "pilot" else ():
                eng = self._make_engine(rounding, y)
                n_snap = max(2, sweeps * dn // every)
                blocks = eng.advance(n_snap * every, every, keep_y=True)
                self.pilot_samples += eng.steps * self.K
                cs = blocks.y[:, n_snap // 2:, :] @ rounding.T.T
                new = rounding_from_samples(cs.reshape(-1, dn), G)
                # carry the chains over: same points, new coordinates
                y = solve_triangular(new.T, eng.coefficients.T, lower=True).T
                rounding = new
        self.rounding = rounding
        self.engine = self._make_engine(rounding, y)
        self.setup_seconds += time.perf_counter() - t0

    # -- records --------------------------------------------------------------------------
    def _append(self, blocks) -> None:
        if self._mean is None:
            self._mean, self._sq = blocks.mean, blocks.sq
            self._fsnap = blocks.f
        else:
            self._mean = np.concatenate([self._mean, blocks.mean], axis=1)
            self._sq = np.concatenate([self._sq, blocks.sq], axis=1)
            if blocks.f is not None:
                self._fsnap = np.concatenate([self._fsnap, blocks.f], axis=1)
        while self._mean.shape[1] > self.max_records and self._mean.shape[1] % 2 == 0:
            k, r, o = self._mean.shape
            self._mean = self._mean.reshape(k, r // 2, 2, o).mean(axis=2)
            self._sq = self._sq.reshape(k, r // 2, 2, o).mean(axis=2)
            if self._fsnap is not None:
                self._fsnap = self._fsnap[:, 1::2]  # thinning keeps a valid series
            self.block_len *= 2

    def _estimates(self) -> tuple[dict[str, Estimate], int]:
        r = self._mean.shape[1]
        burn = int(self.burn_fraction * r)
        mean, sq = self._mean[:, burn:], self._sq[:, burn:]
        out = {}
        for j, name in enumerate(OBSERVABLES):
            m = float(mean[..., j].mean())
            state_var = max(float(sq[..., j].mean()) - m * m, 0.0)
            out[name] = summarize(mean[..., j], self.block_len, state_var, self.window)
        return out, burn * self.block_len

    # -- running --------------------------------------------------------------------------
    def run(self, seconds: float | None = None, target_se: float | None = None,
            steps: int | None = None, *, force: bool | None = None) -> SampleResult:
        """Sample until the time budget, the target SE or the step count is reached.

        Parameters
        ----------
        seconds : float, optional
            Total budget including the set-up already spent (finite, ``> 0``).
        target_se : float, optional
            Stop once the SE of the sampler's ``observable`` (default ``C``) is at most this
            and reliable (finite, ``> 0``). With ``seconds`` too, whichever comes first;
            with neither ``seconds`` nor ``steps``, a safety cap of one hour applies.
        steps : int, optional
            Maximum steps per chain of the main run (an integer ``>= 1``, rounded up to
            whole record pairs).
        force : bool, optional
            Run even when the set-up is estimated above the time budget, with a
            :class:`~rigidpts.sampling.budget.BudgetWarning` (default: the sampler's
            ``force``).

        Raises
        ------
        ParameterError
            A budget outside its domain or no budget at all (before any work), or a set-up
            estimated above the time budget (before that set-up) unless ``force``.
        ValueError
            The first run of a sampler from :meth:`from_arrays` prepares the polytope: an
            empty or unbounded one, or a failed LP (see
            :func:`~rigidpts.sampling.polytope.prepare_polytope`).

        A second call continues the same chains. The first run of a method in a process
        loads its compiled kernels (:func:`load_kernels`) before the clock starts, as an
        import would.
        """
        budget = check_budget(seconds, steps, target_se, required=True)
        if self.engine is None:
            self._setup(budget.time_limit, self.force if force is None else bool(force))
        if self.poly.dn == 0:
            return self._exact()
        return self._sample(budget)

    def _setup(self, limit: float | None, force: bool) -> None:
        """Budget check, preparation (with a second check before an SVD) and rounding."""
        est = self.setup_estimate()
        check_setup(est.total, self.seconds, limit, force=force,
                    what=f"the set-up ({est.n_contacts} contacts, {est.n_rows} equations,"
                         f" dn >= {est.nullity})")
        load_kernels(self.method, self.rounding_mode)  # not timed: like an import
        if self._poly is None:
            t0 = time.perf_counter()

            def before_svd(m: int, n: int) -> None:
                e = estimate_setup(n, est.nullity, m, rounding=self._rounds)
                check_setup(e.svd + e.start, self.seconds + time.perf_counter() - t0, limit,
                            force=force, what=f"the SVD null space of the {m} x {n} matrix"
                            " (its Gram spectrum is not clean) and the rounding")

            self._prepare(before_svd if limit is not None else None)
        if self._poly.dn > 0:
            self._start()
            self.block_len = self._initial_block()

    def _sample(self, budget: Budget) -> SampleResult:
        seconds, target_se, steps = budget.time_limit, budget.target_se, budget.steps
        eng = self.engine
        start_steps = eng.steps
        chunk = 32 * self.block_len
        converged = False
        while True:
            if steps is not None:
                chunk = min(chunk, steps - (eng.steps - start_steps))
            if seconds is not None and eng.steps > start_steps:
                rate = eng.steps / max(self.sampling_seconds, 1e-9)
                chunk = min(chunk, int((seconds - self.seconds) * rate))
            # whole blocks, and an even record count afterwards so that pairs can merge
            have = 0 if self._mean is None else self._mean.shape[1]
            nb = max(1, -(-chunk // self.block_len))
            nb += (have + nb) % 2
            chunk = nb * self.block_len
            t0 = time.perf_counter()
            blocks = eng.advance(chunk, self.block_len, keep_f=self.keep_forces)
            self._append(blocks)
            est, burn = self._estimates()
            self.sampling_seconds += time.perf_counter() - t0
            obs = est[self.observable]
            self.trace.append((self.seconds, est["C"].mean, est["C"].se))
            if target_se is not None and obs.se <= target_se and obs.reliable \
                    and obs.rhat <= self.max_rhat:
                converged = True
                break
            if steps is not None and eng.steps - start_steps >= steps:
                break
            if seconds is not None and self.seconds >= seconds:
                break
            chunk = max(eng.steps // 2, 2 * self.block_len)
            if target_se is not None and obs.se > 0 and obs.reliable:
                need = eng.steps * ((obs.se / target_se) ** 2 - 1.0)
                chunk = int(min(max(need, eng.steps / 4), eng.steps))
        return self._result(est, burn, converged)

    def _initial_block(self) -> int:
        if self.method == "chr":
            return max(1, self.poly.dn)  # one sweep
        if self.method == "random-walk":
            return 16
        return 1

    def _result(self, est: dict[str, Estimate], burn: int, converged: bool) -> SampleResult:
        eng = self.engine
        acceptance = (float(eng.accepted.sum() / (eng.steps * self.K))
                      if self.method == "random-walk" and eng.steps else None)
        fmean = fse = None
        if self._fsnap is not None:
            kept = self._fsnap[:, int(self.burn_fraction * self._fsnap.shape[1]):]
            full = self.engine.embed(kept)
            fmean = full.mean(axis=(0, 1))
            fse = np.zeros(self.poly.n)
            for i in self.poly.free:  # snapshots are single states: block length 1
                fse[i] = summarize(full[..., i], 1, None, self.window).se
        return SampleResult(
            method=self.method, nullity=self.poly.dn, n_contacts=self.poly.n, estimates=est,
            samples=int(eng.steps * self.K), pilot_samples=int(self.pilot_samples),
            seconds=self.seconds, setup_seconds=self.setup_seconds, trace=list(self.trace),
            converged=converged, reliable=bool(est["C"].reliable), burn_in=burn,
            block_len=self.block_len, chains=self.K, acceptance=acceptance,
            rounding_spread=self.rounding.spread if self.rounding else None,
            polytope=self.poly.info(), forces_mean=fmean, forces_se=fse)

    def _exact(self) -> SampleResult:
        """``dn = 0``: the polytope is the point ``f0``; ``C = 1``, ``eta = 0`` exactly."""
        f = self.poly.reference
        mf = float(f.sum() / max(self.poly.n, 1))
        exact = {"C": 1.0, "eta": 0.0, "eta2": 0.0, "mean_force": mf}
        est = {k: Estimate(v, 0.0, 0.0, float("inf"), 0.0, 1.0, 0.0, True)
               for k, v in exact.items()}
        return SampleResult(
            method=self.method, nullity=0, n_contacts=self.poly.n, estimates=est, samples=0,
            pilot_samples=0, seconds=self.seconds, setup_seconds=self.setup_seconds,
            trace=[(self.seconds, 1.0, 0.0)], converged=True, reliable=True, burn_in=0,
            block_len=0, chains=self.K, exact=True, polytope=self.poly.info(),
            forces_mean=f.copy() if self.keep_forces else None,
            forces_se=np.zeros(self.poly.n) if self.keep_forces else None)


_LOADED: set[tuple[str, str]] = set()


def load_kernels(method: str = "chr", rounding: str = "dikin") -> None:
    """Load (compile on a cold cache) the numba kernels of ``method`` once per process.

    :meth:`Sampler.run` calls it before its clock starts, so that a time budget measures the
    sampling, not the one-time loading of machine code (about 0.2 s from the on-disk cache).

    Examples
    --------
    >>> load_kernels("chr")          # idempotent: the second call returns at once
    >>> load_kernels("chr")
    """
    key = (method, rounding)
    if key in _LOADED:
        return
    _LOADED.add(key)
    A, b = np.ones((1, 3)), np.ones(1)  # a triangle: the smallest polytope with dn = 2
    Sampler.from_arrays(A, b, method=method, rounding=rounding, chains=2, seed=0).run(steps=8)
