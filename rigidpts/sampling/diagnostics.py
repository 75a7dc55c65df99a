"""MCMC error analysis: integrated autocorrelation time, ESS, batch means, split R-hat.

Every function takes ``chains``, an array of shape ``(K, N)``: ``K`` chains of ``N`` records
each (a 1-D array is one chain). Records may be single states or *block means* of ``b``
consecutive states; the estimators below work on whatever the records are, and
:func:`summarize` converts to per-state quantities when it is told the per-state variance.

Rules (see docs/sampling.md):

- **Autocorrelation across chains** (Stan / Vehtari et al. 2021, eq. 10): with ``W`` the mean
  within-chain variance, ``B/N`` the variance of the chain means and
  ``var+ = (N-1)/N W + B/N``, ``rho_t = 1 - (W - mean_k gamma_k(t)) / var+``. Chains with
  different means raise ``var+`` and so every ``rho_t``: the spread between chains lengthens
  ``tau`` and widens the error bar instead of being hidden.
- **Window** ``"sokal"`` (default): ``tau(M) = 1 + 2 sum_{t=1}^{M} rho_t``; take the smallest
  ``M >= c tau(M)`` with ``c = 5`` (Sokal 1997, Madras & Sokal 1988). ``"geyer"``: Geyer's
  (1992) initial monotone sequence on pair sums ``rho_{2m} + rho_{2m+1}``.
- **Reliability**: Sokal's estimate is trusted when the series is long compared with the
  window, ``N >= 50 tau`` (per chain); :class:`Estimate` carries the flag.
- **Batch means** (check): each chain is cut into ``n_batches`` (20) equal batches; the SE is
  the standard deviation of all ``K n_batches`` batch means over ``sqrt(K n_batches)``. It
  is biased low while a batch is shorter than a few ``tau``.
- **Split R-hat** (Gelman et al., BDA3 sec. 11.4): each chain is split in halves, and
  ``R = sqrt(var+ / W)`` over the ``2K`` halves. Values above ~1.01-1.05 mean the chains
  have not forgotten their starts.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Estimate",
    "autocorrelation",
    "batch_means_se",
    "integrated_time",
    "split_rhat",
    "summarize",
]

SOKAL_C = 5.0
RELIABLE_LENGTH = 50.0  # Sokal: trust tau when N >= 50 tau
N_BATCHES = 20


def _as_chains(chains: ArrayLike) -> NDArray[np.float64]:
    x = np.asarray(chains, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2:
        raise ValueError(f"chains must have shape (K, N), got {x.shape}")
    return x


def _autocov(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per-chain autocovariance ``gamma_k(t)``, biased (1/N) normaliser, via FFT."""
    k, n = x.shape
    d = x - x.mean(axis=1, keepdims=True)
    size = 1 << int(np.ceil(np.log2(2 * n)))
    spec = np.fft.rfft(d, size, axis=1)
    return np.fft.irfft(spec * np.conj(spec), size, axis=1)[:, :n] / n


def autocorrelation(chains: ArrayLike) -> NDArray[np.float64]:
    """Combined autocorrelation ``rho_t`` of ``K`` chains (Stan's multi-chain estimator).

    Examples
    --------
    >>> rho = autocorrelation(np.random.default_rng(0).normal(size=(4, 1000)))
    >>> float(rho[0]), bool(abs(rho[1]) < 0.05)
    (1.0, True)
    """
    x = _as_chains(chains)
    k, n = x.shape
    if n < 2:
        return np.ones(1)
    acov = _autocov(x)
    w = acov[:, 0].mean() * n / (n - 1.0)
    var_plus = acov[:, 0].mean()
    if k > 1:
        var_plus += x.mean(axis=1).var(ddof=1)
    if var_plus <= 0:
        out = np.zeros(n)
        out[0] = 1.0
        return out
    rho = 1.0 - (w - acov.mean(axis=0)) / var_plus
    rho[0] = 1.0
    return rho


def integrated_time(chains: ArrayLike, method: str = "sokal", c: float = SOKAL_C) -> float:
    """Integrated autocorrelation time ``tau = 1 + 2 sum rho_t`` in units of records.

    Parameters
    ----------
    chains : array_like, shape (K, N) or (N,)
    method : {"sokal", "geyer"}
        Window rule, see the module docstring.
    c : float
        Sokal's window constant.

    Examples
    --------
    An AR(1) series ``x_t = phi x_{t-1} + noise`` has ``tau = (1 + phi) / (1 - phi)``:

    >>> rng = np.random.default_rng(1)
    >>> phi, x = 0.8, np.zeros((4, 20000))
    >>> for t in range(1, x.shape[1]):
    ...     x[:, t] = phi * x[:, t - 1] + rng.normal(size=4)
    >>> bool(abs(integrated_time(x) / 9.0 - 1.0) < 0.15)
    True
    """
    rho = autocorrelation(chains)
    n = len(rho)
    if n < 2:
        return 1.0
    if method == "sokal":
        taus = 2.0 * np.cumsum(rho) - 1.0  # tau(M) for M = 0, 1, ...
        ok = np.flatnonzero(np.arange(n) >= c * taus)
        m = int(ok[0]) if len(ok) else n - 1
        return float(max(taus[m], 1.0 / n))
    if method == "geyer":
        pairs = rho[: 2 * (n // 2)].reshape(-1, 2).sum(axis=1)
        stop = np.flatnonzero(pairs <= 0)
        pairs = pairs[: stop[0]] if len(stop) else pairs
        if len(pairs) == 0:
            return 1.0
        pairs = np.minimum.accumulate(pairs)
        return float(max(2.0 * pairs.sum() - 1.0, 1.0 / n))
    raise ValueError(f"unknown window method {method!r}; use 'sokal' or 'geyer'")


def batch_means_se(chains: ArrayLike, n_batches: int = N_BATCHES) -> float:
    """Standard error of the grand mean from ``n_batches`` batch means per chain.

    Examples
    --------
    >>> x = np.random.default_rng(2).normal(size=(4, 4000))
    >>> round(float(batch_means_se(x) * np.sqrt(x.size)), 1)
    1.0
    """
    x = _as_chains(chains)
    k, n = x.shape
    nb = min(n_batches, n)
    if nb < 2:
        return float("nan")
    length = n // nb
    means = x[:, n - nb * length:].reshape(k, nb, length).mean(axis=2).ravel()
    return float(means.std(ddof=1) / np.sqrt(len(means)))


def split_rhat(chains: ArrayLike) -> float:
    """Split R-hat: each chain cut in halves, ``sqrt(var+ / W)`` over the halves.

    Examples
    --------
    >>> rng = np.random.default_rng(3)
    >>> round(split_rhat(rng.normal(size=(4, 1000))), 2)
    1.0
    >>> split_rhat(rng.normal(size=(4, 1000)) + np.arange(4)[:, None]) > 1.5
    True
    """
    x = _as_chains(chains)
    k, n = x.shape
    half = n // 2
    if half < 2:
        return float("nan")
    halves = np.concatenate([x[:, :half], x[:, n - half:]], axis=0)
    w = halves.var(axis=1, ddof=1).mean()
    b_over_n = halves.mean(axis=1).var(ddof=1)
    var_plus = (half - 1.0) / half * w + b_over_n
    if w <= 0:
        return 1.0 if b_over_n <= 0 else float("inf")
    return float(np.sqrt(var_plus / w))


@dataclass(frozen=True)
class Estimate:
    """Mean of an observable with its errors.

    ``se`` comes from the integrated autocorrelation time; ``se_batch`` from batch means (a
    check); ``ess`` is the effective number of independent *states*, ``sd**2 / se**2`` with
    ``sd`` the per-state standard deviation; ``tau`` is the autocorrelation time in states
    (``n_states / ess``); ``reliable`` says the series is at least ``50 tau`` long per chain.
    """

    mean: float
    se: float
    se_batch: float
    ess: float
    tau: float
    rhat: float
    sd: float
    reliable: bool

    def to_dict(self) -> dict[str, Any]:
        """Plain floats for JSON."""
        return {k: (bool(v) if isinstance(v, bool | np.bool_) else float(v))
                for k, v in asdict(self).items()}


def summarize(
    chains: ArrayLike,
    block: int = 1,
    state_var: float | None = None,
    method: str = "sokal",
) -> Estimate:
    """Estimate from ``K`` chains of records that are means of ``block`` states each.

    Parameters
    ----------
    chains : array_like, shape (K, N)
        Records (block means).
    block : int
        States per record.
    state_var : float, optional
        Variance of the observable over single states (from the kernel's sums of squares).
        Without it, records are taken to be single states.
    method : {"sokal", "geyer"}

    Examples
    --------
    >>> e = summarize(np.random.default_rng(4).normal(size=(4, 2500)))
    >>> round(e.mean / e.se, 0) in range(-4, 5), round(e.ess / 1e4, 1), e.reliable
    (True, 1.0, True)
    """
    x = _as_chains(chains)
    k, n = x.shape
    mean = float(x.mean())
    if n == 0:
        nan = float("nan")
        return Estimate(nan, nan, nan, 0.0, nan, nan, nan, False)
    tau_rec = integrated_time(x, method) if n > 1 else 1.0
    rec_var = float(x.var(ddof=1)) if x.size > 1 else 0.0
    if k > 1 and n > 1:
        # var+ of the combined estimator: within-chain variance plus spread of chain means
        rec_var = float(x.var(axis=1, ddof=1).mean() * (n - 1) / n + x.mean(axis=1).var(ddof=1))
    se = float(np.sqrt(max(rec_var, 0.0) * tau_rec / (k * n)))
    sd2 = max(float(state_var) if state_var is not None else rec_var, 0.0)
    n_states = k * n * max(block, 1)
    # ESS in states: the number of independent states that would give the same SE
    ess = sd2 / se**2 if se > 0 else float(n_states)
    tau_states = n_states / ess if ess > 0 else float("inf")
    return Estimate(
        mean=mean,
        se=se,
        se_batch=batch_means_se(x),
        ess=float(ess),
        tau=float(tau_states),
        rhat=split_rhat(x),
        sd=float(np.sqrt(sd2)),
        reliable=bool(n >= RELIABLE_LENGTH * tau_rec),
    )
