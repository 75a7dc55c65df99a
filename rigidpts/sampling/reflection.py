"""Specular reflection off the facets ``f_i = 0``: the pieces both reflecting walks share.

The flat billiard walk (:mod:`rigidpts.sampling.billiard`) and its biased form, reflective
HMC with exact parabolic flights (:mod:`rigidpts.sampling.hmc`), move ``f`` until the first
facet hit, reflect the velocity there off the facet normal ``a_i = W[i, :]`` (whose
force-space image is row ``i`` of ``W W^T``) and reject a step that needs more than
``max_reflections`` reflections. This module holds what both kernels call for that: the
first hit among the hit times, the Gram row of a facet and the end of a step (accept, or
restore the old state); :class:`~rigidpts.sampling.billiard.BilliardWalk` drives the flat
kernel and its subclass :class:`~rigidpts.sampling.hmc.ReflectiveHMC` (the engine ``hmc``)
the parabolic one.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["BIG", "FASTMATH"]

FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}  # no nnan/ninf, as in chr
BIG = 1e300


@njit(cache=True)
def _first_hit(r):
    """``(min r, argmin r)`` (the first index among equals, as ``np.argmin``); ``(BIG, -1)``
    when no ``r < BIG``. Four lanes keep the compare chains independent."""
    n = r.shape[0]
    m4 = n - n % 4
    b = np.full(4, BIG)
    ib = np.full(4, -1)
    for i in range(0, m4, 4):
        for j in range(4):
            if r[i + j] < b[j]:
                b[j] = r[i + j]
                ib[j] = i + j
    for i in range(m4, n):
        if r[i] < b[0]:
            b[0] = r[i]
            ib[0] = i
    best, imin = b[0], ib[0]
    for j in range(1, 4):
        if ib[j] >= 0 and (b[j] < best or (b[j] == best and ib[j] < imin)):
            best, imin = b[j], ib[j]
    return best, imin


@njit(cache=True)
def _gram_row(M, W, i, gbuf):
    """Row ``i`` of ``W W^T`` (the force-space image of facet ``i``'s normal): from the
    precomputed Gram matrix, or computed into ``gbuf`` in O(n dn) when there is none."""
    if M.shape[0] > 0:
        return M[i]
    for j in range(W.shape[0]):
        gj = 0.0
        for k in range(W.shape[1]):
            gj += W[j, k] * W[i, k]
        gbuf[j] = gj
    return gbuf


@njit(cache=True)
def _end_step(ok, nref, f, y, acc, f_old, y_old, acc_old, accepted, stats):
    """Count the reflections; keep the new state, or restore the old one (a rejection)."""
    stats[0] += nref
    if ok:
        accepted[0] += 1
    else:
        f[:] = f_old
        y[:] = y_old
        acc[:] = acc_old
        stats[1] += 1
