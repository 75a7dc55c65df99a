"""Finite-size scaling: ``<R0>_g = L g(L^(1/nu) <P>_g)`` with ``L = sqrt(M)``.

For a trial ``nu`` every system size gives one curve ``(X, Y) = (ln(L^(1/nu) P), ln(R0/L))``.
The collapse quality is the mean squared vertical distance, in these log variables, between
each curve's points and the other curves interpolated linearly at the same ``X`` (only
where the curves overlap), averaged over every ordered pair of sizes:

    Q(nu) = sum_{i != j} sum_{k in overlap(i, j)} (Y_ik - Y_j(X_ik))^2 / (number of terms)

A perfect collapse has ``Q = 0``. The best ``nu`` minimises ``Q`` on a grid; its interval is
the bootstrap percentile interval of the minimiser when packings are resampled (within each
system size). Points of the plateau (``R0 = L``) collapse for every ``nu`` and only dilute
``Q``, so they are kept: the paper's collapse includes them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.scaling.fits import (
    LEVEL,
    bootstrap_indices,
    contributing_packings,
    geometry_average,
    too_few_packings,
)

__all__ = ["Curve", "CollapseResult", "scaled_curve", "collapse_quality", "scan_collapse",
           "fss_exponent", "DEFAULT_NUS"]

DEFAULT_NUS = np.round(np.arange(0.25, 1.0001, 0.005), 3)
"""Trial exponents of :func:`fss_exponent` unless given."""
MIN_OVERLAP = 3  # points a comparison needs; fewer makes Q meaningless


@dataclass(frozen=True)
class Curve:
    """One system size: ``L = sqrt(M)`` and the geometry averages ``P``, ``R0`` per dphi."""

    L: float
    P: NDArray[np.float64]
    R0: NDArray[np.float64]


def scaled_curve(curve: Curve, nu: float) -> tuple[NDArray, NDArray]:
    """``(ln(L^(1/nu) P), ln(R0 / L))`` sorted by the first, finite points only.

    Examples
    --------
    >>> X, Y = scaled_curve(Curve(10.0, np.array([0.01, 0.1]), np.array([10.0, 4.0])), 0.5)
    >>> np.round(np.exp(X), 6).tolist(), np.round(np.exp(Y), 6).tolist()
    ([1.0, 10.0], [1.0, 0.4])
    """
    P, R0 = np.asarray(curve.P, float), np.asarray(curve.R0, float)
    ok = np.isfinite(P) & np.isfinite(R0) & (P > 0) & (R0 > 0)
    X = np.log(P[ok]) + np.log(curve.L) / nu
    Y = np.log(R0[ok] / curve.L)
    order = np.argsort(X)
    return X[order], Y[order]


def _prepared(curves: Sequence[Curve]) -> list[tuple[float, NDArray, NDArray]]:
    """Per curve ``(ln L, ln P, ln(R0/L))`` on finite points, sorted by P (a trial nu only
    shifts ``ln P`` by ``ln L / nu``, so the order is the same for every nu)."""
    out = []
    for c in curves:
        X, Y = scaled_curve(c, 1.0)
        out.append((float(np.log(c.L)), X - np.log(c.L), Y))
    return out


def _quality(prep: list[tuple[float, NDArray, NDArray]], nu: float) -> tuple[float, int]:
    total, terms = 0.0, 0
    for i, (li, Pi, Yi) in enumerate(prep):
        Xi = Pi + li / nu
        for j, (lj, Pj, Yj) in enumerate(prep):
            if i == j or len(Pj) < 2:
                continue
            Xj = Pj + lj / nu
            inside = (Xi >= Xj[0]) & (Xi <= Xj[-1])
            k = int(np.count_nonzero(inside))
            if k < MIN_OVERLAP:
                continue
            d = Yi[inside] - np.interp(Xi[inside], Xj, Yj)
            total += float(d @ d)
            terms += k
    return (total / terms if terms else float("inf")), terms


def collapse_quality(curves: Sequence[Curve], nu: float) -> tuple[float, int]:
    """``(Q, terms)`` for one trial ``nu`` (``Q = inf`` when no two curves overlap).

    Examples
    --------
    Curves built from ``g(u) = (1 + u^(2 nu))^(-1/2)`` with ``nu = 0.46`` collapse exactly:

    >>> P = np.logspace(-4, -1, 12)
    >>> cs = [Curve(L, P, L * (1 + (L ** (1 / 0.46) * P) ** 0.92) ** -0.5) for L in (5, 10, 30)]
    >>> q_true, _ = collapse_quality(cs, 0.46)
    >>> q_true < 1e-3 < collapse_quality(cs, 0.55)[0]
    True
    """
    return _quality(_prepared(curves), nu)


def scan_collapse(curves: Sequence[Curve], nus: ArrayLike = DEFAULT_NUS) -> NDArray[np.float64]:
    """``Q(nu)`` for every trial exponent."""
    prep = _prepared(curves)
    return np.array([_quality(prep, float(nu))[0] for nu in np.asarray(nus)])


@dataclass(frozen=True)
class CollapseResult:
    """Best ``nu`` on the grid, its bootstrap interval and the quality curve."""

    nu: float
    ci: tuple[float, float]
    nus: NDArray[np.float64]
    quality: NDArray[np.float64]
    n_sizes: int
    n_points: int
    boot: NDArray[np.float64] = field(repr=False, default_factory=lambda: np.zeros(0))
    ci_reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Scalars and the curve as lists."""
        return {"value": self.nu, "ci_low": self.ci[0], "ci_high": self.ci[1],
                "n_sizes": self.n_sizes, "n_points": self.n_points,
                "nus": self.nus.tolist(), "quality": self.quality.tolist()}


def fss_exponent(
    sizes: Sequence[tuple[float, ArrayLike, ArrayLike]],
    nus: ArrayLike = DEFAULT_NUS,
    *,
    n_boot: int = 200,
    seed: int = 0,
    level: float = LEVEL,
) -> CollapseResult:
    """Best collapse exponent from per-packing data of several system sizes.

    Parameters
    ----------
    sizes : sequence of (L, P, R0)
        Per system size: ``L = sqrt(M)`` and arrays of shape ``(packings, dphis)`` of the
        pressure and the length (NaN where missing). Geometry averages are taken here.
    nus : array_like
        Trial exponents (a grid; the minimum is reported on it).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> data = []
    >>> for L in (5.0, 10.0, 20.0):
    ...     P = np.logspace(-4, -1, 10) * np.exp(rng.normal(0, 0.05, (8, 10)))
    ...     data.append((L, P, L * (1 + (L ** (1 / 0.46) * P) ** 0.92) ** -0.5))
    >>> res = fss_exponent(data, n_boot=20)
    >>> abs(res.nu - 0.46) <= 0.01, res.ci[0] <= res.nu <= res.ci[1]
    (True, True)
    """
    nus = np.asarray(nus, float)
    arrays = [(float(L), np.atleast_2d(np.asarray(P, float)),
               np.atleast_2d(np.asarray(R, float))) for L, P, R in sizes]

    def curves(picks: list[NDArray] | None) -> list[Curve]:
        out = []
        for k, (L, P, R) in enumerate(arrays):
            idx = slice(None) if picks is None else picks[k]
            out.append(Curve(L, geometry_average(P[idx]), geometry_average(R[idx])))
        return out

    q = scan_collapse(curves(None), nus)
    best = float(nus[int(np.argmin(q))]) if np.isfinite(q).any() else float("nan")
    # the bootstrap resamples the packings of each size: the size with the fewest decides
    fewest = min((contributing_packings(P, R, np.ones(P.shape[1], bool))
                  for _, P, R in arrays), default=0)
    why = too_few_packings(fewest)
    n_boot = 0 if why else n_boot
    draws = [bootstrap_indices(P.shape[0], n_boot, seed + k) for k, (_, P, _) in
             enumerate(arrays)]
    boot = np.full(n_boot, np.nan)
    for b in range(n_boot):
        qb = scan_collapse(curves([d[b] for d in draws]), nus)
        if np.isfinite(qb).any():
            boot[b] = nus[int(np.argmin(qb))]
    ok = boot[np.isfinite(boot)]
    if len(ok) >= 10:
        lo, hi = np.percentile(ok, [50 * (1 - level), 50 * (1 + level)])
        ci = (float(lo), float(hi))
    else:
        ci = (float("nan"), float("nan"))
    n_points = sum(int(np.isfinite(c.R0).sum()) for c in curves(None))
    return CollapseResult(best, ci, nus, q, len(arrays), n_points, boot,
                          why and f"{why} (at the size with the fewest)")
