"""numba kernels of :mod:`rigidpts.generate.fire`: Verlet lists, forces, the FIRE 2.0 loop.

Plain-formula counterparts for the tests: :mod:`rigidpts.packing.reference`
(``energy``, ``grain_forces``, ``bruteforce_contacts``). Positions are wrapped into
``[0, L)`` whenever the neighbour list is rebuilt; between rebuilds each listed pair keeps
its image offset, so the separation is ``x_j + offset - x_i`` with no branch, the same
arithmetic as :func:`rigidpts.network.find_contacts`.

One code path for disks and spheres. The box arrives as a tuple of d floats
(:func:`box_tuple`), so the dimension ``d = len(box)`` is a compile-time constant of each
specialisation: the loops ``for a in range(d)`` unroll, and a 2D run is as fast as the
former two-component code. Every per-axis sum starts from ``0.0`` and adds the axes in
order, so a 2D run also rounds exactly as that code did (``0.0 + x*x + y*y`` equals
``x*x + y*y`` bit for bit).

Two FIRE loops for central forces. :func:`_fire_loop` with the serial kernel
(:func:`_fire_central`) is the reference: one loop over the half Verlet list (pairs
``i < j``), scattering ``+/-`` pair forces into one array, then serial passes over the
grains. Disks below 8192 grains always use it, so their minimisations are bit-identical to
every committed 2D result. :func:`_fire_blocked` (:func:`_fire_central_blocked`) threads
the whole step: the grains are cut into ``B`` contiguous blocks (numbered along the cell
rows, :func:`rigidpts.generate.fire.spatial_order`, so a block is a strip of the box), one
per thread, for the Verlet list (:func:`_neighbor_list_blocked`, the serial list exactly),
the forces with the residual and norms (:func:`_block_forces_sums`, on
:func:`rigidpts.grains._central_kernels.block_forces`) and the fused update
(:func:`_block_step`). Every sum over
grains is taken per block in grain order and the blocks are added in order, so a run is
fixed by ``B`` whatever the thread schedule, is the serial loop bit for bit at ``B = 1``,
and differs from it by round-off only (summation order) for ``B > 1``. :func:`_fire` takes
the number of blocks (``chunks=0``: the serial loop, the default); which runs use which is
decided in :func:`rigidpts.generate.fire._fire_chunks` (spheres from ``N >= 512``, disks
from ``N >= 8192``, ``B = numba.get_num_threads()`` when that is above 1), so those
minimisations are reproducible for a fixed ``NUMBA_NUM_THREADS`` but not bit-identical to
the serial loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from rigidpts.grains import _central_kernels as _central
from rigidpts.grains import _ellipse_kernels as _ellipse

__all__ = ["box_tuple", "generalised_forces", "safe_skin"]

# Status codes of the numba loop.
_CONVERGED, _MAX_STEPS, _STAGNATED, _ZERO_ENERGY = 0, 1, 2, 3


def box_tuple(box: np.ndarray) -> tuple[float, ...]:
    """The box as the kernels take it: a tuple, whose length numba knows at compile time.

    Examples
    --------
    >>> box_tuple(np.array([3.0, 4.0, 5.0]))
    (3.0, 4.0, 5.0)
    """
    return tuple(float(b) for b in box)


def safe_skin(packing, skin: float) -> float:
    """The Verlet skin of ``packing`` (a :class:`~rigidpts.packing.model.Packing`), shrunk in
    tiny boxes so every listed pair is closer than L/2 (one image) and never negative."""
    room = 0.5 * float(packing.box.min()) - 2.0 * float(packing.reach.max())
    return float(max(0.0, min(skin, 0.9 * room)))


# ---------------------------------------------------------------------------------------
# numba kernels
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def _image_offset(r, la):
    """Offset ``o`` along one axis such that ``r + o`` is the minimum image of ``r``.

    Equivalent to ``shift * L`` with ``shift = -round(dx / L)`` as in
    :func:`rigidpts.network.find_contacts` for every pair closer than L/2.
    """
    return -la if r > 0.5 * la else (la if r < -0.5 * la else 0.0)


@njit(cache=True)
def _try_pair(pos, radii, box, skin, i, j, count, out_i, out_j, out_o, fill):
    three = len(box) == 3
    ox = _image_offset(pos[j, 0] - pos[i, 0], box[0])
    oy = _image_offset(pos[j, 1] - pos[i, 1], box[1])
    oz = _image_offset(pos[j, 2] - pos[i, 2], box[2]) if three else 0.0
    vx = (pos[j, 0] + ox) - pos[i, 0]
    vy = (pos[j, 1] + oy) - pos[i, 1]
    r2 = vx * vx + vy * vy
    if three:
        vz = (pos[j, 2] + oz) - pos[i, 2]
        r2 += vz * vz
    cut = radii[i] + radii[j] + skin
    if r2 < cut * cut:
        if fill:
            out_i[count] = i
            out_j[count] = j
            out_o[count, 0] = ox
            out_o[count, 1] = oy
            if three:
                out_o[count, 2] = oz
        return count + 1
    return count


@njit(cache=True)
def _cell_grid(pos, radii, box, skin):
    """The periodic cell list of :func:`_scan_pairs`: cells no smaller than the largest
    cutoff, counts ``(ncx, ncy, ncz)`` (``ncz = 1`` in 2D), linked lists ``head``/``nxt``
    and each grain's cell. ``ncx = 0`` when a box has fewer than three cells along an axis
    (the stencil would repeat a cell): then all pairs are tried."""
    n = pos.shape[0]
    three = len(box) == 3
    rc = 2.0 * radii.max() + skin
    ncx = int(box[0] / rc)
    ncy = int(box[1] / rc)
    ncz = int(box[2] / rc) if three else 1
    if ncx < 3 or ncy < 3 or (three and ncz < 3):
        ncx = 0
        ncy = ncz = 1
    head = -np.ones(max(ncx, 1) * ncy * ncz, np.int64)
    nxt = -np.ones(n, np.int64)
    cells = np.zeros((n, 3), np.int64)
    if ncx == 0:
        return ncx, ncy, ncz, head, nxt, cells
    for i in range(n):
        cx = min(int(pos[i, 0] / box[0] * ncx), ncx - 1)
        cy = min(int(pos[i, 1] / box[1] * ncy), ncy - 1)
        cz = min(int(pos[i, 2] / box[2] * ncz), ncz - 1) if three else 0
        cells[i, 0] = cx
        cells[i, 1] = cy
        cells[i, 2] = cz
        c = (cx * ncy + cy) * ncz + cz
        nxt[i] = head[c]
        head[c] = i
    return ncx, ncy, ncz, head, nxt, cells


@njit(cache=True)
def _scan_grain(pos, radii, box, skin, i, ncx, ncy, ncz, head, nxt, cells, count, out_i,
                out_j, out_o, fill):
    """The pairs ``(i, j > i)`` of grain ``i`` in :func:`_scan_pairs`'s order: the 3x3 (or
    27) neighbour cells in raster order, each cell's grains in list order (all ``j > i``
    in index order without a grid); returns ``count`` plus their number."""
    if ncx == 0:
        for j in range(i + 1, pos.shape[0]):
            count = _try_pair(pos, radii, box, skin, i, j, count, out_i, out_j, out_o, fill)
        return count
    three = len(box) == 3
    reach_z = 1 if three else 0
    for dx in range(-1, 2):
        cx = (cells[i, 0] + dx) % ncx
        for dy in range(-1, 2):
            cy = (cells[i, 1] + dy) % ncy
            for dz in range(-reach_z, reach_z + 1):
                cz = (cells[i, 2] + dz) % ncz if three else 0
                j = head[(cx * ncy + cy) * ncz + cz]
                while j >= 0:
                    if j > i:
                        count = _try_pair(pos, radii, box, skin, i, j, count, out_i, out_j,
                                          out_o, fill)
                    j = nxt[j]
    return count


@njit(cache=True)
def _scan_pairs(pos, radii, box, skin, out_i, out_j, out_o, fill):
    """Count (and if ``fill``, store) pairs with ``r < R_i + R_j + skin``.

    A periodic cell list with cells no smaller than the largest cutoff: 3x3 neighbour cells
    in 2D, 27 in 3D, visited in raster order, cell index ``(cx * ncy + cy) * ncz + cz``
    (``ncz = 1`` in 2D: the (x, y) order it always had). Boxes with fewer than three cells
    along an axis fall back to all pairs (the stencil would repeat a cell).
    """
    ncx, ncy, ncz, head, nxt, cells = _cell_grid(pos, radii, box, skin)
    count = 0
    for i in range(pos.shape[0]):
        count = _scan_grain(pos, radii, box, skin, i, ncx, ncy, ncz, head, nxt, cells, count,
                            out_i, out_j, out_o, fill)
    return count


@njit(cache=True)
def _neighbor_list(pos, radii, box, skin):
    """Verlet list of wrapped ``pos``: pair indices and image offsets (m, d), fixed until
    rebuilt."""
    d = len(box)
    dummy_i = np.empty(0, np.int64)
    dummy_o = np.empty((0, d), np.float64)
    m = _scan_pairs(pos, radii, box, skin, dummy_i, dummy_i, dummy_o, False)
    pi = np.empty(m, np.int64)
    pj = np.empty(m, np.int64)
    po = np.empty((m, d), np.float64)
    _scan_pairs(pos, radii, box, skin, pi, pj, po, True)
    return pi, pj, po


@njit(cache=True, parallel=True)
def _neighbor_list_blocked(pos, radii, box, skin, blocks):
    """:func:`_neighbor_list` with the scan over the grains cut into ``blocks`` contiguous
    blocks, one per thread: each block counts its pairs, then fills its stretch of the
    list. The same pairs in the same order as :func:`_neighbor_list` (the same
    :func:`_scan_grain` per grain), on any number of blocks."""
    n = pos.shape[0]
    d = len(box)
    ncx, ncy, ncz, head, nxt, cells = _cell_grid(pos, radii, box, skin)
    dummy_i = np.empty(0, np.int64)
    dummy_o = np.empty((0, d), np.float64)
    counts = np.zeros(blocks + 1, np.int64)
    for c in prange(blocks):
        m = 0
        for i in range((n * c) // blocks, (n * (c + 1)) // blocks):
            m = _scan_grain(pos, radii, box, skin, i, ncx, ncy, ncz, head, nxt, cells, m,
                            dummy_i, dummy_i, dummy_o, False)
        counts[c + 1] = m
    for c in range(blocks):
        counts[c + 1] += counts[c]
    pi = np.empty(counts[blocks], np.int64)
    pj = np.empty(counts[blocks], np.int64)
    po = np.empty((counts[blocks], d), np.float64)
    for c in prange(blocks):
        m = counts[c]
        for i in range((n * c) // blocks, (n * (c + 1)) // blocks):
            m = _scan_grain(pos, radii, box, skin, i, ncx, ncy, ncz, head, nxt, cells, m, pi,
                            pj, po, True)
    return pi, pj, po


@njit(cache=True)
def _dot_row(x, y, i, d):
    """``x[i] . y[i]`` over ``d`` axes, summed from 0.0 (the rounding of ``ax bx + ay by``)."""
    s = 0.0
    for a in range(d):
        s += x[i, a] * y[i, a]
    return s


@njit(cache=True)
def _wrap_inplace(pos, box):
    """Keep coordinates in [0, L) the way :func:`~rigidpts.packing.model.wrap_positions` does."""
    for i in range(pos.shape[0]):
        for a in range(len(box)):
            x = pos[i, a]
            if x >= box[a] or x < 0.0:
                x = x % box[a]
                if x >= box[a]:
                    x = 0.0
                pos[i, a] = x


@njit(cache=True)
def _row_dot(x, y, i, box):
    """``x[i] . y[i]``: the ``d = len(box)`` position axes (a compile-time count) then the
    other coordinates ``d <= c < nq``, summed from 0.0 in that order."""
    d = len(box)
    nq = x.shape[1]
    s = 0.0
    for a in range(d):
        s += x[i, a] * y[i, a]
    for c in range(d, nq):
        s += x[i, c] * y[i, c]
    return s


@njit(cache=True)
def _pinned_residual(frc, mobile, scale, box, energy, fsum, nc):
    """Zero the immobile grains' generalised forces; returns (energy, residual, mean force).

    The residual is ``max_g sqrt(|F_g|^2 + sum_c (G_gc / scale_gc)^2) / mean(f)`` with
    ``F`` the force (the first ``d = len(box)`` columns) and ``G_gc`` the other generalised
    forces, divided by a length ``scale`` (N, c - d) so that every row is a force (for an
    ellipse's torque, its semi-major axis): the measure of
    :attr:`rigidpts.network.ContactNetwork.residual`, here over all grains and pairs.
    """
    d = len(box)
    nq = frc.shape[1]
    m = 0.0
    for g in range(frc.shape[0]):
        if not mobile[g]:
            for c in range(nq):
                frc[g, c] = 0.0
        v = _dot_row(frc, frc, g, d)
        for c in range(d, nq):
            t = frc[g, c] / scale[g, c - d]
            v += t * t
        if v > m:
            m = v
    if nc == 0:
        return energy, 0.0, 0.0
    mean_f = fsum / nc
    return energy, math.sqrt(m) / mean_f, mean_f


@njit(cache=True)
def _stagnation(res, energy, step, mark_res, mark_energy, mark_step, best_res, mean_f,
                floor_abs, patience):
    """FIRE's stagnation clock after a step: the mark (residual, energy, step) moves on when
    the residual halves or the energy drops by a relative 1e-10 (a slow rearrangement or
    unjamming still lowers U; a state at the round-off floor does neither); returns the
    mark and whether ``patience`` steps passed without that (40 times fewer within 3x of
    the floor estimate ``floor_abs``)."""
    if res < 0.5 * mark_res or energy < (1.0 - 1e-10) * mark_energy:
        return min(res, mark_res), energy, step, False
    near_floor = best_res * mean_f <= 3.0 * floor_abs
    return (mark_res, mark_energy, mark_step,
            step - mark_step > (patience // 40 if near_floor else patience))


@njit(inline="always")
def _fire_loop(q, params, reach, box, k, mass, scale, mobile, tol, max_steps, dt_max,
               alpha0, n_delay, skin, patience, energy_floor, floor_abs, best, forces, buf):
    """FIRE 2.0 from rest over the generalised coordinates ``q`` (N, c); ``best`` receives
    the lowest-residual state. Returns (status, steps, best residual).

    The first ``d = len(box)`` columns of ``q`` are positions (wrapped, listed, and the
    Verlet displacement), with the unit mass; the others (an ellipse's angle) only move,
    with the masses ``mass`` (N, c - d) (for an angle the moment of inertia). FIRE runs in
    the mass-weighted coordinates ``sqrt(m) q``: the power is ``G.v``, the norms are
    ``|v|^2 = sum m v^2`` and ``|G|^2 = sum G^2 / m``, and the mixing is
    ``v <- (1 - alpha) v + alpha (|v| / |G|) G / m``. ``forces(q, params, box, k, pi, pj,
    po, out, state, buf)`` is the grain's pair kernel (``state``: per-pair scratch, -1 after
    every list rebuild); ``scale`` is the residual's (:func:`_pinned_residual`). Only grains
    with ``mobile`` set move. The position loops run over the compile-time ``d``, as the
    disk and sphere loop always did, so disks and spheres round exactly as before.

    Inlined into each specialisation below, so the kernel is a compile-time constant of a
    cached function: a jitted function passed as an argument is a dynamic global to numba,
    and a function taking one is recompiled in every process (measured).
    """
    f_inc, f_dec, f_alpha = 1.1, 0.5, 0.99
    dt_min = 0.02 * dt_max
    n = q.shape[0]
    nq = q.shape[1]
    d = len(box)
    vel = np.zeros_like(q)
    frc = np.zeros_like(q)
    disp = np.zeros((n, d))
    _wrap_inplace(q, box)
    pi, pj, po = _neighbor_list(q, reach, box, skin)
    state = -np.ones(pi.shape[0])
    energy, fsum, nc = forces(q, params, box, k, pi, pj, po, frc, state, buf)
    energy, res, mean_f = _pinned_residual(frc, mobile, scale, box, energy, fsum, nc)
    best[:, :] = q
    if mean_f == 0.0 or energy <= energy_floor * n:
        return _ZERO_ENERGY, 0, 0.0
    best_res = res
    if res <= tol:
        return _CONVERGED, 0, best_res
    dt = min(0.1, dt_max)
    alpha = alpha0
    n_pos = 0
    mark_res, mark_energy, mark_step = res, energy, 0  # the stagnation clock (_stagnation)
    half_skin2 = 0.25 * skin * skin
    for step in range(1, max_steps + 1):
        power = 0.0
        for i in range(n):
            power += _row_dot(frc, vel, i, box)
        if power > 0.0:
            n_pos += 1
            if n_pos > n_delay:
                dt = min(dt * f_inc, dt_max)
                alpha *= f_alpha
        else:
            n_pos = 0
            if step > n_delay:  # FIRE 2.0 initial delay: keep dt during the first steps
                dt = max(dt * f_dec, dt_min)
                alpha = alpha0
            for i in range(n):  # half a step back uphill, then stop
                for a in range(d):
                    q[i, a] -= 0.5 * dt * vel[i, a]
                    disp[i, a] -= 0.5 * dt * vel[i, a]
                    vel[i, a] = 0.0
                for c in range(d, nq):
                    q[i, c] -= 0.5 * dt * vel[i, c]
                    vel[i, c] = 0.0
        vnorm2 = 0.0
        fnorm2 = 0.0
        for i in range(n):
            for a in range(d):
                vel[i, a] += dt * frc[i, a]  # semi-implicit Euler, m = 1
                vnorm2 += vel[i, a] * vel[i, a]
                fnorm2 += frc[i, a] * frc[i, a]
            for c in range(d, nq):
                m = mass[i, c - d]
                vel[i, c] += dt * frc[i, c] / m
                vnorm2 += m * vel[i, c] * vel[i, c]
                fnorm2 += frc[i, c] * frc[i, c] / m
        mix = alpha * math.sqrt(vnorm2 / fnorm2) if fnorm2 > 0.0 else 0.0
        maxd2 = 0.0
        for i in range(n):
            for a in range(d):
                vel[i, a] = (1.0 - alpha) * vel[i, a] + mix * frc[i, a]
                q[i, a] += dt * vel[i, a]
                disp[i, a] += dt * vel[i, a]
            for c in range(d, nq):
                vel[i, c] = (1.0 - alpha) * vel[i, c] + mix * frc[i, c] / mass[i, c - d]
                q[i, c] += dt * vel[i, c]
            d2 = _dot_row(disp, disp, i, d)
            if d2 > maxd2:
                maxd2 = d2
        if maxd2 > half_skin2:  # someone moved half a skin: new pairs may be in range
            _wrap_inplace(q, box)  # between rebuilds the list's image offsets stay valid
            pi, pj, po = _neighbor_list(q, reach, box, skin)
            state = -np.ones(pi.shape[0])
            disp[:, :] = 0.0
        energy, fsum, nc = forces(q, params, box, k, pi, pj, po, frc, state, buf)
        energy, res, mean_f = _pinned_residual(frc, mobile, scale, box, energy, fsum, nc)
        if mean_f == 0.0 or energy <= energy_floor * n:
            best[:, :] = q
            return _ZERO_ENERGY, step, 0.0
        if res < best_res:
            best_res = res
            best[:, :] = q
            if res <= tol:
                return _CONVERGED, step, best_res
        mark_res, mark_energy, mark_step, stuck = _stagnation(
            res, energy, step, mark_res, mark_energy, mark_step, best_res, mean_f, floor_abs,
            patience)
        if stuck:
            return _STAGNATED, step, best_res
    return _MAX_STEPS, max_steps, best_res


# ---------------------------------------------------------------------------------------
# The one FIRE loop, specialised per pair kernel: each is its own cached compile, so a run
# compiles only the kernels it uses (a 2D run below 8192 disks never the threaded sum).
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def _fire_central(q, params, reach, box, k, mass, scale, mobile, tol, max_steps, dt_max,
                  alpha0, n_delay, skin, patience, energy_floor, floor_abs, best, buf):
    """:func:`_fire_loop` with the serial central-force kernel (disks, spheres)."""
    return _fire_loop(q, params, reach, box, k, mass, scale, mobile, tol, max_steps, dt_max,
                      alpha0, n_delay, skin, patience, energy_floor, floor_abs, best,
                      _central.fire_forces, buf)


@njit(cache=True)
def _fire_ellipse(q, params, reach, box, k, mass, scale, mobile, tol, max_steps, dt_max,
                  alpha0, n_delay, skin, patience, energy_floor, floor_abs, best, buf):
    """:func:`_fire_loop` with the Perram-Wertheim kernel (ellipses, ``q = (x, y, theta)``)."""
    return _fire_loop(q, params, reach, box, k, mass, scale, mobile, tol, max_steps, dt_max,
                      alpha0, n_delay, skin, patience, energy_floor, floor_abs, best,
                      _ellipse.fire_forces, buf)


# ---------------------------------------------------------------------------------------
# The threaded loop of central-force grains: blocks of grains, one per thread.
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def block_layout(pi, pj, n, blocks):
    """Blocks of the half Verlet list ``(pi, pj)`` (sorted by first grain, ``pi < pj``) for
    :func:`rigidpts.grains._central_kernels.block_forces`.

    Returns ``gstart`` (blocks + 1): block ``c`` holds the grains ``[gstart[c],
    gstart[c + 1])``, ``n c / blocks`` rounded down; ``pstart`` (blocks + 1): its own
    pairs, those whose first grain it holds; ``incoming`` and ``istart`` (blocks + 1): the
    pairs whose second grain it holds and whose first grain an earlier block holds, in pair
    order, are ``incoming[istart[c]:istart[c + 1]]``. With grains numbered along the cell
    rows (:func:`~rigidpts.generate.fire.spatial_order`) those are the pairs across a
    block's first rows and across the box: a few per cent of the list.

    Raises ``ValueError`` if the list is not sorted by first grain.
    """
    m = pi.shape[0]
    gstart = np.empty(blocks + 1, np.int64)
    for c in range(blocks + 1):
        gstart[c] = (n * c) // blocks
    for q in range(1, m):
        if pi[q] < pi[q - 1]:
            raise ValueError("the pair list is not sorted by first grain")
    pstart = np.searchsorted(pi, gstart)
    owner_j = np.searchsorted(gstart, pj, side="right") - 1
    counts = np.zeros(blocks + 1, np.int64)
    for c in range(blocks):
        for q in range(pstart[c], pstart[c + 1]):
            if owner_j[q] > c:
                counts[owner_j[q] + 1] += 1
    istart = np.cumsum(counts)
    fill = istart[:-1].copy()
    incoming = np.empty(istart[blocks], np.int64)
    for q in range(m):  # in pair order: each block's incoming pairs stay in pair order
        c = owner_j[q]
        if pi[q] < gstart[c]:
            incoming[fill[c]] = q
            fill[c] += 1
    return gstart, pstart, incoming, istart


@njit(cache=True, parallel=True)
def _block_forces_sums(q, radii, box, k, pi, pj, po, gstart, pstart, incoming, istart, frc,
                       vel, mobile, dt_up, dt_down, part_e, part_f, part_n, sums):
    """The forces of each block of grains
    (:func:`~rigidpts.grains._central_kernels.block_forces`), then in the same thread its
    sums: the pinned grains' forces zeroed, and ``sums[c]`` = (max |F_g|^2, power F.v,
    |v + dt_up F|^2, |0 + dt_down F|^2, |F|^2), each summed over the grains in order as
    :func:`_fire_loop` sums them. The velocity norm of the next step is so known for
    either sign of the power before the power is, and one parallel region per step does
    the forces and all sums."""
    d = len(box)
    for c in prange(gstart.shape[0] - 1):
        e, f, n_c = _central.block_forces(q, radii, box, k, pi, pj, po, gstart[c],
                                          gstart[c + 1], pstart[c], pstart[c + 1],
                                          incoming[istart[c]:istart[c + 1]], frc)
        part_e[c] = e
        part_f[c] = f
        part_n[c] = n_c
        big = 0.0
        power = 0.0
        up = 0.0
        down = 0.0
        fnorm2 = 0.0
        for g in range(gstart[c], gstart[c + 1]):
            if not mobile[g]:
                for a in range(d):
                    frc[g, a] = 0.0
            f2 = 0.0
            fv = 0.0
            for a in range(d):
                f2 += frc[g, a] * frc[g, a]
                fv += frc[g, a] * vel[g, a]
            if f2 > big:
                big = f2
            power += fv
            for a in range(d):
                v = vel[g, a] + dt_up * frc[g, a]
                up += v * v
                v = 0.0 + dt_down * frc[g, a]
                down += v * v
                fnorm2 += frc[g, a] * frc[g, a]
        sums[c, 0] = big
        sums[c, 1] = power
        sums[c, 2] = up
        sums[c, 3] = down
        sums[c, 4] = fnorm2


@njit(cache=True, parallel=True)
def _block_step(q, vel, frc, disp, best, gstart, keep_best, stop, dt, alpha, mix, part):
    """One FIRE update per block of grains, fused: ``best <- q`` if ``keep_best``, half a
    step back and ``v = 0`` if ``stop``, then ``v += dt F``, the mixing and ``q += dt v``;
    ``part[c]`` the block's largest squared Verlet displacement."""
    d = q.shape[1]
    for c in prange(gstart.shape[0] - 1):
        maxd2 = 0.0
        for i in range(gstart[c], gstart[c + 1]):
            if keep_best:
                for a in range(d):
                    best[i, a] = q[i, a]
            d2 = 0.0
            for a in range(d):
                if stop:
                    q[i, a] -= 0.5 * dt * vel[i, a]
                    disp[i, a] -= 0.5 * dt * vel[i, a]
                    vel[i, a] = 0.0
                vel[i, a] += dt * frc[i, a]
                vel[i, a] = (1.0 - alpha) * vel[i, a] + mix * frc[i, a]
                q[i, a] += dt * vel[i, a]
                disp[i, a] += dt * vel[i, a]
                d2 += disp[i, a] * disp[i, a]
            if d2 > maxd2:
                maxd2 = d2
        part[c] = maxd2


@njit(cache=True, parallel=True)
def _copy_rows(dst, src, gstart):
    for c in prange(gstart.shape[0] - 1):
        for i in range(gstart[c], gstart[c + 1]):
            for a in range(src.shape[1]):
                dst[i, a] = src[i, a]


@njit(cache=True)
def _fire_blocked(q, radii, box, k, mobile, tol, max_steps, dt_max, alpha0, n_delay, skin,
                  patience, energy_floor, floor_abs, best, blocks):
    """:func:`_fire_loop` of central-force grains on ``blocks`` contiguous blocks of grains,
    every O(N) pass threaded; same arguments, same returns.

    Each step is two parallel loops over the blocks: the forces and the block sums
    (:func:`_block_forces_sums`: the residual, the power and both candidate velocity
    norms) and the fused update (:func:`_block_step`); the serial FIRE logic between them is
    :func:`_fire_loop`'s, operation for operation. Every sum over grains is taken per
    block in grain order and the blocks are added in order, so a run depends on
    ``blocks`` only, never on the thread schedule, and one block is :func:`_fire_loop`
    with the serial kernel bit for bit. The serial loop's passes (power, velocity, mixing,
    residual, best copy) become two; the Verlet list is rebuilt block by block
    (:func:`_neighbor_list_blocked`).
    """
    f_inc, f_dec, f_alpha = 1.1, 0.5, 0.99
    dt_min = 0.02 * dt_max
    n = q.shape[0]
    d = len(box)
    vel = np.zeros_like(q)
    frc = np.zeros_like(q)
    disp = np.zeros((n, d))
    part_e = np.empty(blocks)
    part_f = np.empty(blocks)
    part_n = np.empty(blocks, np.int64)
    sums = np.empty((blocks, 5))
    moved = np.empty(blocks)
    _wrap_inplace(q, box)
    pi, pj, po = _neighbor_list_blocked(q, radii, box, skin, blocks)
    gstart, pstart, incoming, istart = block_layout(pi, pj, n, blocks)
    dt = min(0.1, dt_max)
    alpha = alpha0
    n_pos = 0
    # the two time steps the first step can take (power > 0, power <= 0): see the loop
    dt_up = min(dt * f_inc, dt_max) if n_pos + 1 > n_delay else dt
    dt_down = max(dt * f_dec, dt_min) if 1 > n_delay else dt
    _block_forces_sums(q, radii, box, k, pi, pj, po, gstart, pstart, incoming, istart, frc,
                       vel, mobile, dt_up, dt_down, part_e, part_f, part_n, sums)
    energy, fsum, nc, big, power, up, down, fnorm2 = _add_sums(part_e, part_f, part_n, sums)
    _copy_rows(best, q, gstart)
    mean_f = fsum / nc if nc else 0.0
    if mean_f == 0.0 or energy <= energy_floor * n:
        return _ZERO_ENERGY, 0, 0.0
    res = math.sqrt(big) / mean_f
    best_res = res
    if res <= tol:
        return _CONVERGED, 0, best_res
    mark_res, mark_energy, mark_step = res, energy, 0
    half_skin2 = 0.25 * skin * skin
    keep_best = False
    for step in range(1, max_steps + 1):
        if power > 0.0:
            n_pos += 1
            if n_pos > n_delay:
                dt = min(dt * f_inc, dt_max)
                alpha *= f_alpha
            stop = False
            vnorm2 = up
        else:
            n_pos = 0
            if step > n_delay:
                dt = max(dt * f_dec, dt_min)
                alpha = alpha0
            stop = True
            vnorm2 = down
        mix = alpha * math.sqrt(vnorm2 / fnorm2) if fnorm2 > 0.0 else 0.0
        _block_step(q, vel, frc, disp, best, gstart, keep_best, stop, dt, alpha, mix, moved)
        keep_best = False
        maxd2 = moved.max()
        if maxd2 > half_skin2:
            _wrap_inplace(q, box)
            pi, pj, po = _neighbor_list_blocked(q, radii, box, skin, blocks)
            gstart, pstart, incoming, istart = block_layout(pi, pj, n, blocks)
            disp[:, :] = 0.0
        dt_up = min(dt * f_inc, dt_max) if n_pos + 1 > n_delay else dt
        dt_down = max(dt * f_dec, dt_min) if step + 1 > n_delay else dt
        _block_forces_sums(q, radii, box, k, pi, pj, po, gstart, pstart, incoming, istart,
                           frc, vel, mobile, dt_up, dt_down, part_e, part_f, part_n, sums)
        energy, fsum, nc, big, power, up, down, fnorm2 = _add_sums(part_e, part_f, part_n,
                                                                   sums)
        mean_f = fsum / nc if nc else 0.0
        if mean_f == 0.0 or energy <= energy_floor * n:
            _copy_rows(best, q, gstart)
            return _ZERO_ENERGY, step, 0.0
        res = math.sqrt(big) / mean_f
        if res < best_res:
            best_res = res
            keep_best = True  # copied at the start of the next update, before q moves
            if res <= tol:
                _copy_rows(best, q, gstart)
                return _CONVERGED, step, best_res
        mark_res, mark_energy, mark_step, stuck = _stagnation(
            res, energy, step, mark_res, mark_energy, mark_step, best_res, mean_f, floor_abs,
            patience)
        if stuck:
            if keep_best:
                _copy_rows(best, q, gstart)
            return _STAGNATED, step, best_res
    if keep_best:
        _copy_rows(best, q, gstart)
    return _MAX_STEPS, max_steps, best_res


@njit(cache=True)
def _add_sums(part_e, part_f, part_n, sums):
    """The per-block energies, force sums, contact counts and :func:`_block_forces_sums`
    sums over the blocks in block order (the largest |F_g|^2: their maximum)."""
    energy = part_e[0]
    fsum = part_f[0]
    nc = part_n[0]
    big = sums[0, 0]
    power = sums[0, 1]
    up = sums[0, 2]
    down = sums[0, 3]
    fnorm2 = sums[0, 4]
    for c in range(1, sums.shape[0]):
        energy += part_e[c]
        fsum += part_f[c]
        nc += part_n[c]
        big = max(big, sums[c, 0])
        power += sums[c, 1]
        up += sums[c, 2]
        down += sums[c, 3]
        fnorm2 += sums[c, 4]
    return energy, fsum, nc, big, power, up, down, fnorm2


@njit(cache=True)
def _fire_central_blocked(q, params, reach, box, k, mass, scale, mobile, tol, max_steps,
                          dt_max, alpha0, n_delay, skin, patience, energy_floor, floor_abs,
                          best, buf):
    """:func:`_fire_blocked` behind the signature of the other loops, on ``buf.shape[0]``
    blocks (``mass``, ``scale``: empty for central forces)."""
    return _fire_blocked(q, reach, box, k, mobile, tol, max_steps, dt_max, alpha0, n_delay,
                         skin, patience, energy_floor, floor_abs, best, buf.shape[0])


def _fire(pos: np.ndarray, radii: np.ndarray, box: tuple[float, ...], k: float,
          mobile: np.ndarray, tol: float, max_steps: int, dt_max: float, alpha0: float,
          n_delay: int, skin: float, patience: int, energy_floor: float, floor_abs: float,
          best: np.ndarray, chunks: int = 0) -> tuple[int, int, float]:
    """FIRE of central-force grains at unit masses: ``pos`` (N, d) is the state, ``best``
    receives the lowest-residual one; ``chunks = 0`` runs the serial loop, ``chunks = B >=
    1`` the threaded loop on B blocks of grains. Returns (status, steps, best residual)."""
    none = np.empty((pos.shape[0], 0))  # no coordinates but the positions
    run = _fire_central_blocked if chunks > 0 else _fire_central
    buf = np.empty((max(chunks, 0), 0))
    return run(pos, radii, radii, box, k, none, none, mobile, tol, max_steps, dt_max, alpha0,
               n_delay, skin, patience, energy_floor, floor_abs, best, buf)


def generalised_forces(q: np.ndarray, params: object, reach: np.ndarray,
                       box: tuple[float, ...], k: float, skin: float, forces
                       ) -> tuple[float, np.ndarray]:
    """Energy and generalised forces ``-dU/dq`` (shape of ``q``) of the pair kernel
    ``forces`` over a fresh Verlet list (no warm start), outside FIRE."""
    q = np.ascontiguousarray(q, dtype=np.float64)
    pi, pj, po = _neighbor_list(q, reach, box, skin)
    out = np.zeros_like(q)
    energy, _, _ = forces(q, params, box, k, pi, pj, po, out, -np.ones(pi.shape[0]),
                          np.empty((0, *q.shape)))
    return float(energy), out
