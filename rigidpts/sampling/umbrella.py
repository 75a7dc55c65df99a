"""The distribution of one contact's force in a force network ensemble, by umbrella sampling.

Plain sampling of ``{f >= 0 : A f = b}`` sees a contact's force ``x = f_c`` at large values
only as often as the flat measure puts it there: a few thousand networks resolve its
marginal density ``p0(x)`` down to about 1e-3 of its peak. Umbrella windows push the walk
out: window ``k`` samples the same polytope under the linear bias

    p_k(f) ∝ exp(lambda_k f_c / fbar)            (``fbar`` = mean of ``f0``)

(an explicit :class:`~rigidpts.sampling.bias.BiasTerms` with one nonzero linear term, drawn
exactly on every chord by ``chr``), and the windows are joined by MBAR (Shirts and Chodera,
J. Chem. Phys. 129, 124105 (2008)): with reduced bias energies ``u_k(x) = -lambda_k x /
fbar`` and ``N_k`` samples in window ``k``, the free energies solve

    f_i = -ln sum_n exp(-u_i(x_n)) / sum_k N_k exp(f_k - u_k(x_n)),   f_0 = 0,

and sample ``n`` carries the unbiased weight ``W_n ∝ 1 / sum_k N_k exp(f_k - u_k(x_n))``.
The density is the weighted histogram of the pooled ``x_n``. Its errors come from a
bootstrap over the chains of each window (the chains are independent; the samples within
one are not), and bins whose bootstrap density is zero in some resample are flagged.

:func:`stretched_tail` fits ``p0(x) = A exp(-c x^a)`` to the tail in ``ln p0`` with each
bin's error, with a bootstrap interval on ``a`` from the same resamples.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import logsumexp

from rigidpts.errors import ParameterError, show

__all__ = ["window_terms", "sample_windows", "mbar_weights", "Marginal", "umbrella_marginal",
           "TailFit", "stretched_tail"]


def window_terms(f0: ArrayLike, contact: int, lam: float) -> Any:
    """:class:`~rigidpts.sampling.bias.BiasTerms` of the window ``exp(lam f_c / fbar)``.

    Examples
    --------
    >>> t = window_terms([1.0, 3.0], 1, 2.0)
    >>> t.linear.tolist(), float(t.log_density([1.0, 3.0]))
    ([0.0, -1.0], 3.0)
    """
    from rigidpts.sampling.bias import Bias, BiasTerms

    f0 = np.asarray(f0, float)
    if not 0 <= contact < f0.size:
        raise ParameterError(f"contact must be an index below {f0.size}, got {show(contact)}")
    fbar = float(f0.mean())
    linear = np.zeros(f0.size)
    linear[contact] = -lam / fbar
    # kind "tilt" marks a linear measure (order 1) for the walks; the terms carry it
    return BiasTerms(Bias("tilt", -float(lam)) if lam else Bias(), linear, np.zeros(f0.size),
                     np.zeros(f0.size), fbar, 1.0)


def sample_windows(A: Any, b: ArrayLike, f0: ArrayLike, contact: int,
                   lambdas: ArrayLike, *, steps: int = 4000, chains: int = 4,
                   seed: int = 0, burn_fraction: float = 0.2) -> list[NDArray[np.float64]]:
    """Per window the samples of ``f_c``, shape ``(chains, records)``: ``chr`` chains of
    ``steps`` steps each under :func:`window_terms`, burn-in dropped.

    Raises
    ------
    ParameterError
        The polytope is a single point (nullity 0), or a bad contact index.
    """
    from rigidpts.sampling.sampler import Sampler

    out = []
    for k, lam in enumerate(np.asarray(lambdas, float)):
        s = Sampler.from_arrays(A, b, f0, method="chr", chains=chains, seed=seed + k,
                                bias=window_terms(f0, contact, float(lam)),
                                keep_forces=True)
        result = s.run(steps=steps)
        if s.engine is None:  # no walk ran: the polytope is one point
            raise ParameterError(f"the force polytope is a single network (nullity "
                                 f"{result.nullity}): f_c = f0_c, nothing to sample")
        nets = s.networks()[:, :, contact]          # (chains, records)
        keep = nets.shape[1] - int(burn_fraction * nets.shape[1])
        out.append(np.ascontiguousarray(nets[:, -keep:]))
    return out


def mbar_weights(x: NDArray, counts: NDArray, lambdas: NDArray, fbar: float, *,
                 tol: float = 1e-9, max_iter: int = 10000, start: NDArray | None = None
                 ) -> tuple[NDArray, NDArray]:
    """MBAR for linear biases: the normalised unbiased weights of the pooled samples ``x``
    (``counts[k]`` of them from window ``k``, in order) and the windows' free energies
    (BFGS on MBAR's convex objective from ``start``, default zeros, until the
    self-consistency residual per sample is below ``tol``).

    Examples
    --------
    Two windows of one exponential density ``p0(x) = exp(-x)``: the tilt ``exp(x/2)``
    gives ``exp(-x/2) / 2``, and ``f_1 = -ln 2``:

    >>> rng = np.random.default_rng(0)
    >>> x = np.concatenate([rng.exponential(1.0, 20000), rng.exponential(2.0, 20000)])
    >>> w, f = mbar_weights(x, np.array([20000, 20000]), np.array([0.0, 0.5]), 1.0)
    >>> round(float(f[1]), 2), round(float(np.sum(w * x)), 2)
    (-0.69, 1.0)
    """
    from scipy.optimize import minimize

    lambdas = np.asarray(lambdas, float)
    u = -np.outer(lambdas, x) / fbar                       # (windows, samples)
    counts = np.asarray(counts, float)
    logn = np.log(counts)

    # MBAR's free energies minimise the convex sum_n ln sum_k N_k exp(f_k - u_kn)
    # - sum_k N_k f_k (f_0 = 0 fixed); its gradient is the self-consistency condition
    def objective(g: NDArray) -> tuple[float, NDArray]:
        f = np.concatenate([[0.0], g])
        a = logn[:, None] + f[:, None] - u
        lse = logsumexp(a, axis=0)
        grad = np.exp(a - lse[None, :]).sum(axis=1) - counts
        return float(lse.sum() - counts @ f), grad[1:]

    f = np.zeros(1)
    if len(lambdas) > 1:
        g0 = np.zeros(len(lambdas) - 1) if start is None else np.asarray(start, float)[1:]
        res = minimize(objective, g0, jac=True, method="BFGS",
                       options={"gtol": tol * counts.sum(), "maxiter": max_iter})
        f = np.concatenate([[0.0], res.x])
    log_den = logsumexp(logn[:, None] + f[:, None] - u, axis=0)
    w = np.exp(-log_den - logsumexp(-log_den))
    return w, f


@dataclass(frozen=True)
class Marginal:
    """The unbiased density of one contact's force: bin ``edges`` (in units of ``fbar``),
    ``density`` per bin with its bootstrap ``se``, the windows' ``lambdas`` and free
    energies ``free``, samples per window, and ``plain``: the density from the unbiased
    window alone (NaN where it has no sample), for comparison."""

    edges: NDArray[np.float64]
    density: NDArray[np.float64]
    se: NDArray[np.float64]
    plain: NDArray[np.float64]
    lambdas: NDArray[np.float64]
    free: NDArray[np.float64]
    samples: list[int] = field(default_factory=list)
    n_boot: int = 0

    @property
    def centers(self) -> NDArray[np.float64]:
        """Bin centres."""
        return 0.5 * (self.edges[1:] + self.edges[:-1])

    def to_dict(self) -> dict[str, Any]:
        """Plain lists and floats."""
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                for k, v in asdict(self).items()}


def _density(x: NDArray, w: NDArray, edges: NDArray) -> NDArray:
    hist, _ = np.histogram(x, bins=edges, weights=w)
    return hist / (np.sum(w) * np.diff(edges))


def umbrella_marginal(windows: list[NDArray], lambdas: ArrayLike, fbar: float,
                      edges: ArrayLike, *, n_boot: int = 100, seed: int = 0) -> Marginal:
    """Join the windows' samples (:func:`sample_windows`; ``x`` in force units) by MBAR
    into the unbiased density of ``x / fbar`` on ``edges``, with bootstrap errors over each
    window's chains.

    Raises
    ------
    ParameterError
        Windows and lambdas of different lengths, or an unbiased window missing.
    """
    lambdas = np.asarray(lambdas, float)
    if len(windows) != len(lambdas) or not np.any(lambdas == 0):
        raise ParameterError(f"need one sample array per lambda and a lambda = 0 window, got "
                             f"{len(windows)} windows for lambdas {show(lambdas.tolist())}")
    edges = np.asarray(edges, float)

    x = np.concatenate([s.ravel() for s in windows])
    counts = np.array([s.size for s in windows])
    w, free = mbar_weights(x, counts, lambdas, fbar)

    def estimate(ws: list[NDArray]) -> NDArray:  # a resample starts from the full solution
        xb = np.concatenate([s.ravel() for s in ws])
        wb, _ = mbar_weights(xb, np.array([s.size for s in ws]), lambdas, fbar, start=free)
        return _density(xb / fbar, wb, edges)

    density = _density(x / fbar, w, edges)
    rng = np.random.default_rng(seed)
    boots = []
    for _ in range(n_boot):
        boots.append(estimate([s[rng.integers(0, s.shape[0], s.shape[0])] for s in windows]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        se = np.std(np.array(boots), axis=0, ddof=1) if n_boot > 1 else np.full_like(density,
                                                                                     np.nan)
    flat = windows[int(np.flatnonzero(lambdas == 0)[0])].ravel() / fbar
    plain = _density(flat, np.ones(flat.size), edges)
    plain = np.where(plain > 0, plain, np.nan)
    return Marginal(edges, density, se, plain, lambdas, free, counts.tolist(), n_boot)


@dataclass(frozen=True)
class TailFit:
    """``p0(x) = A exp(-c x^a)`` on the bins with ``x >= x_min``: parameters, a bootstrap
    interval of ``a`` (over the per-bin errors), ``chi2 / dof`` and the points fitted."""

    A: float
    c: float
    a: float
    a_ci: tuple[float, float]
    chi2_dof: float
    points: int
    x_min: float
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain floats."""
        return asdict(self)


def stretched_tail(x: ArrayLike, p: ArrayLike, se: ArrayLike, x_min: float = 1.0, *,
                   n_boot: int = 200, seed: int = 0, level: float = 0.95) -> TailFit:
    """Fit ``ln p = ln A - c x^a`` by least squares weighted with ``se / p`` on the bins with
    ``x >= x_min``, ``p > 0`` and ``se > 0``; the interval of ``a`` from ``n_boot``
    Gaussian resamples of ``p`` within its errors.

    Examples
    --------
    >>> x = np.linspace(0.5, 6, 30)
    >>> p = 2.0 * np.exp(-0.8 * x**1.5)
    >>> f = stretched_tail(x, p, 0.02 * p, n_boot=50)
    >>> round(f.a, 3), round(f.c, 3), f.a_ci[0] < 1.5 < f.a_ci[1]
    (1.5, 0.8, True)
    """
    from scipy.optimize import least_squares

    x, p, se = (np.asarray(v, float) for v in (x, p, se))
    ok = (x >= x_min) & np.isfinite(p) & (p > 0) & np.isfinite(se) & (se > 0)
    nan = math.nan
    if ok.sum() < 4:
        return TailFit(nan, nan, nan, (nan, nan), nan, int(ok.sum()), x_min,
                       f"{int(ok.sum())} bins with x >= {x_min:g} and a density, need 4")
    xs, lp, sl = x[ok], np.log(p[ok]), se[ok] / p[ok]

    def solve(lp_: NDArray) -> NDArray:
        def res(t: NDArray) -> NDArray:
            with np.errstate(over="ignore", invalid="ignore"):
                r = (t[0] - math.exp(min(t[1], 50.0)) * xs ** math.exp(min(t[2], 5.0)) - lp_)
            return np.nan_to_num(r / sl, nan=1e12, posinf=1e12, neginf=-1e12)
        r = least_squares(res, np.array([lp_.max(), 0.0, 0.0]), method="lm", max_nfev=5000)
        return r.x

    t = solve(lp)
    chi2 = float(np.sum(((t[0] - math.exp(t[1]) * xs ** math.exp(t[2]) - lp) / sl) ** 2))
    rng = np.random.default_rng(seed)
    boot = []
    for _ in range(n_boot):
        pb = p[ok] + se[ok] * rng.standard_normal(ok.sum())
        if np.all(pb > 0):
            boot.append(math.exp(solve(np.log(pb))[2]))
    ci = (nan, nan)
    if len(boot) >= 10:
        lo, hi = np.percentile(boot, [50 * (1 - level), 50 * (1 + level)])
        ci = (float(lo), float(hi))
    return TailFit(float(math.exp(t[0])), float(math.exp(t[1])), float(math.exp(t[2])), ci,
                   chi2 / max(int(ok.sum()) - 3, 1), int(ok.sum()), float(x_min))
