"""Energy minimisation of an ellipse packing: FIRE 2.0 over positions and angles, then Newton.

The pair energy is ``(k/2)(1 - sqrt(F_ij))^2`` with ``F_ij`` the Perram-Wertheim contact
function (:mod:`rigidpts.packing.ellipse`); every grain has three degrees of freedom
``(x, y, theta)``. The numba kernels, the masses (``m = 1``) and moments of inertia
(``I = (a^2 + b^2)/4``) are documented in :mod:`rigidpts.generate._ellipse_kernels`.

Residual. Over the non-rattlers ``g`` (fewer than 3 contacts, removed recursively, as for
disks) ``max_g sqrt(Fx_g^2 + Fy_g^2 + (tau_g / a_g)^2) / mean(f)``, with ``a_g`` the
semi-major axis and ``mean(f)`` the mean force of the network contacts
(:func:`ellipse_network`); the torque is divided by ``a_g`` so that all three rows are
forces.

Newton polish. FIRE hands over at ``newton_switch``; then a Newton step ``J dq = -G`` on the
non-rattlers' generalised forces ``G = (F, tau)``. The Jacobian ``J = dG/dq`` is built by
central finite differences (step ``1e-6``, or 1/20 of the smallest overlap if that is
smaller, so that no contact opens; the representable step is used) over the contact
network: a greedy colouring of
its distance-2 graph groups grains that share no contact and no common neighbour, so
perturbing one coordinate of a whole colour class at once gives one column per grain, and
``3 x 2 x n_colours`` force evaluations (about 100 for a 2D packing) give all of ``J``. One
grain's ``x, y`` are pinned (translations); the angles of round grains (aspect ratio 1, no
torque) are not unknowns. The step is solved by sparse LU and accepted only if it lowers the
residual and not the energy.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from rigidpts.errors import ConvergenceError
from rigidpts.generate._ellipse_kernels import (
    _CONVERGED,
    _MAX_STEPS,
    _ZERO_ENERGY,
    _fire,
    _forces,
    _neighbor_list,
    _pair_table,
    inertia,
)
from rigidpts.generate._fire_kernels import box_tuple
from rigidpts.generate.result import MinimizeResult
from rigidpts.network import find_rattlers
from rigidpts.packing.model import Packing, require_shape

__all__ = ["EllipseNetwork", "ellipse_energy_forces_torques", "ellipse_network",
           "minimize_ellipses"]

_FD_STEP = 1e-6


def _arrays(packing: Packing) -> tuple:
    require_shape(packing, ("ellipse",), "the ellipse minimiser")
    ax = packing.semi_axes
    return (np.ascontiguousarray(ax[:, 0]), np.ascontiguousarray(ax[:, 1]),
            box_tuple(packing.box))


def _safe_skin(packing: Packing, skin: float) -> float:
    """Shrink the skin in tiny boxes so every listed pair is closer than L/2 (one image)."""
    room = 0.5 * float(packing.box.min()) - 2.0 * float(packing.reach.max())
    return float(max(0.0, min(skin, 0.9 * room)))


def ellipse_energy_forces_torques(packing: Packing, skin: float = 0.3
                                  ) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """Total energy, forces ``-dU/dx`` (N, 2) and torques ``-dU/dtheta`` (N,), via numba.

    Examples
    --------
    Two aligned ellipses (a = 0.75, b = 0.5) overlapping tip to tip by 0.1:

    >>> p = Packing([[1.0, 2.0], [2.4, 2.0]], [0.5, 0.5], [5.0, 5.0],
    ...             aspect_ratios=[1.5, 1.5], angles=[0.0, 0.0])
    >>> e, f, t = ellipse_energy_forces_torques(p)
    >>> round(e, 6), f.round(6).tolist(), bool(np.abs(t).max() < 1e-15)
    (0.002222, [[-0.044444, 0.0], [0.044444, 0.0]], True)
    """
    major, minor, box = _arrays(packing)
    pos = np.ascontiguousarray(packing.positions)
    pi, pj, po = _neighbor_list(pos, major, box, _safe_skin(packing, skin))
    frc, trq = np.zeros_like(pos), np.zeros(packing.n)
    energy, _, _ = _forces(pos, np.ascontiguousarray(packing.angles), major, minor, packing.k,
                           pi, pj, po, frc, trq)
    return float(energy), frc, trq


@dataclass(frozen=True, eq=False)
class EllipseNetwork:
    """Contacts (``F < 1``) of an ellipse packing between non-rattlers.

    Attributes
    ----------
    i, j : ndarray of int64
        Network contacts (both grains non-rattlers).
    offset : ndarray, shape (c, 2)
        Image offsets: ``r = x_j + offset - x_i``.
    F : ndarray
        Perram-Wertheim contact function per contact (``< 1``).
    force, normal, arm_i, arm_j : ndarray
        Force magnitude ``f``, unit normal from ``i`` to ``j``, lever arms
        ``(p - x_i) x n`` and ``(p - x_j) x n`` per contact.
    rattler : ndarray of bool
        Grains with fewer than 3 contacts, removed recursively.
    net_force : ndarray, shape (N, 2)
        Sum of network contact forces per grain.
    torque : ndarray, shape (N,)
        Sum of network contact torques per grain.
    residual : float
        ``max_g sqrt(|F_g|^2 + (tau_g/a_g)^2) / mean(f)`` over non-rattlers (0 if no
        contacts).
    n_all_contacts : int
        Touching pairs, rattlers included.
    """

    i: NDArray[np.int64]
    j: NDArray[np.int64]
    offset: NDArray[np.float64]
    F: NDArray[np.float64]
    force: NDArray[np.float64]
    normal: NDArray[np.float64]
    arm_i: NDArray[np.float64]
    arm_j: NDArray[np.float64]
    rattler: NDArray[np.bool_]
    net_force: NDArray[np.float64]
    torque: NDArray[np.float64]
    residual: float
    n_all_contacts: int

    @property
    def n_contacts(self) -> int:
        """Number of network contacts."""
        return int(len(self.i))

    @property
    def z(self) -> float:
        """Mean contact number of the non-rattlers (0 if all rattle)."""
        nr = int((~self.rattler).sum())
        return 2.0 * self.n_contacts / nr if nr else 0.0


def ellipse_network(packing: Packing) -> EllipseNetwork:
    """Contacts, rattlers, net forces and torques and the residual of an ellipse packing.

    Examples
    --------
    >>> p = Packing([[1.0, 2.0], [2.4, 2.0]], [0.5, 0.5], [5.0, 5.0],
    ...             aspect_ratios=[1.5, 1.5], angles=[0.0, 0.0])
    >>> net = ellipse_network(p)
    >>> net.n_all_contacts, net.n_contacts, net.rattler.tolist(), net.residual
    (1, 0, [True, True], 0.0)
    """
    major, minor, box = _arrays(packing)
    pos = np.ascontiguousarray(packing.positions)
    pi, pj, po = _neighbor_list(pos, major, box, 0.0)
    tab = _pair_table(pos, np.ascontiguousarray(packing.angles), major, minor, packing.k,
                      pi, pj, po)
    hit = tab[:, 0] < 1.0
    n_all = int(hit.sum())
    rattler = find_rattlers(packing.n, pi[hit], pj[hit], 3)
    keep = hit & ~rattler[pi] & ~rattler[pj]
    order = np.lexsort((pj[keep], pi[keep]))
    i, j, off, tab = pi[keep][order], pj[keep][order], po[keep][order], tab[keep][order]
    f, normal = tab[:, 1], tab[:, 2:4]
    net = np.zeros((packing.n, 2))
    trq = np.zeros(packing.n)
    push = f[:, None] * normal
    np.add.at(net, j, push)
    np.add.at(net, i, -push)
    np.add.at(trq, i, -f * tab[:, 4])
    np.add.at(trq, j, f * tab[:, 5])
    residual = 0.0
    if len(i):
        norm = np.sqrt(np.sum(net**2, axis=1) + (trq / major) ** 2)
        residual = float(np.max(norm[~rattler]) / np.mean(f))
    return EllipseNetwork(i, j, off, tab[:, 0], f, normal, tab[:, 4], tab[:, 5], rattler, net, trq,
                          residual, n_all)


# ---------------------------------------------------------------------------------------
# Newton polish with a coloured finite-difference Jacobian
# ---------------------------------------------------------------------------------------
def _colour_classes(n: int, i: NDArray, j: NDArray, grains: NDArray) -> tuple:
    """Greedy colouring of the distance-2 contact graph of ``grains``; also returns the
    closed neighbourhoods (CSR of ``A + I``)."""
    adj = sp.coo_matrix((np.ones(2 * len(i)), (np.r_[i, j], np.r_[j, i])), shape=(n, n))
    closed = (adj + sp.identity(n)).tocsr()
    closed.data[:] = 1.0
    two = (closed @ closed).tocsr()
    colour = -np.ones(n, np.int64)
    for g in grains:
        nb = two.indices[two.indptr[g]:two.indptr[g + 1]]
        used = set(colour[nb].tolist())
        c = 0
        while c in used:
            c += 1
        colour[g] = c
    return colour, closed


def _jacobian(packing: Packing, net: EllipseNetwork, dof: NDArray[np.int64]) -> sp.csc_matrix:
    """``J = d(F, tau)/d(x, y, theta)`` over the unknowns ``dof`` (N, 3; -1 = fixed)."""
    major, minor, _ = _arrays(packing)
    pos0 = np.array(packing.positions)
    ang0 = np.array(packing.angles)
    grains = np.flatnonzero(~net.rattler)
    colour, closed = _colour_classes(packing.n, net.i, net.j, grains)
    pi, pj, po = net.i, net.j, np.ascontiguousarray(net.offset)
    frc, trq = np.zeros_like(pos0), np.zeros(packing.n)
    # Keep every contact closed while perturbed: a step well below the smallest overlap.
    gap = float(np.min(1.0 - np.sqrt(net.F))) * 2.0 * float(minor.min())
    h = float(np.clip(0.05 * gap, 1e-13, _FD_STEP))

    def gen_force(pos: NDArray, ang: NDArray) -> NDArray:
        _forces(pos, ang, major, minor, packing.k, pi, pj, po, frc, trq)
        return np.column_stack([frc, trq])

    rows, cols, vals = [], [], []
    for c in range(int(colour.max()) + 1):
        members = np.flatnonzero(colour == c)
        for t in range(3):
            s = members[dof[members, t] >= 0]
            if len(s) == 0:
                continue
            out, moved = [], []
            for sign in (1.0, -1.0):
                pos, ang = pos0.copy(), ang0.copy()
                q = pos[:, t] if t < 2 else ang
                q[s] += sign * h
                moved.append(q[s] - (pos0[s, t] if t < 2 else ang0[s]))
                out.append(gen_force(pos, ang))
            width = np.zeros(packing.n)
            width[s] = moved[0] - moved[1]  # the representable step actually taken
            diff = out[0] - out[1]
            sub = closed[s]
            src = np.repeat(s, np.diff(sub.indptr))  # the perturbed grain of each row
            tgt = sub.indices
            for t2 in range(3):
                r = dof[tgt, t2]
                ok = r >= 0
                rows.append(r[ok])
                cols.append(dof[src[ok], t])
                vals.append(diff[tgt[ok], t2] / width[src[ok]])
    m = int(dof.max()) + 1
    return sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(m, m)).tocsc()


def _newton_polish(packing: Packing, tol: float, max_iter: int
                   ) -> tuple[Packing, float, int]:
    """Newton steps with the energy as merit; returns the lowest-residual state seen, its
    residual and the accepted step count.

    A step is taken if it lowers the residual without raising the energy, or lowers the
    energy (halved up to 3 times until it does). Near jamming the full step from a FIRE
    state at residual ~1e-5 often overshoots the residual while still lowering the
    energy; the iteration then converges from the lower-energy state.
    """
    net = ellipse_network(packing)
    cur, best, best_res, accepted = packing, packing, net.residual, 0
    cur_res = best_res
    cur_energy = ellipse_energy_forces_torques(packing)[0]
    round_grain = packing.aspect_ratios == 1.0
    for _ in range(max_iter):
        if best_res <= tol or net.n_contacts == 0:
            break
        grains = np.flatnonzero(~net.rattler)
        free = np.zeros((packing.n, 3), bool)
        free[grains] = True
        free[round_grain, 2] = False
        free[grains[0], :2] = False  # pin one grain: translations
        dof = -np.ones((packing.n, 3), np.int64)
        dof[free] = np.arange(int(free.sum()))
        jac = _jacobian(cur, net, dof)
        rhs = np.column_stack([net.net_force, net.torque])[free]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", spla.MatrixRankWarning)
                dq = spla.splu(jac).solve(-rhs)
        except (RuntimeError, spla.MatrixRankWarning):
            break
        if not np.all(np.isfinite(dq)) or rhs @ dq <= 0 or np.abs(dq).max() > 0.05:
            break
        step = np.zeros((packing.n, 3))
        step[free] = dq
        for _halve in range(4):
            trial = cur.with_state(cur.positions + step[:, :2], cur.angles + step[:, 2])
            tnet = ellipse_network(trial)
            t_energy = ellipse_energy_forces_torques(trial)[0]
            if (tnet.residual < cur_res and t_energy <= cur_energy * (1 + 1e-9)) or \
                    t_energy < cur_energy * (1 - 1e-12):
                break
            step *= 0.5
        else:
            break
        cur, cur_res, cur_energy, net = trial, tnet.residual, t_energy, tnet
        accepted += 1
        if cur_res < best_res:
            best, best_res = cur, cur_res
    return best, best_res, accepted


def _floor_force(packing: Packing) -> float:
    """Absolute force resolution of float64 positions, as for disks: ~1.5 ulp(L/2) k/d^2
    with ``d`` twice the smallest semi-minor axis."""
    s_min = 2.0 * float(packing.radii.min())
    return 1.5 * float(np.spacing(0.5 * packing.box.max())) * packing.k / s_min**2


def _run_fire(packing: Packing, mobile: NDArray, tol: float, budget: int, opts: dict
              ) -> tuple[int, int, Packing]:
    major, minor, box = _arrays(packing)
    pos = np.array(packing.positions, dtype=np.float64, order="C")
    ang = np.array(packing.angles, dtype=np.float64)
    best_pos, best_ang = np.empty_like(pos), np.empty_like(ang)
    code, taken, _ = _fire(pos, ang, major, minor, inertia(major, minor), box, packing.k,
                           mobile, tol, budget, opts["dt_max"], opts["alpha0"],
                           opts["n_delay"], opts["skin"], opts["patience"],
                           opts["energy_floor"], opts["floor_abs"], best_pos, best_ang)
    return code, taken, packing.with_state(best_pos, best_ang)


def _relax_rattlers(packing: Packing, tol: float, budget: int, opts: dict
                    ) -> tuple[Packing, int]:
    """FIRE on the rattlers alone (the network frozen) until they carry no force."""
    net = ellipse_network(packing)
    if net.n_all_contacts == net.n_contacts or budget <= 0:
        return packing, 0
    local = {**opts, "patience": 1_000, "energy_floor": 0.0}
    _, taken, relaxed = _run_fire(packing, np.ascontiguousarray(net.rattler), tol,
                                  min(budget, 20_000), local)
    still = ellipse_network(relaxed)
    if still.n_contacts == net.n_contacts and np.array_equal(still.rattler, net.rattler):
        return relaxed, taken
    return packing, taken


def minimize_ellipses(
    packing: Packing,
    *,
    tol: float = 1e-12,
    max_steps: int = 1_000_000,
    dt_max: float = 0.4,
    alpha0: float = 0.25,
    n_delay: int = 20,
    patience: int = 20_000,
    energy_floor: float = 1e-30,
    newton: bool = True,
    newton_switch: float = 1e-5,
    skin: float = 0.3,
    strict: bool = False,
) -> MinimizeResult:
    """Minimise the ellipse energy at fixed box over positions and angles.

    Same parameters, loop and result as :func:`rigidpts.generate.minimize` (which
    calls this for ellipse packings): FIRE 2.0 to ``newton_switch``, rattler relaxation,
    Newton polish with a coloured finite-difference Jacobian, FIRE again with a tighter
    hand-over if Newton cannot finish, and a final relaxation of the rattlers. The residual
    is :attr:`EllipseNetwork.residual` of the returned packing.

    Parameters
    ----------
    packing : Packing
        Start state, ``packing.shape == "ellipse"``; grains, box and aspect ratios are kept.
    tol, max_steps, dt_max, alpha0, n_delay, patience, energy_floor, newton, newton_switch,
    skin, strict
        As in :func:`rigidpts.generate.minimize`.

    Returns
    -------
    MinimizeResult

    Raises
    ------
    ConvergenceError
        Only with ``strict=True``, when the residual stays above ``tol``.
    ValueError
        Non-positive ``tol``, ``dt_max`` or ``max_steps``.
    InvalidPackingError
        ``packing`` is not an ellipse packing.

    Examples
    --------
    Two crossed, overlapping ellipses push (and turn) apart:

    >>> p = Packing([[1.0, 2.0], [2.0, 2.0]], [0.5, 0.5], [5.0, 5.0],
    ...             aspect_ratios=[1.5, 1.5], angles=[0.0, 1.0])
    >>> r = minimize_ellipses(p)
    >>> r.converged, r.status, r.energy
    (True, 'zero_energy', 0.0)
    """
    if not (tol > 0 and dt_max > 0 and max_steps > 0):
        raise ValueError(f"tol, dt_max and max_steps must be positive, got {tol}, {dt_max},"
                         f" {max_steps}")
    _arrays(packing)
    start = time.perf_counter()
    floor_abs = _floor_force(packing)
    opts = {"dt_max": dt_max, "alpha0": alpha0, "n_delay": n_delay, "patience": patience,
            "energy_floor": energy_floor, "floor_abs": floor_abs,
            "skin": _safe_skin(packing, skin)}
    everyone = np.ones(packing.n, dtype=np.bool_)
    current = packing
    steps, newton_steps, code = 0, 0, _MAX_STEPS
    switch = max(tol, newton_switch) if newton else tol
    while steps < max_steps:
        code, taken, current = _run_fire(current, everyone, switch, max_steps - steps, opts)
        steps += taken
        if code == _ZERO_ENERGY:
            break
        current, taken = _relax_rattlers(current, tol, max_steps - steps, opts)
        steps += taken
        net = ellipse_network(current)
        res = net.residual
        if newton and res > tol:
            current, res, acc = _newton_polish(current, tol, max_iter=12)
            newton_steps += acc
            net = ellipse_network(current) if acc else net
        mean_f = float(net.force.mean()) if net.n_contacts else 0.0
        if res <= max(tol, floor_abs / mean_f if mean_f > 0 else tol):
            break
        if code != _CONVERGED or switch <= 0.01 * tol:
            break
        switch = max(0.01 * tol, 0.1 * min(switch, res))
    if code != _ZERO_ENERGY:
        current, taken = _relax_rattlers(current, tol, max_steps - steps, opts)
        steps += taken
    net = ellipse_network(current)
    residual = net.residual
    energy = ellipse_energy_forces_torques(current, skin)[0]
    mean_f = float(net.force.mean()) if net.n_contacts else 0.0
    if code == _ZERO_ENERGY:
        status = "zero_energy"
    elif residual <= tol:
        status = "converged"
    elif mean_f > 0 and residual <= 3.0 * floor_abs / mean_f:
        status = "floor"
    else:
        status = "max_steps" if code == _MAX_STEPS else "stagnated"
    converged = status in ("zero_energy", "converged")
    current = current.with_state(current.positions, current.angles, residual=residual)
    result = MinimizeResult(current, steps, residual, energy, time.perf_counter() - start,
                            converged, status, newton_steps)
    if strict and not converged:
        raise ConvergenceError(
            f"minimize_ellipses stopped ({status}) at residual {residual:.3g} > tol"
            f" {tol:.3g} after {steps} FIRE steps")
    return result
