"""The scaling function of eta_bar^2 against its fitting window: ``G(y) = G0 exp(-(b/y)^alpha)``.

The paper collapses ``G = P^(1/2) eta_bar^2`` against ``y = R P^(1/2)`` and fits the
stretched exponential "for small values of y". The report's fit
(:func:`rigidpts.scaling.fits.stretched_fit`) takes every size, in ``ln G``, and drops the
points with ``G = 0``; at large ``y`` a stretched exponential cannot follow the growth of
``G`` (``eta_bar^2`` grows with the region), so the fitted ``alpha`` depends on how far the
window reaches. Here the fit is made in linear ``G`` with each point's standard error over
packings, on the points with ``y <= y_max``, for a list of windows:

- the point estimate ``<G>_g`` and ``<y>_g`` are the means over packings of a
  ``(dphi, size)`` point, its error ``se`` the standard error of the mean over the packings
  that have it; a point whose packings all give ``G = 0`` (every force of the region
  determined: an exact zero) is kept with the smallest positive ``se`` of the window, so
  that it pulls the curve to zero without an infinite weight;
- the least squares minimise ``sum ((G0 exp(-(b/y)^alpha) - <G>_g) / se)^2`` over
  ``ln G0``, ``ln b``, ``ln alpha``; ``chi2_dof`` says how well the model follows the window
  (the points share packings, so it is a guide, not a test);
- the intervals are bootstrap percentiles over packings (the points' means and errors
  recomputed from each resample and refitted from the full-data optimum), for ``G0``, ``b``,
  ``alpha`` and the ratio ``G0 / b``.

A window with fewer than 5 points gives no fit, one over fewer than
:data:`~rigidpts.scaling.fits.MIN_PACKINGS` packings no interval (the reason is stated).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import ParameterError, show
from rigidpts.scaling.fits import LEVEL, _percentile_ci, bootstrap_indices, too_few_packings

__all__ = ["WindowFit", "point_means", "window_fit", "alpha_windows", "windows_markdown",
           "DEFAULT_Y_MAX", "MIN_POINTS"]

DEFAULT_Y_MAX = (0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, math.inf)
"""Upper ends of the fitting windows of :func:`alpha_windows` (``inf``: every point)."""
MIN_POINTS = 5
"""Points a window needs for a three-parameter fit with a degree of freedom to spare."""
PARAMS = ("G0", "b", "alpha", "G0_over_b")


@dataclass(frozen=True)
class WindowFit:
    """The stretched exponential fitted on ``y_min <= y <= y_max`` (NaN and ``reason``: no fit).

    ``ci`` maps ``G0``, ``b``, ``alpha`` and ``G0_over_b`` to bootstrap intervals (NaN and
    ``ci_reason`` when there are too few packings); ``n_points`` counts the window's points,
    ``n_zero`` those with ``G = 0`` in every packing, ``n_packings`` the packings with a point
    in the window.
    """

    y_min: float
    y_max: float
    G0: float
    b: float
    alpha: float
    G0_over_b: float
    chi2_dof: float
    n_points: int
    n_zero: int
    n_packings: int
    ci: dict[str, tuple[float, float]] = field(default_factory=dict)
    n_boot: int = 0
    reason: str = ""
    ci_reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain floats, ints and strings (NaN and inf allowed)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> WindowFit:
        """The fit back from :meth:`to_dict` (keys that are not fields, e.g. the report's
        ``N``, are ignored)."""
        names = set(cls.__dataclass_fields__)
        fields = {k: v for k, v in d.items() if k in names}
        return cls(**{**fields, "ci": {k: tuple(v) for k, v in fields.get("ci", {}).items()}})


def point_means(Y: ArrayLike, G: ArrayLike) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Per point (column): ``<y>_g``, ``<G>_g``, the standard error of ``<G>_g`` over the
    packings that have the point, and that number of packings.

    Examples
    --------
    >>> y, g, se, k = point_means([[1.0, 2.0], [1.0, np.nan]], [[0.2, 0.5], [0.4, np.nan]])
    >>> y.tolist(), np.round(g, 6).tolist(), np.round(se, 6).tolist(), k.tolist()
    ([1.0, 2.0], [0.3, 0.5], [0.1, nan], [2, 1])
    """
    Y, G = np.atleast_2d(np.asarray(Y, float)), np.atleast_2d(np.asarray(G, float))
    if Y.shape != G.shape:
        raise ParameterError(f"Y and G need the same shape, got {Y.shape} and {G.shape}")
    ok = np.isfinite(Y) & np.isfinite(G)
    k = ok.sum(axis=0)
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        y = np.nanmean(np.where(ok, Y, np.nan), axis=0)
        g = np.nanmean(np.where(ok, G, np.nan), axis=0)
        sd = np.nanstd(np.where(ok, G, np.nan), axis=0, ddof=1)
        se = np.where(k >= 2, sd / np.sqrt(k), np.nan)
    return y, g, se, k


def _model(y: NDArray, t: NDArray) -> NDArray:
    return np.exp(t[0]) * np.exp(-((np.exp(t[1]) / y) ** np.exp(t[2])))


_LO = np.array([-50.0, math.log(1e-6), math.log(0.05)])
_HI = np.array([50.0, math.log(1e6), math.log(20.0)])


def _solve(y: NDArray, g: NDArray, se: NDArray, start: NDArray) -> NDArray | str:
    from scipy.optimize import least_squares

    start = np.clip(start, _LO + 1e-9, _HI - 1e-9)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        res = least_squares(lambda t: (_model(y, t) - g) / se, start, bounds=(_LO, _HI),
                            x_scale=1.0, ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=2000)
    if not res.success or not np.all(np.isfinite(res.x)):
        return f"least squares failed ({res.message})"
    if np.any(np.isclose(res.x, _LO, atol=1e-6)) or np.any(np.isclose(res.x, _HI, atol=1e-6)):
        return ("the fit ran to a parameter bound: the window does not determine G0, b and "
                "alpha")
    return res.x


def _starts(y: NDArray, g: NDArray) -> list[NDArray]:
    top = max(float(g.max()), 1e-12)
    return [np.array([math.log(top * f), math.log(float(np.median(y)) * s), math.log(a)])
            for f in (1.5, 3.0) for s in (0.5, 1.0) for a in (0.5, 1.0, 2.0)]


def _window(y: NDArray, g: NDArray, se: NDArray, inside: NDArray
            ) -> tuple[NDArray, NDArray, NDArray, int]:
    """The window's points with their errors; exact zeros get the smallest positive se."""
    pick = inside & np.isfinite(y) & np.isfinite(g) & (y > 0)
    y, g, se = y[pick], g[pick], se[pick]
    zero = (g == 0) & ~(se > 0)
    pos = se[np.isfinite(se) & (se > 0)]
    floor = float(pos.min()) if len(pos) else math.nan
    se = np.where(zero, floor, se)
    good = np.isfinite(se) & (se > 0)
    return y[good], g[good], se[good], int(zero[good].sum())


def window_fit(Y: ArrayLike, G: ArrayLike, y_max: float = math.inf, *, y_min: float = 0.0,
               n_boot: int = 200, seed: int = 0, level: float = LEVEL) -> WindowFit:
    """Fit ``G0 exp(-(b/y)^alpha)`` in linear G on the points with ``y_min <= <y>_g <= y_max``.

    ``Y`` and ``G`` have shape ``(packings, points)``: per packing ``R P^(1/2)`` and
    ``P^(1/2) eta_bar^2`` of each ``(dphi, size)`` point (NaN where a packing has none). The
    window is chosen on the full-data ``<y>_g`` and kept for the bootstrap resamples.

    Examples
    --------
    >>> from rigidpts.scaling.fits import stretched_exponential
    >>> y = np.tile(np.linspace(0.2, 3.0, 15), (12, 1))
    >>> G = stretched_exponential(y, 4.0, 1.5, 0.8) * np.linspace(0.9, 1.1, 12)[:, None]
    >>> f = window_fit(y, G, 2.0, n_boot=40)
    >>> f.n_points, round(f.alpha, 6), round(f.G0_over_b, 6), f.ci["alpha"][0] <= 0.8
    (10, 0.8, 2.666667, True)
    """
    for name, v in (("y_max", y_max), ("y_min", y_min)):
        if not isinstance(v, int | float) or math.isnan(v):
            raise ParameterError(f"{name} must be a number, got {show(v)}")
    if not y_min < y_max:
        raise ParameterError(f"need y_min < y_max, got {show(y_min)} and {show(y_max)}")
    Y, G = np.atleast_2d(np.asarray(Y, float)), np.atleast_2d(np.asarray(G, float))
    y, g, se, _ = point_means(Y, G)
    inside = (y >= y_min) & (y <= y_max)
    wy, wg, wse, n_zero = _window(y, g, se, inside)
    cols = np.flatnonzero(inside)
    k = int((np.isfinite(Y[:, cols]) & np.isfinite(G[:, cols])).any(axis=1).sum())
    nan = math.nan

    def empty(reason: str) -> WindowFit:
        return WindowFit(y_min, y_max, nan, nan, nan, nan, nan, len(wy), n_zero, k,
                         reason=reason)

    if len(wy) < MIN_POINTS:
        return empty(f"{len(wy)} points with a standard error in the window, a fit needs "
                     f"at least {MIN_POINTS}")
    best: NDArray | str = "no start converged"
    cost = math.inf
    for start in _starts(wy, wg):
        r = _solve(wy, wg, wse, start)
        if isinstance(r, str):
            best = r if isinstance(best, str) else best
            continue
        c = float(np.sum(((_model(wy, r) - wg) / wse) ** 2))
        if c < cost:
            best, cost = r, c
    if isinstance(best, str):
        return empty(best)
    G0, b, alpha = (float(v) for v in np.exp(best))
    chi2_dof = cost / (len(wy) - 3)
    why = too_few_packings(k)
    if why or n_boot == 0:
        return WindowFit(y_min, y_max, G0, b, alpha, G0 / b, chi2_dof, len(wy), n_zero, k,
                         {p: (nan, nan) for p in PARAMS}, 0,
                         ci_reason=why or "n_boot = 0")
    boots = []
    for idx in bootstrap_indices(Y.shape[0], n_boot, seed):
        by, bg, bse, _ = point_means(Y[idx], G[idx])
        ry, rg, rse, _ = _window(by, bg, bse, inside)
        if len(ry) < MIN_POINTS:
            continue
        r = _solve(ry, rg, rse, best)
        if not isinstance(r, str):
            v = np.exp(r)
            boots.append((v[0], v[1], v[2], v[0] / v[1]))
    arr = np.array(boots) if boots else np.full((0, 4), nan)
    ci = {p: _percentile_ci(arr[:, i], level) for i, p in enumerate(PARAMS)}
    reason = "" if len(boots) >= 10 else f"only {len(boots)} of {n_boot} resamples fitted"
    return WindowFit(y_min, y_max, G0, b, alpha, G0 / b, chi2_dof, len(wy), n_zero, k, ci,
                     n_boot, ci_reason=reason)


def alpha_windows(Y: ArrayLike, G: ArrayLike, y_max: tuple[float, ...] = DEFAULT_Y_MAX, *,
                  n_boot: int = 200, seed: int = 0, level: float = LEVEL) -> list[WindowFit]:
    """:func:`window_fit` for every upper end in ``y_max`` (same resamples for all).

    Examples
    --------
    >>> from rigidpts.scaling.fits import stretched_exponential
    >>> y = np.tile(np.linspace(0.2, 3.0, 15), (8, 1))
    >>> G = stretched_exponential(y, 4.0, 1.5, 0.8) * (1 + 0.01 * np.arange(8))[:, None]
    >>> [f.n_points for f in alpha_windows(y, G, (0.5, 1.0, math.inf), n_boot=0)]
    [2, 5, 15]
    """
    return [window_fit(Y, G, m, n_boot=n_boot, seed=seed, level=level) for m in y_max]


def _ci_text(ci: tuple[float, float] | None) -> str:
    if not ci or not all(math.isfinite(v) for v in ci):
        return "–"
    return f"[{ci[0]:.3g}, {ci[1]:.3g}]"


def windows_markdown(fits: list[WindowFit]) -> str:
    """One Markdown row per window: its points, alpha, G0, b and G0/b with intervals."""
    head = ("| y window | points (G = 0) | packings | alpha | 95 % CI | G0 | 95 % CI | b | "
            "95 % CI | G0/b | 95 % CI | chi2/dof |")
    rows = [head, "|" + "---|" * 12]
    for f in fits:
        top = "all" if math.isinf(f.y_max) else f"{f.y_max:g}"
        win = f"y <= {top}" if f.y_min == 0 else f"{f.y_min:g} <= y <= {top}"
        if f.reason:
            rows.append(f"| {win} | {f.n_points} ({f.n_zero}) | {f.n_packings} | "
                        f"no fit: {f.reason} |" + " |" * 8)
            continue
        rows.append(f"| {win} | {f.n_points} ({f.n_zero}) | {f.n_packings} | {f.alpha:.3g} | "
                    f"{_ci_text(f.ci.get('alpha'))} | {f.G0:.3g} | {_ci_text(f.ci.get('G0'))}"
                    f" | {f.b:.3g} | {_ci_text(f.ci.get('b'))} | {f.G0_over_b:.3g} | "
                    f"{_ci_text(f.ci.get('G0_over_b'))} | {f.chi2_dof:.3g} |")
    return "\n".join(rows)
