"""Biased force network ensembles: the non-flat measures on the force polytope as the
terms of a log-concave density.

The flat ensemble is uniform on ``{f >= 0 : A f = b}``. A biased one has the density

    p(f) ∝ exp(-g·f - sum_c q_c (f_c - h_c)^2)        on the same polytope,

with per-contact ``g`` (linear), ``q >= 0`` (quadratic) and ``h`` (its centre), all
fixed by the region before sampling. Every such density is log-concave, so on a chord
``f + t v`` it is a truncated exponential (``q = 0``) or a truncated normal in ``t``, which
:mod:`rigidpts.sampling.truncated` draws exactly. ``fbar`` is the mean of ``f0`` over the
region's variable contacts, and sets the force scale:

============  =================================================  ===========================
measure       density                                            physics
============  =================================================  ===========================
``flat``      1                                                  the paper's ensemble
``tilt:B``    ``exp(-B sum_c f_c / fbar)``                       a force "temperature"
                                                                 ``fbar / B`` (B < 0 favours
                                                                 large forces)
``gauss:B``   ``exp(-B sum_c (f_c - f0_c)^2 / fbar^2)``, B >= 0  elastic-energy-like pull
                                                                 toward the packing's own
                                                                 network
``energy:B``  ``exp(-B sum_c f_c^2 / fbar^2)``, B >= 0           the Boltzmann weight of the
                                                                 elastic energy stored in the
                                                                 contacts (harmonic springs)
``shear:B``   ``exp(B Sxy / (fbar V))``                          a small imposed shear
                                                                 stress, either sign
============  =================================================  ===========================

``Sxy = sum_c f_c r_c^x n_c^y`` runs over the variable contacts with both ends interior
(each once; ``r_c`` the centre-to-centre vector and ``n_c`` its unit normal, so the product
does not depend on the contact's orientation) and ``V`` is the region's volume: ``R^d`` for
a square region, the box volume for the whole system. ``B = 0`` is the flat measure for
every kind.

A harmonic contact ``U = (k/2)(1 - r/s)^2`` carries the force ``f = (k/s)(1 - r/s)`` and
stores ``U = s^2 f^2 / (2k)``, so ``energy:B`` is ``exp(-E / T)`` with ``B = s^2 fbar^2 /
(2 k T)`` when every contact has the same ``s`` (monodisperse grains); in a mixture it
weighs every contact alike, where ``E`` weighs it by ``s_c^2``. ``tilt`` weighs much less
than it seems: the trace of the virial, ``sum_c f_c (r_c . n_c)`` over a region's variable
contacts, is fixed by force balance (:func:`virial_trace_weights`), so on the polytope
``sum_c f_c`` moves only through the spread of the contact lengths ``r_c . n_c``.

This module builds the terms and evaluates the density and its gradient;
:func:`face_bias` hands them to the walks (``chr``, ``hit-and-run``: the exact chord
conditional; ``random-walk``: a Metropolis test), through ``Sampler(..., bias=...)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import ParameterError, show

__all__ = ["KINDS", "Bias", "BiasTerms", "parse_bias", "bias_terms", "reference_terms",
           "virial_trace_weights", "frictional_bias_terms",
           "shear_moment", "face_bias"]

KINDS = ("flat", "tilt", "gauss", "energy", "shear")


@dataclass(frozen=True)
class Bias:
    """A measure: its ``kind`` (:data:`KINDS`) and strength ``beta``.

    Examples
    --------
    >>> str(Bias("tilt", 1.5)), Bias("gauss", 0.0).is_flat, str(Bias())
    ('tilt:1.5', True, 'flat')
    """

    kind: str = "flat"
    beta: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ParameterError(f"bias must be one of {', '.join(KINDS)}, got "
                                 f"{show(self.kind)}")
        if isinstance(self.beta, bool) or not isinstance(self.beta, int | float) \
                or not math.isfinite(self.beta):
            raise ParameterError(f"bias strength must be a finite number, got "
                                 f"{show(self.beta)}")
        if self.kind == "flat" and self.beta != 0:
            raise ParameterError("the flat measure has no strength")
        if self.kind in ("gauss", "energy") and self.beta < 0:
            raise ParameterError(f"{self.kind}:BETA needs BETA >= 0 (a negative one is not "
                                 f"log-concave), got {show(self.beta)}")
        object.__setattr__(self, "beta", float(self.beta))

    @property
    def is_flat(self) -> bool:
        """True for the flat measure (any kind at ``beta = 0``)."""
        return self.beta == 0.0

    @property
    def order(self) -> int:
        """The measure's order in ``f``: 0 flat, 1 linear (``tilt``, ``shear``), 2 quadratic
        (``gauss``, ``energy``); what a walk's capabilities are checked against
        (:mod:`rigidpts.sampling.engines`).

        Examples
        --------
        >>> Bias().order, Bias("tilt", 2).order, Bias("shear", -1).order, Bias("gauss", 1).order
        (0, 1, 1, 2)
        >>> Bias("gauss", 0.0).order, Bias("energy", 3).order   # flat at zero strength
        (0, 2)
        """
        if self.is_flat:
            return 0
        return 2 if self.kind in ("gauss", "energy") else 1

    def __str__(self) -> str:
        return "flat" if self.kind == "flat" else f"{self.kind}:{self.beta:g}"


def parse_bias(text: str | Bias | None) -> Bias:
    """``"flat"``, ``"tilt:BETA"``, ``"gauss:BETA"``, ``"energy:BETA"``, ``"shear:BETA"``
    (or a :class:`Bias`, or None for flat).

    Examples
    --------
    >>> parse_bias("shear:-0.5"), parse_bias(None)
    (Bias(kind='shear', beta=-0.5), Bias(kind='flat', beta=0.0))
    >>> parse_bias("tilt")
    Traceback (most recent call last):
    ...
    rigidpts.errors.ParameterError: bias 'tilt' needs a strength: tilt:BETA
    """
    if text is None:
        return Bias()
    if isinstance(text, Bias):
        return text
    if not isinstance(text, str):
        raise ParameterError(f"bias must be a string such as 'tilt:1.5', got {show(text)}")
    kind, sep, value = text.strip().partition(":")
    if kind == "flat" and not sep:
        return Bias()
    if not sep:
        raise ParameterError(f"bias {text!r} needs a strength: {kind}:BETA")
    try:
        beta = float(value)
    except ValueError:
        raise ParameterError(f"bias {text!r}: the strength {value!r} is not a number"
                             ) from None
    return Bias(kind, beta)


@dataclass(frozen=True)
class BiasTerms:
    """``log p(f) = -linear·f - sum quadratic (f - center)^2 + const`` for one region's
    variable contacts (arrays of length ``n``), with the force scale ``fbar`` and the
    region volume ``volume``."""

    bias: Bias
    linear: NDArray[np.float64]
    quadratic: NDArray[np.float64]
    center: NDArray[np.float64]
    fbar: float
    volume: float

    @property
    def order(self) -> int:
        """0 under the flat measure, else 2 if any quadratic term is nonzero, else 1 (as
        :attr:`Bias.order`, from the terms themselves)."""
        if self.bias.is_flat:
            return 0
        return 2 if bool(np.any(self.quadratic)) else 1

    def log_density(self, f: ArrayLike) -> NDArray[np.float64] | float:
        """Unnormalised ``log p`` of one network ``f`` (shape ``(n,)``) or of many
        (``(k, n)``)."""
        f = np.asarray(f, float)
        return -(f @ self.linear) - ((f - self.center) ** 2) @ self.quadratic

    def gradient(self, f: ArrayLike) -> NDArray[np.float64]:
        """``d log p / d f``."""
        f = np.asarray(f, float)
        return -self.linear - 2.0 * self.quadratic * (f - self.center)


def _interior_pairs(system: Any) -> NDArray[np.bool_]:
    """Per variable contact: are both ends interior?"""
    net = system.network
    inside = np.zeros(net.packing.n, dtype=bool)
    inside[system.region.interior] = True
    c = system.contacts
    return inside[net.i[c]] & inside[net.j[c]]


def _shear_weights(system: Any) -> NDArray[np.float64]:
    """Per variable contact, ``r^x n^y`` if both ends are interior, else 0: ``Sxy = w.f``."""
    net = system.network
    c = system.contacts
    return net.vector[c, 0] * net.normal[c, 1] * _interior_pairs(system)


def _volume(system: Any) -> float:
    box = system.network.packing.box
    if system.is_whole:
        return float(np.prod(box))
    return float(system.region.boundary.size) ** system.dim


def shear_moment(system: Any, f: ArrayLike) -> NDArray[np.float64] | float:
    """``Sxy = sum_c f_c r_c^x n_c^y`` over the variable contacts with both ends interior
    (for the whole system and ``f = f0``, ``V sigma_xy``).

    Examples
    --------
    >>> from rigidpts.data import jammed_network
    >>> from rigidpts.system import build_system
    >>> net = jammed_network(60, 0.05, seed=1)
    >>> s = build_system(net, net.packing.box.max(), net.packing.box / 2)
    >>> xy = float(shear_moment(s, s.f0)) / float(net.packing.box.prod())
    >>> bool(abs(xy - net.stress[0, 1]) < 1e-12)      # the whole system: V sigma_xy
    True
    """
    return np.asarray(f, float) @ _shear_weights(system)


def virial_trace_weights(system: Any) -> NDArray[np.float64]:
    """Per variable contact, ``w_c = r_c . n_c`` (the centre-to-centre vector along the
    contact normal: the contact length ``r_c`` for disks and spheres), so that ``sum_c f_c
    w_c`` is the trace of the region's virial ``sum_c f_c r_c (x) n_c``.

    The trace is the same for every network of the polytope of a region that does not
    wrap, and of the whole system. Sum ``x_i . (row of grain i)`` over every grain with
    rows: each variable contact appears in the rows of both its grains and contributes
    ``f_c (x_j - x_i) . n_c``, while the right-hand sides give a constant, so ``w`` lies in
    the row space of ``A``. The whole system's stress rows fix it directly (``V tr sigma``).
    A region that wraps around the torus has no consistent positions ``x_i``, and there the
    trace moves. On the polytope of a non-wrapping region, ``tilt:B`` is therefore the
    measure ``exp(-B sum_c f_c (1 - w_c / wbar) / fbar)`` for any constant ``wbar``: it
    weighs only the spread of the contact lengths.

    Examples
    --------
    >>> from scipy.linalg import null_space
    >>> from rigidpts.data import jammed_network
    >>> from rigidpts.system import build_system
    >>> net = jammed_network(100, 0.02, seed=3)
    >>> s = build_system(net, 8.0, net.packing.box / 2)
    >>> w = virial_trace_weights(s)
    >>> G = null_space(s.A.toarray())                  # the directions of the polytope
    >>> bool(np.abs(G.T @ w).max() < 1e-12 * np.linalg.norm(w)), G.shape[1] > 0
    (True, True)
    """
    net = system.network
    c = system.contacts
    return np.einsum("ij,ij->i", net.vector[c], net.normal[c])


def reference_terms(bias: str | Bias | None, f0: ArrayLike, volume: float = 1.0) -> BiasTerms:
    """The terms of a ``flat``, ``tilt``, ``gauss`` or ``energy`` measure from the reference
    network
    ``f0`` alone (``fbar = mean f0``); ``shear`` needs the region's geometry
    (:func:`bias_terms`).

    Examples
    --------
    >>> t = reference_terms("gauss:2", [1.0, 3.0])
    >>> t.fbar, t.quadratic.tolist(), t.center.tolist()
    (2.0, [0.5, 0.5], [1.0, 3.0])
    >>> t = reference_terms("energy:2", [1.0, 3.0])     # centred on zero force
    >>> t.quadratic.tolist(), t.center.tolist(), float(t.log_density([2.0, 2.0]))
    ([0.5, 0.5], [0.0, 0.0], -4.0)
    """
    bias = parse_bias(bias)
    f0 = np.asarray(f0, float)
    if f0.ndim != 1 or f0.size == 0 or not np.all(np.isfinite(f0)):
        raise ParameterError("a bias needs a finite reference network f0 with one force per"
                             " variable contact")
    if bias.kind == "shear":
        raise ParameterError("shear:BETA needs the region's geometry: build the sampler with"
                             " Sampler.from_system (or pass BiasTerms from bias_terms)")
    fbar = float(np.mean(f0))
    if not fbar > 0:
        raise ParameterError(f"the reference network's mean force must be > 0, got {fbar:g}")
    n = f0.size
    linear, quadratic, center = np.zeros(n), np.zeros(n), np.zeros(n)
    if bias.kind == "tilt":
        linear[:] = bias.beta / fbar
    elif bias.kind == "gauss":
        quadratic[:] = bias.beta / fbar**2
        center = f0.copy()
    elif bias.kind == "energy":
        quadratic[:] = bias.beta / fbar**2
    return BiasTerms(bias, linear, quadratic, center, fbar, float(volume))


def face_bias(terms: BiasTerms, poly: Any) -> Any:
    """The terms on the face coordinates of a prepared polytope (what the kernels take).

    The contacts that are zero in every network only add a constant to ``log p``. The
    kernels take one quadratic strength for all contacts (every measure here has one).

    Raises
    ------
    ParameterError
        Terms of the wrong length, or a quadratic strength that differs between contacts.
    """
    from rigidpts.sampling._kernels import FaceBias

    if terms.linear.shape != (poly.n,) or terms.quadratic.shape != (poly.n,) \
            or terms.center.shape != (poly.n,):
        raise ParameterError(f"bias terms have {terms.linear.shape[0]} contacts, the"
                             f" polytope {poly.n}")
    q = terms.quadratic[poly.free]
    if q.size and (np.ptp(q) > 1e-12 * abs(q).max() or q.min() < 0):
        raise ParameterError("the walks take one quadratic bias strength >= 0 for every"
                             " contact")
    return FaceBias(np.ascontiguousarray(terms.linear[poly.free]),
                    float(q[0]) if q.size else 0.0,
                    np.ascontiguousarray(terms.center[poly.free]))


def frictional_bias_terms(bias: str | Bias | None, system: Any, lift: Any) -> BiasTerms:
    """The terms of ``bias`` on a frictional region, on the Coulomb slacks the walks sample
    (:func:`~rigidpts.sampling.lift.coulomb_lift`; the map ``x = X s`` is linear, so a term
    linear in the unknowns stays linear, ``g_s = X^T g_x``).

    ``fbar`` is the mean normal force of the region's contacts, and

    - ``tilt:B`` weighs the normal forces, ``exp(-B sum_c fn_c / fbar)``;
    - ``shear:B`` weighs ``exp(B Sxy / (fbar V))`` with ``Sxy`` the region's shear virial
      of the full contact forces, ``sum_c (fn n + ft t) (x) r`` symmetrised, over the
      contacts with both ends interior (the whole system: ``V sigma_xy``);
    - ``gauss:B`` is ``exp(-B sum_c [(fn - fn0)^2 + ((ft - ft0) / mu)^2] / fbar^2)``: the
      pull toward the packing's own network in the metric of ``C`` and ``eta``
      (:func:`~rigidpts.sampling.lift.coulomb_lift`), which is ``|s - s0|^2`` on the slacks,
      one strength for every slack as the walks take it; at ``mu -> 0`` (every contact
      sliding) it is twice the frictionless ``gauss:B`` exponent.

    ``energy:B`` is refused: a frictional contact's elastic energy ``fn^2 / (2 kn) + ft^2 /
    (2 kt)`` weighs the tangential force by ``kn / kt``, not by ``1 / mu^2``, and is not
    diagonal on the slacks.

    Raises
    ------
    ParameterError
        ``energy:B``, or a region without contacts.
    """
    from rigidpts.network import stress_components

    bias = parse_bias(bias)
    if system.n_contacts == 0:
        raise ParameterError("the region has no variable contact: no force network to bias")
    if bias.kind == "energy":
        raise ParameterError("energy:BETA is not defined on frictional regions: a contact's"
                             " elastic energy weighs ft by kn/kt, not the Coulomb metric of"
                             " the walks; use tilt, gauss or shear")
    net, contacts = system.network, system.contacts
    fbar = float(np.mean(net.force[contacts]))
    if not fbar > 0:
        raise ParameterError(f"the region's mean normal force must be > 0, got {fbar:g}")
    volume = _volume(system)
    counts = net.unknown_counts[contacts]
    normal = np.concatenate([[0], np.cumsum(counts)[:-1]])  # fn: each contact's first
    linear_x = np.zeros(int(counts.sum()))
    k = lift.k
    quadratic, center = np.zeros(k), np.zeros(k)
    if bias.kind == "tilt":
        linear_x[normal] = bias.beta / fbar
    elif bias.kind == "shear":
        xy = stress_components(system.dim).index((0, 1))
        w = net.stress_entries(contacts)[:, xy] * np.repeat(_interior_pairs(system), counts)
        linear_x = -bias.beta * w / (fbar * volume)  # log p = +beta Sxy / (fbar V)
    elif bias.kind == "gauss":
        quadratic[:] = bias.beta / fbar**2
        center = np.asarray(lift.reference, dtype=float).copy()
    linear = np.asarray(lift.X.T @ linear_x, dtype=float).ravel()
    return BiasTerms(bias, linear, quadratic, center, fbar, volume)


def bias_terms(bias: str | Bias | None, system: Any) -> BiasTerms:
    """The density terms of ``bias`` on the region of ``system``
    (a :class:`~rigidpts.system.ForceBalanceSystem`); see the module docstring.

    Examples
    --------
    >>> from rigidpts.data import jammed_network
    >>> from rigidpts.system import build_system
    >>> net = jammed_network(60, 0.05, seed=1)
    >>> s = build_system(net, 5.0, net.packing.box / 2)
    >>> t = bias_terms("tilt:2", s)
    >>> bool(np.allclose(t.linear, 2 / s.f0.mean())), float(t.quadratic.max())
    (True, 0.0)
    """
    bias = parse_bias(bias)
    if system.n_contacts == 0:
        raise ParameterError("the region has no variable contact: no force network to bias")
    volume = _volume(system)
    if bias.kind != "shear":
        return reference_terms(bias, system.f0, volume)
    fbar = float(np.mean(system.f0))
    linear = -bias.beta * _shear_weights(system) / (fbar * volume)  # log p = +beta Sxy / (fbar V)
    zero = np.zeros(system.n_contacts)
    return BiasTerms(bias, linear, zero, zero.copy(), fbar, volume)
