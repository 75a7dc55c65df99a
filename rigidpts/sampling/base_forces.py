"""The force network ensemble of a measured frictional region with bounded extra forces.

A measured network (photoelastic disks, :mod:`rigidpts.packing.io_photoelastic`) may not
balance with its listed contacts alone (:func:`rigidpts.sampling.balance.load_bearing`):
grains lean on the base plate, or contacts were missed. Give each free grain an extra
in-plane force ``F_g`` at its centre (no torque), bounded by ``|F_gx|, |F_gy| <= cap`` (a
box, so that the set stays a polytope; the Euclidean bound of the same forces is at most
``sqrt 2`` times it). Below the frame's
:func:`~rigidpts.sampling.balance.minimum_base_force` no network carries the whole measured
load, and the reference carries less.

1. :func:`nearest_with_base`: the reference, the network ``(f*, F*)`` balanced with such
   forces that is nearest to the measurement in the Coulomb metric's L1 norm, ``sum_c
   |fn - fn_m| + |ft - ft_m| / mu`` (one LP; a sliding contact's tied ``ft`` makes its
   ``fn`` count twice). A sub-region's loads cannot be the raw
   measured boundary forces: those are off balance by up to tens of mean forces
   (``docs/friction.md``).
2. :func:`base_force_polytope`: the square ``R``'s polytope

       {(f, F) : A(R) f + B F = b*(R),  |ft| <= mu fn, fn >= 0,  |F_g| <= cap},

   with ``b*(R)`` from the reference forces of the contacts that are not variable (as
   :func:`rigidpts.system.build_system` takes them from the packing), and ``F`` on the free
   constraint grains. It holds the reference's restriction.
3. :func:`measured_region`: the uniform ensemble of that polytope
   (:meth:`~rigidpts.sampling.sampler.Sampler.from_facets` from its Chebyshev centre), with
   ``C = <v_m^ . v^>`` against the *measured* forces and ``C_reference`` against the
   reference, ``v = (fn, ft / mu)`` per contact as in
   :func:`~rigidpts.sampling.lift.coulomb_lift` (a sliding contact's ``ft / mu = sign(ft_m)
   fn``; the extra forces do not enter), and the normal forces of every kept network for
   ``P(f)``.

On a balanced packing with ``cap = 0`` the reference is the packing and the ensemble is its
frictional force network ensemble.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import ConvergenceError, ParameterError
from rigidpts.network import ContactNetwork
from rigidpts.sampling.balance import extra_force_columns

__all__ = ["BaseReference", "BaseForcePolytope", "MeasuredRegion", "nearest_with_base",
           "base_force_polytope", "measured_region", "coulomb_vectors"]


def coulomb_vectors(network: ContactNetwork, contacts: NDArray[np.int64],
                    unknowns: ArrayLike) -> NDArray[np.float64]:
    """``(fn, ft / mu)`` per contact (last axis ``2 len(contacts)``) of networks given by
    their unknowns (last axis: the unknowns of ``contacts``, contact-major); a sliding
    contact's tangential force is tied to its cone, ``ft / mu = sign(ft_m) fn``.

    Examples
    --------
    A sticking contact (fn, ft) = (1, 0.25) and a sliding one at its cone, mu = 0.5:

    >>> from rigidpts.grains import FrictionalDisks
    >>> from rigidpts.packing import ContactForces, Packing
    >>> t = ContactForces([0, 0], [1, 2], [1.0, 2.0], [0.25, -1.0], 0.5,
    ...                   sliding=[False, True], fixed=[1, 2])
    >>> net = ContactNetwork(Packing([[2, 2], [1, 2], [2, 1]], [0.5] * 3, [8, 8],
    ...                              grain_model=FrictionalDisks(), contact_forces=t))
    >>> net.unknown_forces.tolist(), coulomb_vectors(net, np.arange(2), net.unknown_forces)
    ([1.0, 0.25, 2.0], array([ 1. ,  0.5,  2. , -2. ]))
    """
    counts = network.unknown_counts[contacts]
    start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    x = np.asarray(unknowns, dtype=float)
    fn = x[..., start]
    mu = network.grains.friction(network)[contacts]
    stick = counts == 2
    tangential = np.empty_like(fn)
    tangential[..., stick] = x[..., start[stick] + 1] / mu[stick]
    sign = np.where(network.grains.tangential_force(network)[contacts] < 0, -1.0, 1.0)
    tangential[..., ~stick] = sign[~stick] * fn[..., ~stick]
    out = np.empty(fn.shape[:-1] + (2 * len(contacts),))
    out[..., 0::2], out[..., 1::2] = fn, tangential
    return out


def _check(network: ContactNetwork, cap: float) -> None:
    if not network.grains.coulomb_cones:
        raise ParameterError(f"extra forces are for frictional packings; {network.grains.name}"
                             " grains have no Coulomb cones")
    if not (np.isfinite(cap) and cap >= 0):
        raise ParameterError(f"cap must be a force >= 0, got {cap!r}")
    if network.n_contacts == 0:
        raise ParameterError("the network has no contact")


@dataclass(frozen=True, eq=False)
class BaseReference:
    """The result of :func:`nearest_with_base`: ``forces`` (the network's unknowns), ``base``
    (``(len(free), 2)``, on the grains ``free``), ``cap``, ``change`` (the L1 distance to the
    measurement over the measurement's L1 norm, Coulomb metric) and ``seconds``."""

    forces: NDArray[np.float64]
    base: NDArray[np.float64]
    free: NDArray[np.int64]
    cap: float
    change: float
    seconds: float


def nearest_with_base(network: ContactNetwork, cap: float) -> BaseReference:
    """The network balanced with extra forces of at most ``cap`` per component that is
    nearest to the measured one (module docstring), by one LP (HiGHS IPM).

    The total load is not held fixed: below the frame's
    :func:`~rigidpts.sampling.balance.minimum_base_force` the nearest network carries less
    than the measured load (with ``cap = 0`` and no load-bearing contact, none: ``change =
    1``), and ``change`` says how much moved.

    Raises
    ------
    ParameterError
        No Coulomb cones, no contact, or a bad ``cap``.

    Examples
    --------
    A disk pressed by walls from the left and below (measured fn = 1 and 2, mu = 0.5) needs
    0.75 per component at least; with ``cap = 1`` the nearest network moves one unit of
    normal load (fn from (1, 2) to (1, 1)): a third of the measurement.

    >>> from rigidpts.grains import FrictionalDisks
    >>> from rigidpts.packing import ContactForces, Packing
    >>> t = ContactForces([0, 0], [1, 2], [1.0, 2.0], [0.0, 0.0], 0.5, fixed=[1, 2])
    >>> net = ContactNetwork(Packing([[2, 2], [1, 2], [2, 1]], [0.5] * 3, [8, 8],
    ...                              grain_model=FrictionalDisks(), contact_forces=t))
    >>> r = nearest_with_base(net, 1.0)
    >>> bool(np.abs(r.base).max() <= 1.0 + 1e-9), round(r.change, 6)
    (True, 0.333333)
    """
    from scipy.optimize import linprog

    from rigidpts.sampling.facets import coulomb_facets
    from rigidpts.system import force_matrix

    t0 = time.perf_counter()
    _check(network, cap)
    contacts = np.arange(network.n_contacts, dtype=np.int64)
    grains = np.flatnonzero(~network.rattler)  # a wall's rows are empty: it takes any load
    A = force_matrix(network, contacts, grains)
    B, free = extra_force_columns(network, grains, A.shape[0])
    G, _ = coulomb_facets(network, contacts)
    n, e = A.shape[1], B.shape[1]
    measured = np.asarray(network.unknown_forces, dtype=float)
    # the Coulomb metric: ft in units of mu; a sliding contact's fn moves its tied ft / mu
    # with it (|ft - ft_m| / mu = |fn - fn_m| on the cone), so it counts twice
    counts = network.unknown_counts
    weight = np.ones(n)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    stick = counts == 2
    mu = network.grains.friction(network)
    if np.any(mu[stick] <= 0):
        raise ParameterError("a sticking contact with mu = 0 has no cone to measure ft in")
    weight[start[stick] + 1] = 1.0 / mu[stick]
    weight[start[~stick]] = 2.0
    # variables (f, F, p, q): f - p + q = f_m, A f + B F = 0, G f <= 0, p, q >= 0
    eye = sp.identity(n, format="csr")
    a_eq = sp.vstack([sp.hstack([eye, sp.csr_matrix((n, e)), -eye, eye]),
                      sp.hstack([A, B, sp.csr_matrix((A.shape[0], 2 * n))])]).tocsr()
    b_eq = np.concatenate([measured, np.zeros(A.shape[0])])
    a_ub = sp.hstack([G, sp.csr_matrix((G.shape[0], e + 2 * n))]).tocsr()
    cost = np.concatenate([np.zeros(n + e), weight, weight])
    bounds = [(None, None)] * n + [(-cap, cap)] * e + [(0, None)] * (2 * n)
    res = linprog(cost, A_ub=a_ub, b_ub=np.zeros(G.shape[0]), A_eq=a_eq, b_eq=b_eq,
                  bounds=bounds, method="highs-ipm")
    if res.status != 0:
        raise ConvergenceError(f"nearest_with_base: the LP failed: {res.message}")
    f = res.x[:n]
    change = float(np.sum(weight * np.abs(f - measured)) / np.sum(weight * np.abs(measured)))
    return BaseReference(f.copy(), res.x[n:n + e].reshape(-1, 2).copy(), free, float(cap),
                         change, time.perf_counter() - t0)


@dataclass(frozen=True, eq=False)
class BaseForcePolytope:
    """``{x : A x = b, G x <= h}`` of a square with extra forces (module docstring): the
    first ``n_forces`` unknowns are the contacts' (``system``'s columns), then two per grain
    of ``free``; ``reference`` is the reference's point of it; ``tight`` facets, which hold
    with equality at every point, are among the equations."""

    A: sp.csr_matrix
    b: NDArray[np.float64]
    G: sp.csr_matrix
    h: NDArray[np.float64]
    n_forces: int
    free: NDArray[np.int64]
    reference: NDArray[np.float64]
    system: object
    tight: int = 0


def base_force_polytope(network: ContactNetwork, reference: BaseReference, size: float,
                        center: ArrayLike) -> BaseForcePolytope:
    """The polytope of the square of side ``size`` about ``center`` (module docstring)."""
    from rigidpts.errors import RegionError
    from rigidpts.sampling.facets import coulomb_facets, implicit_equalities
    from rigidpts.system import build_system, region_loads

    _check(network, reference.cap)
    system = build_system(network, float(size), center, check=False)  # measured: off balance
    if system.is_whole or system.wraps:
        raise RegionError(f"the square of side {size:g} wraps around the box: take a square"
                          " inside it")
    b = region_loads(network, system.region, reference.forces)
    B, free = extra_force_columns(network, system.grains, system.A.shape[0])
    cones, _ = coulomb_facets(network, system.contacts)
    eye = sp.identity(B.shape[1], format="csr")
    G = sp.block_diag([cones, sp.vstack([eye, -eye])], format="csr")
    h = np.concatenate([np.zeros(cones.shape[0]), np.full(2 * B.shape[1], reference.cap)])
    index = {int(g): k for k, g in enumerate(reference.free)}
    x_ref = np.concatenate([reference.forces[network.unknowns(system.contacts)],
                            reference.base[[index[int(g)] for g in free]].ravel()])
    A = sp.hstack([system.A, B]).tocsr()
    # facets no network of the square leaves (a contact nothing can load, an extra force at
    # its bound throughout) are equations: the rest has an interior to sample
    tight = implicit_equalities(A, b, G, h)
    A = sp.vstack([A, G[tight]]).tocsr()
    return BaseForcePolytope(A, np.concatenate([b, h[tight]]), G[~tight].tocsr(), h[~tight],
                             system.n_unknowns, free, x_ref, system, int(tight.sum()))


@dataclass(frozen=True, eq=False)
class MeasuredRegion:
    """What :func:`measured_region` measured.

    Attributes
    ----------
    C, C_se, C_ess, C_rhat : float
        The overlap with the measured forces (module docstring) and its diagnostics.
    C_reference, C_reference_se : float
        The overlap with the reference's forces.
    reliable : bool
        Both error bars are trustworthy (:mod:`rigidpts.sampling.diagnostics`).
    fn_samples : ndarray
        Normal forces of every kept network after burn-in (networks x contacts).
    fn_measured, fn_reference : ndarray
        The measured and the reference's normal forces of the region's contacts.
    margin : float
        The start's distance to the nearest facet (Chebyshev radius), force units.
    dimension, n_contacts, n_free : int
    tight : int
        Facets that hold with equality throughout (moved into the equations).
    seconds : float
    """

    C: float
    C_se: float
    C_ess: float
    C_rhat: float
    C_reference: float
    C_reference_se: float
    reliable: bool
    fn_samples: NDArray[np.float64]
    fn_measured: NDArray[np.float64]
    fn_reference: NDArray[np.float64]
    margin: float
    dimension: int
    n_contacts: int
    n_free: int
    tight: int
    seconds: float


def measured_region(network: ContactNetwork, reference: BaseReference, size: float,
                    center: ArrayLike, *, seconds: float = 5.0, method: str = "auto",
                    chains: int = 4, seed: int = 0) -> MeasuredRegion:
    """Sample the square's ensemble with extra forces (module docstring) for ``seconds`` of
    walk (the set-up comes on top: :attr:`MeasuredRegion.seconds` is the whole).

    Raises
    ------
    ParameterError
        No frictional model, no contact, or a polytope that is a single point (every facet
        holds with equality: nothing to sample).
    RegionError
        A square that wraps around the box.
    """
    from rigidpts.sampling.diagnostics import summarize
    from rigidpts.sampling.facets import interior_point
    from rigidpts.sampling.sampler import Sampler

    t0 = time.perf_counter()
    poly = base_force_polytope(network, reference, size, center)
    if poly.G.shape[0] == 0:
        raise ParameterError(f"the square of side {size:g} has a single network (every facet"
                             " holds with equality): its ensemble has dimension 0")
    start = interior_point(poly.A, poly.b, poly.G, poly.h)
    # seconds bounds the walk; the set-up (the equalities' LPs, the lift, the rounding)
    # comes on top and is in the result's seconds (force: never refused for it)
    sampler = Sampler.from_facets(poly.A, poly.b, poly.G, poly.h, start.x, method,
                                  chains=chains, seed=seed, keep_forces=True, force=True)
    sampler.run(seconds=seconds)
    x = sampler.networks()[..., :poly.n_forces]
    x = x[:, x.shape[1] // 10:]
    contacts = poly.system.contacts
    v = coulomb_vectors(network, contacts, x)
    norm = np.linalg.norm(v, axis=-1)

    def overlap(ref: NDArray) -> tuple[float, float, float, float, bool]:
        r = coulomb_vectors(network, contacts, ref)
        est = summarize((v @ r) / (norm * np.linalg.norm(r)), 1, None, "sokal")
        return float(est.mean), float(est.se), float(est.ess), float(est.rhat), \
            bool(est.reliable)

    c = overlap(poly.system.f0)
    c_ref = overlap(poly.reference[:poly.n_forces])
    first = np.concatenate([[0], np.cumsum(network.unknown_counts[contacts])[:-1]])
    first = first.astype(np.int64)
    return MeasuredRegion(
        c[0], c[1], c[2], c[3], c_ref[0], c_ref[1], c[4] and c_ref[4],
        x[..., first].reshape(-1, len(contacts)), np.asarray(poly.system.f0)[first],
        poly.reference[:poly.n_forces][first], float(start.margin), int(sampler.poly.dn),
        len(contacts), len(poly.free), poly.tight, time.perf_counter() - t0)
