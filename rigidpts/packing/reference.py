"""Plain NumPy reference routines: all-pairs contacts, energy and forces, O(N^2).

Any dimension: positions (N, d) and a box of d lengths.

They exist to test the fast paths (the cKDTree contact search, the numba FIRE kernels)
against a formula a reader can check by eye. Do not use them for large N.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["bruteforce_contacts", "energy", "grain_forces"]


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
