"""Polytopes {f >= 0 : A f = b} with known uniform moments, for the sampler tests."""

from __future__ import annotations

import numpy as np


def simplex(n: int):
    """{f >= 0 : sum f = 1}: Dirichlet(1, ..., 1); E f = 1/n, Var f = (n-1)/(n^2 (n+1))."""
    return np.ones((1, n)), np.array([1.0]), np.full(n, 1.0 / n), \
        np.full(n, (n - 1) / (n**2 * (n + 1.0)))


def box(sides):
    """[0, a_1] x ... x [0, a_d] as x + s = a: E x = a/2, Var x = a^2/12 (first d coords)."""
    a = np.asarray(sides, dtype=float)
    d = len(a)
    A = np.hstack([np.eye(d), np.eye(d)])
    return A, a, np.concatenate([a / 2, a / 2]), np.concatenate([a**2 / 12, a**2 / 12])


POLYGON = np.array([[1.0, 1.0], [4.0, 1.5], [5.0, 4.0], [2.5, 5.0], [0.5, 3.0]])


def polygon(vertices=POLYGON):
    """A convex polygon (counter-clockwise vertices in x, y > 0) as {(x, s) >= 0 : P x + s = q}.

    Returns A, b and the exact centroid (shoelace formula) of the first two coordinates.
    """
    v = np.asarray(vertices, dtype=float)
    nxt = np.roll(v, -1, axis=0)
    rows, rhs = [], []
    for p, q in zip(v, nxt, strict=True):
        # inside is left of p -> q: (q - p) x (z - p) >= 0  <=>  a . z <= c
        a = np.array([q[1] - p[1], -(q[0] - p[0])])
        rows.append(a)
        rhs.append(a @ p)
    m = len(rows)
    A = np.hstack([np.array(rows), np.eye(m)])
    cross = v[:, 0] * nxt[:, 1] - nxt[:, 0] * v[:, 1]
    area = cross.sum() / 2
    cx = np.sum((v[:, 0] + nxt[:, 0]) * cross) / (6 * area)
    cy = np.sum((v[:, 1] + nxt[:, 1]) * cross) / (6 * area)
    return A, np.array(rhs), np.array([cx, cy])


def face():
    """f1 + f2 + f3 = 1 and f1 + f2 - f4 = 1 force f3 = f4 = 0: the segment f1 + f2 = 1."""
    return np.array([[1.0, 1, 1, 0], [1, 1, 0, -1]]), np.array([1.0, 1.0])
