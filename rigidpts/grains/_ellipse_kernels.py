"""numba pair kernel of ellipses: the Perram-Wertheim pair, with forces and torques.

Ellipse ``g`` has centre ``x_g``, semi-axes ``a_g >= b_g`` and orientation ``theta_g``; the
pair energy is ``U = (k/2)(1 - sqrt(F))^2`` for ``F < 1``, ``F`` the Perram-Wertheim contact
function. Per pair, ``F`` is found by Newton's method on ``F'(lam) = 0``, started at the disk
value ``lam0 = a_i / (a_i + a_j)`` and kept inside ``(0, 1)`` by halving the step, exactly as
the plain reference :func:`rigidpts.packing.ellipse.contact_function`, until a step is below
``1e-9`` (the error is then ~1e-18: quadratic convergence). Inside FIRE each listed pair's
Newton is warm-started from its ``lam*`` of the previous step (1-2 iterations instead of
~5): the per-pair ``state`` of the kernel, which the FIRE loop resets to -1 (no warm start)
whenever it rebuilds the pair list. Force and torques follow the formulas of that module's
docstring (envelope theorem). The plain O(N^2) counterpart for the tests is
:func:`rigidpts.packing.reference.ellipse_energy_forces_torques`.

:func:`fire_forces` has the signature of every pair kernel of the generator's one FIRE loop
(:mod:`rigidpts.generate._fire_kernels`): ``(q, params, box, k, pi, pj, po, out, state,
buf)`` with generalised coordinates ``q = (x, y, theta)`` per grain, (N, 3), the semi-axes
``params = (major, minor)``, and the generalised forces ``out = (Fx, Fy, tau) = -dU/dq``.
Pairs come from the generator's cell/Verlet list with the bounding-circle radius ``a_g`` as
reach. This module imports numpy and numba only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["fire_forces", "inertia"]

_NEWTON_STEPS = 60


def inertia(major: np.ndarray, minor: np.ndarray) -> np.ndarray:
    """Moment of inertia ``(a^2 + b^2) / 4`` of a uniform ellipse of unit mass.

    Examples
    --------
    >>> inertia(np.array([0.75]), np.array([0.5])).tolist()
    [0.203125]
    """
    return (np.asarray(major, float) ** 2 + np.asarray(minor, float) ** 2) / 4.0


@njit(cache=True)
def _shape(a, b, th):
    """Entries (m00, m01, m11) of ``Q diag(a^2, b^2) Q^T``."""
    c = math.cos(th)
    s = math.sin(th)
    a2 = a * a
    b2 = b * b
    return a2 * c * c + b2 * s * s, (a2 - b2) * c * s, a2 * s * s + b2 * c * c


@njit(cache=True)
def _solve(i00, i01, i11, j00, j01, j11, rx, ry, lam):
    """``C(lam) = (1 - lam) M_i + lam M_j`` (entries, determinant) and ``u = C^-1 r``."""
    c00 = (1.0 - lam) * i00 + lam * j00
    c01 = (1.0 - lam) * i01 + lam * j01
    c11 = (1.0 - lam) * i11 + lam * j11
    det = c00 * c11 - c01 * c01
    ux = (c11 * rx - c01 * ry) / det
    uy = (c00 * ry - c01 * rx) / det
    return c00, c01, c11, det, ux, uy


@njit(cache=True)
def _pw(i00, i01, i11, j00, j01, j11, rx, ry, lam):
    """Perram-Wertheim ``F``, ``lam*`` and ``u = C(lam*)^-1 r`` of one pair."""
    d00 = j00 - i00
    d01 = j01 - i01
    d11 = j11 - i11
    for _ in range(_NEWTON_STEPS):
        c00, c01, c11, det, ux, uy = _solve(i00, i01, i11, j00, j01, j11, rx, ry, lam)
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
    _, _, _, _, ux, uy = _solve(i00, i01, i11, j00, j01, j11, rx, ry, lam)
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
def fire_forces(q, axes, box, k, pi, pj, po, out, state, buf):
    """Fill ``out`` (N, 3) with the generalised forces ``(Fx, Fy, tau) = -dU/dq`` of the
    coordinates ``q = (x, y, theta)``; return (energy, sum of contact forces, contacts).

    ``axes = (major, minor)``. Each pair's Newton starts at ``state[p]`` if it lies in
    (0, 1) (a warm start), and the maximiser found is written back; ``buf`` is unused.
    """
    major, minor = axes
    shp = _shapes(q[:, 2], major, minor)
    out[:, :] = 0.0
    energy = 0.0
    fsum = 0.0
    nc = 0
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        F, f, nx, ny, px, py, rx, ry, lam = _pair(q, shp, major, k, i, j, po[p, 0],
                                                  po[p, 1], state[p])
        state[p] = lam
        if F >= 1.0:
            continue
        dd = 1.0 - math.sqrt(F)
        energy += 0.5 * k * dd * dd
        fsum += f
        nc += 1
        fx = f * nx
        fy = f * ny
        out[j, 0] += fx
        out[j, 1] += fy
        out[i, 0] -= fx
        out[i, 1] -= fy
        out[i, 2] -= px * fy - py * fx
        out[j, 2] += (px - rx) * fy - (py - ry) * fx
    return energy, fsum, nc
