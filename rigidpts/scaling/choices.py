"""The choices behind an exponent, made explicit: how ``R0`` is read, what it is plotted
against, how states are averaged, which points are left out, and the window of ``mu``.

Every fit of :mod:`rigidpts.scaling.report` takes a :class:`Choices`. ``BASELINE`` is
rigidpts' default and ``PAPER_CHOICES`` what the paper's text says it did (Mailman &
Chakraborty, "Deviation from the Mean-Field Exponent": "A linear fit of ln<R0>_g as
function of ln<P>_g establishes an exponent of nu = 0.461 +- 0.012 [...] The lowest
overcompression, dphi = 0.001, is left out of the fit because nearly all of the
geometries have R0 = L. The inclusion of dphi = 0.001 changes the exponent to
nu = 0.45 +- 0.015"):

========================  ==========================  ===================================
choice                    baseline                    the paper
========================  ==========================  ===================================
``r0``                    ``"exact"``: the entry      ``"grid"``: the first integer size
                          size at which dn turns      with dn > 0 ("the value of R at
                          positive (a float)          which dn(R) is first greater than
                                                      zero")
``x``                     ``"pressure"``: <P>_g       ``"pressure"`` ("ln<R0>_g as
                                                      function of ln<P>_g")
``average``               ``"dphi"``: geometry        ``"dphi"``
                          averages at fixed nominal
                          dphi
``max_saturated``         0.5: a point is left out    1.0: no saturation rule
                          when more than half of its
                          sweeps have R0 = L
``exclude_dphi``          none                        ``(0.001,)``: the lowest
                                                      overcompression, left out by name
``protocol``              the study's first           ``"decompress"`` ("through
                                                      decompression")
========================  ==========================  ===================================

The paper's second number (``nu = 0.45``, "the inclusion of dphi = 0.001") is
``PAPER_CHOICES.changed(exclude_dphi=())``: :data:`PAPER_WITH_LOWEST`.

``exclude_dphi`` lists nominal dphis left out of the ``R0`` fits (``nu`` and
``nu_nominal``) whatever their saturated fraction; the saturation rule is applied on top.
Both decide per dphi (or per P bin), never per state: a rule applied to each state's own
``R0`` would select on the outcome (at low dphi it would keep the short ``R0`` and drop
the long ones).

``average = "pressure_bins"`` groups the states of one N into ``bins`` logarithmic bins of
the x-variable (per packing, the mean in each bin; then geometry averages over packings);
``average = "states"`` fits every (packing, dphi) state as its own point, over the
dphis the saturation rule keeps (every state of a kept dphi enters, those at ``R0 = L``
too, as in the geometry average of that dphi). ``x = "dphi"``
uses ``phi - phi_J`` of each state's own trajectory (equal to the nominal dphi for
``compress``; for ``decompress`` measured from the re-found jamming point).

``mu`` is the exponent of the slope in R of ``gamma = dn - dn_nom`` (``slope ~ P^-mu``),
fitted over the sizes ``mu_sizes = (r_min, r_max)`` at which no region wraps round the box
and over the points with ``<P>_g`` in ``mu_pressure``. Below ``R0`` there is no null space,
so there ``gamma = -dn_nom`` is purely nominal: a window below ``R0`` measures the nominal
count, not a correction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rigidpts.errors import ParameterError, show
from rigidpts.scaling import data as D
from rigidpts.scaling.fits import (
    LEVEL,
    ExponentFit,
    _loglog_slope,
    _percentile_ci,
    bootstrap_indices,
    exponent_fit,
    geometry_average,
    linear_fit,
    too_few_packings,
)

__all__ = ["Choices", "BASELINE", "PAPER_CHOICES", "PAPER_WITH_LOWEST", "R0_MODES", "X_AXES",
           "AVERAGES", "r0_exponent", "mu_exponent", "states_fit", "binned", "select_tables"]

R0_MODES = ("exact", "grid")
X_AXES = ("pressure", "dphi")
AVERAGES = ("dphi", "pressure_bins", "states")
CENTERS = ("all", "first")


@dataclass(frozen=True)
class Choices:
    """One combination of analysis choices (see the module docstring).

    Examples
    --------
    >>> Choices().describe()
    'baseline'
    >>> PAPER_CHOICES.describe()
    'r0 = grid, max_saturated = 1, protocol = decompress, exclude_dphi = [0.001]'
    >>> Choices(average="median")
    Traceback (most recent call last):
    ...
    rigidpts.errors.ParameterError: average must be one of dphi, pressure_bins, states, got 'median'
    """

    r0: str = "exact"
    x: str = "pressure"
    average: str = "dphi"
    bins: int = 12
    max_saturated: float = 0.5
    centers: str = "all"
    mu_sizes: tuple[float, float | None] = (2.0, None)
    mu_pressure: tuple[float | None, float | None] = (None, None)
    protocol: str | None = None
    exclude_dphi: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for name, allowed in (("r0", R0_MODES), ("x", X_AXES), ("average", AVERAGES),
                              ("centers", CENTERS)):
            if getattr(self, name) not in allowed:
                raise ParameterError(f"{name} must be one of {', '.join(allowed)}, got "
                                     f"{show(getattr(self, name))}")
        if isinstance(self.bins, bool) or not isinstance(self.bins, int) or self.bins < 2:
            raise ParameterError(f"bins must be an integer >= 2, got {show(self.bins)}")
        if not 0.0 <= self.max_saturated <= 1.0:
            raise ParameterError(f"max_saturated is a fraction in [0, 1], got "
                                 f"{show(self.max_saturated)}")
        lo, hi = self.mu_sizes
        if not (math.isfinite(lo) and lo >= 0) or (hi is not None and not hi > lo):
            raise ParameterError(f"mu_sizes must be (r_min >= 0, r_max > r_min or None), got"
                                 f" {show(self.mu_sizes)}")
        plo, phi = self.mu_pressure
        if (plo is not None and not plo > 0) or (phi is not None and not phi > (plo or 0)):
            raise ParameterError(f"mu_pressure must be (P_min > 0 or None, P_max > P_min or"
                                 f" None), got {show(self.mu_pressure)}")
        if self.protocol not in (None, "compress", "decompress"):
            raise ParameterError(f"protocol must be compress, decompress or None, got "
                                 f"{show(self.protocol)}")
        try:
            ex = tuple(float(d) for d in self.exclude_dphi)
        except (TypeError, ValueError):
            ex = (math.nan,)
        if isinstance(self.exclude_dphi, str) or not all(math.isfinite(d) and d > 0
                                                          for d in ex):
            raise ParameterError(f"exclude_dphi must be a sequence of dphis > 0, got "
                                 f"{show(self.exclude_dphi)}")
        object.__setattr__(self, "exclude_dphi", ex)  # frozen: normalise to floats

    def changed(self, **kw: Any) -> Choices:
        """A copy with some choices changed."""
        return replace(self, **kw)

    def describe(self, base: Choices | None = None) -> str:
        """The choices that differ from ``base`` (default :data:`BASELINE`)."""
        base = BASELINE if base is None else base
        diff = [f"{k} = {_text(getattr(self, k))}" for k in self.__dataclass_fields__
                if getattr(self, k) != getattr(base, k)]
        return ", ".join(diff) if diff else "baseline"


def _text(v: Any) -> str:
    if isinstance(v, tuple):
        return "[" + ", ".join("-" if x is None else f"{x:g}" for x in v) + "]"
    return f"{v:g}" if isinstance(v, float) else str(v)


BASELINE = Choices()
"""rigidpts' defaults."""
PAPER_CHOICES = Choices(r0="grid", max_saturated=1.0, protocol="decompress",
                        exclude_dphi=(0.001,))
"""The paper's choices as its text states them: grid R0, ``<P>_g``, geometry averages at
fixed dphi, decompression, dphi = 0.001 left out by name (no saturation threshold)."""
PAPER_WITH_LOWEST = PAPER_CHOICES.changed(exclude_dphi=())
"""The paper's choices with dphi = 0.001 included (its ``nu = 0.45 +- 0.015``)."""


def select_tables(tables: dict[str, Any], choices: Choices) -> dict[str, Any]:
    """The tables as ``choices`` reads them: event sweeps on the integer grid, and only the
    box centre's sweeps with ``centers = "first"``."""
    out = dict(tables)
    if "nullity" in out:
        out["nullity"] = D.events_on_grid(out["nullity"])
    if choices.centers == "first":
        for kind, df in out.items():
            if kind != "packing" and "center_index" in df.columns:
                out[kind] = df[df["center_index"] == 0]
    return out


def excluded(dphis: NDArray, exclude: tuple[float, ...]) -> NDArray[np.bool_]:
    """Which of ``dphis`` are in ``exclude`` (to a relative 1e-9).

    Examples
    --------
    >>> excluded(np.array([0.001, 0.002, 0.1]), (0.001, 0.1)).tolist()
    [True, False, True]
    """
    dphis = np.asarray(dphis, float)
    out = np.zeros(dphis.shape, bool)
    for d in exclude:
        out |= np.isclose(dphis, d, rtol=1e-9, atol=0.0)
    return out


def states_fit(X: NDArray, Y: NDArray, include: NDArray, *, sign: float = -1.0,
               n_boot: int = 1000, seed: int = 0, level: float = LEVEL) -> ExponentFit:
    """Every included ``(packing, point)`` state as its own point of ``ln Y`` against
    ``ln X``; the interval is a bootstrap over packings (rows resampled whole).

    Examples
    --------
    >>> rng = np.random.default_rng(3)
    >>> P = np.exp(rng.uniform(-8, -2, (30, 6)))
    >>> R0 = 3.0 * P**-0.4 * np.exp(rng.normal(0, 0.05, P.shape))
    >>> f = states_fit(P, R0, np.ones(P.shape, bool), n_boot=200)
    >>> f.ci[0] < 0.4 < f.ci[1], f.n_points
    (True, 180)
    """
    X, Y = np.asarray(X, float), np.asarray(Y, float)
    ok = np.asarray(include, bool) & (X > 0) & (Y > 0) & np.isfinite(X) & np.isfinite(Y)
    with np.errstate(divide="ignore", invalid="ignore"):
        ols = linear_fit(np.log(X[ok]), np.log(Y[ok]), level)
    k = int(ok.any(axis=1).sum())
    why = too_few_packings(k)
    boot = np.array([sign * _loglog_slope(X[idx].ravel(), Y[idx].ravel(), ok[idx].ravel())
                     for idx in bootstrap_indices(X.shape[0], 0 if why else n_boot, seed)])
    ci = (math.nan, math.nan) if why else _percentile_ci(boot, level)
    ols_ci = tuple(sorted((sign * ols.slope_ci[0], sign * ols.slope_ci[1])))
    return ExponentFit(float(sign * ols.slope), ci, ols_ci, ols.intercept, int(ok.sum()), k,
                       ok[ok], X[ok], Y[ok], boot, why)


def binned(X: NDArray, *others: NDArray, bins: int = 12) -> tuple[NDArray, ...]:
    """Per packing, the mean of ``X`` and of each of ``others`` in ``bins`` logarithmic
    bins of ``X`` spanning every state: arrays of shape ``(packings, bins)``, NaN where a
    packing has no state in a bin.

    Examples
    --------
    >>> X = np.array([[1.0, 2.0, 10.0, 20.0], [1.5, 3.0, 12.0, np.nan]])
    >>> Xb, Yb = binned(X, 2 * X, bins=2)
    >>> Xb.tolist(), (Yb == 2 * Xb).all()
    ([[1.5, 15.0], [2.25, 12.0]], np.True_)
    """
    X = np.asarray(X, float)
    good = np.isfinite(X) & (X > 0)
    if not good.any():
        return tuple(np.full((X.shape[0], bins), np.nan) for _ in (X, *others))
    lx = np.log(X[good])
    edges = np.linspace(lx.min(), lx.max(), bins + 1)
    which = np.full(X.shape, -1)
    which[good] = np.clip(np.searchsorted(edges, lx, side="right") - 1, 0, bins - 1)
    out = []
    for A in (X, *others):
        A = np.asarray(A, float)
        sums = np.zeros((X.shape[0], bins))
        counts = np.zeros((X.shape[0], bins))
        rows, cols = np.nonzero((which >= 0) & np.isfinite(A))
        np.add.at(sums, (rows, which[rows, cols]), A[rows, cols])
        np.add.at(counts, (rows, which[rows, cols]), 1)
        with np.errstate(invalid="ignore"):
            out.append(np.where(counts > 0, sums / np.maximum(counts, 1), np.nan))
    return tuple(out)


def _x_values(avg: Any, n: int, dphis: NDArray, P: NDArray, choices: Choices) -> NDArray:
    if choices.x == "pressure":
        return P
    if "dphi_realised" in avg.columns:
        return D.pivot(avg, n, "dphi_realised", list(dphis))[2]
    return np.broadcast_to(dphis, P.shape).copy()  # no packing table: the nominal dphi


def r0_exponent(avg: Any, n: int, choices: Choices = BASELINE, *, nominal: bool = False,
                n_boot: int = 1000, seed: int = 0) -> tuple[ExponentFit, NDArray]:
    """``nu`` (or ``nu_nominal``) at one N under ``choices`` from the per-packing table of
    :func:`rigidpts.scaling.data.per_packing`.

    Returns the fit and the saturated fraction of each dphi (of each P bin with
    ``average = "pressure_bins"``): the points with ``fraction <= choices.max_saturated``
    whose dphi is not in ``choices.exclude_dphi`` enter. With ``average = "states"``
    the rule keeps or drops whole dphis, so every state of a kept dphi enters.
    """
    suffix = ("_nominal" if nominal else "") + ("_grid" if choices.r0 == "grid" else "")
    _, dphis, P = D.pivot(avg, n, "pressure")
    Y = D.pivot(avg, n, "R0" + suffix, list(dphis))[2]
    S = D.pivot(avg, n, "at_system" + suffix, list(dphis))[2]
    X = _x_values(avg, n, dphis, P, choices)
    named = excluded(dphis, choices.exclude_dphi)
    if choices.average == "pressure_bins":  # the named dphis' states enter no bin
        X = np.where(named, np.nan, X)
        X, Y, S = binned(X, Y, S, bins=choices.bins)
        named = np.zeros(X.shape[1], bool)
    frac = geometry_average(S)
    keep = (frac <= choices.max_saturated) & ~named
    if choices.average == "states":
        include = np.broadcast_to(keep, Y.shape)
        return states_fit(X, Y, include, n_boot=n_boot, seed=seed), frac
    return exponent_fit(X, Y, keep, n_boot=n_boot, seed=seed), frac


def mu_exponent(nullity: Any, n: int, choices: Choices = BASELINE, *, n_boot: int = 1000,
                seed: int = 0) -> tuple[ExponentFit | None, dict[str, Any]]:
    """``mu`` at one N: the slope in R of ``gamma`` over ``choices.mu_sizes`` per packing
    state, fitted as ``<slope>_g ~ <P>_g^-mu`` over the points with ``<P>_g`` in
    ``choices.mu_pressure``. None when fewer than two sizes are in the window."""
    r_min, r_max = choices.mu_sizes
    g = D.gamma_slopes(nullity, n, r_min=r_min, r_max=r_max)
    if g["sizes"].size < 2:
        return None, g
    p = geometry_average(g["P"])
    lo, hi = choices.mu_pressure
    keep = np.ones(p.shape, bool)
    if lo is not None:
        keep &= p >= lo
    if hi is not None:
        keep &= p <= hi
    return exponent_fit(g["P"], g["slope"], keep, n_boot=n_boot, seed=seed), g
