"""Run budgets and sampler options: one validator for every budget and every option, and
the set-up cost model that keeps a time budget honest.

**Budgets.** A run stops at the first of three limits (see docs/sampling.md):

- ``seconds``: the time budget, set-up included, a finite number ``> 0``;
- ``target_se``: the standard error of ``C`` to reach (once it is reliable), finite ``> 0``;
- ``steps``: at most this many steps per chain, an integer ``>= 1``.

**Limits.** A budget that cannot be meant is refused before any work: ``seconds`` above
:data:`MAX_SECONDS` (one day per run or region), ``steps`` above :data:`MAX_STEPS`
(``10^12`` per chain), a ``target_se`` below :data:`TARGET_SE_FLOOR` (``10^6`` machine
epsilons, ``2.2e-10``: the rounding error of a mean accumulated over ``10^12`` states is of
that order, and no run within the limits above gets there) and more than
:data:`MAX_CHAINS` (256) chains (:func:`check_options`).

``seconds`` and ``target_se`` may be given together: the run stops at whichever comes first
(a target with a time cap). A ``target_se`` with neither ``seconds`` nor ``steps`` is capped
at :data:`TARGET_ONLY_CAP` seconds. :func:`check_budget` is the one validator: the
:class:`~rigidpts.sampling.sampler.Sampler`, :func:`~rigidpts.sampling.correlation.correlate`
and the command line all call it before any work, and it raises
:class:`~rigidpts.errors.ParameterError` (NaN included) with the argument's name.

**The set-up cost model.** Before a sampler can take a step it prepares the polytope (its
null space) and rounds it (analytic centre and Dikin ellipsoid). A region of a packing
(:meth:`~rigidpts.sampling.sampler.Sampler.from_system`) gets the sparse null space of
:func:`~rigidpts.sampling.null_space.projected_null_space` (exact row pivots, a sparse LU,
``2 dn`` solves, a thin QR); bare arrays get the dense null space of the ``n x n`` Gram
matrix, or an SVD when that is not clean. On a big region the dense path costs far more
than a small time budget (``N = 4096``, whole system: ~540 s). The cost follows from the
problem size:

    prep   = PREP_PER_N * n                    face check, start point
    eigh   = EIGH_PER_N3 * n^3                  dense: null space from the Gram matrix
           = SPARSE_PER_NDN[d] * n * dn         sparse: 2 dn solves with the LU factors,
             + QR_PER_NDN2[d] * n * dn^2          and the thin QR of the n x dn basis
    svd    = SVD_PER_MN2 * m * n^2              null space by the SVD (fallback, m rows)
    start  = START_PER_NDN[d] * n * dn          analytic centre (sparse Newton steps) and
             + START_PER_NDN2[d] * n * dn^2       the rounding, chr/hit-and-run/billiard
    gram   = GRAM_PER_N2DN * n^2 * dn           billiard and hmc: W W^T (n <= GRAM_MAX)
    first  = FLY_PER_NDN2 * n * dn^2 * 2 K      billiard and hmc above GRAM_MAX: the first
                                                pair of records of K chains (Gram rows on
                                                the fly, ~dn reflections of O(n dn) a step)
    total  = OVERHEAD + prep + eigh + start + gram + first   (before any set-up)

with ``d`` the spatial dimension of the network (``dim=``; the 3D constants when it is not
known): the sparse factors of a 3D contact network fill more (the LU of the whole 3D
``N = 2048`` system holds 5.0e6 entries for 6150 rows, the 2D ``N = 4096`` one 8.8e5 for
8195), which the dense terms do not see.

The constants are the fit of ``benchmarks/bench_sampler.py --setup-cost``
(``benchmarks/_setup_cost.py``, ``benchmarks/results/bench_setup_cost.json``): every stage
timed apart, each region in a fresh interpreter, on squares of side ``0.3, 0.5, 0.75 L``
and the whole system of 2D packings with ``N = 300 .. 4096`` and 3D ones with ``N = 2048``
at ``dphi = 0.01, 0.1`` (``n`` up to 10601, ``dn`` up to 2894), on an idle 2-core machine
with one BLAS thread; non-negative least squares on the relative error over the regions
where a stage takes at least 0.02 s. Model / measured lies within 0.6-1.4 for the null
space (2D and 3D), ``W W^T``, the dense eigh and SVD, and 0.2-1.45 for the centring and
rounding. On the largest systems: the whole 2D ``N = 4096`` system at ``dphi = 0.1`` (``n =
10601, dn = 2408``) is estimated at 22.3 s against 28.7 s measured, the 3D ``N = 2048`` one
(``n = 9041, dn = 2894``) at 40.0 s against 44.0 s. The constants before this fit were
medians from a loaded machine and over-counted 5-11 times there (236.7 s estimated for the
2D system, so a 120 s budget was refused for a set-up of 29 s). A loaded machine makes the
set-up slower than its estimate (up to ten times: the same 3D set-up took 396 s while
other jobs held both cores); the set-up's own deadline covers that. More BLAS threads help
only on idle cores: when the cores are shared, oversubscribed BLAS threads make a dense
eigh many times slower (a 633 x 633 one took 2-4 s against 0.05 s on one thread), which is
why the set-up runs on one BLAS thread unless asked (:mod:`rigidpts.sampling.blas`).

``FLY_PER_NDN2`` was measured by ``benchmarks/bench_budget.py`` on the whole ``N = 4096``
system (``n = 8726, dn = 699``: the first pair of records of 4 chains took 33.7 s, 4.2 s a
chain-step on a loaded machine). The first pair is counted as set-up because a run cannot
stop before it (a timed run stops at whole pairs of records, so that ``steps=`` replays
it); for the other walks a step costs at most ``O(n dn)`` and the term is negligible. The
set-up runs under the BLAS policy of :mod:`rigidpts.sampling.blas` (one thread unless
asked), the policy the constants were measured under. Since an estimate can be off several
times on a loaded machine, the set-up's loops also check the run's deadline and give up
(``ParameterError``) once it has passed (:func:`~rigidpts.sampling.slicing.setup_deadline`).

The sampler checks three times: before any set-up, that ``elapsed + total`` fits the time
budget; when the Gram spectrum is not clean and the SVD fallback is needed, that ``elapsed
+ svd + start`` still fits; and once the null space is known, that ``elapsed + start +
gram`` at the exact ``dn`` still fits. Otherwise it raises
:class:`~rigidpts.errors.ParameterError` with the estimate, before the expensive step (the
command line names its options: "... is estimated at ~40 s, more than the time budget of
--seconds 30 ... Raise --seconds to >= 60, give --steps, ..."); with ``force=True``
(``--force``) it warns (:class:`BudgetWarning`) and goes on. The sampling after the set-up
keeps the deadline itself: its kernel calls are sliced by their measured cost
(:mod:`rigidpts.sampling.slicing`).

Examples
--------
>>> check_budget(seconds=2, target_se=1e-3)
Budget(seconds=2.0, steps=None, target_se=0.001)
>>> check_budget(steps=0)
Traceback (most recent call last):
...
rigidpts.errors.ParameterError: steps must be an integer >= 1, got 0
>>> e = estimate_setup(8716, 695, sparse=True, gram=True, dim=2)  # 2D N = 4096, whole
>>> round(e.total, 1)                       # billiard: 5.5 s measured, 1.2 of it the null space
4.2
>>> round(e.eigh, 2)
1.16
>>> round(estimate_setup(8716, 695).total)  # the same as bare arrays (dense): refused at 10 s
54
"""

from __future__ import annotations

import math
import numbers
import sys
import warnings
from dataclasses import dataclass
from typing import Any

from rigidpts.errors import ParameterError, show
from rigidpts.sampling.billiard import AUTO_BILLIARD_FROM, GRAM_MAX
from rigidpts.sampling.engines import engine_for, methods

__all__ = [
    "AUTO_BILLIARD_FROM",
    "METHODS",
    "WALKS",
    "resolve_method",
    "check_options",
    "Budget",
    "BudgetWarning",
    "ReliabilityWarning",
    "EIGH_PER_N3",
    "FLY_PER_NDN2",
    "GRAM_PER_N2DN",
    "QR_PER_NDN2",
    "OVERHEAD",
    "PREP_PER_N",
    "SPARSE_PER_NDN",
    "START_PER_NDN",
    "START_PER_NDN2",
    "SVD_PER_MN2",
    "SetupEstimate",
    "TARGET_ONLY_CAP",
    "MAX_CHAINS",
    "MAX_SECONDS",
    "MAX_STEPS",
    "TARGET_SE_FLOOR",
    "check_budget",
    "check_setup",
    "estimate_setup",
]

TARGET_ONLY_CAP = 3600.0
"""Seconds: the safety cap of a run given only a target SE."""
MAX_SECONDS = 86400.0
"""Seconds: the largest time budget of one run (one region), one day."""
MAX_STEPS = 10**12
"""The largest step budget per chain."""
TARGET_SE_FLOOR = 1e6 * sys.float_info.epsilon
"""The smallest target standard error, ``10^6`` machine epsilons (``2.2e-10``)."""
MAX_CHAINS = 256
"""The most chains of one sampler."""

# Set-up cost constants (seconds): the fit of benchmarks/bench_sampler.py --setup-cost on
# an idle 2-core machine with one BLAS thread (model / measured over the regions fitted in
# brackets); the terms where the sparse factors' fill enters are per spatial dimension.
EIGH_PER_N3 = 7.9e-11       # Gram eigh, per n^3                          [0.61, 1.41]
SVD_PER_MN2 = 3.4e-10       # SVD null space, per m n^2                   [0.80, 1.17]
PREP_PER_N = 2.7e-5         # face check and start, per n                 [0.69, 1.25]
SPARSE_PER_NDN = {2: 1.45e-7, 3: 3.4e-7}   # sparse null space: 2 dn solves, per n dn
QR_PER_NDN2 = {2: 6.8e-11, 3: 1.0e-10}     # ... and its thin QR, per n dn^2
#                                            (2D [0.59, 1.39]; 3D [0.96, 1.05])
START_PER_NDN = {2: 1.45e-7, 3: 1.7e-7}    # sparse Newton centring, per n dn
START_PER_NDN2 = {2: 1.6e-11, 3: 1.4e-10}  # ... and the dense rounding, per n dn^2
#                                            (2D [0.17, 1.45]; 3D [0.25, 1.40])
GRAM_PER_N2DN = 3.5e-11     # billiard W W^T (upper half + mirror), per n^2 dn  [0.53, 1.34]
FLY_PER_NDN2 = 9.9e-10      # billiard step, Gram rows on the fly, per n dn^2 chain-step
#                             (benchmarks/bench_budget.py, N = 4096 whole, loaded machine)
OVERHEAD = 2e-3             # fixed cost of a preparation (Python, small arrays)


class BudgetWarning(RuntimeWarning):
    """A run was forced (``force=True``) although its set-up is estimated above its budget."""


class ReliabilityWarning(UserWarning):
    """A result's error bar is not reliable at the end of its budget (a chain shorter than
    50 autocorrelation times, or split R-hat above 1.05): e.g. a correlation sweep's ``q0``
    after its extended budget (:data:`rigidpts.sampling.correlation.Q0_EXTENSION`)."""


@dataclass(frozen=True)
class Budget:
    """A validated budget (see :func:`check_budget`)."""

    seconds: float | None = None
    steps: int | None = None
    target_se: float | None = None

    @property
    def time_limit(self) -> float | None:
        """The seconds the run may take: ``seconds``, the one-hour cap of a target-only run,
        or None (a run limited by ``steps`` alone)."""
        if self.seconds is not None:
            return self.seconds
        if self.target_se is not None and self.steps is None:
            return TARGET_ONLY_CAP
        return None




def _positive_seconds(name: str, value: Any, low: float = 0.0,
                      high: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be a number, got {show(value)}")
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(f"{name} must be a finite number > 0, got {show(value)}")
    if v < low:
        raise ParameterError(f"{name} must be at least {low:.2g} (the floor of a target"
                             f" standard error, 1e6 machine epsilons), got {show(value)}")
    if v > high:
        raise ParameterError(f"{name} must be at most {high:g} (one day per run), got"
                             f" {show(value)}")
    return v


def _steps(name: str, value: Any) -> int:
    ok = not isinstance(value, bool) and isinstance(value, numbers.Real)
    v = float(value) if ok else math.nan
    if not (ok and math.isfinite(v) and v >= 1 and v == int(v)):
        raise ParameterError(f"{name} must be an integer >= 1, got {show(value)}")
    if v > MAX_STEPS:
        raise ParameterError(f"{name} must be at most {MAX_STEPS:.0e} per chain, got"
                             f" {show(value)}")
    return int(v)


def check_budget(seconds: float | None = None, steps: int | None = None,
                 target_se: float | None = None, *, required: bool = False,
                 names: dict[str, str] | None = None) -> Budget:
    """Validate a run's budget; the one check every entry point calls before any work.

    Parameters
    ----------
    seconds : float, optional
        Time budget in seconds, set-up included: finite and ``> 0``.
    steps : int, optional
        Steps per chain: an integer ``>= 1`` (an integral float such as ``1e5`` is accepted).
    target_se : float, optional
        Target standard error of ``C``: finite and ``> 0``. May be combined with ``seconds``
        (whichever comes first) and with ``steps``.
    required : bool
        Refuse a budget with none of the three.
    names : dict, optional
        The names to use in messages (e.g. ``{"seconds": "--sampler-seconds"}`` for a
        command-line option); by default the argument names.

    Returns
    -------
    Budget

    Raises
    ------
    ParameterError
        A value outside its domain (NaN, inf, zero, negative, a non-integer step count, a
        non-number), beyond its limit (``seconds > MAX_SECONDS``, ``steps > MAX_STEPS``,
        ``target_se < TARGET_SE_FLOOR``), or no budget at all when ``required``.

    Examples
    --------
    >>> check_budget(seconds=float("nan"))
    Traceback (most recent call last):
    ...
    rigidpts.errors.ParameterError: seconds must be a finite number > 0, got nan
    >>> check_budget(steps=1e5).steps, check_budget(target_se=1e-3).time_limit
    (100000, 3600.0)
    >>> check_budget(seconds=1e12)
    Traceback (most recent call last):
    ...
    rigidpts.errors.ParameterError: seconds must be at most 86400 (one day per run), got 1e+12
    """
    name = {"seconds": "seconds", "steps": "steps", "target_se": "target_se", **(names or {})}
    budget = Budget(
        None if seconds is None else _positive_seconds(name["seconds"], seconds,
                                                       high=MAX_SECONDS),
        None if steps is None else _steps(name["steps"], steps),
        None if target_se is None else _positive_seconds(name["target_se"], target_se,
                                                         low=TARGET_SE_FLOOR))
    if required and budget == Budget():
        raise ParameterError("give a budget: seconds, target_se or steps")
    return budget


@dataclass(frozen=True)
class SetupEstimate:
    """Estimated seconds of each set-up stage of one sampler (see the module docstring).

    ``total`` is the fast path (``overhead + prep + eigh + start + gram + first``, ``eigh``
    the null space: the sparse projection or the dense Gram eigenvectors; ``gram`` the
    billiard's force-space Gram matrix; ``first`` the first pair of records of a billiard
    that computes its Gram rows on the fly); ``svd`` is the extra cost when that null space is not
    accepted and the SVD runs too.
    """

    n_contacts: int
    n_rows: int
    nullity: int
    overhead: float
    prep: float
    eigh: float
    svd: float
    start: float
    gram: float = 0.0
    first: float = 0.0

    @property
    def total(self) -> float:
        """Seconds of the set-up on the fast path."""
        return self.overhead + self.prep + self.eigh + self.start + self.gram + self.first


def estimate_setup(n_contacts: int, nullity: int, n_rows: int | None = None, *,
                   rounding: bool = True, prepared: bool = False,
                   sparse: bool = False, gram: bool = False,
                   chains: int = 0, dim: int | None = None) -> SetupEstimate:
    """Estimated set-up seconds of a sampler on ``n_contacts`` unknowns and ``n_rows``
    equations with null-space dimension ``nullity``.

    Parameters
    ----------
    n_contacts, nullity : int
        ``n`` and ``dn`` (a lower bound such as ``n - n_rows`` when ``dn`` is not known).
    n_rows : int, optional
        ``m``, the rows of ``A`` (default ``n - dn``).
    rounding : bool
        The method rounds the polytope (``chr``, ``hit-and-run``; not ``random-walk``).
    prepared : bool
        The polytope is already prepared: only the rounding is left.
    sparse : bool
        The null space is the sparse projection (a region of a packing, with exact pivots),
        not the dense Gram eigenvectors.
    gram : bool
        The walk precomputes the force-space Gram matrix ``W W^T`` (the billiard and hmc
        engines: up to :data:`~rigidpts.sampling.billiard.GRAM_MAX` contacts it is
        precomputed, above they cache its rows as they are hit, and the first pair of
        records of ``chains`` chains, which computes them, is counted).
    chains : int
        The chains of the run (for the first pair of records, see ``gram``).
    dim : int, optional
        The spatial dimension of the contact network (2 for disks and ellipses, 3 for
        spheres): the fill of the sparse factors, and so the sparse null space and the
        centring, grow faster in 3D. None (bare arrays): the larger, 3D, constants.

    Examples
    --------
    The whole ``N = 1600`` system, ``dphi = 0.01``, dense (bare arrays) and sparse:

    >>> e = estimate_setup(3427, 272, 3157)
    >>> round(e.eigh, 1), round(e.svd, 1)          # measured 3.9, 14.1
    (3.2, 12.6)
    >>> e = estimate_setup(3427, 272, 3157, sparse=True, dim=2)
    >>> round(e.eigh, 2), round(e.start, 2)        # measured 0.14, 0.18
    (0.15, 0.14)
    """
    n = max(int(n_contacts), 0)
    dn = min(max(int(nullity), 0), n)
    m = n - dn if n_rows is None else max(int(n_rows), 0)
    start = (_for_dim(START_PER_NDN, dim) * n * dn + _for_dim(START_PER_NDN2, dim) * n * dn * dn
             if rounding and dn > 0 else 0.0)
    g = GRAM_PER_N2DN * n * n * dn if gram and n <= GRAM_MAX else 0.0
    first = FLY_PER_NDN2 * n * dn * dn * 2 * max(int(chains), 0) if gram and n > GRAM_MAX \
        else 0.0
    if prepared:
        return SetupEstimate(n, m, dn, 0.0, 0.0, 0.0, 0.0, start, g, first)
    null = (_for_dim(SPARSE_PER_NDN, dim) * n * dn + _for_dim(QR_PER_NDN2, dim) * n * dn * dn
            if sparse else EIGH_PER_N3 * n**3)
    return SetupEstimate(n, m, dn, OVERHEAD, PREP_PER_N * n, null, SVD_PER_MN2 * m * n * n,
                         start, g, first)


def _for_dim(constants: dict[int, float], dim: int | None) -> float:
    """A constant of the spatial dimension ``dim``; the largest when it is not known."""
    return constants[dim] if dim in constants else max(constants.values())


def check_setup(estimate: float, elapsed: float, limit: float | None, *, force: bool,
                what: str) -> None:
    """Refuse (or, with ``force``, warn about) a set-up that cannot fit the time budget.

    Parameters
    ----------
    estimate : float
        Estimated seconds of the set-up still to run.
    elapsed : float
        Seconds of the run spent so far (they count against the budget).
    limit : float or None
        The time budget (None: no time limit, nothing to check).
    force : bool
        Warn with :class:`BudgetWarning` and return instead of raising.
    what : str
        The stage and problem size, for the message.

    Raises
    ------
    ParameterError
        ``elapsed + estimate > limit`` and not ``force``.

    Examples
    --------
    >>> check_setup(0.5, 0.0, 10.0, force=False, what="set-up")     # fits: nothing happens
    >>> check_setup(76.0, 0.0, 10.0, force=False, what="set-up of n = 8600")
    Traceback (most recent call last):
    ...
    rigidpts.errors.ParameterError: set-up of n = 8600 is estimated at ~76 s, more than the ...
    """
    if limit is None or elapsed + estimate <= limit:
        return
    spent = f" after {elapsed:.3g} s already spent" if elapsed > 0.005 else ""
    msg = (f"{what} is estimated at ~{estimate:.3g} s{spent}, more than the time budget of"
           f" seconds={limit:g} (set-up cost model of rigidpts.sampling.budget)")
    if force:
        warnings.warn(msg + "; going on because force=True: the run will exceed its budget",
                      BudgetWarning, stacklevel=3)
        return
    raise ParameterError(msg + f". Raise seconds to >= {1.5 * (elapsed + estimate):.2g}, give"
                         " a budget in steps, a smaller region, or force=True to run anyway")


# -- the sampler's options ------------------------------------------------------------------

METHODS = methods()
"""The built-in ``method=`` choices: ``"auto"`` (:func:`resolve_method`) and every method of
the engine registry (:mod:`rigidpts.sampling.engines`; :func:`check_options` asks the
registry itself, so a walk registered later is accepted too)."""
WALKS = METHODS[1:]
"""The built-in walks' methods (:class:`~rigidpts.sampling.sampler.Sampler`)."""


def resolve_method(method: str, nullity: int, order: int = 0) -> str:
    """The name of the engine that ``method`` runs on a polytope of dimension ``nullity``
    under a measure of ``order`` (0 flat, 1 linear, 2 quadratic:
    :func:`~rigidpts.sampling.engines.engine_for`).

    Examples
    --------
    >>> resolve_method("auto", 3), resolve_method("auto", 150), resolve_method("chr", 150)
    ('chr', 'billiard', 'chr')
    >>> resolve_method("auto", 150, order=2), resolve_method("billiard", 150, order=1)
    ('chr', 'hmc')
    """
    return engine_for(method, nullity, order).name
ROUNDINGS = ("dikin", "pilot", "none")
WINDOWS = ("sokal", "geyer")


def check_options(method: str, chains: Any, step: Any, rounding: str, burn_fraction: Any,
                  window: str, observable: str) -> None:
    """Check a sampler's options before anything is prepared.

    Raises
    ------
    ParameterError
        An unknown method, rounding, window or observable; ``chains`` not an integer
        in ``[1, MAX_CHAINS]``; ``step`` not finite ``> 0``; ``burn_fraction`` outside ``[0, 1)``.
    """
    from rigidpts.sampling._kernels import OBSERVABLES as observables

    def choice(name: str, value: Any, allowed: tuple[str, ...]) -> None:
        if value not in allowed:
            raise ParameterError(f"unknown {name} {value!r}; choose one of {', '.join(allowed)}")

    choice("method", method, methods())
    choice("rounding", rounding, ROUNDINGS)
    choice("window", window, WINDOWS)
    choice("observable", observable, observables)
    if isinstance(chains, bool) or not isinstance(chains, numbers.Integral) or chains < 1:
        raise ParameterError(f"chains must be an integer >= 1, got {show(chains)}")
    if chains > MAX_CHAINS:
        raise ParameterError(f"chains must be at most {MAX_CHAINS}, got {show(chains)}")
    if isinstance(step, bool) or not isinstance(step, numbers.Real) \
            or not (math.isfinite(step) and step > 0):
        raise ParameterError(f"step must be a finite number > 0, got {show(step)}")
    if isinstance(burn_fraction, bool) or not isinstance(burn_fraction, numbers.Real) \
            or not 0.0 <= burn_fraction < 1.0:
        raise ParameterError(f"burn_fraction must lie in [0, 1), got {show(burn_fraction)}")
