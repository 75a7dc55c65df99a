"""numba kernels of :mod:`rigidpts.generate.fire`: Verlet lists, forces, the FIRE 2.0 loop.

Plain-formula counterparts for the tests: :mod:`rigidpts.packing.reference`
(``energy``, ``grain_forces``, ``bruteforce_contacts``). Positions are wrapped into
``[0, L)`` whenever the neighbour list is rebuilt; between rebuilds each listed pair keeps
its image offset, so the separation is ``x_j + offset - x_i`` with no branch, the same
arithmetic as :func:`rigidpts.network.find_contacts`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Status codes of the numba loop.
_CONVERGED, _MAX_STEPS, _STAGNATED, _ZERO_ENERGY = 0, 1, 2, 3


# ---------------------------------------------------------------------------------------
# numba kernels
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def _image_offset(pos, lx, ly, i, j):
    """Offsets (ox, oy) such that ``x_j + o - x_i`` is the minimum image of wrapped x.

    Equivalent to ``shift * L`` with ``shift = -round(dx / L)`` as in
    :func:`rigidpts.network.find_contacts` for every pair closer than L/2.
    """
    rx = pos[j, 0] - pos[i, 0]
    ry = pos[j, 1] - pos[i, 1]
    ox = -lx if rx > 0.5 * lx else (lx if rx < -0.5 * lx else 0.0)
    oy = -ly if ry > 0.5 * ly else (ly if ry < -0.5 * ly else 0.0)
    return ox, oy


@njit(cache=True)
def _try_pair(pos, radii, lx, ly, skin, i, j, count, out_i, out_j, out_o, fill):
    ox, oy = _image_offset(pos, lx, ly, i, j)
    vx = (pos[j, 0] + ox) - pos[i, 0]
    vy = (pos[j, 1] + oy) - pos[i, 1]
    cut = radii[i] + radii[j] + skin
    if vx * vx + vy * vy < cut * cut:
        if fill:
            out_i[count] = i
            out_j[count] = j
            out_o[count, 0] = ox
            out_o[count, 1] = oy
        return count + 1
    return count


@njit(cache=True)
def _scan_pairs(pos, radii, box, skin, out_i, out_j, out_o, fill):
    """Count (and if ``fill``, store) pairs with ``r < R_i + R_j + skin``.

    A periodic cell list with cells no smaller than the largest cutoff; boxes with fewer
    than three cells along an axis fall back to all pairs (the 3x3 stencil would repeat).
    """
    n = pos.shape[0]
    lx, ly = box[0], box[1]
    rc = 2.0 * radii.max() + skin
    ncx = int(lx / rc)
    ncy = int(ly / rc)
    count = 0
    if ncx < 3 or ncy < 3:
        for i in range(n):
            for j in range(i + 1, n):
                count = _try_pair(pos, radii, lx, ly, skin, i, j, count, out_i, out_j, out_o,
                                  fill)
        return count
    head = -np.ones(ncx * ncy, np.int64)
    nxt = -np.ones(n, np.int64)
    cell_x = np.empty(n, np.int64)
    cell_y = np.empty(n, np.int64)
    for i in range(n):
        cx = min(int(pos[i, 0] / lx * ncx), ncx - 1)
        cy = min(int(pos[i, 1] / ly * ncy), ncy - 1)
        cell_x[i] = cx
        cell_y[i] = cy
        c = cx * ncy + cy
        nxt[i] = head[c]
        head[c] = i
    for i in range(n):
        for dx in range(-1, 2):
            cx = (cell_x[i] + dx) % ncx
            for dy in range(-1, 2):
                cy = (cell_y[i] + dy) % ncy
                j = head[cx * ncy + cy]
                while j >= 0:
                    if j > i:
                        count = _try_pair(pos, radii, lx, ly, skin, i, j, count, out_i, out_j,
                                          out_o, fill)
                    j = nxt[j]
    return count


@njit(cache=True)
def _neighbor_list(pos, radii, box, skin):
    """Verlet list of wrapped ``pos``: pair indices and image offsets, fixed until rebuilt."""
    dummy_i = np.empty(0, np.int64)
    dummy_o = np.empty((0, 2), np.float64)
    m = _scan_pairs(pos, radii, box, skin, dummy_i, dummy_i, dummy_o, False)
    pi = np.empty(m, np.int64)
    pj = np.empty(m, np.int64)
    po = np.empty((m, 2), np.float64)
    _scan_pairs(pos, radii, box, skin, pi, pj, po, True)
    return pi, pj, po


@njit(cache=True)
def _forces(pos, radii, k, pi, pj, po, out):
    """Fill ``out`` with -dU/dx; return (energy, sum of contact forces, contacts)."""
    out[:] = 0.0
    energy = 0.0
    fsum = 0.0
    nc = 0
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        vx = (pos[j, 0] + po[p, 0]) - pos[i, 0]
        vy = (pos[j, 1] + po[p, 1]) - pos[i, 1]
        s = radii[i] + radii[j]
        r2 = vx * vx + vy * vy
        if r2 >= s * s:
            continue
        r = math.sqrt(r2)
        d = 1.0 - r / s
        f = (k / s) * d
        energy += 0.5 * k * d * d
        fsum += f
        nc += 1
        w = f / r  # same rounding as reference.grain_forces: (f / r) * vec
        px = w * vx
        py = w * vy
        out[j, 0] += px
        out[j, 1] += py
        out[i, 0] -= px
        out[i, 1] -= py
    return energy, fsum, nc


@njit(cache=True)
def _max_norm(a):
    m = 0.0
    for i in range(a.shape[0]):
        v = a[i, 0] * a[i, 0] + a[i, 1] * a[i, 1]
        if v > m:
            m = v
    return math.sqrt(m)


@njit(cache=True)
def _wrap_inplace(pos, box):
    """Keep coordinates in [0, L) the way :func:`~rigidpts.packing.model.wrap_positions` does."""
    for i in range(pos.shape[0]):
        for a in range(2):
            x = pos[i, a]
            if x >= box[a] or x < 0.0:
                x = x % box[a]
                if x >= box[a]:
                    x = 0.0
                pos[i, a] = x


@njit(cache=True)
def _eval(pos, radii, k, pi, pj, po, frc, mobile):
    """Forces with the immobile grains' zeroed; returns (energy, residual, mean force)."""
    energy, fsum, nc = _forces(pos, radii, k, pi, pj, po, frc)
    for i in range(pos.shape[0]):
        if not mobile[i]:
            frc[i, 0] = 0.0
            frc[i, 1] = 0.0
    if nc == 0:
        return energy, 0.0, 0.0
    mean_f = fsum / nc
    return energy, _max_norm(frc) / mean_f, mean_f


@njit(cache=True)
def _fire(pos, radii, box, k, mobile, tol, max_steps, dt_max, alpha0, n_delay, skin,
          patience, energy_floor, floor_abs, best):
    """FIRE 2.0 from rest; ``pos`` is the state, ``best`` receives the lowest-residual one.

    Only grains with ``mobile`` set move. Returns (status, steps, best residual).
    """
    f_inc, f_dec, f_alpha = 1.1, 0.5, 0.99
    dt_min = 0.02 * dt_max
    n = pos.shape[0]
    vel = np.zeros_like(pos)
    frc = np.zeros_like(pos)
    disp = np.zeros_like(pos)
    _wrap_inplace(pos, box)
    pi, pj, po = _neighbor_list(pos, radii, box, skin)
    energy, res, mean_f = _eval(pos, radii, k, pi, pj, po, frc, mobile)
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
            power += frc[i, 0] * vel[i, 0] + frc[i, 1] * vel[i, 1]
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
                for a in range(2):
                    pos[i, a] -= 0.5 * dt * vel[i, a]
                    disp[i, a] -= 0.5 * dt * vel[i, a]
                    vel[i, a] = 0.0
        vnorm2 = 0.0
        fnorm2 = 0.0
        for i in range(n):
            for a in range(2):
                vel[i, a] += dt * frc[i, a]  # semi-implicit Euler, m = 1
                vnorm2 += vel[i, a] * vel[i, a]
                fnorm2 += frc[i, a] * frc[i, a]
        mix = alpha * math.sqrt(vnorm2 / fnorm2) if fnorm2 > 0.0 else 0.0
        maxd2 = 0.0
        for i in range(n):
            for a in range(2):
                vel[i, a] = (1.0 - alpha) * vel[i, a] + mix * frc[i, a]
                pos[i, a] += dt * vel[i, a]
                disp[i, a] += dt * vel[i, a]
            d2 = disp[i, 0] * disp[i, 0] + disp[i, 1] * disp[i, 1]
            if d2 > maxd2:
                maxd2 = d2
        if maxd2 > half_skin2:  # someone moved half a skin: new pairs may be in range
            _wrap_inplace(pos, box)  # between rebuilds the list's image offsets stay valid
            pi, pj, po = _neighbor_list(pos, radii, box, skin)
            disp[:, :] = 0.0
        energy, res, mean_f = _eval(pos, radii, k, pi, pj, po, frc, mobile)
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
