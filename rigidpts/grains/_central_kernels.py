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
    """Fill ``out`` with -dU/dx; return (energy, sum of contact forces, contacts)."""
    out[:] = 0.0
    return _forces_range(pos, radii, box, k, pi, pj, po, out, 0, pi.shape[0])


@njit(cache=True)
def _forces_range(pos, radii, box, k, pi, pj, po, out, lo, hi):
    """The pair forces of the pairs ``lo <= p < hi``, added into ``out`` (not zeroed);
    returns (energy, sum of contact forces, contacts). :func:`_forces` is the whole list."""
    d = len(box)
    energy = 0.0
    fsum = 0.0
    nc = 0
    for p in range(lo, hi):
        i = pi[p]
        j = pj[p]
        r2 = 0.0
        for a in range(d):
            va = (pos[j, a] + po[p, a]) - pos[i, a]
            r2 += va * va
        s = radii[i] + radii[j]
        if r2 >= s * s:
            continue
        r = math.sqrt(r2)
        dd = 1.0 - r / s
        f = (k / s) * dd
        energy += 0.5 * k * dd * dd
        fsum += f
        nc += 1
        w = f / r  # same rounding as reference.grain_forces: (f / r) * vec
        for a in range(d):
            pa = w * ((pos[j, a] + po[p, a]) - pos[i, a])
            out[j, a] += pa
            out[i, a] -= pa
    return energy, fsum, nc


@njit(cache=True)
def _pair_force(pos, radii, k, pi, pj, po, p, out_j):
    """Force of pair ``p`` on its second grain into ``out_j`` (d,), zero out of contact:
    the arithmetic of :func:`_forces_range`, so both grains of a pair see one number."""
    d = out_j.shape[0]
    i = pi[p]
    j = pj[p]
    r2 = 0.0
    for a in range(d):
        va = (pos[j, a] + po[p, a]) - pos[i, a]
        r2 += va * va
    s = radii[i] + radii[j]
    if r2 >= s * s:
        for a in range(d):
            out_j[a] = 0.0
        return
    r = math.sqrt(r2)
    dd = 1.0 - r / s
    f = (k / s) * dd
    w = f / r
    for a in range(d):
        out_j[a] = w * ((pos[j, a] + po[p, a]) - pos[i, a])


@njit(cache=True)
def block_forces(pos, radii, box, k, pi, pj, po, glo, ghi, plo, phi, incoming, out):
    """-dU/dx on the block of grains ``glo <= g < ghi``: its rows of ``out``, zeroed here
    and written by this call only; returns (energy, sum of contact forces, contacts) of its
    own pairs.

    Its own pairs are ``plo <= p < phi``, those whose first grain it holds (the half list
    sorted by first grain, ``pi < pj``): each pushes its first grain and, if it is in the
    block too, its second, in pair order as :func:`_forces_range` does. ``incoming`` are
    the pairs of earlier blocks whose second grain it holds, in pair order: their force on
    that grain is computed here once more, with the same arithmetic (:func:`_pair_force`),
    and added after the block's own pairs. So no two blocks write one row, and one block
    (no incoming pairs) is :func:`_forces` bit for bit.
    """
    d = len(box)
    for g in range(glo, ghi):
        for a in range(d):
            out[g, a] = 0.0
    energy = 0.0
    fsum = 0.0
    nc = 0
    for p in range(plo, phi):
        i = pi[p]
        j = pj[p]
        r2 = 0.0
        for a in range(d):
            va = (pos[j, a] + po[p, a]) - pos[i, a]
            r2 += va * va
        s = radii[i] + radii[j]
        if r2 >= s * s:
            continue
        r = math.sqrt(r2)
        dd = 1.0 - r / s
        f = (k / s) * dd
        energy += 0.5 * k * dd * dd
        fsum += f
        nc += 1
        w = f / r
        mine = j < ghi
        for a in range(d):
            pa = w * ((pos[j, a] + po[p, a]) - pos[i, a])
            if mine:
                out[j, a] += pa
            out[i, a] -= pa
    push = np.empty(d)
    for q in incoming:
        _pair_force(pos, radii, k, pi, pj, po, q, push)
        for a in range(d):
            out[pj[q], a] += push[a]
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
