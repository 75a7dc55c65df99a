"""Ellipse cases of :mod:`rigidpts.data` (no minimisation needed), re-exported by
:mod:`rigidpts.data`.

- :func:`overlapping_ellipse_packing`: random overlapping bidisperse ellipses, a contact
  network with many contacts per grain (not in equilibrium: for geometry and linear algebra).
- :func:`as_ellipses`: a disk packing as ellipses of aspect ratio 1 (circles with the torque
  model), for checking that ellipses reproduce disk results.
- :func:`ellipse_crystal`: a rectangular crystal of ellipses touching at the ends of their
  axes, the exact case whose torque rows vanish identically (nullity by hand).
"""

from __future__ import annotations

import numpy as np

from rigidpts.errors import renamed
from rigidpts.grains import CentralForces
from rigidpts.packing.model import Packing

__all__ = ["overlapping_ellipse_packing", "as_ellipses", "ellipse_crystal"]


def overlapping_ellipse_packing(n: int, side: float, seed: int,
                                grain_aspect: float | None = None,
                                large_fraction: float = 1 / 3, *,
                                aspect: float | None = None) -> Packing:
    """``n`` ellipses (semi-minor axes 0.5 and 0.7, the last ``round(n large_fraction)``
    large; semi-major ``grain_aspect`` times that; uniformly random angles) at uniformly
    random positions in a periodic square of side ``side``.

    Parameters
    ----------
    n : int
        Number of ellipses.
    side : float
        Side of the periodic square.
    seed : int
        Seed of ``numpy.random.default_rng``.
    grain_aspect : float, optional
        Semi-major over semi-minor axis (default None: 1.5).
    large_fraction : float
        Fraction of large ellipses.
    aspect : float, optional
        Alias of ``grain_aspect`` (its earlier name).

    Returns
    -------
    Packing
        Overlapping ellipses, not in equilibrium.

    Examples
    --------
    >>> p = overlapping_ellipse_packing(40, 6.0, seed=1)
    >>> p.shape, p.n, float(p.aspect_ratios[0])
    ('ellipse', 40, 1.5)
    """
    grain_aspect = renamed("grain_aspect", grain_aspect, "aspect", aspect)
    grain_aspect = 1.5 if grain_aspect is None else grain_aspect
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, side, (n, 2))
    radii = np.full(n, 0.5)
    radii[n - round(n * large_fraction):] = 0.7
    return Packing(pos, radii, [side, side], aspect_ratios=np.full(n, float(grain_aspect)),
                   angles=rng.uniform(0, np.pi, n))


def as_ellipses(packing: Packing) -> Packing:
    """The disk packing as ellipses of aspect ratio exactly 1 (angles 0): the same contacts,
    forces and normals bit for bit, and a third, identically zero, row per grain.

    Examples
    --------
    >>> d = Packing([[0.5, 0.5], [1.4, 0.5]], [0.5, 0.5], [3.0, 3.0])
    >>> e = as_ellipses(d)
    >>> e.shape, e.rows_per_grain, e.phi == d.phi
    ('ellipse', 3, True)
    """
    if packing.grains != CentralForces(2):
        raise ValueError(f"as_ellipses needs a disk packing, got {packing.shape} grains")
    return Packing(packing.positions, packing.radii, packing.box, packing.k,
                   dict(packing.metadata), np.ones(packing.n), np.zeros(packing.n))


def ellipse_crystal(nx: int = 4, ny: int = 6, grain_aspect: float | None = None, *,
                    aspect: float | None = None) -> Packing:
    """Equal ellipses (semi-axes ``grain_aspect / 2`` and ``1/2``, all along x) on a rectangular
    lattice filling a periodic box, each pressed on the four ends of its axes by its lattice
    neighbours (centre distances 15/16 of touching, exact in binary).

    Every contact normal passes through both centres, so every torque row of ``A`` is
    identically (exactly) zero, and the force rows are those of a square net: each of the
    ``ny`` rows and ``nx`` columns of contacts is a ring carrying one uniform force. With the
    stress rows (xx and yy independent, xy empty) the whole system has rank
    ``2N - nx - ny + 2``, so ``dn = nx + ny - 2`` against ``dn_nom = 2N - 3N - 3``.

    Parameters
    ----------
    nx, ny : int
        Ellipses along x and along y.
    grain_aspect : float, optional
        Semi-major over semi-minor axis (default None: 2).
    aspect : float, optional
        Alias of ``grain_aspect`` (its earlier name).

    Returns
    -------
    Packing
        The crystal, ``nx * ny`` ellipses.

    Examples
    --------
    >>> net = ContactNetwork(ellipse_crystal())
    >>> net.n_contacts, int(net.rattler.sum()), float(abs(net.lever_arms).max())
    (48, 0, 0.0)
    """
    grain_aspect = renamed("grain_aspect", grain_aspect, "aspect", aspect)
    grain_aspect = 2.0 if grain_aspect is None else grain_aspect
    b = 0.5
    sx, sy = grain_aspect * 15 / 16, 15 / 16
    gx, gy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    pos = np.column_stack([gx.ravel() * sx + 0.25, gy.ravel() * sy + 0.25])
    n = len(pos)
    return Packing(pos, np.full(n, b), [nx * sx, ny * sy],
                   aspect_ratios=np.full(n, float(grain_aspect)), angles=np.zeros(n))
