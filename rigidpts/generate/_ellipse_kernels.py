"""numba kernels of :mod:`rigidpts.generate.ellipse`: PW contacts, forces, torques, FIRE 2.0.

Ellipse ``g`` has centre ``x_g``, semi-axes ``a_g >= b_g`` and orientation ``theta_g``; the
pair energy is ``U = (k/2)(1 - sqrt(F))^2`` for ``F < 1``, ``F`` the Perram-Wertheim contact
function. Per pair, ``F`` is found by Newton's method on ``F'(lam) = 0``, started at the disk
value ``lam0 = a_i / (a_i + a_j)`` and kept inside ``(0, 1)`` by halving the step, exactly as
the plain reference :func:`rigidpts.packing.ellipse.contact_function`, until a step is below
``1e-9`` (the error is then ~1e-18: quadratic convergence). Inside FIRE each listed pair's
Newton is warm-started from its ``lam*`` of the previous step (1-2 iterations instead of
~5). Force and torques
follow the formulas of that module's docstring (envelope theorem). Pairs are listed by the
disk generator's cell/Verlet list (:func:`rigidpts.generate._fire_kernels._neighbor_list`)
with the bounding-circle radius ``a_g`` as reach: pairs with ``|r| < a_i + a_j + skin``.

Dynamics of FIRE. Each grain has three degrees of freedom ``(x, y, theta)``. Units are those
of the disk generator: small-grain diameter, ``k`` and the grain mass are 1. Every grain has
translational mass ``m_g = 1`` (as in :mod:`rigidpts.generate._fire_kernels`, whatever its
size) and moment of inertia ``I_g = m_g (a_g^2 + b_g^2) / 4``, that of a uniform ellipse of
mass ``m_g``. FIRE 2.0 then runs in the mass-weighted coordinates ``sqrt(m) q``: the power is
``P = F.v + tau.omega``, the velocity norm ``|v|^2 = sum m v^2 + I omega^2`` and the force
norm ``|F|^2 = sum F^2 / m + tau^2 / I``, and the mixing is
``v <- (1 - alpha) v + alpha (|v| / |F|) F / m``, ``omega <- (1 - alpha) omega +
alpha (|v| / |F|) tau / I``.

The convergence measure inside the loop is ``max_g sqrt(Fx^2 + Fy^2 + (tau_g / a_g)^2) /
mean(f)`` over all grains and all overlapping pairs (the network's residual restricted to
non-rattlers is computed in :mod:`rigidpts.generate.ellipse`).

:func:`reference_energy_forces_torques` is the plain O(N^2) NumPy counterpart built on
:class:`rigidpts.packing.ellipse.EllipseContacts`, for the tests.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from rigidpts.generate._fire_kernels import (
    _CONVERGED,
    _MAX_STEPS,
    _STAGNATED,
    _ZERO_ENERGY,
    _neighbor_list,
    _wrap_inplace,
)
from rigidpts.packing.ellipse import EllipseContacts, shape_matrices

__all__ = ["reference_energy_forces_torques", "inertia"]

_NEWTON_STEPS = 60
_ = (_CONVERGED, _MAX_STEPS, _STAGNATED, _ZERO_ENERGY)  # re-exported status codes


def inertia(major: NDArray, minor: NDArray) -> NDArray[np.float64]:
    """Moment of inertia ``(a^2 + b^2) / 4`` of a uniform ellipse of unit mass.

    Examples
    --------
    >>> inertia(np.array([0.75]), np.array([0.5])).tolist()
    [0.203125]
    """
    return (np.asarray(major, float) ** 2 + np.asarray(minor, float) ** 2) / 4.0


# ---------------------------------------------------------------------------------------
# numba kernels
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def _shape(a, b, th):
    """Entries (m00, m01, m11) of ``Q diag(a^2, b^2) Q^T``."""
    c = math.cos(th)
    s = math.sin(th)
    a2 = a * a
    b2 = b * b
    return a2 * c * c + b2 * s * s, (a2 - b2) * c * s, a2 * s * s + b2 * c * c


@njit(cache=True)
def _pw(i00, i01, i11, j00, j01, j11, rx, ry, lam):
    """Perram-Wertheim ``F``, ``lam*`` and ``u = C(lam*)^-1 r`` of one pair."""
    d00 = j00 - i00
    d01 = j01 - i01
    d11 = j11 - i11
    for _ in range(_NEWTON_STEPS):
        c00 = (1.0 - lam) * i00 + lam * j00
        c01 = (1.0 - lam) * i01 + lam * j01
        c11 = (1.0 - lam) * i11 + lam * j11
        det = c00 * c11 - c01 * c01
        ux = (c11 * rx - c01 * ry) / det
        uy = (c00 * ry - c01 * rx) / det
        g = rx * ux + ry * uy
        dux = d00 * ux + d01 * uy
        duy = d01 * ux + d11 * uy
        g1 = -(ux * dux + uy * duy)
        wx = (c11 * dux - c01 * duy) / det
        wy = (c00 * duy - c01 * dux) / det
        g2 = 2.0 * (dux * wx + duy * wy)
        w = lam * (1.0 - lam)
        f1 = (1.0 - 2.0 * lam) * g + w * g1
        f2 = -2.0 * g + 2.0 * (1.0 - 2.0 * lam) * g1 + w * g2
        step = -f1 / f2 if f2 < 0.0 else 0.0
        new = lam + step
        for _h in range(60):  # stay strictly inside (0, 1)
            if 0.0 < new < 1.0:
                break
            new = 0.5 * (lam + new)
        # Quadratic convergence: after a step below 1e-9 the error is ~1e-18.
        done = abs(new - lam) <= 1e-9 * max(lam, 1e-300)
        lam = new
        if done:
            break
    c00 = (1.0 - lam) * i00 + lam * j00
    c01 = (1.0 - lam) * i01 + lam * j01
    c11 = (1.0 - lam) * i11 + lam * j11
    det = c00 * c11 - c01 * c01
    ux = (c11 * rx - c01 * ry) / det
    uy = (c00 * ry - c01 * rx) / det
    return lam * (1.0 - lam) * (rx * ux + ry * uy), lam, ux, uy


@njit(cache=True)
def _shapes(ang, major, minor):
    """Shape-matrix entries of every grain, (N, 3)."""
    out = np.empty((ang.shape[0], 3))
    for g in range(ang.shape[0]):
        out[g, 0], out[g, 1], out[g, 2] = _shape(major[g], minor[g], ang[g])
    return out


@njit(cache=True)
def _pair(pos, shp, major, k, i, j, ox, oy, lam0):
    """One pair: (F, f, nx, ny, px, py, rx, ry, lam); ``F >= 1`` (and f = 0) if apart.

    ``p`` is the contact point relative to ``x_i``, ``r = x_j + o - x_i``. Newton starts at
    ``lam0`` if it lies in (0, 1) (a warm start), else at the disk value ``a_i/(a_i+a_j)``.
    """
    rx = (pos[j, 0] + ox) - pos[i, 0]
    ry = (pos[j, 1] + oy) - pos[i, 1]
    reach = major[i] + major[j]
    if rx * rx + ry * ry >= reach * reach:  # bounding circles apart: F >= 1
        return 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, rx, ry, -1.0
    i00, i01, i11 = shp[i, 0], shp[i, 1], shp[i, 2]
    lam0 = lam0 if 0.0 < lam0 < 1.0 else major[i] / reach
    F, lam, ux, uy = _pw(i00, i01, i11, shp[j, 0], shp[j, 1], shp[j, 2], rx, ry, lam0)
    if F >= 1.0:
        return F, 0.0, 0.0, 0.0, 0.0, 0.0, rx, ry, lam
    sf = math.sqrt(F)
    nu = math.hypot(ux, uy)
    f = k * (1.0 - sf) * (lam * (1.0 - lam) * nu / sf)
    px = (1.0 - lam) * (i00 * ux + i01 * uy)
    py = (1.0 - lam) * (i01 * ux + i11 * uy)
    return F, f, ux / nu, uy / nu, px, py, rx, ry, lam


@njit(cache=True)
def _forces(pos, ang, major, minor, k, pi, pj, po, frc, trq):
    """Fill ``frc`` (N, 2) and ``trq`` (N,) with the generalised forces ``-dU/dq``; return
    (energy, sum of contact forces, contacts)."""
    return _forces_warm(pos, ang, major, minor, k, pi, pj, po, frc, trq,
                        -np.ones(pi.shape[0]))


@njit(cache=True)
def _forces_warm(pos, ang, major, minor, k, pi, pj, po, frc, trq, lamv):
    """:func:`_forces` with each pair's Newton started at ``lamv[p]`` (if in (0, 1)); the
    maximisers found are written back (FIRE's warm start between steps)."""
    shp = _shapes(ang, major, minor)
    frc[:, :] = 0.0
    trq[:] = 0.0
    energy = 0.0
    fsum = 0.0
    nc = 0
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        F, f, nx, ny, px, py, rx, ry, lam = _pair(pos, shp, major, k, i, j, po[p, 0],
                                                  po[p, 1], lamv[p])
        lamv[p] = lam
        if F >= 1.0:
            continue
        dd = 1.0 - math.sqrt(F)
        energy += 0.5 * k * dd * dd
        fsum += f
        nc += 1
        fx = f * nx
        fy = f * ny
        frc[j, 0] += fx
        frc[j, 1] += fy
        frc[i, 0] -= fx
        frc[i, 1] -= fy
        trq[i] -= px * fy - py * fx
        trq[j] += (px - rx) * fy - (py - ry) * fx
    return energy, fsum, nc


@njit(cache=True)
def _pair_table(pos, ang, major, minor, k, pi, pj, po):
    """Per listed pair: F, f and the torque arms; columns (F, f, nx, ny, arm_i, arm_j).

    ``arm_i = (p - x_i) x n`` and ``arm_j = (p - x_j) x n``: ``tau_i = -f arm_i``,
    ``tau_j = f arm_j``.
    """
    m = pi.shape[0]
    out = np.empty((m, 6))
    shp = _shapes(ang, major, minor)
    for p in range(m):
        F, f, nx, ny, px, py, rx, ry, _l = _pair(pos, shp, major, k, pi[p], pj[p],
                                                 po[p, 0], po[p, 1], -1.0)
        out[p, 0] = F
        out[p, 1] = f
        out[p, 2] = nx
        out[p, 3] = ny
        out[p, 4] = px * ny - py * nx
        out[p, 5] = (px - rx) * ny - (py - ry) * nx
    return out


@njit(cache=True)
def _eval(pos, ang, major, minor, k, pi, pj, po, frc, trq, mobile, lamv):
    """Forces with the immobile grains' zeroed; returns (energy, residual, mean force)."""
    energy, fsum, nc = _forces_warm(pos, ang, major, minor, k, pi, pj, po, frc, trq, lamv)
    res2 = 0.0
    for g in range(pos.shape[0]):
        if not mobile[g]:
            frc[g, 0] = 0.0
            frc[g, 1] = 0.0
            trq[g] = 0.0
        t = trq[g] / major[g]
        v = frc[g, 0] * frc[g, 0] + frc[g, 1] * frc[g, 1] + t * t
        if v > res2:
            res2 = v
    if nc == 0:
        return energy, 0.0, 0.0
    mean_f = fsum / nc
    return energy, math.sqrt(res2) / mean_f, mean_f


@njit(cache=True)
def _fire(pos, ang, major, minor, inert, box, k, mobile, tol, max_steps, dt_max, alpha0,
          n_delay, skin, patience, energy_floor, floor_abs, best_pos, best_ang):
    """FIRE 2.0 over positions and angles from rest; ``best_*`` receive the lowest-residual
    state. Returns (status, steps, best residual). Same control flow as the disk kernel."""
    f_inc, f_dec, f_alpha = 1.1, 0.5, 0.99
    dt_min = 0.02 * dt_max
    n = pos.shape[0]
    vel = np.zeros_like(pos)
    om = np.zeros(n)
    frc = np.zeros_like(pos)
    trq = np.zeros(n)
    disp = np.zeros_like(pos)
    _wrap_inplace(pos, box)
    pi, pj, po = _neighbor_list(pos, major, box, skin)
    lamv = -np.ones(pi.shape[0])
    energy, res, mean_f = _eval(pos, ang, major, minor, k, pi, pj, po, frc, trq, mobile,
                                lamv)
    best_pos[:, :] = pos
    best_ang[:] = ang
    if mean_f == 0.0 or energy <= energy_floor * n:
        return _ZERO_ENERGY, 0, 0.0
    best_res = res
    if res <= tol:
        return _CONVERGED, 0, best_res
    dt = min(0.1, dt_max)
    alpha = alpha0
    n_pos = 0
    mark_res, mark_energy, mark_step = res, energy, 0
    half_skin2 = 0.25 * skin * skin
    for step in range(1, max_steps + 1):
        power = 0.0
        for g in range(n):
            power += frc[g, 0] * vel[g, 0] + frc[g, 1] * vel[g, 1] + trq[g] * om[g]
        if power > 0.0:
            n_pos += 1
            if n_pos > n_delay:
                dt = min(dt * f_inc, dt_max)
                alpha *= f_alpha
        else:
            n_pos = 0
            if step > n_delay:
                dt = max(dt * f_dec, dt_min)
                alpha = alpha0
            for g in range(n):  # half a step back uphill, then stop
                for a in range(2):
                    pos[g, a] -= 0.5 * dt * vel[g, a]
                    disp[g, a] -= 0.5 * dt * vel[g, a]
                    vel[g, a] = 0.0
                ang[g] -= 0.5 * dt * om[g]
                om[g] = 0.0
        vnorm2 = 0.0
        fnorm2 = 0.0
        for g in range(n):
            for a in range(2):
                vel[g, a] += dt * frc[g, a]  # semi-implicit Euler, m = 1
                vnorm2 += vel[g, a] * vel[g, a]
                fnorm2 += frc[g, a] * frc[g, a]
            om[g] += dt * trq[g] / inert[g]
            vnorm2 += inert[g] * om[g] * om[g]
            fnorm2 += trq[g] * trq[g] / inert[g]
        mix = alpha * math.sqrt(vnorm2 / fnorm2) if fnorm2 > 0.0 else 0.0
        maxd2 = 0.0
        for g in range(n):
            for a in range(2):
                vel[g, a] = (1.0 - alpha) * vel[g, a] + mix * frc[g, a]
                pos[g, a] += dt * vel[g, a]
                disp[g, a] += dt * vel[g, a]
            om[g] = (1.0 - alpha) * om[g] + mix * trq[g] / inert[g]
            ang[g] += dt * om[g]
            d2 = disp[g, 0] * disp[g, 0] + disp[g, 1] * disp[g, 1]
            if d2 > maxd2:
                maxd2 = d2
        if maxd2 > half_skin2:  # rotations keep the bounding circles: translations only
            _wrap_inplace(pos, box)
            pi, pj, po = _neighbor_list(pos, major, box, skin)
            lamv = -np.ones(pi.shape[0])
            disp[:, :] = 0.0
        energy, res, mean_f = _eval(pos, ang, major, minor, k, pi, pj, po, frc, trq, mobile,
                                    lamv)
        if mean_f == 0.0 or energy <= energy_floor * n:
            best_pos[:, :] = pos
            best_ang[:] = ang
            return _ZERO_ENERGY, step, 0.0
        if res < best_res:
            best_res = res
            best_pos[:, :] = pos
            best_ang[:] = ang
            if res <= tol:
                return _CONVERGED, step, best_res
        if res < 0.5 * mark_res or energy < (1.0 - 1e-10) * mark_energy:
            mark_res, mark_energy, mark_step = min(res, mark_res), energy, step
        else:
            near_floor = best_res * mean_f <= 3.0 * floor_abs
            if step - mark_step > (patience // 40 if near_floor else patience):
                return _STAGNATED, step, best_res
    return _MAX_STEPS, max_steps, best_res


# ---------------------------------------------------------------------------------------
# plain reference
# ---------------------------------------------------------------------------------------
def reference_energy_forces_torques(
    positions: NDArray, angles: NDArray, semi_axes: NDArray, box: NDArray, k: float = 1.0,
) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """All-pairs O(N^2) energy, forces ``(N, 2)`` and torques ``(N,)`` in plain NumPy.

    Built on :class:`rigidpts.packing.ellipse.EllipseContacts` (minimum-image pairs whose
    bounding circles overlap, then ``F < 1``).

    Examples
    --------
    Two disks (aspect ratio 1) overlapping by 0.1: the harmonic disk force ``0.1``.

    >>> e, f, t = reference_energy_forces_torques(
    ...     np.array([[0.5, 0.5], [1.4, 0.5]]), np.zeros(2), np.full((2, 2), 0.5),
    ...     np.array([3.0, 3.0]))
    >>> round(e, 6), f.round(6).tolist(), bool(np.abs(t).max() < 1e-15)
    (0.005, [[-0.1, 0.0], [0.1, 0.0]], True)
    """
    positions = np.asarray(positions, float)
    box = np.asarray(box, float)
    major, minor = semi_axes[:, 0], semi_axes[:, 1]
    n = len(positions)
    ii, jj = np.triu_indices(n, k=1)
    vec = positions[jj] - positions[ii]
    vec -= np.round(vec / box) * box
    near = np.hypot(vec[:, 0], vec[:, 1]) < major[ii] + major[jj]
    ii, jj, vec = ii[near], jj[near], vec[near]
    forces, torques = np.zeros((n, 2)), np.zeros(n)
    if len(ii) == 0:
        return 0.0, forces, torques
    m = shape_matrices(major, minor, angles)
    g = EllipseContacts.compute(m[ii], m[jj], vec)
    hit = g.F < 1.0
    ii, jj, vec = ii[hit], jj[hit], vec[hit]
    sf = np.sqrt(g.F[hit])
    f = k * (1.0 - sf) * g.scale[hit]
    push = f[:, None] * g.normal[hit]
    np.add.at(forces, jj, push)
    np.add.at(forces, ii, -push)
    arm_i = g.point[hit, 0] * g.normal[hit, 1] - g.point[hit, 1] * g.normal[hit, 0]
    rel = g.point[hit] - vec
    arm_j = rel[:, 0] * g.normal[hit, 1] - rel[:, 1] * g.normal[hit, 0]
    np.add.at(torques, ii, -f * arm_i)
    np.add.at(torques, jj, f * arm_j)
    return float(0.5 * k * np.sum((1.0 - sf) ** 2)), forces, torques
