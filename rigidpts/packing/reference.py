"""Plain NumPy reference routines: all-pairs contacts, energy and forces, O(N^2).

Any dimension: positions (N, d) and a box of d lengths; ellipses (positions, angles and semi-axes)
by :func:`ellipse_energy_forces_torques`.

They exist to test the fast paths (the cKDTree contact search, the numba FIRE kernels)
against a formula a reader can check by eye. Do not use them for large N.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rigidpts.grains.perram_wertheim import EllipseContacts, shape_matrices

__all__ = ["bruteforce_contacts", "ellipse_energy_forces_torques", "energy",
           "grain_forces"]


def _norm(vec: NDArray) -> NDArray:
    """Row lengths by ``hypot`` axis after axis (in 2D exactly ``np.hypot(x, y)``)."""
    return np.hypot.reduce(vec, axis=1)


def bruteforce_contacts(
    positions: NDArray, radii: NDArray, box: NDArray
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Every pair ``i < j`` with minimum-image distance below ``R_i + R_j``.

    Returns ``(i, j, shift, vector)`` where ``vector = x_j + shift * L - x_i`` is the
    minimum-image separation and ``shift`` its integer image offset, sorted by ``(i, j)``.
    """
    n = len(radii)
    ii, jj = np.triu_indices(n, k=1)
    raw = positions[jj] - positions[ii]
    shift = -np.round(raw / box).astype(np.int64)
    vec = raw + shift * box
    dist = _norm(vec)
    touching = dist < radii[ii] + radii[jj]
    return ii[touching], jj[touching], shift[touching], vec[touching]


def energy(positions: NDArray, radii: NDArray, box: NDArray, k: float = 1.0) -> float:
    """Total harmonic energy ``sum (k/2)(1 - r/s)^2`` over overlapping pairs."""
    i, j, _, vec = bruteforce_contacts(positions, radii, box)
    s = radii[i] + radii[j]
    r = _norm(vec)
    return float(0.5 * k * np.sum((1.0 - r / s) ** 2))


def grain_forces(positions: NDArray, radii: NDArray, box: NDArray, k: float = 1.0) -> NDArray:
    """Force on every grain, ``-dU/dx_i``, shape (N, d)."""
    i, j, _, vec = bruteforce_contacts(positions, radii, box)
    s = radii[i] + radii[j]
    r = _norm(vec)
    f = (k / s) * (1.0 - r / s)
    push = (f / r)[:, None] * vec  # force on j, along +n_ij; i gets the opposite
    out = np.zeros_like(positions)
    np.add.at(out, j, push)
    np.add.at(out, i, -push)
    return out


def ellipse_energy_forces_torques(
    positions: NDArray, angles: NDArray, semi_axes: NDArray, box: NDArray, k: float = 1.0,
) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """Ellipses: all-pairs O(N^2) energy, forces ``(N, 2)`` and torques ``(N,)`` in plain NumPy.

    The reference of the generator's Perram-Wertheim kernel
    (:mod:`rigidpts.grains._ellipse_kernels`).

    Built on :class:`rigidpts.packing.ellipse.EllipseContacts` (minimum-image pairs whose
    bounding circles overlap, then ``F < 1``).

    Examples
    --------
    Two disks (aspect ratio 1) overlapping by 0.1: the harmonic disk force ``0.1``.

    >>> e, f, t = ellipse_energy_forces_torques(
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
