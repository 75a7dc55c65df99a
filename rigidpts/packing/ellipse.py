"""Ellipse contact geometry: the Perram-Wertheim contact function, its contact point and normal.

Ellipse ``i`` has centre ``x_i``, semi-axes ``a_i >= b_i`` and major axis at angle
``theta_i``; its shape matrix is ``M_i = Q(theta_i) diag(a_i^2, b_i^2) Q(theta_i)^T``. For a
pair with separation ``r = x_j - x_i`` (minimum image) Perram and Wertheim (1985) define

    F(lam) = lam (1 - lam) r^T C(lam)^-1 r,   C(lam) = (1 - lam) M_i + lam M_j,

and ``F_ij = max_{0 <= lam <= 1} F(lam)`` (``F`` is strictly concave in ``lam``). Scaling both
ellipses about their centres by ``mu`` divides ``F`` by ``mu^2``, so the ellipses overlap
iff ``F_ij < 1``, and scaled by ``sqrt(F_ij)`` they touch at the **contact point**

    p = x_i + (1 - lam*) M_i u,   u = C(lam*)^-1 r,

with common **normal** ``n = u / |u|`` (pointing from ``i`` to ``j``). For two disks
``F_ij = (r / (R_i + R_j))^2``, ``lam* = R_i / (R_i + R_j)`` and ``p`` divides the centre line
in the ratio ``R_i : R_j``.

The pair energy ``U = (k/2) (1 - sqrt(F_ij))^2`` (for ``F_ij < 1``) is the disk energy
``(k/2)(1 - r/s)^2`` for disks. By the envelope theorem its force on ``j`` is ``f n`` with
magnitude

    f = k (1 - sqrt(F)) lam (1 - lam) |u| / sqrt(F)        (= (k/s)(1 - r/s) for disks),

and its torques are those of that force acting at ``p``: ``tau_i = (p - x_i) x (-f n)``,
``tau_j = (p - x_j) x (f n)`` (``a x b = a_x b_y - a_y b_x``). So a contact of two
ellipses is still one scalar force on a fixed line of action, and ``A`` gains one torque row
per grain whose entries are the lever arms ``(p - x_g) x n``.

This module is the plain NumPy reference, vectorised over pairs; the generator's numba
kernel (:mod:`rigidpts.grains._ellipse_kernels`) computes the same quantities and the tests
compare the two.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["EllipseContacts", "shape_matrices", "contact_function", "cross"]

_NEWTON_STEPS = 60


def cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """2D cross product ``a_x b_y - a_y b_x`` of row vectors.

    Examples
    --------
    >>> float(cross(np.array([1.0, 0.0]), np.array([0.0, 2.0])))
    2.0
    """
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def shape_matrices(major: ArrayLike, minor: ArrayLike, angles: ArrayLike) -> NDArray[np.float64]:
    """``M = Q diag(a^2, b^2) Q^T`` per ellipse, shape (n, 2, 2).

    Examples
    --------
    >>> shape_matrices([2.0], [1.0], [np.pi / 2]).round(12).tolist()
    [[[1.0, 0.0], [0.0, 4.0]]]
    """
    a2, b2 = np.asarray(major, float) ** 2, np.asarray(minor, float) ** 2
    c, s = np.cos(angles), np.sin(angles)
    m = np.empty((len(a2), 2, 2))
    m[:, 0, 0] = a2 * c * c + b2 * s * s
    m[:, 1, 1] = a2 * s * s + b2 * c * c
    m[:, 0, 1] = m[:, 1, 0] = (a2 - b2) * c * s
    return m


def _solve(c: NDArray, r: NDArray) -> NDArray:
    """``C^-1 r`` for stacks of symmetric 2x2 matrices."""
    det = c[:, 0, 0] * c[:, 1, 1] - c[:, 0, 1] * c[:, 1, 0]
    ux = (c[:, 1, 1] * r[:, 0] - c[:, 0, 1] * r[:, 1]) / det
    uy = (c[:, 0, 0] * r[:, 1] - c[:, 1, 0] * r[:, 0]) / det
    return np.column_stack([ux, uy])


def contact_function(mi: NDArray, mj: NDArray, r: NDArray,
                     lam0: NDArray | None = None) -> tuple[NDArray, NDArray, NDArray]:
    """Perram-Wertheim ``F_ij``, the maximiser ``lam*`` and ``u = C(lam*)^-1 r`` per pair.

    Newton's method on ``F'(lam) = 0`` (``F`` is strictly concave), kept inside ``(0, 1)`` by
    halving the step, to full float64 precision; ``lam0`` defaults to
    ``sqrt(tr M_i) / (sqrt(tr M_i) + sqrt(tr M_j))``, the disk value.

    Examples
    --------
    Two disks of radii 0.5 and 0.7 at distance 1.1: ``F = (1.1/1.2)^2``, ``lam* = 5/12``.

    >>> mi, mj = np.array([0.25 * np.eye(2)]), np.array([0.49 * np.eye(2)])
    >>> F, lam, u = contact_function(mi, mj, np.array([[1.1, 0.0]]))
    >>> round(float(F[0]), 12) == round((1.1 / 1.2) ** 2, 12), round(float(lam[0]), 12)
    (True, 0.416666666667)
    """
    d = mj - mi
    if lam0 is None:
        ti = np.sqrt(np.trace(mi, axis1=1, axis2=2))
        tj = np.sqrt(np.trace(mj, axis1=1, axis2=2))
        lam = ti / (ti + tj)
    else:
        lam = np.array(lam0, float, copy=True)
    for _ in range(_NEWTON_STEPS):
        c = (1.0 - lam)[:, None, None] * mi + lam[:, None, None] * mj
        u = _solve(c, r)
        g = np.einsum("ni,ni->n", r, u)
        du = np.einsum("nij,nj->ni", d, u)
        g1 = -np.einsum("ni,ni->n", u, du)
        g2 = 2.0 * np.einsum("ni,ni->n", du, _solve(c, du))
        w = lam * (1.0 - lam)
        f1 = (1.0 - 2.0 * lam) * g + w * g1
        f2 = -2.0 * g + 2.0 * (1.0 - 2.0 * lam) * g1 + w * g2
        step = np.where(f2 < 0, -f1 / np.where(f2 < 0, f2, -1.0), 0.0)
        new = lam + step
        for _halve in range(60):  # stay strictly inside (0, 1)
            out = (new <= 0.0) | (new >= 1.0)
            if not out.any():
                break
            new = np.where(out, 0.5 * (lam + new), new)
        done = np.abs(new - lam) <= 4.0 * np.finfo(float).eps * np.maximum(lam, 1e-300)
        lam = new
        if done.all():
            break
    c = (1.0 - lam)[:, None, None] * mi + lam[:, None, None] * mj
    u = _solve(c, r)
    return lam * (1.0 - lam) * np.einsum("ni,ni->n", r, u), lam, u


@dataclass(frozen=True)
class EllipseContacts:
    """Contact geometry of ellipse pairs ``(i, j)`` with separations ``vector``.

    Attributes
    ----------
    F : ndarray
        Perram-Wertheim contact function; ``F < 1`` means overlap.
    lam : ndarray
        Its maximiser ``lam*``.
    normal : ndarray, shape (n, 2)
        Unit contact normal from ``i`` to ``j``.
    point : ndarray, shape (n, 2)
        Contact point relative to ``x_i`` (so ``point - vector`` is relative to ``x_j``'s
        image).
    scale : ndarray
        ``lam (1 - lam) |u| / sqrt(F)``: the force magnitude is ``k (1 - sqrt(F)) scale``.
    """

    F: NDArray[np.float64]
    lam: NDArray[np.float64]
    normal: NDArray[np.float64]
    point: NDArray[np.float64]
    scale: NDArray[np.float64]

    @classmethod
    def compute(cls, mi: NDArray, mj: NDArray, vector: NDArray) -> EllipseContacts:
        """Geometry of pairs with shape matrices ``mi``, ``mj`` and separations ``vector``.

        Examples
        --------
        Two equal ellipses side by side along their minor axes touch at the midpoint.

        >>> m = shape_matrices([1.0, 1.0], [0.5, 0.5], [np.pi / 2, np.pi / 2])
        >>> g = EllipseContacts.compute(m[:1], m[1:], np.array([[0.9, 0.0]]))
        >>> round(float(g.F[0]), 12), (g.normal.round(12) + 0.0).tolist(), g.point.tolist()
        (0.81, [[1.0, 0.0]], [[0.45, 0.0]])
        """
        F, lam, u = contact_function(mi, mj, vector)
        norm_u = np.hypot(u[:, 0], u[:, 1])
        point = (1.0 - lam)[:, None] * np.einsum("nij,nj->ni", mi, u)
        scale = lam * (1.0 - lam) * norm_u / np.sqrt(F)
        return cls(F, lam, u / norm_u[:, None], point, scale)

    def lever_arms(self, vector: NDArray) -> tuple[NDArray, NDArray]:
        """``(p - x_i) x n`` and ``(p - x_j) x n``: the torque-row entries per unit force."""
        return cross(self.point, self.normal), cross(self.point - vector, self.normal)
