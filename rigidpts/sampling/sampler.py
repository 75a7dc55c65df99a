"""The sampler object: preparation, pilot rounding, run to a target SE or a time budget.

A :class:`Sampler` owns ``K`` chains of one method on one prepared polytope. :meth:`run`
advances them in chunks that grow geometrically; after each chunk it discards the burn-in,
estimates every observable with its error (:func:`rigidpts.sampling.diagnostics.summarize`)
and appends ``(seconds, C, se)`` to the trace. It stops at the first of: the time budget,
the target standard error of the chosen observable (only once that error is *reliable*:
``N >= 50 tau`` per chain and split R-hat below ``max_rhat``), or a number of steps.

Clock: ``seconds`` counts everything from the start of the preparation (face LP, null space,
interior point), the pilot and rounding, and all sampling including burn-in. Within a chunk
the engine runs its kernel in slices sized by the measured cost per step and stops at the
deadline (:mod:`rigidpts.sampling.slicing`), so a time budget holds however slow one step
is; the set-up runs under the BLAS policy of :mod:`rigidpts.sampling.blas`.

The budget is the contract (:mod:`rigidpts.sampling.budget`): :meth:`Sampler.run` checks
its budget, then estimates the set-up from the problem size before doing it, and refuses
one estimated above a time budget (``ParameterError``; ``force=True``: a ``BudgetWarning``).
So :meth:`Sampler.from_arrays` only validates the arrays; the first run prepares the
polytope, and that time counts in its ``seconds``.

Records and the burn-in rule (the first ``burn_fraction``, default 10 %, of every chain's
records is discarded at every evaluation) are those of
:class:`~rigidpts.sampling.records.ChainRecords`.

Compiled kernels: the first run of a walk in a process loads its numba kernels
(:func:`load_kernels`, by running that walk on a triangle) before its clock starts, so
that no time budget pays for the one-time loading of machine code.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solve_triangular

from rigidpts.errors import ParameterError, UnboundedEnsembleError
from rigidpts.sampling._kernels import Engine
from rigidpts.sampling.bias import (
    BiasTerms,
    bias_terms,
    face_bias,
    frictional_bias_terms,
    parse_bias,
    reference_terms,
)
from rigidpts.sampling.blas import blas_limits, resolve_blas_threads
from rigidpts.sampling.budget import (
    METHODS,
    Budget,
    SetupEstimate,
    check_budget,
    check_options,
    check_setup,
    estimate_setup,
)
from rigidpts.sampling.diagnostics import Estimate, summarize
from rigidpts.sampling.engines import candidates, check_method, engine_for, method_rounds
from rigidpts.sampling.lift import FacetLift, coulomb_lift, lift_facets
from rigidpts.sampling.polytope import (
    Polytope,
    Rounding,
    analytic_center,
    is_bounded,
    prepare_polytope,
    rounding_from_hessian,
    rounding_from_samples,
    validate_problem,
)
from rigidpts.sampling.problem import Problem, resolve_bias, warm_coordinates
from rigidpts.sampling.random_walk import DEFAULT_STEP
from rigidpts.sampling.records import ChainRecords
from rigidpts.sampling.result import SampleResult
from rigidpts.sampling.slicing import (
    check_setup_deadline,
    setup_deadline,
    setup_deadline_time,
    setup_grace,
)

__all__ = [
    "load_kernels", "METHODS", "TIE_FACTOR", "TIE_FLOOR", "SampleResult", "Sampler",
    "check_options"]

CHECK_SECONDS = 2.0
"""Seconds of sampling between two checks of :attr:`Sampler.stop` and calls of
:attr:`Sampler.progress` (when either is set, the chunks are cut to about this length)."""
TIE_FACTOR, TIE_FLOOR = 10.0, 1e-12
"""A sticking contact of a frictional region within ``TIE_FACTOR`` times the packing's own
balance residual (or the region's, or ``TIE_FLOOR``, in the packing's mean normal force,
whichever is largest) of its Coulomb cone is sampled as sliding
(:func:`~rigidpts.sampling.lift.coulomb_lift`, ``tie_within``)."""
DEFAULT_PILOT = (200,)  # sweeps (dn steps each) per chain of each covariance pilot stage
SNAPSHOTS_PER_SWEEP = 8


class Sampler:
    """``K`` chains of ``method`` on ``{f >= 0 : A f = b}`` with the flat or a biased measure.

    Parameters
    ----------
    polytope : Polytope
        From :func:`~rigidpts.sampling.prepare_polytope` (or use
        :meth:`from_arrays` / :meth:`from_system`).
    method : {"auto", "chr", "hit-and-run", "random-walk", "billiard"}
        ``"auto"`` (the default) picks the walk from the dimension once the polytope is
        prepared (:func:`~rigidpts.sampling.engines.engine_for`: ``chr`` below
        ``dn = 6``, ``billiard`` from there); :attr:`method` then names the engine that
        ran (``"hmc"`` for the billiard method under a linear bias),
        :attr:`requested_method` what was asked for. Under ``gauss`` and ``energy`` ``"auto"`` is
        ``chr`` at every dimension (no billiard engine takes a quadratic bias). Any
        method registered in :mod:`rigidpts.sampling.engines` is accepted.
    bias : str, Bias or BiasTerms, optional
        The measure (:mod:`rigidpts.sampling.bias`): ``"flat"`` (default), ``"tilt:BETA"``,
        ``"gauss:BETA"``, ``"energy:BETA"`` or ``"shear:BETA"`` (this one needs the region:
        :meth:`from_system`), or explicit :class:`~rigidpts.sampling.bias.BiasTerms`.
        ``chr`` and ``hit-and-run`` draw each chord's conditional exactly; ``random-walk``
        adds a Metropolis test; ``billiard`` runs the engine ``hmc`` (reflective HMC with
        exact parabolic flights) under ``tilt`` and ``shear`` and refuses ``gauss`` and ``energy``.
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
        Run the chains in numba threads (``prange``, ``NUMBA_NUM_THREADS`` of them);
        results are identical. Off by default: it pays on idle cores only (see
        docs/sampling.md, "Parallel chains"); a loaded machine makes it slower.
    keep_forces : bool
        Keep snapshots of every force, for per-contact means and errors.
    force : bool
        Default of :meth:`run`'s ``force``: run even when the set-up is estimated above
        the time budget (with a :class:`~rigidpts.sampling.budget.BudgetWarning`).
    start : array_like (K, n) or (n,), optional
        Networks on all ``n`` contacts to start the chains from (a warm start, e.g. the
        last states of a smaller nested region extended by ``f0``); each must solve
        ``A f = b`` and be strictly positive on the face. The rounding is computed as
        usual; burn-in is still discarded and diagnosed.
    blas_threads : int, optional
        BLAS threads of the set-up's dense and sparse solves (:mod:`rigidpts.sampling.blas`):
        by default ``RIGIDPTS_BLAS_THREADS`` if set, else 1 (a time budget must hold on a
        loaded machine); ``0`` leaves the BLAS as configured.

    Examples
    --------
    The simplex ``{f >= 0 : f1 + f2 + f3 = 1}``: ``E f_i = 1/3``.

    >>> s = Sampler.from_arrays(np.ones((1, 3)), [1.0], method="chr", seed=1, keep_forces=True)
    >>> r = s.run(steps=20000)
    >>> bool(np.all(np.abs(r.forces_mean - 1 / 3) < 5 * r.forces_se))
    True
    """

    def __init__(self, polytope: Polytope | Problem, method: str = "auto", *, chains: int = 4,
                 seed: int | None = None, step: float = DEFAULT_STEP, rounding: str = "dikin",
                 pilot: tuple[int, ...] = DEFAULT_PILOT, burn_fraction: float = 0.1,
                 refresh: int | None = None, parallel: bool = False, keep_forces: bool = False,
                 window: str = "sokal", max_records: int = 4096, max_rhat: float = 1.05,
                 observable: str = "C", force: bool = False, start: ArrayLike | None = None,
                 bias: Any = None, blas_threads: int | None = None):
        check_options(method, chains, step, rounding, burn_fraction, window, observable)
        resolve_blas_threads(blas_threads)  # a bad value (or environment) before any work
        self.blas_threads = blas_threads
        prepared = isinstance(polytope, Polytope)
        self.bias, self._terms = resolve_bias(bias, polytope.n if prepared
                                              else polytope.A.shape[1])
        self._order = self.bias.order if self._terms is None else self._terms.order
        check_method(method, self._order)  # the walk takes the measure: before any work
        self._poly: Polytope | None = polytope if prepared else None
        self._problem: Problem | None = None if prepared else polytope
        self._dim = None if prepared else polytope.dim  # for the set-up cost model
        self.force = bool(force)
        self.requested_method = method
        self.method = method  # the engine's name once the dimension is known
        self._walk: type[Engine] | None = None
        if prepared:
            self._resolve(polytope.dn)
        self.K = int(chains)
        self.seed = seed
        self.rngs = [np.random.default_rng(s) for s in
                     np.random.SeedSequence(seed).spawn(self.K)]
        self.step = float(step)
        self.rounding_mode = rounding
        self.pilot = tuple(int(p) for p in pilot)
        self.burn_fraction = float(burn_fraction)
        self.refresh = refresh
        self.parallel = bool(parallel)
        self.keep_forces = keep_forces
        self.window = window
        self.records = ChainRecords(max_records)
        self.max_rhat = float(max_rhat)
        self.start = None if start is None else np.atleast_2d(np.asarray(start, dtype=float))
        self.observable = observable
        self.setup_seconds = polytope.setup_seconds if prepared else 0.0
        self.setup_estimated: float | None = None  # the estimate before the first set-up
        self._first_pair = 0.0  # estimated seconds of the first record pair (budget.first)
        self.sampling_seconds = 0.0
        self._evaluation_seconds = 0.0  # the longest evaluation of the records after a chunk
        self.pilot_samples = 0
        self.engine: Engine | None = None
        self.rounding: Rounding | None = None
        self.trace: list[tuple[float, float, float]] = []
        self.stop: Callable[[], bool] | None = None
        self.progress: Callable[[dict[str, Any]], None] | None = None
        self.check_seconds = CHECK_SECONDS
        self.lift: FacetLift | None = None  # general facets: the walks sample the slacks

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_arrays(cls, A: Any, b: ArrayLike, f0: ArrayLike | None = None, method: str = "auto",
                    *, face: str = "auto", pivots: Any = None, check_bounded: bool = False,
                    dim: int | None = None, mean_divisor: float | None = None,
                    **kw: Any) -> Sampler:
        """A sampler on ``{f >= 0 : A f = b}``: the arrays are checked now, the polytope is
        prepared (timed, after the budget check) by the first :meth:`run`.

        ``dim`` is the spatial dimension of the network behind ``A`` (2 or 3), read by the
        set-up cost model (:func:`~rigidpts.sampling.budget.estimate_setup`); None for bare
        arrays. :meth:`from_system` passes it. ``mean_divisor`` divides ``sum f`` in the
        ``mean_force`` observable (default ``n``).

        Raises
        ------
        ValueError
            Shapes that do not match, non-finite entries, a bad keyword (see the class).
        """
        return cls(Problem(*validate_problem(A, b, f0, face), face, pivots, check_bounded, dim,
                           mean_divisor), method, **kw)

    @classmethod
    def from_facets(cls, A: Any, b: ArrayLike, G: Any, h: ArrayLike,
                    x0: ArrayLike | None = None, method: str = "auto", *,
                    scale: ArrayLike | None = None, **kw: Any) -> Sampler:
        """A sampler on a polytope with general facets, ``{x : A x = b, G x <= h}``.

        The walks sample its slacks ``s = D (h - G x) >= 0`` (:mod:`rigidpts.sampling.lift`;
        ``D = diag(scale)``, default ``1 / |g_i|``): every method, the rounding and the
        diagnostics apply unchanged, and the uniform measure on the slacks is the uniform
        measure on the polytope. :meth:`networks`, ``forces_mean`` and ``forces_se`` are the
        points ``x``; the observables ``C`` and ``eta`` are those of the slacks (with ``x0``
        the reference), ``mean_force`` the mean slack. A ``start`` is given as points ``x``.
        The frictionless problem ``{f >= 0 : A f = b}`` (``G = -I``, ``h = 0``, unit scales)
        gives the walks exactly the problem of :meth:`from_arrays`.

        Raises
        ------
        ParameterError
            Bad shapes or values, an unbounded polytope (:func:`~rigidpts.sampling.lift.
            lift_facets`), or a biased measure (defined for frictional regions only,
            through :meth:`from_system`).

        Examples
        --------
        A sticking contact's cone at ``fn = 1``, ``|ft| <= 0.5``: ``ft`` is uniform on
        ``[-0.5, 0.5]``, with variance ``1 / 12``.

        >>> G = np.array([[-0.5, 1.0], [-0.5, -1.0]])
        >>> s = Sampler.from_facets([[1.0, 0.0]], [1.0], G, [0.0, 0.0], seed=1, keep_forces=True)
        >>> r = s.run(steps=4000)
        >>> ft = s.networks()[..., 1]
        >>> bool(np.all(np.abs(ft) <= 0.5 + 1e-12)), abs(float(ft.var()) - 1 / 12) < 0.01
        (True, True)
        """
        return cls._from_lift(lift_facets(A, b, G, h, x0, scale=scale), method, **kw)

    @classmethod
    def _from_lift(cls, lift: FacetLift, method: str, *, slack_bias: BiasTerms | None = None,
                   **kw: Any) -> Sampler:
        """The sampler of the slacks of ``lift``; ``slack_bias``: a measure's terms on the
        slacks (a frictional region's, :func:`~rigidpts.sampling.bias.frictional_bias_terms`)."""
        bias = kw.get("bias")
        if bias is not None and (isinstance(bias, BiasTerms) or not parse_bias(bias).is_flat):
            raise ParameterError("a biased measure on a polytope with general facets is"
                                 " defined for frictional regions (Sampler.from_system), not"
                                 " for bare facets: sample the flat ensemble")
        if slack_bias is not None:
            kw["bias"] = slack_bias
        if kw.get("start") is not None:
            kw["start"] = lift.slacks(np.atleast_2d(np.asarray(kw["start"], dtype=float)))
        s = cls.from_arrays(lift.A, lift.b, lift.reference, method,
                            mean_divisor=lift.mean_divisor, **kw)
        s.lift = lift
        return s

    @classmethod
    def from_system(cls, system: Any, method: str = "auto", **kw) -> Sampler:
        """A sampler for a :class:`~rigidpts.system.ForceBalanceSystem`: reference ``f0(R)``.

        The null space is the sparse projection onto the null space of the pivot rows of
        one exact frontal pass (:func:`rigidpts.rank.exact.exact_basis`), computed in the
        set-up. A region that wraps around the periodic box (not the whole system) is
        checked for boundedness by one LP in the set-up, and an unbounded one raises
        :class:`~rigidpts.errors.UnboundedEnsembleError` before any step. A ``bias`` is
        built on the region (:func:`~rigidpts.sampling.bias_terms`).

        A frictional region (:class:`~rigidpts.grains.FrictionalDisks`) is the polytope
        ``{A f = b, |ft| <= mu fn, fn >= 0}``: the walks sample its Coulomb slacks
        (:func:`~rigidpts.sampling.lift.coulomb_lift`), ``C`` and ``eta`` are those of the
        contact forces ``(fn, ft / mu)`` and ``mean_force`` the mean normal force;
        :meth:`networks` and ``start`` are the unknowns ``(fn, ft)``. At the packing's
        precision (its balance residual, e.g. ``1.5e-8`` mean forces for LAMMPS packings at
        ``P = 1e-3``): a sticking contact nearer to its cone than ten times that precision
        (or than ``1e-11`` mean forces) is sampled as sliding (:data:`TIE_FACTOR`,
        ``Sampler.lift.tied`` counts them), and the region is sampled with the loads its
        reference carries, ``A(R) f0(R)`` (tied), which differ from ``b(R)`` by that
        precision: the packing's own forces are then a point of the polytope. A biased
        measure on a frictional region (``tilt``, ``gauss``, ``shear``) is that of
        :func:`~rigidpts.sampling.bias.frictional_bias_terms`, on the slacks.

        Raises
        ------
        ParameterError
            ``energy:B`` on a frictional region, a sticking contact with ``mu = 0``, or a
            model with tangential unknowns and no Coulomb cones
            (:attr:`~rigidpts.grains.GrainModel.coulomb_cones`).
        """
        model = system.network.grains
        frictional = not model.nonnegative_unknowns
        if frictional and not model.coulomb_cones:
            raise ParameterError(f"the force network ensemble needs every unknown to be a"
                                 f" normal force or bounded by a Coulomb cone; {model.name}"
                                 f" grains have {model.unknowns_per_contact} unknowns per"
                                 " contact and no cone")
        bias = kw.get("bias")
        if (bias is not None and not frictional and not isinstance(bias, BiasTerms)
                and not parse_bias(bias).is_flat):
            kw["bias"] = bias_terms(bias, system)

        def pivots(tied: NDArray | None = None) -> Callable[[], Any]:
            """The exact pivots of the region, found in the set-up; with ``tied`` contacts
            (sampled as sliding, their columns merged) those of that network."""
            def find() -> tuple[NDArray, NDArray]:
                from rigidpts.rank.exact import exact_basis

                network = (_tied_network(system.network, tied)
                           if tied is not None and len(tied) else system.network)
                return exact_basis(network, system.contacts, system.grains,
                                   stress_rows=system.is_whole,
                                   center=system.region.boundary.center)
            return find

        where = {"check_bounded": system.wraps and not system.is_whole,
                 "dim": system.network.packing.dim}
        if frictional:
            # thresholds in the packing's force unit: a region may hold grains whose forces
            # are a millionth of the mean, balanced only to the packing's precision
            unit = float(np.mean(system.network.force)) if system.network.n_contacts else 1.0
            precision = float(system.network.residual) * unit
            off = float(np.max(np.abs(system.A @ system.f0 - system.b), initial=0.0))
            # a sticking contact nearer to its cone than the packing's precision slides
            tie = TIE_FACTOR * max(off, precision, TIE_FLOOR * unit)
            lift = coulomb_lift(system.network, system.contacts, system.A, system.b,
                                system.f0, tie_within=tie)
            # sample the loads the (tied) reference carries: they differ from b(R) by the
            # packing's precision, and the reference is then a point of the polytope
            # (the lift's offset is zero, so its slacks' loads are the loads themselves)
            lift = dataclasses.replace(lift, b=np.asarray(system.A @ lift.x(lift.reference)))
            slack_bias = None
            if isinstance(bias, BiasTerms):
                raise ParameterError("explicit BiasTerms are on the unknowns; a frictional"
                                     " region's walks sample its slacks: give the measure"
                                     " by name (tilt:B, gauss:B, shear:B)")
            if bias is not None and not parse_bias(bias).is_flat:
                slack_bias = frictional_bias_terms(bias, system, lift)
                kw.pop("bias")
            # the rows independent in A are those of the slacks' A X (X one-to-one on each
            # contact): the exact pivots carry over
            return cls._from_lift(lift, method, pivots=pivots(lift.tied_contacts),
                                  slack_bias=slack_bias, **where, **kw)
        return cls.from_arrays(system.A, system.b, system.f0, method, pivots=pivots(), **where,
                               **kw)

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
            if p.check_bounded and not is_bounded(p.A):
                polytope = ("{f >= 0 : A f = b}" if self.lift is None
                            else "{A f = b, |ft| <= mu fn}")
                raise UnboundedEnsembleError(
                    f"the region wraps around the periodic box and its force network ensemble"
                    f" {polytope} is unbounded (compressive self-stresses round the"
                    " torus): C(R) is not defined; take a smaller size or the whole system")
            self._poly = prepare_polytope(p.A, p.b, p.f0, face=p.face, pivots=p.pivots,
                                          before_svd=before_svd, mean_divisor=p.mean_divisor)
        except ParameterError as exc:
            if self.lift is None:
                raise
            # the walks' problem is the slacks': say so in the polytope's own terms
            raise ParameterError(str(exc).replace(
                "{f >= 0 : A f = b}", "{x : A x = b, G x <= h} (friction: |ft| <= mu fn)"
            ).replace("f >= 0", "s >= 0")) from exc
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
                                  prepared=True, gram=self._gram(self._poly.dn),
                                  chains=self.K, dim=self._dim)
        A = self._problem.A
        bound = self._problem.nullity_bound
        return estimate_setup(A.shape[1], bound, A.shape[0], rounding=self._rounds,
                              sparse=self._problem.pivots is not None, gram=self._gram(bound),
                              chains=self.K, dim=self._dim)

    def _gram(self, nullity: int) -> bool:
        """Whether the walk run at this dimension computes the Gram matrix ``W W^T``."""
        walk = self._walk or engine_for(self.requested_method, nullity, self._order)
        return bool(walk.gram_matrix)

    def _resolve(self, nullity: int) -> None:
        """Pick the engine (the registry's :func:`~rigidpts.sampling.engines.engine_for`)."""
        self._walk = engine_for(self.requested_method, nullity, self._order)
        self.method = self._walk.name

    @property
    def _rounds(self) -> bool:
        """Whether the start computes the analytic centre and a rounding."""
        walk_rounds = (self._walk.rounds if self._walk is not None
                       else method_rounds(self.requested_method, self._order))
        return walk_rounds and self.rounding_mode != "none"

    def networks(self) -> NDArray[np.float64]:
        """The kept force-network snapshots on all ``n`` contacts, shape (K, S, n).

        Needs ``keep_forces=True``; one snapshot per record (block end), burn-in included.
        With general facets (:meth:`from_facets`, a frictional region) the points ``x``, on
        all unknowns.
        """
        return self._unknowns(self.engine.embed(self.records.kept_forces(0.0)))

    def current_networks(self) -> NDArray[np.float64]:
        """The chains' current networks on all ``n`` coordinates (the unknowns ``x`` with
        general facets), shape (K, n)."""
        return self._unknowns(self.engine.forces())

    def _unknowns(self, f: NDArray) -> NDArray[np.float64]:
        """Walk coordinates (last axis) as the problem's unknowns: the points of the slacks
        with general facets, else unchanged."""
        return f if self.lift is None else self.lift.x(f)

    def estimate(self, observable: str = "C", burn_fraction: float | None = None) -> Estimate:
        """All chains pooled, with another burn-in fraction if given (e.g. 0: no burn-in)."""
        return self._summaries(observable, burn_fraction, pooled=True)[0]

    def chain_estimates(self, observable: str = "C",
                        burn_fraction: float | None = None) -> list[Estimate]:
        """Each chain analysed on its own, as a single walk would be."""
        return self._summaries(observable, burn_fraction, pooled=False)

    def _summaries(self, observable: str, burn_fraction: float | None,
                   pooled: bool) -> list[Estimate]:
        frac = self.burn_fraction if burn_fraction is None else float(burn_fraction)
        return self.records.summaries(observable, frac, self.window, pooled)

    @property
    def block_len(self) -> int:
        """States per record (doubles as records merge)."""
        return self.records.block_len

    @property
    def steps(self) -> int:
        """Main-run steps per chain so far."""
        return 0 if self.engine is None else int(self.engine.steps)

    # -- pilot and rounding ---------------------------------------------------------------
    def _make_engine(self, rounding: Rounding, y0: NDArray) -> Engine:
        kw: dict[str, Any] = {"refresh": self.refresh, "parallel": self.parallel}
        if not self.bias.is_flat:
            terms = self._terms or reference_terms(self.bias, self.poly.reference)
            kw["bias"] = face_bias(terms, self.poly)
        kw.update({option: getattr(self, option) for option in self._walk.options})
        return self._walk(self.poly, rounding, y0, self.rngs, **kw)

    def _start(self) -> None:
        t0 = time.perf_counter()
        G, dn = self.poly.G, self.poly.dn
        rounding = Rounding.identity(G)
        y = np.zeros((self.K, dn))
        if self._rounds:
            c, H, _ = analytic_center(self.poly.x, G, rows=self.poly.pivot_rows)
            rounding = rounding_from_hessian(H, G)
            y = np.tile(solve_triangular(rounding.T, c, lower=True), (self.K, 1))
            every = max(1, dn // SNAPSHOTS_PER_SWEEP)
            for sweeps in self.pilot if self.rounding_mode == "pilot" else ():
                eng = self._make_engine(rounding, y)
                n_snap = max(2, sweeps * dn // every)
                # a walk: sliced against the set-up's deadline, and given up (ParameterError)
                # when it cannot end before it
                blocks = eng.advance(n_snap * every, every, keep_y=True,
                                     deadline=setup_deadline_time())
                if eng.timed_out:
                    check_setup_deadline("the pilot rounding", float("inf"))
                self.pilot_samples += eng.steps * self.K
                cs = blocks.y[:, n_snap // 2:, :] @ rounding.T.T
                new = rounding_from_samples(cs.reshape(-1, dn), G)
                # carry the chains over: same points, new coordinates
                y = solve_triangular(new.T, eng.coefficients.T, lower=True).T
                rounding = new
        if self.start is not None:
            y = warm_coordinates(self.start, self.poly, rounding, self.K)
        self.rounding = rounding
        self.engine = self._make_engine(rounding, y)
        self.setup_seconds += time.perf_counter() - t0

    # -- running --------------------------------------------------------------------------
    def run(self, seconds: float | None = None, target_se: float | None = None,
            steps: int | None = None, *, force: bool | None = None,
            until_reliable: bool = False) -> SampleResult:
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
        until_reliable : bool
            Also stop as soon as the error of ``observable`` is reliable and its split
            R-hat at most ``max_rhat`` (used to extend an unreliable run, e.g. ``q0``).

        Two hooks, set as attributes, are called between chunks: ``stop`` (a callable
        returning ``True`` ends the run there, and the result has ``partial = True``) and
        ``progress`` (called with ``{"seconds", "steps", "samples", "C", "se",
        "reliable"}``); with either set, chunks last about :data:`CHECK_SECONDS`.
        The result's ``steps`` (per chain) replays the run: a fresh sampler with the same
        seed and options run with ``steps=result.steps`` gives bit-identical estimates
        (under every measure: the walks read their random streams in order, so the slices
        of :mod:`rigidpts.sampling.slicing` never change a chain, and a timed run stops
        only at whole pairs of records).

        Raises
        ------
        ParameterError
            A budget outside its domain or no budget at all (before any work), or a set-up
            estimated above the time budget (before that set-up) unless ``force``.
        ValueError
            The first run of a sampler from :meth:`from_arrays` prepares the polytope: an
            empty or unbounded one, or a failed LP (see
            :func:`~rigidpts.sampling.prepare_polytope`).

        A second call continues the same chains. The first run of a method in a process
        loads its compiled kernels (:func:`load_kernels`) before the clock starts, as an
        import would.
        """
        budget = check_budget(seconds, steps, target_se, required=True)
        forced = self.force if force is None else bool(force)
        if self.engine is None:
            self._setup(budget.time_limit, forced)
        if self.poly.dn == 0:
            return self._exact()
        if self.records.count == 0 and self._first_pair > 0:
            # the first pair of records cannot be cut (a billiard computing its Gram rows on
            # the fly takes seconds a step): it must fit in what the set-up left
            check_setup(self._first_pair, self.seconds, budget.time_limit, force=forced,
                        what=f"the first pair of records ({self.K} chains, {self.method},"
                             f" dn = {self.poly.dn}, Gram rows on the fly)")
        return self._sample(budget, until_reliable)

    def load_kernels(self) -> float:
        """Load (compile on a cold cache) the kernels this sampler's walk can use, once per
        process; returns the seconds it took (0 when already loaded).

        :meth:`run` calls it before its clock starts; a caller that times more than the run
        (e.g. a region's set-up as well) calls it first and leaves its time out, so that no
        one-time compilation is reported as, or eats, a time budget.
        """
        t0 = time.perf_counter()
        engines = ([self._walk] if self._walk is not None  # else all it may pick
                   else candidates(self.requested_method, self._order))
        for walk in dict.fromkeys(cls.method for cls in engines):
            load_kernels(walk, self.rounding_mode, biased=not self.bias.is_flat)
        return time.perf_counter() - t0

    def _setup(self, limit: float | None, force: bool) -> None:
        """Budget check, preparation (with a second check before an SVD) and rounding."""
        est = self.setup_estimate()
        if self.setup_estimated is None:
            self.setup_estimated = est.total
        check_setup(est.total, self.seconds, limit, force=force,
                    what=f"the set-up ({est.n_contacts} contacts, {est.n_rows} equations,"
                         f" dn >= {est.nullity})")
        self.load_kernels()  # untimed: one-time machine code, not this run's work
        # the estimate can be off on a loaded machine: the set-up's loops check the deadline
        # too, and give up (ParameterError) once it has passed; force=True: no deadline
        deadline = (None if limit is None or force
                    else time.perf_counter() + limit - self.seconds + setup_grace(limit))
        with blas_limits(self.blas_threads), setup_deadline(deadline, limit, est.total):
            if self._poly is None:
                t0 = time.perf_counter()

                def before_svd(m: int, n: int) -> None:
                    e = estimate_setup(n, est.nullity, m, rounding=self._rounds,
                                       dim=self._dim)
                    check_setup(e.svd + e.start, self.seconds + time.perf_counter() - t0,
                                limit, force=force, what=f"the SVD null space of the {m} x {n}"
                                " matrix (its Gram spectrum is not clean) and the rounding")

                self._prepare(before_svd if limit is not None else None)
            if self._walk is None:
                self._resolve(self._poly.dn)
            if self._poly.dn > 0:
                rest = self.setup_estimate()  # at the exact dn, before the rounding
                check_setup(rest.total, self.seconds, limit, force=force,
                            what=f"the rounding and start ({rest.n_contacts} free contacts,"
                                 f" dn = {rest.nullity}, {self._walk.name})")
                self._first_pair = rest.first
                self._start()
                self.records.block_len = self._initial_block()

    def _sample(self, budget: Budget, until_reliable: bool = False) -> SampleResult:
        seconds, target_se, steps = budget.time_limit, budget.target_se, budget.steps
        eng = self.engine
        start_steps = eng.steps
        chunk = 32 * self.block_len
        converged = partial = False
        hooked = self.stop is not None or self.progress is not None
        while True:
            if steps is not None:
                chunk = min(chunk, steps - (eng.steps - start_steps))
            rate = eng.steps / max(self.sampling_seconds, 1e-9) if eng.steps else None
            if seconds is not None and rate is not None and eng.steps > start_steps:
                chunk = min(chunk, int((seconds - self.seconds) * rate))
            if hooked and rate is not None:  # check the hooks every few seconds
                chunk = min(chunk, max(int(self.check_seconds * rate), 1))
            # whole blocks, and an even record count afterwards so that pairs can merge
            have = self.records.count
            nb = max(1, -(-chunk // self.block_len))
            nb += (have + nb) % 2
            # stop at the merge point (``max_records + 2`` records: the pairs merge and
            # ``block_len`` doubles there): so every record's length depends on its place
            # in the run only, never on the chunks, and ``steps=`` replays a timed run
            nb = min(nb, self.records.max_records + 2 - have)
            chunk = nb * self.block_len
            t0 = time.perf_counter()
            deadline = None
            if seconds is not None:  # the kernels are sliced to end before it (engine.advance)
                deadline = t0 + (seconds - self.seconds) - self._evaluation_seconds
            # an early stop only at whole pairs of records (a replay with steps= then runs the
            # same records), and never before the first pair
            pair = 2 * self.block_len
            stops = (pair, pair) if have == 0 else ((have % 2) * self.block_len, pair)
            blocks = eng.advance(chunk, self.block_len, keep_f=self.keep_forces,
                                 deadline=deadline, stops=stops)
            t1 = time.perf_counter()
            self.records.append(blocks)
            est, burn = self.records.estimates(self.burn_fraction, self.window)
            t2 = time.perf_counter()
            self._evaluation_seconds = max(self._evaluation_seconds, t2 - t1)
            self.sampling_seconds += t2 - t0
            obs = est[self.observable]
            self.trace.append((self.seconds, est["C"].mean, est["C"].se))
            if self.progress is not None:
                self.progress({"seconds": self.seconds, "steps": int(eng.steps),
                               "samples": int(eng.steps * self.K), "C": est["C"].mean,
                               "se": est["C"].se, "reliable": bool(est["C"].reliable)})
            settled = obs.reliable and obs.rhat <= self.max_rhat
            if target_se is not None and obs.se <= target_se and settled:
                converged = True
                break
            if until_reliable and settled:
                break
            if self.stop is not None and self.stop():
                partial = True
                break
            if steps is not None and eng.steps - start_steps >= steps:
                break
            if seconds is not None and (self.seconds >= seconds or eng.timed_out):
                break
            chunk = max(eng.steps // 2, 2 * self.block_len)
            if target_se is not None and obs.se > 0 and obs.reliable:
                # the ratio is capped (the chunk is at most eng.steps anyway): a tiny
                # target must not overflow the square
                ratio = min(obs.se / target_se, 2.0)
                need = eng.steps * (ratio * ratio - 1.0)
                chunk = int(min(max(need, eng.steps / 4), eng.steps))
        return self._result(est, burn, converged, partial)

    def _initial_block(self) -> int:
        return self._walk.start_block(self.poly.dn)

    def _result(self, est: dict[str, Estimate], burn: int, converged: bool,
                partial: bool = False) -> SampleResult:
        eng = self.engine
        acceptance = (float(eng.accepted.sum() / (eng.steps * self.K))
                      if self._walk.reports_acceptance and eng.steps else None)
        fmean = fse = None
        if self.records.forces is not None:
            full = self._unknowns(self.engine.embed(self.records.kept_forces(
                self.burn_fraction)))
            fmean = full.mean(axis=(0, 1))
            fse = np.zeros(full.shape[-1])
            moving = (self.poly.free if self.lift is None
                      else np.flatnonzero(np.ptp(full, axis=(0, 1)) > 0))
            for i in moving:  # snapshots are single states: block length 1
                fse[i] = summarize(full[..., i], 1, None, self.window).se
        return SampleResult(
            method=self.method, requested_method=self.requested_method, bias=str(self.bias),
            nullity=self.poly.dn, n_contacts=self.poly.n, estimates=est,
            samples=int(eng.steps * self.K), pilot_samples=int(self.pilot_samples),
            seconds=self.seconds, setup_seconds=self.setup_seconds, trace=list(self.trace),
            converged=converged, reliable=bool(est["C"].reliable), burn_in=burn,
            block_len=self.block_len, chains=self.K, acceptance=acceptance,
            rounding_spread=self.rounding.spread if self.rounding else None,
            polytope=self.poly.info(), forces_mean=fmean, forces_se=fse,
            steps=int(eng.steps), partial=partial, setup_estimate=self.setup_estimated,
            tied=0 if self.lift is None else self.lift.tied)

    def _exact(self) -> SampleResult:
        """``dn = 0``: the polytope is the point ``f0``; ``C = 1``, ``eta = 0`` exactly."""
        f = self.poly.reference
        divisor = self.poly.n if self.poly.mean_divisor is None else self.poly.mean_divisor
        mf = float(f.sum() / max(divisor, 1))
        f = self._unknowns(f)
        exact = {"C": 1.0, "eta": 0.0, "eta2": 0.0, "mean_force": mf}
        est = {k: Estimate(v, 0.0, 0.0, float("inf"), 0.0, 1.0, 0.0, True)
               for k, v in exact.items()}
        return SampleResult(
            method=self.method, requested_method=self.requested_method, bias=str(self.bias),
            nullity=0, n_contacts=self.poly.n, estimates=est, samples=0,
            pilot_samples=0, seconds=self.seconds, setup_seconds=self.setup_seconds,
            trace=[(self.seconds, 1.0, 0.0)], converged=True, reliable=True, burn_in=0,
            block_len=0, chains=self.K, exact=True, polytope=self.poly.info(),
            forces_mean=f.copy() if self.keep_forces else None,
            forces_se=np.zeros(len(f)) if self.keep_forces else None,
            setup_estimate=self.setup_estimated, tied=0 if self.lift is None else self.lift.tied)

    def __repr__(self) -> str:
        # never prepares the polytope: before the first run only n and the bound n - m exist
        if self._poly is not None:
            size = f"n={self._poly.n}, dn={self._poly.dn}"
        else:
            size = (f"n={self._problem.A.shape[1]}, dn>={self._problem.nullity_bound},"
                    " not prepared")
        bias = "" if self.bias.is_flat else f", bias={str(self.bias)!r}"
        return (f"Sampler(method={self.method!r}, {size}, chains={self.K}, steps={self.steps}"
                f"{bias}, {self.seconds:.3g} s)")


# -- one-time loading of the compiled (numba) kernels, outside any timed run --------------
_LOADED: set[tuple[str, str]] = set()


def _tied_network(network: Any, contacts: NDArray) -> Any:
    """``network`` with ``contacts`` (sticking) flagged as sliding, ``ft = sign(ft) mu fn``:
    the network whose columns are the tied lift's (its exact pivots are the lift's)."""
    from rigidpts.network import ContactNetwork
    from rigidpts.packing import ContactForces, Packing

    p = network.packing
    t = p.contact_forces
    rows = network.grains.table_rows(network)[contacts]
    ft, sliding = t.ft.copy(), t.sliding.copy()
    sign = np.where(t.ft[rows] < 0, -1.0, 1.0)
    ft[rows] = sign * t.mu[rows] * t.fn[rows]
    sliding[rows] = True
    table = ContactForces(t.i, t.j, t.fn, ft, t.mu, sliding=sliding, slide_tol=t.slide_tol,
                          arm=t.arm, fixed=t.fixed)
    return ContactNetwork(Packing(p.positions, p.radii, p.box, p.k, p.metadata,
                                  grain_model=p.grain_model, contact_forces=table))


def load_kernels(method: str = "chr", rounding: str = "dikin", biased: bool = False) -> None:
    """Load (compile on a cold cache) the numba kernels of ``method`` once per process
    (``biased``: its kernels under a bias too).

    :meth:`Sampler.run` calls it before its clock starts, so that a time budget measures the
    sampling, not the one-time loading of machine code (about 0.2 s from the on-disk cache).

    Examples
    --------
    >>> load_kernels("chr")          # idempotent: the second call returns at once
    >>> load_kernels("chr")
    """
    key = (method, rounding, biased)
    if key in _LOADED:
        return
    _LOADED.add(key)
    from rigidpts.rank.frontal import DEFAULT_PRIME, basis_pivots_mod_p

    def pivots() -> tuple[NDArray, NDArray]:  # the exact pass of a region's sparse null space
        return basis_pivots_mod_p([0, 0, 0], [0, 1, 2], [1, 1, 1], (1, 3), DEFAULT_PRIME)

    A, b = np.ones((1, 3)), np.ones(1)  # a triangle: the smallest polytope with dn = 2
    Sampler.from_arrays(A, b, method=method, rounding=rounding, chains=2, seed=0,
                        pivots=pivots).run(steps=8)
    if biased:
        Sampler.from_arrays(A, b, method=method, rounding=rounding, chains=2, seed=0,
                            pivots=pivots, bias="tilt:1").run(steps=8)
