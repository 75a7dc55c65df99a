"""What the one FIRE of :mod:`rigidpts.generate.fire` needs for ellipses, beyond the kernel.

Ellipse packings are minimised by :func:`rigidpts.generate.minimize` like disks and
spheres: the same FIRE 2.0 loop over the generalised coordinates ``q = (x, y, theta)`` per
grain, with the Perram-Wertheim pair kernel (:mod:`rigidpts.grains._ellipse_kernels`, pair
energy ``(k/2)(1 - sqrt(F_ij))^2``), unit masses for the positions and the moment of
inertia ``I = (a^2 + b^2)/4`` of a uniform ellipse for the angle, and the residual of
:attr:`rigidpts.network.ContactNetwork.residual` (torque over the semi-major axis, so that
all three rows are forces). This module holds the two ellipse pieces of that minimiser:

- :func:`ellipse_energy_forces_torques`, the energy, forces and torques of a packing;
- :func:`newton_matrix`, the Hessian of the Newton polish. Built by central finite
  differences of the generalised forces (step ``1e-6``, or 1/20 of the smallest overlap if
  that is smaller, so that no contact opens; the representable step is used) over the
  contact network: a greedy colouring of its distance-2 graph groups grains that share no
  contact and no common neighbour, so perturbing one coordinate of a whole colour class at
  once gives one column per grain, and ``3 x 2 x n_colours`` force evaluations (about 100
  for a 2D packing) give the whole matrix.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from rigidpts.generate._fire_kernels import box_tuple, generalised_forces, safe_skin
from rigidpts.grains import Ellipses
from rigidpts.grains._ellipse_kernels import fire_forces
from rigidpts.network import ContactNetwork
from rigidpts.packing.model import Packing, require_grains

__all__ = ["ellipse_energy_forces_torques", "newton_matrix"]

_FD_STEP = 1e-6


def coordinates(packing: Packing) -> NDArray[np.float64]:
    """The generalised coordinates ``(x, y, theta)`` of every grain, (N, 3), C order."""
    return np.ascontiguousarray(np.column_stack([packing.positions, packing.angles]))


def axes(packing: Packing) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The kernel's per-grain parameters: contiguous semi-major and semi-minor axes."""
    ax = packing.semi_axes
    return np.ascontiguousarray(ax[:, 0]), np.ascontiguousarray(ax[:, 1])


def ellipse_energy_forces_torques(packing: Packing, skin: float = 0.3
                                  ) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """Total energy, forces ``-dU/dx`` (N, 2) and torques ``-dU/dtheta`` (N,), via numba.

    Examples
    --------
    Two aligned ellipses (a = 0.75, b = 0.5) overlapping tip to tip by 0.1:

    >>> p = Packing([[1.0, 2.0], [2.4, 2.0]], [0.5, 0.5], [5.0, 5.0],
    ...             aspect_ratios=[1.5, 1.5], angles=[0.0, 0.0])
    >>> e, f, t = ellipse_energy_forces_torques(p)
    >>> round(e, 6), f.round(6).tolist(), bool(np.abs(t).max() < 1e-15)
    (0.002222, [[-0.044444, 0.0], [0.044444, 0.0]], True)
    """
    require_grains(packing, Ellipses, "the ellipse energy")
    ax = axes(packing)
    energy, gen = generalised_forces(coordinates(packing), ax, ax[0], box_tuple(packing.box),
                                     packing.k, safe_skin(packing, skin), fire_forces)
    return energy, np.ascontiguousarray(gen[:, :2]), np.ascontiguousarray(gen[:, 2])


def _colour_classes(n: int, i: NDArray, j: NDArray, grains: NDArray) -> tuple:
    """Greedy colouring of the distance-2 contact graph of ``grains``; also returns the
    closed neighbourhoods (CSR of ``A + I``)."""
    adj = sp.coo_matrix((np.ones(2 * len(i)), (np.r_[i, j], np.r_[j, i])), shape=(n, n))
    closed = (adj + sp.identity(n)).tocsr()
    closed.data[:] = 1.0
    two = (closed @ closed).tocsr()
    colour = -np.ones(n, np.int64)
    for g in grains:
        nb = two.indices[two.indptr[g]:two.indptr[g + 1]]
        used = set(colour[nb].tolist())
        c = 0
        while c in used:
            c += 1
        colour[g] = c
    return colour, closed


def newton_matrix(packing: Packing, net: ContactNetwork, free: NDArray[np.bool_]
                  ) -> sp.csc_matrix:
    """Hessian ``H = -dG/dq`` of the network's generalised forces ``G = (F, tau)`` over the
    coordinates ``free`` (N, 3), numbered in row-major order, by coloured central
    differences of the pair kernel over the network contacts."""
    dof = -np.ones(free.shape, np.int64)
    dof[free] = np.arange(int(free.sum()))
    ax = axes(packing)
    box = box_tuple(packing.box)
    q0 = coordinates(packing)
    grains = np.flatnonzero(~net.rattler)
    colour, closed = _colour_classes(packing.n, net.i, net.j, grains)
    pi, pj = net.i, net.j
    po = np.ascontiguousarray(net.shift * packing.box)
    out = np.zeros_like(q0)
    lam = np.empty(len(pi))
    none = np.empty((0, *q0.shape))
    # Keep every contact closed while perturbed: a step well below the smallest overlap.
    gap = float(np.min(1.0 - np.sqrt(net.ellipse_geometry.F))) * 2.0 * float(ax[1].min())
    h = float(np.clip(0.05 * gap, 1e-13, _FD_STEP))

    def gen_force(q: NDArray) -> NDArray:
        lam[:] = -1.0
        fire_forces(q, ax, box, packing.k, pi, pj, po, out, lam, none)
        return out.copy()

    rows, cols, vals = [], [], []
    for c in range(int(colour.max()) + 1):
        members = np.flatnonzero(colour == c)
        for t in range(3):
            s = members[dof[members, t] >= 0]
            if len(s) == 0:
                continue
            res, moved = [], []
            for sign in (1.0, -1.0):
                q = q0.copy()
                q[s, t] += sign * h
                moved.append(q[s, t] - q0[s, t])
                res.append(gen_force(q))
            width = np.zeros(packing.n)
            width[s] = moved[0] - moved[1]  # the representable step actually taken
            diff = res[0] - res[1]
            sub = closed[s]
            src = np.repeat(s, np.diff(sub.indptr))  # the perturbed grain of each row
            tgt = sub.indices
            for t2 in range(3):
                r = dof[tgt, t2]
                ok = r >= 0
                rows.append(r[ok])
                cols.append(dof[src[ok], t])
                vals.append(-diff[tgt[ok], t2] / width[src[ok]])
    m = int(dof.max()) + 1
    return sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(m, m)).tocsc()
