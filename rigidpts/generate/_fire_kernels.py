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

Two force kernels. :func:`_forces` is the serial reference: one loop over the half Verlet
list (pairs ``i < j``), scattering ``+/-`` pair forces into one array. Disks always use it,
so 2D minimisations are bit-identical to every committed 2D result.
:func:`_forces_parallel` (``parallel=True``) cuts the pair list into ``T`` contiguous
chunks, accumulates each chunk into its own buffer ``buf[c]`` of shape (N, d) in a
``prange`` over the chunks, then adds the buffers in the fixed order ``buf[0] + buf[1] +
...`` and the per-chunk energy, force sum and contact count likewise. The chunk boundaries
depend only on the pair count and ``T``, so the result is deterministic for a given ``T``
(whatever the thread scheduling), and equals :func:`_forces` bit for bit when ``T = 1``;
for ``T > 1`` it differs from it by round-off only (summation order). :func:`_fire` takes
the number of chunks (``chunks=0``: the serial kernel, the default); which runs use which
is decided in :func:`rigidpts.generate.fire._fire_chunks` (spheres, ``N >= 512``,
``T = numba.get_num_threads()``), so 3D minimisations are reproducible for a fixed
``NUMBA_NUM_THREADS`` but not bit-identical to the serial kernel.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["box_tuple"]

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
def _scan_pairs(pos, radii, box, skin, out_i, out_j, out_o, fill):
    """Count (and if ``fill``, store) pairs with ``r < R_i + R_j + skin``.

    A periodic cell list with cells no smaller than the largest cutoff: 3x3 neighbour cells
    in 2D, 27 in 3D, visited in raster order, cell index ``(cx * ncy + cy) * ncz + cz``
    (``ncz = 1`` in 2D: the (x, y) order it always had). Boxes with fewer than three cells
    along an axis fall back to all pairs (the stencil would repeat a cell).
    """
    n = pos.shape[0]
    three = len(box) == 3
    rc = 2.0 * radii.max() + skin
    ncx = int(box[0] / rc)
    ncy = int(box[1] / rc)
    ncz = int(box[2] / rc) if three else 1
    count = 0
    if ncx < 3 or ncy < 3 or (three and ncz < 3):
        for i in range(n):
            for j in range(i + 1, n):
                count = _try_pair(pos, radii, box, skin, i, j, count, out_i, out_j, out_o,
                                  fill)
        return count
    head = -np.ones(ncx * ncy * ncz, np.int64)
    nxt = -np.ones(n, np.int64)
    cell_x = np.empty(n, np.int64)
    cell_y = np.empty(n, np.int64)
    cell_z = np.zeros(n, np.int64)
    for i in range(n):
        cx = min(int(pos[i, 0] / box[0] * ncx), ncx - 1)
        cy = min(int(pos[i, 1] / box[1] * ncy), ncy - 1)
        cz = min(int(pos[i, 2] / box[2] * ncz), ncz - 1) if three else 0
        cell_x[i] = cx
        cell_y[i] = cy
        cell_z[i] = cz
        c = (cx * ncy + cy) * ncz + cz
        nxt[i] = head[c]
        head[c] = i
    reach_z = 1 if three else 0
    for i in range(n):
        for dx in range(-1, 2):
            cx = (cell_x[i] + dx) % ncx
            for dy in range(-1, 2):
                cy = (cell_y[i] + dy) % ncy
                for dz in range(-reach_z, reach_z + 1):
                    cz = (cell_z[i] + dz) % ncz if three else 0
                    j = head[(cx * ncy + cy) * ncz + cz]
                    while j >= 0:
                        if j > i:
                            count = _try_pair(pos, radii, box, skin, i, j, count, out_i,
                                              out_j, out_o, fill)
                        j = nxt[j]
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


@njit(cache=True)
def _forces(pos, radii, box, k, pi, pj, po, out):
    """Fill ``out`` with -dU/dx; return (energy, sum of contact forces, contacts)."""
    out[:] = 0.0
    return _forces_range(pos, radii, box, k, pi, pj, po, out, 0, pi.shape[0])


@njit(cache=True)
def _forces_range(pos, radii, box, k, pi, pj, po, out, lo, hi):
    """The pair forces of the pairs ``lo <= p < hi``, added into ``out`` (not zeroed);
    returns (energy, sum of contact forces, contacts). :func:`_forces` is the whole list,
    :func:`_forces_parallel` one chunk per thread."""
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


@njit(cache=True, parallel=True)
def _forces_parallel(pos, radii, box, k, pi, pj, po, out, buf):
    """:func:`_forces` in ``T = buf.shape[0]`` chunks, run in parallel over numba's
    threads (T of them in :func:`_fire`); ``buf`` (T, N, d) is scratch.

    Chunk ``c`` takes the pairs ``[m c / T, m (c + 1) / T)`` of the list (m pairs) and
    accumulates into ``buf[c]``; then ``out = buf[0] + buf[1] + ...`` and the energy, force
    sum and contact count are summed over the chunks in the same order. Deterministic for
    a given ``T``; equal to :func:`_forces` up to summation order (bit for bit if T = 1).
    Only the chunk loop runs in parallel (one parallel region per call); the reduction is
    a serial O(T N d) pass.
    """
    t = buf.shape[0]
    if t == 0:  # no chunks: the serial kernel
        return _forces(pos, radii, box, k, pi, pj, po, out)
    d = len(box)
    m = pi.shape[0]
    part_e = np.empty(t, np.float64)
    part_f = np.empty(t, np.float64)
    part_n = np.empty(t, np.int64)
    for c in prange(t):
        lo = (m * c) // t
        hi = (m * (c + 1)) // t
        b = buf[c]
        for i in range(b.shape[0]):
            for a in range(d):
                b[i, a] = 0.0
        e, f, n_c = _forces_range(pos, radii, box, k, pi, pj, po, b, lo, hi)
        part_e[c] = e
        part_f[c] = f
        part_n[c] = n_c
    for i in range(out.shape[0]):
        for a in range(d):
            acc = buf[0, i, a]
            for c in range(1, t):
                acc += buf[c, i, a]
            out[i, a] = acc
    energy = part_e[0]
    fsum = part_f[0]
    nc = part_n[0]
    for c in range(1, t):
        energy += part_e[c]
        fsum += part_f[c]
        nc += part_n[c]
    return energy, fsum, nc


@njit(cache=True)
def _dot_row(x, y, i, d):
    """``x[i] . y[i]`` over ``d`` axes, summed from 0.0 (the rounding of ``ax bx + ay by``)."""
    s = 0.0
    for a in range(d):
        s += x[i, a] * y[i, a]
    return s


@njit(cache=True)
def _max_norm(x, box):
    d = len(box)
    m = 0.0
    for i in range(x.shape[0]):
        v = _dot_row(x, x, i, d)
        if v > m:
            m = v
    return math.sqrt(m)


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
def _pinned_residual(frc, mobile, box, energy, fsum, nc):
    """Zero the immobile grains' forces; returns (energy, residual, mean force)."""
    for i in range(frc.shape[0]):
        if not mobile[i]:
            for a in range(len(box)):
                frc[i, a] = 0.0
    if nc == 0:
        return energy, 0.0, 0.0
    mean_f = fsum / nc
    return energy, _max_norm(frc, box) / mean_f, mean_f


@njit(cache=True)
def _eval(pos, radii, box, k, pi, pj, po, frc, mobile):
    """Forces with the immobile grains' zeroed; returns (energy, residual, mean force)."""
    energy, fsum, nc = _forces(pos, radii, box, k, pi, pj, po, frc)
    return _pinned_residual(frc, mobile, box, energy, fsum, nc)


@njit(cache=True)
def _eval_parallel(pos, radii, box, k, pi, pj, po, frc, mobile, buf):
    """:func:`_eval` with :func:`_forces_parallel` (``buf``: its (T, N, d) scratch)."""
    energy, fsum, nc = _forces_parallel(pos, radii, box, k, pi, pj, po, frc, buf)
    return _pinned_residual(frc, mobile, box, energy, fsum, nc)


@njit(cache=True)
def _eval_with(pos, radii, box, k, pi, pj, po, frc, mobile, buf):
    """:func:`_eval` if ``buf`` has no chunks (the serial reference), else
    :func:`_eval_parallel` over ``buf.shape[0]`` chunks."""
    if buf.shape[0] == 0:
        return _eval(pos, radii, box, k, pi, pj, po, frc, mobile)
    return _eval_parallel(pos, radii, box, k, pi, pj, po, frc, mobile, buf)


@njit(cache=True)
def _fire(pos, radii, box, k, mobile, tol, max_steps, dt_max, alpha0, n_delay, skin,
          patience, energy_floor, floor_abs, best, chunks=0):
    """FIRE 2.0 from rest; ``pos`` is the state, ``best`` receives the lowest-residual one.

    Only grains with ``mobile`` set move. ``chunks = 0`` evaluates the forces with the
    serial :func:`_forces`, ``chunks = T >= 1`` with :func:`_forces_parallel` over T chunks
    (the vector updates stay serial either way). Returns (status, steps, best residual).
    """
    f_inc, f_dec, f_alpha = 1.1, 0.5, 0.99
    dt_min = 0.02 * dt_max
    n = pos.shape[0]
    d = len(box)
    vel = np.zeros_like(pos)
    frc = np.zeros_like(pos)
    disp = np.zeros_like(pos)
    buf = np.empty((max(chunks, 0), n, d), np.float64)  # no chunks: the serial kernel
    _wrap_inplace(pos, box)
    pi, pj, po = _neighbor_list(pos, radii, box, skin)
    energy, res, mean_f = _eval_with(pos, radii, box, k, pi, pj, po, frc, mobile, buf)
    best[:, :] = pos
    if mean_f == 0.0 or energy <= energy_floor * n:
        return _ZERO_ENERGY, 0, 0.0
    best_res = res
    if res <= tol:
        return _CONVERGED, 0, best_res
    dt = min(0.1, dt_max)
    alpha = alpha0
    n_pos = 0
    # Stagnation clock: reset when the residual halves or the energy drops by a relative
    # 1e-10 (a slow rearrangement or unjamming still lowers U; a state at the round-off
    # floor does neither). Within 3x of the floor estimate the clock runs 40x faster.
    mark_res, mark_energy, mark_step = res, energy, 0
    half_skin2 = 0.25 * skin * skin
    for step in range(1, max_steps + 1):
        power = 0.0
        for i in range(n):
            power += _dot_row(frc, vel, i, d)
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
                    pos[i, a] -= 0.5 * dt * vel[i, a]
                    disp[i, a] -= 0.5 * dt * vel[i, a]
                    vel[i, a] = 0.0
        vnorm2 = 0.0
        fnorm2 = 0.0
        for i in range(n):
            for a in range(d):
                vel[i, a] += dt * frc[i, a]  # semi-implicit Euler, m = 1
                vnorm2 += vel[i, a] * vel[i, a]
                fnorm2 += frc[i, a] * frc[i, a]
        mix = alpha * math.sqrt(vnorm2 / fnorm2) if fnorm2 > 0.0 else 0.0
        maxd2 = 0.0
        for i in range(n):
            for a in range(d):
                vel[i, a] = (1.0 - alpha) * vel[i, a] + mix * frc[i, a]
                pos[i, a] += dt * vel[i, a]
                disp[i, a] += dt * vel[i, a]
            d2 = _dot_row(disp, disp, i, d)
            if d2 > maxd2:
                maxd2 = d2
        if maxd2 > half_skin2:  # someone moved half a skin: new pairs may be in range
            _wrap_inplace(pos, box)  # between rebuilds the list's image offsets stay valid
            pi, pj, po = _neighbor_list(pos, radii, box, skin)
            disp[:, :] = 0.0
        energy, res, mean_f = _eval_with(pos, radii, box, k, pi, pj, po, frc, mobile, buf)
        if mean_f == 0.0 or energy <= energy_floor * n:
            best[:, :] = pos
            return _ZERO_ENERGY, step, 0.0
        if res < best_res:
            best_res = res
            best[:, :] = pos
            if res <= tol:
                return _CONVERGED, step, best_res
        if res < 0.5 * mark_res or energy < (1.0 - 1e-10) * mark_energy:
            mark_res, mark_energy, mark_step = min(res, mark_res), energy, step
        else:
            near_floor = best_res * mean_f <= 3.0 * floor_abs
            if step - mark_step > (patience // 40 if near_floor else patience):
                return _STAGNATED, step, best_res
    return _MAX_STEPS, max_steps, best_res
