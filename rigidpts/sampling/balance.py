"""The balanced force network nearest to measured forces: a reference for the ensemble.

Forces measured in an experiment (photoelastic disks: :mod:`rigidpts.packing.io_photoelastic`)
do not balance: every grain's force and torque sums are off by the measurement error (2 to 67
mean forces over a frame, ``docs/friction.md``). A sub-region's load ``b(R)``, read from
the measured forces of its boundary contacts, is then in general not carried by any
network inside the Coulomb cones, and its force network ensemble is empty. The nearest
balanced network,

    f* = argmin |f - f_m|^2  subject to  A f = 0 (every free grain: force and torque),
                                         |ft| <= mu fn, fn >= 0 (every contact's cone),

(the sum over the unknowns of ``A``: ``(fn, ft)`` of sticking contacts, ``fn`` of sliding
ones; walls are fixed grains and take any load) is a reference that is balanced by
construction and differs from the measurement by as little as the constraints allow.
:func:`balance_forces` computes it by Dykstra's alternating projections between the two
convex sets: the affine set ``A f = 0`` (one sparse LU of the KKT matrix of the independent
rows, exact pivots of :func:`rigidpts.rank.exact.exact_basis`) and the product of the
contacts' cones (a closed-form projection per contact). Dykstra's corrections make the limit
the projection onto the *intersection*, not just a point of it. It stops when the two
iterates agree to ``tol`` mean forces and reports the iterations, the balance residual and
the cone violation of the result (the cone projection's side: it is inside every cone; its
residual is what is left of the imbalance).

Whether there is anything to project onto is a question of its own: the balanced
compressive networks in the cones form a convex cone, and :func:`load_bearing` finds, by
one linear program, the contacts that carry force in at least one of them. A free grain
whose contacts all lie within a half-plane (more than ``pi + 2 atan(mu)`` of its
directions free of contacts) cannot balance and carries nothing, and its neighbours may
follow: a measured contact network that misses contacts can have no load-bearing contact
at all, and then the nearest balanced network is zero.

Examples
--------
Three touching free disks in a triangle with unit normal forces: no compressive network
balances them (each disk is pushed out of the triangle), and the nearest balanced network in
the cones is zero.

>>> from rigidpts.grains import FrictionalDisks
>>> from rigidpts.network import ContactNetwork
>>> from rigidpts.packing import ContactForces, Packing
>>> h = 3 ** 0.5 / 2
>>> t = ContactForces([0, 0, 1], [1, 2, 2], [1.0, 1.0, 1.0], [0.0, 0.0, 0.0], 0.5)
>>> p = Packing([[4, 4], [5, 4], [4.5, 4 + h]], [0.5] * 3, [16, 16],
...             grain_model=FrictionalDisks(), contact_forces=t)
>>> b = balance_forces(ContactNetwork(p))
>>> bool(np.allclose(b.forces, 0.0, atol=1e-9)), round(b.change, 6)
(True, 1.0)
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from rigidpts.errors import ConvergenceError, ParameterError
from rigidpts.network import ContactNetwork
from rigidpts.packing import ContactForces, Packing
from rigidpts.system import force_matrix

__all__ = ["BalancedForces", "BaseForce", "balance_forces", "extra_force_columns",
           "load_bearing", "minimum_base_force", "project_cones"]


@dataclass(frozen=True, eq=False)
class BalancedForces:
    """The result of :func:`balance_forces`.

    Attributes
    ----------
    packing : Packing
        The measured packing with the balanced forces (its network's contacts; a contact
        that ends on its cone is sliding, one with ``fn = 0`` has zero force).
    forces, measured : ndarray
        The balanced and the measured unknowns (the network's columns).
    change : float
        ``|f* - f_m| / |f_m|``.
    residual : float
        ``max |A f*|`` over the free grains, in mean normal forces.
    iterations : int
    seconds : float
    """

    packing: Packing
    forces: NDArray[np.float64]
    measured: NDArray[np.float64]
    change: float
    residual: float
    iterations: int
    seconds: float


def project_cones(f: NDArray, first: NDArray, stick: NDArray, mu: NDArray,
                  slide: NDArray) -> NDArray[np.float64]:
    """Per contact, the nearest point of its cone: ``|ft| <= mu fn`` for the sticking
    contacts (unknowns ``first[stick]``, ``first[stick] + 1``), ``fn >= 0`` for the sliding
    ones (``first[slide]``).

    Examples
    --------
    >>> f = np.array([1.0, 2.0, -1.0, 0.5, 3.0])  # (fn, ft) outside, (fn, ft) polar, fn
    >>> project_cones(f, np.array([0, 2, 4]), np.array([0, 1]), np.array([0.5, 0.5]),
    ...               np.array([2])).round(3).tolist()
    [1.6, 0.8, 0.0, 0.0, 3.0]
    """
    out = f.copy()
    fn, ft = f[first[stick]], f[first[stick] + 1]
    norm = np.sqrt(1.0 + mu * mu)
    inside = np.abs(ft) <= mu * fn
    polar = mu * np.abs(ft) <= -fn  # within the polar cone: the apex is nearest
    # the nearest point of the boundary ray (1, sign(ft) mu) / norm
    along = np.maximum((fn + mu * np.abs(ft)) / norm, 0.0)
    pn = np.where(inside, fn, np.where(polar, 0.0, along / norm))
    pt = np.where(inside, ft, np.where(polar, 0.0, np.sign(ft) * mu * along / norm))
    out[first[stick]], out[first[stick] + 1] = pn, pt
    out[first[slide]] = np.maximum(f[first[slide]], 0.0)
    return out


def balance_forces(network: ContactNetwork, *, tol: float = 1e-10,
                   max_iter: int = 100000) -> BalancedForces:
    """The balanced network nearest (least squares) to the packing's listed forces, inside
    every Coulomb cone (module docstring).

    Parameters
    ----------
    network : ContactNetwork
        Of a frictional packing (:class:`~rigidpts.grains.FrictionalDisks`), e.g. measured.
    tol : float
        Stop when the affine and the cone iterate agree to ``tol`` mean forces (max norm).
    max_iter : int

    Raises
    ------
    ParameterError
        A model without Coulomb cones.
    ConvergenceError
        ``max_iter`` iterations without reaching ``tol`` (the message gives the gap).
    """
    model = network.grains
    if not model.coulomb_cones:
        raise ParameterError(f"balance_forces needs a frictional packing; {model.name} grains"
                             " have no Coulomb cones")
    t0 = time.perf_counter()
    packing = network.packing
    contacts = np.arange(network.n_contacts, dtype=np.int64)
    grains = np.flatnonzero(~network.rattler)  # a wall's rows are zero: it takes any load
    A = force_matrix(network, contacts, grains)
    f_m = network.unknown_forces.astype(float)
    n = len(f_m)
    counts = network.unknown_counts
    first = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    stick, slide = np.flatnonzero(counts == 2), np.flatnonzero(counts == 1)
    mu = model.friction(network)[stick]
    scale = float(np.mean(f_m[first])) if n else 1.0
    if n and A.nnz:
        from rigidpts.rank.exact import exact_basis

        rows, _ = exact_basis(network, contacts, grains)
        Ap = sp.csr_matrix(A[np.asarray(rows, dtype=np.int64)])
        r = Ap.shape[0]
        kkt = sp.bmat([[sp.identity(n), Ap.T], [Ap, None]], format="csc")
        lu = spla.splu(kkt)

        def affine(x: NDArray) -> NDArray:
            """The nearest point of ``A f = 0``."""
            return lu.solve(np.concatenate([x, np.zeros(r)]))[:n]
    else:
        def affine(x: NDArray) -> NDArray:
            return x

    def cones(x: NDArray) -> NDArray:
        return project_cones(x, first, stick, mu, slide)

    x, p, q = f_m.copy(), np.zeros(n), np.zeros(n)
    gap = np.inf
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported
        y = affine(x + p)
        p = x + p - y
        x_new = cones(y + q)
        q = y + q - x_new
        gap = float(np.max(np.abs(x_new - y), initial=0.0)) / scale
        step = float(np.max(np.abs(x_new - x), initial=0.0)) / scale
        x = x_new
        if gap <= tol and step <= tol:
            break
    else:
        raise ConvergenceError(f"balance_forces: {max_iter} iterations, the balanced and the"
                               f" cone iterates still {gap:.3g} mean forces apart")
    residual = float(np.max(np.abs(A @ x), initial=0.0)) / scale
    change = float(np.linalg.norm(x - f_m) / max(np.linalg.norm(f_m), 1e-300))
    fn = x[first].copy()
    ft = np.zeros(network.n_contacts)
    ft[stick] = x[first[stick] + 1]
    table = packing.contact_forces
    trows = model.table_rows(network)
    ft[slide] = table.sign[trows[slide]] * table.mu[trows[slide]] * fn[slide]
    fn = np.maximum(fn, 0.0)
    arm = None if table.arm is None else table.arm[trows]
    fixed = np.flatnonzero(network.fixed)
    balanced = ContactForces(network.i, network.j, fn, ft, table.mu[trows],
                             sliding=table.sliding[trows] & (fn > 0), arm=arm,
                             fixed=fixed if len(fixed) else None)
    out = Packing(packing.positions, packing.radii, packing.box, packing.k,
                  {**packing.metadata, "balanced_change": change,
                   "balanced_residual": residual, "balanced_iterations": it},
                  grain_model=model, contact_forces=balanced)
    return BalancedForces(out, x, f_m, change, residual, it, time.perf_counter() - t0)


def load_bearing(network: ContactNetwork) -> NDArray[np.bool_]:
    """Per contact: does some balanced network inside the cones (``A f = 0`` on every free
    grain, ``|ft| <= mu fn``) load it, ``fn > 0``.

    One LP (HiGHS) on the homogeneous cone: maximise ``sum t`` with ``t_c <= fn_c``,
    ``0 <= t_c <= 1``. The cone is closed under sums, so its optimum has ``t_c = 1`` exactly
    for the contacts some balanced network loads, ``t_c = 0`` for the others.

    Raises
    ------
    ParameterError
        A model without Coulomb cones.

    Examples
    --------
    Three free disks in a triangle carry nothing; a disk between two walls carries both
    its contacts.

    >>> from rigidpts.grains import FrictionalDisks
    >>> from rigidpts.network import ContactNetwork
    >>> from rigidpts.packing import ContactForces, Packing
    >>> t = ContactForces([0, 0, 1], [1, 2, 2], [1.0] * 3, [0.0] * 3, 0.5)
    >>> p = Packing([[4, 4], [5, 4], [4.5, 4 + 3 ** 0.5 / 2]], [0.5] * 3, [16, 16],
    ...             grain_model=FrictionalDisks(), contact_forces=t)
    >>> load_bearing(ContactNetwork(p)).tolist()
    [False, False, False]
    >>> t = ContactForces([0, 0], [1, 2], [1.0, 2.0], [0.0, 0.0], 0.5, fixed=[1, 2])
    >>> p = Packing([[2, 2], [1, 2], [3, 2]], [0.5] * 3, [8, 8], grain_model=FrictionalDisks(),
    ...             contact_forces=t)
    >>> load_bearing(ContactNetwork(p)).tolist()
    [True, True]
    """
    from scipy.optimize import linprog

    from rigidpts.sampling.facets import coulomb_facets

    if not network.grains.coulomb_cones:
        raise ParameterError(f"load_bearing needs a frictional packing; {network.grains.name}"
                             " grains have no Coulomb cones")
    nc = network.n_contacts
    if nc == 0:
        return np.zeros(0, dtype=bool)
    contacts = np.arange(nc, dtype=np.int64)
    A = force_matrix(network, contacts, np.flatnonzero(~network.rattler))
    G, _ = coulomb_facets(network, contacts)
    n = A.shape[1]
    first = np.concatenate([[0], np.cumsum(network.unknown_counts)[:-1]]).astype(np.int64)
    # variables (f, t): G f <= 0, t_c - fn_c <= 0, A f = 0
    pick = sp.csr_matrix((np.ones(nc), (np.arange(nc), first)), shape=(nc, n))
    a_ub = sp.vstack([sp.hstack([G, sp.csr_matrix((G.shape[0], nc))]),
                      sp.hstack([-pick, sp.identity(nc)])]).tocsr()
    a_eq = sp.hstack([A, sp.csr_matrix((A.shape[0], nc))]).tocsr()
    cost = np.concatenate([np.zeros(n), -np.ones(nc)])
    res = linprog(cost, A_ub=a_ub, b_ub=np.zeros(a_ub.shape[0]), A_eq=a_eq,
                  b_eq=np.zeros(A.shape[0]), bounds=[(None, None)] * n + [(0, 1)] * nc,
                  method="highs")
    if res.status != 0:
        raise ConvergenceError(f"load_bearing: the LP failed: {res.message}")
    return res.x[n:] > 0.5


def extra_force_columns(network: ContactNetwork, grains: NDArray[np.int64], n_rows: int
                        ) -> tuple[sp.csr_matrix, NDArray[np.int64]]:
    """``B`` (``n_rows x 2 m``): an extra in-plane force on the two force rows of each free
    grain among the constraint ``grains`` (rows ``k i``, ``k i + 1`` of grain ``grains[i]``;
    walls, fixed grains, get none), and those ``m`` free grains.

    Examples
    --------
    >>> from rigidpts.data import jammed_network
    >>> net = jammed_network(30, 0.05, seed=1)
    >>> grains = np.flatnonzero(~net.rattler)
    >>> B, free = extra_force_columns(net, grains, 2 * len(grains))
    >>> B.shape == (2 * len(grains), 2 * len(free)), bool(B.sum() == 2 * len(free))
    (True, True)
    """
    k = network.rows_per_grain
    at = np.flatnonzero(~network.fixed[grains])
    rows = (k * at[:, None] + np.arange(2)[None, :]).ravel()
    B = sp.csr_matrix((np.ones(2 * len(at)), (rows, np.arange(2 * len(at)))),
                      shape=(n_rows, 2 * len(at)))
    return B, grains[at]


@dataclass(frozen=True, eq=False)
class BaseForce:
    """The result of :func:`minimum_base_force`.

    Attributes
    ----------
    bound : float
        The smallest ``F`` such that a network inside the cones with the measured total
        normal load balances every free grain with an extra in-plane force of components
        ``|F_x|, |F_y| <= F`` at its centre; in force units.
    relative : float
        ``bound`` over the mean measured normal force.
    forces : ndarray
        That network's unknowns (the network's columns).
    base : ndarray, shape (free grains, 2)
        The extra force on each free grain (``free`` its indices).
    free : ndarray of int
    seconds : float
    """

    bound: float
    relative: float
    forces: NDArray[np.float64]
    base: NDArray[np.float64]
    free: NDArray[np.int64]
    seconds: float


def minimum_base_force(network: ContactNetwork) -> BaseForce:
    """How large an extra force per grain (friction with the base plate, a missed contact)
    the listed contacts need to carry the measured load in balance.

    One LP (HiGHS): minimise ``F`` over networks ``f`` inside every cone (``|ft| <= mu fn``,
    ``fn >= 0``) whose total normal force is the measured one, and extra forces ``F_g`` at
    the centre of each free grain (no torque) with ``|F_gx|, |F_gy| <= F``, such that every
    free grain balances, ``A f + F_g = 0`` (force rows; the torque rows with ``f`` alone).
    ``F = 0`` exactly when the listed network can carry the load by itself; a frictionless
    packing in force balance needs none. The bound is in the max norm per component (a
    polytope; the Euclidean bound of the same forces is at most ``sqrt(2)`` times it).

    Raises
    ------
    ParameterError
        A model without Coulomb cones, or no contact.
    ConvergenceError
        The LP failed.

    Examples
    --------
    A free disk pressed by wall disks from the left and from below, measured load ``fn = 1 +
    2``: nothing in the contacts balances it. Without friction the load splits 1.5 / 1.5 and
    the extra force is ``(-1.5, -1.5)``; with ``mu`` the torque row allows ``ft = -+ tau``
    on the two contacts, which takes ``tau <= mu fn`` off each component: ``F = 1.5 (1 -
    mu)``. A disk between two walls needs none.

    >>> from rigidpts.grains import FrictionalDisks
    >>> from rigidpts.network import ContactNetwork
    >>> from rigidpts.packing import ContactForces, Packing
    >>> def corner(mu):
    ...     t = ContactForces([0, 0], [1, 2], [1.0, 2.0], [0.0, 0.0], mu, fixed=[1, 2])
    ...     return ContactNetwork(Packing([[2, 2], [1, 2], [2, 1]], [0.5] * 3, [8, 8],
    ...                                   grain_model=FrictionalDisks(), contact_forces=t))
    >>> [round(minimum_base_force(corner(mu)).bound, 9) for mu in (0.0, 0.5)]
    [1.5, 0.75]
    >>> t = ContactForces([0, 0], [1, 2], [1.0, 2.0], [0.0, 0.0], 0.5, fixed=[1, 2])
    >>> p = Packing([[2, 2], [1, 2], [3, 2]], [0.5] * 3, [8, 8], grain_model=FrictionalDisks(),
    ...             contact_forces=t)
    >>> minimum_base_force(ContactNetwork(p)).bound
    0.0
    """
    from scipy.optimize import linprog

    from rigidpts.sampling.facets import coulomb_facets

    t0 = time.perf_counter()
    if not network.grains.coulomb_cones:
        raise ParameterError(f"minimum_base_force needs a frictional packing;"
                             f" {network.grains.name} grains have no Coulomb cones")
    nc = network.n_contacts
    if nc == 0:
        raise ParameterError("the network has no contact")
    contacts = np.arange(nc, dtype=np.int64)
    grains = np.flatnonzero(~network.rattler)  # a wall's rows are empty: it takes any load
    A = force_matrix(network, contacts, grains)
    B, free = extra_force_columns(network, grains, A.shape[0])
    G, _ = coulomb_facets(network, contacts)
    n, m = A.shape[1], len(free)
    first = np.concatenate([[0], np.cumsum(network.unknown_counts)[:-1]]).astype(np.int64)
    # variables (f, F_g, F): G f <= 0, F_g - F <= 0, -F_g - F <= 0; A f + B F_g = 0,
    # sum fn = the measured sum
    ones = sp.csr_matrix(np.ones((2 * m, 1)))
    eye = sp.identity(2 * m, format="csr")
    a_ub = sp.vstack([sp.hstack([G, sp.csr_matrix((G.shape[0], 2 * m + 1))]),
                      sp.hstack([sp.csr_matrix((2 * m, n)), eye, -ones]),
                      sp.hstack([sp.csr_matrix((2 * m, n)), -eye, -ones])]).tocsr()
    load = np.zeros((1, n))
    load[0, first] = 1.0
    a_eq = sp.vstack([sp.hstack([A, B, sp.csr_matrix((A.shape[0], 1))]),
                      sp.hstack([sp.csr_matrix(load), sp.csr_matrix((1, 2 * m + 1))])]).tocsr()
    measured = float(np.sum(network.force))
    b_eq = np.zeros(a_eq.shape[0])
    b_eq[-1] = measured
    cost = np.zeros(n + 2 * m + 1)
    cost[-1] = 1.0
    # the interior-point solver (with HiGHS's crossover to a vertex): on a measured frame
    # that balances without extra forces (F = 0, a degenerate optimum) the dual simplex
    # did not finish in 5 minutes where this takes 5 s (annulus 6 at mu = 10)
    res = linprog(cost, A_ub=a_ub, b_ub=np.zeros(a_ub.shape[0]), A_eq=a_eq, b_eq=b_eq,
                  bounds=[(None, None)] * (n + 2 * m) + [(0, None)], method="highs-ipm")
    if res.status != 0:
        raise ConvergenceError(f"minimum_base_force: the LP failed: {res.message}")
    bound = float(res.x[-1]) if res.x[-1] > 0 else 0.0  # (not -0.0)
    return BaseForce(bound, bound / (measured / nc), res.x[:n].copy(),
                     res.x[n:n + 2 * m].reshape(m, 2).copy(), free,
                     time.perf_counter() - t0)
