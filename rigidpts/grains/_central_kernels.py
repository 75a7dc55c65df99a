"""numba pair kernel of central-force grains (disks, spheres; any d): the harmonic pair.

Pair energy ``U = (k/2)(1 - r/s)^2`` for ``r < s = R_i + R_j``, force magnitude
``f = (k/s)(1 - r/s)`` along the centre line. Plain-formula counterparts for the tests:
:func:`rigidpts.packing.reference.energy` and :func:`~rigidpts.packing.reference.grain_forces`.

The kernels take the pair list of the generator (half Verlet list ``i < j`` with image
offsets ``po``: the separation is ``x_j + po - x_i``, no branch) and the box as a tuple of
d floats, so ``d = len(box)`` is a compile-time constant and the loops ``for a in range(d)``
unroll. Every per-axis sum starts from ``0.0`` and adds the axes in order, so a 2D run
rounds exactly as the former two-component code did.

Two force sums. :func:`_forces` is the serial reference: one loop over the pairs,
scattering ``+/-`` pair forces into one array (disks below 8192 grains always use it, so
their minimisations are bit-identical to every committed 2D result).
:func:`blocked_forces` (``parallel=True``) is the sum of the threaded FIRE loop
(:func:`rigidpts.generate._fire_kernels._fire_blocked`): the grains are cut into ``B``
contiguous blocks, each thread fills the rows of its own block, computing the few pairs
that reach into it from an earlier block once more for their force on its grain. No
thread writes a row of another, no (N, d) buffer per thread is zeroed and summed, and the
result depends on ``B`` only (bit for bit :func:`_forces` at ``B = 1``).

:func:`fire_forces` is the serial sum behind the signature every pair kernel of the
generator's one FIRE loop has (:mod:`rigidpts.generate._fire_kernels`): ``(q, params, box,
k, pi, pj, po, out, state, buf)``, generalised coordinates ``q`` (here the positions,
(N, d)), per-grain parameters (here the radii), per-pair scratch ``state`` (unused by
central forces) and the thread buffers ``buf`` (unused). This module imports numpy and
numba only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["blocked_forces", "fire_forces"]


@njit(cache=True)
def _forces(pos, radii, box, k, pi, pj, po, out):
    """Fill ``out`` with -dU/dx; return (energy, sum of contact forces, contacts): the
    whole system as one block of :func:`block_forces` (every grain its own, no pair
    coming from elsewhere)."""
    return block_forces(pos, radii, box, k, pi, pj, po, 0, pos.shape[0], 0, pi.shape[0],
                        np.empty(0, np.int64), out)


@njit(cache=True)
def _pair(pos, radii, box, k, pi, pj, po, p):
    """Pair ``p`` of the list: its overlap ``1 - r/s``, force magnitude ``f = (k/s)(1 -
    r/s)`` and ``w = f / r`` (the force on the second grain is ``w (x_j + po - x_i)``, the
    rounding of ``reference.grain_forces``); the overlap is -1 out of contact. Both grains
    of a pair, in whichever block, see these numbers."""
    d = len(box)
    i = pi[p]
    j = pj[p]
    r2 = 0.0
    for a in range(d):
        va = (pos[j, a] + po[p, a]) - pos[i, a]
        r2 += va * va
    s = radii[i] + radii[j]
    if r2 >= s * s:
        return -1.0, 0.0, 0.0
    r = math.sqrt(r2)
    dd = 1.0 - r / s
    f = (k / s) * dd
    return dd, f, f / r


@njit(cache=True)
def block_forces(pos, radii, box, k, pi, pj, po, glo, ghi, plo, phi, incoming, out):
    """-dU/dx on the block of grains ``glo <= g < ghi``: its rows of ``out``, zeroed here
    and written by this call only; returns (energy, sum of contact forces, contacts) of its
    own pairs.

    Its own pairs are ``plo <= p < phi``, those whose first grain it holds (the half list
    sorted by first grain, ``pi < pj``): each pushes its first grain and, if it is in the
    block too, its second, in pair order. ``incoming`` are the pairs of earlier blocks
    whose second grain it holds, in pair order: their force on that grain is computed here
    once more (:func:`_pair`, the same numbers) and added after the block's own pairs. So
    no two blocks write one row, and one block (no incoming pairs) is :func:`_forces`.
    """
    d = len(box)
    for g in range(glo, ghi):
        for a in range(d):
            out[g, a] = 0.0
    energy = 0.0
    fsum = 0.0
    nc = 0
    for p in range(plo, phi):
        dd, f, w = _pair(pos, radii, box, k, pi, pj, po, p)
        if dd < 0.0:
            continue
        energy += 0.5 * k * dd * dd
        fsum += f
        nc += 1
        i = pi[p]
        j = pj[p]
        mine = j < ghi
        for a in range(d):
            pa = w * ((pos[j, a] + po[p, a]) - pos[i, a])
            if mine:
                out[j, a] += pa
            out[i, a] -= pa
    for p in incoming:
        dd, f, w = _pair(pos, radii, box, k, pi, pj, po, p)
        if dd < 0.0:
            continue
        i = pi[p]
        j = pj[p]
        for a in range(d):
            out[j, a] += w * ((pos[j, a] + po[p, a]) - pos[i, a])
    return energy, fsum, nc


@njit(cache=True, parallel=True)
def blocked_forces(pos, radii, box, k, pi, pj, po, gstart, pstart, incoming, istart, out):
    """:func:`block_forces` on every block of grains, one per thread; fills ``out`` with
    -dU/dx and returns (energy, sum of contact forces, contacts), summed over the blocks in
    block order. Block ``c`` holds the grains ``[gstart[c], gstart[c + 1])``, its pairs
    ``[pstart[c], pstart[c + 1])`` and its incoming pairs ``incoming[istart[c]:istart[c +
    1]]`` (:func:`rigidpts.generate._fire_kernels.block_layout`). The result depends on the
    blocks only, never on the thread schedule; with one block it is :func:`_forces` bit for
    bit, with more it differs by round-off (summation order) only.
    """
    blocks = gstart.shape[0] - 1
    part_e = np.empty(blocks)
    part_f = np.empty(blocks)
    part_n = np.empty(blocks, np.int64)
    for c in prange(blocks):
        e, f, n_c = block_forces(pos, radii, box, k, pi, pj, po, gstart[c], gstart[c + 1],
                                 pstart[c], pstart[c + 1],
                                 incoming[istart[c]:istart[c + 1]], out)
        part_e[c] = e
        part_f[c] = f
        part_n[c] = n_c
    energy = part_e[0]
    fsum = part_f[0]
    nc = part_n[0]
    for c in range(1, blocks):
        energy += part_e[c]
        fsum += part_f[c]
        nc += part_n[c]
    return energy, fsum, nc


@njit(cache=True)
def fire_forces(q, radii, box, k, pi, pj, po, out, state, buf):
    """The FIRE pair kernel: :func:`_forces` (``state`` and ``buf`` unused)."""
    return _forces(q, radii, box, k, pi, pj, po, out)
