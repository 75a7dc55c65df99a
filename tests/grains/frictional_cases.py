"""Frictional disk packings for tests: hand-built pieces and a balanced jammed network.

The jammed case is a frictionless jammed packing whose contact forces get a random
tangential self-stress: ``f = f0 + v`` with ``v`` in the null space of the whole-system
frictional ``A`` (force, torque and stress rows), so the forces balance to the packing's own
residual; ``mu`` is 0.5 except on the few contacts with the largest ``|ft| / fn``, where it is
set to that ratio, so those contacts slide.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from rigidpts.grains import FrictionalDisks
from rigidpts.network import ContactNetwork
from rigidpts.packing import ContactForces, Packing
from rigidpts.system import build_system

__all__ = ["square_piece", "triangle", "jammed_frictional", "with_forces"]


def with_forces(p: Packing, i, j, fn, ft, mu, sliding=None) -> Packing:
    """``p``'s grains as frictional disks with the listed contacts and forces."""
    table = ContactForces(i, j, fn, ft, mu, sliding)
    return Packing(p.positions, p.radii, p.box, p.k, p.metadata,
                   grain_model=FrictionalDisks(), contact_forces=table)


def triangle(mu: float = 0.5, sliding=None) -> Packing:
    """Three touching unit disks in an equilateral triangle (unit forces, no friction used)."""
    h = np.sqrt(3.0) / 2.0
    p = Packing([[4.0, 4.0], [5.0, 4.0], [4.5, 4.0 + h]], [0.5] * 3, [16.0, 16.0])
    return with_forces(p, [0, 0, 1], [1, 2, 2], [1.0] * 3, [0.0] * 3, mu, sliding)


def square_piece(k: int, mu: float = 0.5, sliding=None) -> Packing:
    """A ``k x k`` square-lattice piece of touching unit disks (grain ``b k + a`` at
    ``(a, b)``), every nearest-neighbour pair a contact."""
    pos = [[4.0 + a, 4.0 + b] for b in range(k) for a in range(k)]
    ii, jj = [], []
    for b in range(k):
        for a in range(k):
            g = b * k + a
            if a + 1 < k:
                ii.append(g)
                jj.append(g + 1)
            if b + 1 < k:
                ii.append(g)
                jj.append(g + k)
    p = Packing(pos, [0.5] * len(pos), [4.0 * k + 8.0] * 2)
    n = len(ii)
    return with_forces(p, ii, jj, np.ones(n), np.zeros(n), mu, sliding)


def jammed_frictional(p: Packing, seed: int = 0, n_sliding: int = 4) -> Packing:
    """A frictionless jammed packing with a random balanced self-stress added (normal forces
    within 30 % of the spring forces, ``|ft| <= 0.4 fn``); ``mu = 0.5`` but on the
    ``n_sliding`` contacts of largest ``|ft| / fn``, where ``mu = |ft| / fn``: they slide."""
    net = ContactNetwork(p)
    i, j, f0 = net.i, net.j, net.force
    sticking = with_forces(p, i, j, f0, np.zeros(len(i)), 1.0)
    whole = build_system(ContactNetwork(sticking), float(p.box.max()), p.box / 2)
    null = scipy.linalg.null_space(whole.A.toarray())
    v = (null @ np.random.default_rng(seed).standard_normal(null.shape[1])).reshape(-1, 2)
    a = min(0.3 * np.min(f0 / np.abs(v[:, 0])), 0.28 * np.min(f0 / np.abs(v[:, 1])))
    fn, ft = f0 + a * v[:, 0], a * v[:, 1]
    top = np.argsort(np.abs(ft) / fn)[::-1][:n_sliding]
    mu = np.full(len(i), 0.5)
    mu[top] = np.abs(ft[top]) / fn[top]
    return with_forces(p, i, j, fn, ft, mu)
