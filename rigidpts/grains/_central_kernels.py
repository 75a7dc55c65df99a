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
contiguous blocks, each thread fills the rows of its own block and writes the few forces
on grains of later blocks into slots of their own, added afterwards in a fixed order. No
thread writes a row of another, no (N, d) buffer per thread is zeroed and summed, and the
result depends on ``B`` only (bit for bit :func:`_forces` at ``B = 1``).

:func:`fire_forces` is the serial sum behind the signature every pair kernel of the
generator's one FIRE loop has (:mod:`rigidpts.generate._fire_kernels`): ``(q, params, box,
k, pi, pj, po, out, state, buf)``, generalised coordinates ``q`` (here the positions,
(N, d)), per-grain parameters (here the radii), per-pair scratch ``state`` (unused by
central forces) and the thread buffers ``buf`` (unused). This module imports numba
only.
"""

from __future__ import annotations

import math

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
def _block_range(pos, radii, box, k, pi, pj, po, lo, hi, ghi, slot, spill, out):
    """The pair forces of the pairs ``lo <= p < hi``, whose first grain lies in a block of
    grains that ends before ``ghi``: a pair's force on a second grain inside the block is
    added to ``out`` (the block's rows, zeroed by the caller), on one beyond it written to
    ``spill[slot[p]]`` (zero for a pair out of contact). The arithmetic of each pair is
    :func:`_forces_range`'s; returns (energy, sum of contact forces, contacts)."""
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
            if j >= ghi:
                for a in range(d):
                    spill[slot[p], a] = 0.0
            continue
        r = math.sqrt(r2)
        dd = 1.0 - r / s
        f = (k / s) * dd
        energy += 0.5 * k * dd * dd
        fsum += f
        nc += 1
        w = f / r
        if j < ghi:
            for a in range(d):
                pa = w * ((pos[j, a] + po[p, a]) - pos[i, a])
                out[j, a] += pa
                out[i, a] -= pa
        else:
            c = slot[p]
            for a in range(d):
                pa = w * ((pos[j, a] + po[p, a]) - pos[i, a])
                spill[c, a] = pa
                out[i, a] -= pa
    return energy, fsum, nc


@njit(cache=True, parallel=True)
def blocked_forces(pos, radii, box, k, pi, pj, po, gstart, pstart, slot, sgrain, spill, out,
                   part_e, part_f, part_n):
    """Fill ``out`` with -dU/dx, one block of grains per thread; return (energy, sum of
    contact forces, contacts).

    Block ``c`` holds the grains ``gstart[c] <= g < gstart[c + 1]`` and the pairs
    ``pstart[c] <= p < pstart[c + 1]`` of the half list sorted by first grain, i.e. those
    whose first grain it holds (:func:`rigidpts.generate._fire_kernels.block_layout`). Each
    block zeroes and fills its own rows of ``out``, so no two threads write one row: a
    pair's force on a second grain in a later block goes to its slot ``spill[slot[p]]``,
    and after the parallel loop the spilled forces are added to their grains
    ``sgrain`` in slot order (the pairs' order). The energy, force sum and contact count
    are summed over the blocks in block order (``part_*``: scratch of one entry per block).
    So the result is fixed by the number of blocks, whatever the thread schedule; with one
    block it is :func:`_forces` bit for bit, with more it differs by round-off (summation
    order) only.
    """
    blocks = gstart.shape[0] - 1
    d = len(box)
    for c in prange(blocks):
        for g in range(gstart[c], gstart[c + 1]):
            for a in range(d):
                out[g, a] = 0.0
        e, f, n_c = _block_range(pos, radii, box, k, pi, pj, po, pstart[c], pstart[c + 1],
                                 gstart[c + 1], slot, spill, out)
        part_e[c] = e
        part_f[c] = f
        part_n[c] = n_c
    for s in range(sgrain.shape[0]):
        for a in range(d):
            out[sgrain[s], a] += spill[s, a]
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
