"""Exact three-dimensional cases: a four-contact grain, the fcc crystal and its wheel motifs.

The 3D companions of the disk cases of :mod:`rigidpts.data.disks`
(:func:`~rigidpts.data.triangular_crystal`, :func:`~rigidpts.data.hexagonal_patch`,
:func:`~rigidpts.data.glued_wheel` and :func:`~rigidpts.data.k4_packing`), re-exported, as
those are, by :mod:`rigidpts.data`. Every coordinate
below is a short dyadic fraction, exact in float64, so the exact rank sees the special
positions (coplanar contacts, straight lattice lines, the jitterbug flex) exactly.

- :func:`tetrahedral_cage`: five mutually touching spheres (the complete graph K5): a
  grain with exactly four contacts, three of them to a triangle ``T1 T2 T3``, and a cube
  that holds only the triangle, so that the two grains outside it each have three unknown
  contacts. With the grain in general position local determination fixes every force; with
  it in the plane of the triangle its three unknowns are coplanar and are not fixed locally.
- :func:`fcc_crystal`: equal spheres on a compressed face-centred cubic lattice filling a
  periodic cube (12 contacts per grain, exact force balance by symmetry).
- :func:`cubic_crystal`: a compressed simple cubic crystal (6 contacts per grain). Its
  contacts form closed straight lines around the torus, one free force each, so the force
  polytope of the whole system is a product of three simplices (exact uniform moments).
- :func:`fcc_motif`: finite pieces of that lattice (tetrahedron, octahedron, cuboctahedron,
  the *complete wheel* = a grain with its 12 neighbours and the 24 bonds among them), with
  an optional generic jitter. :data:`MOTIF_STRESSES` lists their self-stress counts.

The 3D wheel analogue. In the triangular lattice a complete wheel (a grain, its 6 spokes and
6 rim bonds: 12 bars on 7 joints, ``2 * 7 - 3 = 11``) has one self-stress, and it is a
*generic* one. In fcc the complete wheel has 36 bars on 13 joints, ``3 * 13 - 6 = 33``:
generically 3 self-stresses and rigid. At the exact fcc positions its rank is 32: one
infinitesimal flex (the cuboctahedron's "jitterbug" twist of its eight triangles, whose
centre distance is stationary at the cuboctahedron) and therefore 4 self-stresses. The one
extra is a special-position stress: ``dn_special = 1``. The tetrahedron, the octahedron
(convex and triangulated, rigid by Dehn's theorem) and the bare cuboctahedron shell have
none at either position.

Examples
--------
>>> net = ContactNetwork.from_packing(fcc_motif("wheel"))
>>> net.packing.n, net.n_contacts, sorted(set(net.degree.tolist()))
(13, 36, [5, 12])
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rigidpts.data._common import check_count
from rigidpts.errors import ParameterError
from rigidpts.network import ContactNetwork
from rigidpts.packing.model import Packing

__all__ = [
    "FCC_CELL",
    "FCC_NEIGHBOURS",
    "MOTIF_STRESSES",
    "CAGE_POSITIONS",
    "tetrahedral_cage",
    "fcc_crystal",
    "cubic_crystal",
    "fcc_sites",
    "fcc_motif",
    "motif_bars",
]

FCC_CELL = 1.375
"""Cubic cell side ``a = 11/8`` of the example fcc crystals (sphere diameter 1): nearest
neighbours are ``a / sqrt 2 = 0.9723`` apart (overlap ``0.028``), next-nearest ones ``a``
(no contact). Every site is a multiple of ``a / 2 = 11/16``, exact in float64."""

FCC_NEIGHBOURS: tuple[tuple[int, int, int], ...] = tuple(
    v for v in itertools.product((-1, 0, 1), repeat=3) if sum(abs(x) for x in v) == 2)
"""The 12 nearest-neighbour steps of fcc in units of ``a / 2``: the permutations of
``(+-1, +-1, 0)`` (the vertices of a cuboctahedron)."""

_MOTIFS: dict[str, tuple[tuple[int, int, int], ...]] = {
    "tetrahedron": ((0, 0, 0), (1, 1, 0), (1, 0, 1), (0, 1, 1)),
    "octahedron": ((0, 0, 0), (2, 0, 0), (1, 1, 0), (1, -1, 0), (1, 0, 1), (1, 0, -1)),
    "cuboctahedron": FCC_NEIGHBOURS,
    "wheel": ((0, 0, 0), *FCC_NEIGHBOURS),
}

MOTIF_STRESSES: dict[str, dict[str, int]] = {
    "tetrahedron": {"grains": 4, "bonds": 6, "rank": 6, "generic_rank": 6, "stresses": 0,
                    "generic_stresses": 0, "special": 0},
    "octahedron": {"grains": 6, "bonds": 12, "rank": 12, "generic_rank": 12, "stresses": 0,
                   "generic_stresses": 0, "special": 0},
    "cuboctahedron": {"grains": 12, "bonds": 24, "rank": 24, "generic_rank": 24,
                      "stresses": 0, "generic_stresses": 0, "special": 0},
    "wheel": {"grains": 13, "bonds": 36, "rank": 32, "generic_rank": 33, "stresses": 4,
              "generic_stresses": 3, "special": 1},
}
"""Self-stress counts of the fcc motifs as finite bar frameworks (every grain's three rows,
nearest-neighbour bonds as bars): ``stresses = bonds - rank`` at the exact fcc positions,
``generic_stresses`` after a generic perturbation, ``special`` the difference
(``dn_special`` of a cube holding the motif). Measured by an exact integer rank
(``tests/analysis/test_exact_3d.py`` recomputes them independently)."""

CAGE_POSITIONS: dict[str, tuple[float, float, float]] = {
    "centroid": (0.3125, 0.3125, 0.25),
    "coplanar": (-0.5, -0.5, 0.0),
    "lifted": (-0.5, -0.5, 0.25),
}
"""Positions of the grain ``C`` of :func:`tetrahedral_cage` relative to ``T1``:
``centroid`` is the centroid of the tetrahedron ``T1..T4`` (its four contacts positively
span space); ``coplanar`` lies in the plane ``z = 0`` of ``T1 T2 T3`` (outside the
triangle); ``lifted`` is the same point raised by ``1/4`` (general position)."""

_CAGE = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.25, 0.25, 1.0))
_CAGE_OFFSET = 4.0


# -- one grain with four contacts -----------------------------------------------------------


def tetrahedral_cage(position: str | ArrayLike = "centroid"
                     ) -> tuple[ContactNetwork, dict[str, Any]]:
    """Five mutually touching spheres (K5): a grain ``C`` with exactly four contacts, to a
    tetrahedron ``T1..T4`` whose six edges are contacts too.

    ``T1 = (0, 0, 0)``, ``T2 = (1, 0, 0)``, ``T3 = (0, 1, 0)``, ``T4 = (1/4, 1/4, 1)`` and
    ``C`` at ``position`` (a key of :data:`CAGE_POSITIONS` or three numbers), all shifted by
    ``(4, 4, 4)`` in a periodic cube of side 8; radius 0.875 for every sphere, so all ten
    pairs overlap and every grain has four contacts (none is a rattler). The springs are not
    in force balance (no all-compressive self-stress exists on K5): a configuration for
    statements about linear algebra.

    Regions (``info["regions"]``, each ``(size, center)``):

    - ``"centre"``: a cube holding ``C`` alone (for the ``centroid`` position): its four
      contacts are the unknowns, each neighbour has one of them, and everything is fixed
      locally: ``n = 4``, ``m = 5``, ``dn_local = 3 * 5 - 4 = 11``, ``dn = 0``.
    - ``"face"``: a cube holding ``T1, T2, T3`` only: nine unknowns (all but ``C-T4``), and
      ``C`` and ``T4`` are boundary grains with three unknowns each. ``T4``'s three are
      independent. ``C``'s three are independent unless ``C`` lies in the plane of the
      triangle (``coplanar``): then ``C`` is not consumed, nor are ``T1..T3`` (their three
      remaining unknowns are coplanar too), and the six forces among ``C, T1, T2, T3`` keep
      the one self-stress of a planar K4 (``dn = 1``, ``dn_special = 1``).
    - ``"all"``: a cube holding all five grains (ten unknowns; K5 has one generic
      self-stress in 3D).

    Parameters
    ----------
    position : str or (float, float, float)
        Where ``C`` sits relative to ``T1``.

    Returns
    -------
    network : ContactNetwork
    info : dict
        ``index`` (name -> grain: ``"T1"``..``"T4"``, ``"C"``), ``regions``.

    Examples
    --------
    >>> net, info = tetrahedral_cage()
    >>> net.n_contacts, net.degree.tolist(), info["index"]["C"]
    (10, [4, 4, 4, 4, 4], 4)
    >>> from rigidpts.analysis import RegionAnalysis
    >>> a = RegionAnalysis(net, *info["regions"]["face"])
    >>> a.nullity, a.terms["local"], a.local.round.tolist()
    (0, 6, [2, 2, 1, 1, 3, 1, 1, 1, 1])
    """
    if isinstance(position, str):
        if position not in CAGE_POSITIONS:
            raise ParameterError(f"position must be one of {sorted(CAGE_POSITIONS)} or three"
                                 f" numbers, got {position!r}")
        c = CAGE_POSITIONS[position]
    else:
        c = tuple(float(x) for x in np.asarray(position, dtype=float).ravel())
        if len(c) != 3:
            raise ParameterError(f"position must have three coordinates, got {position!r}")
    pos = np.array([*_CAGE, c]) + _CAGE_OFFSET
    net = ContactNetwork.from_packing(Packing(pos, np.full(5, 0.875), [8.0, 8.0, 8.0],
                                              metadata={"lattice": "tetrahedral cage"}))
    o = _CAGE_OFFSET
    info = {
        "index": {"T1": 0, "T2": 1, "T3": 2, "T4": 3, "C": 4},
        "regions": {
            "centre": (0.5, tuple(float(x) for x in pos[4])),
            "face": (1.25, (o + 0.5, o + 0.5, o - 0.5)),
            "all": (3.5, (o + 0.25, o + 0.25, o + 0.5)),
        },
    }
    return net, info


# -- the fcc crystal --------------------------------------------------------------------------


def fcc_crystal(k: int = 3, *, cell: float = FCC_CELL, radius: float = 0.5,
                origin: ArrayLike = (0.125, 0.125, 0.125)) -> Packing:
    """Equal spheres on a compressed face-centred cubic lattice filling a periodic cube:
    ``k^3`` cubic cells of side ``a``, four grains each (``N = 4 k^3``).

    Cell ``(x, y, z)`` holds grains at ``a (x, y, z) + a/2 * s + origin`` for the four
    basis steps ``s = (0,0,0), (0,1,1), (1,0,1), (1,1,0)``, in that order (grain index
    ``4 (x k^2 + y k + z) + basis``); the box is ``k a`` along every axis. With the defaults
    (``a = 11/8``, origin ``1/8``) every coordinate and separation is exact in float64: the
    contact vectors are exactly the 12 permutations of ``(+-a/2, +-a/2, 0)``. Every grain
    touches its 12 nearest neighbours and nothing else: ``6 N`` contacts, no rattlers, exact
    force balance by symmetry.

    Parameters
    ----------
    k : int
        Cells per side (>= 2).
    cell : float
        Cubic cell side ``a``, with ``a / sqrt 2 < 2 radius < a`` (nearest neighbours
        overlap, next-nearest do not).
    radius : float
        Radius of every sphere.
    origin : (float, float, float)
        Position of grain 0.

    Returns
    -------
    Packing
        ``metadata``: ``lattice="fcc"``, ``cell`` and ``k``.

    Examples
    --------
    >>> net = ContactNetwork.from_packing(fcc_crystal(2))
    >>> net.packing.n, net.n_contacts, sorted(set(net.degree.tolist())), net.residual < 1e-14
    (32, 192, [12], True)
    >>> sorted({tuple(v) for v in np.abs(net.vector).tolist()})   # exact lattice vectors
    [(0.0, 0.6875, 0.6875), (0.6875, 0.0, 0.6875), (0.6875, 0.6875, 0.0)]
    """
    k = check_count("k", k, 2)
    a = float(cell)
    if not a / np.sqrt(2) < 2 * radius < a:
        raise ParameterError(f"cell {a!r} must satisfy a / sqrt 2 < 2 radius < a for"
                             " nearest-neighbour contacts only")
    o = np.asarray(origin, dtype=float).ravel()[:3]
    basis = np.array([(0, 0, 0), (0, 1, 1), (1, 0, 1), (1, 1, 0)]) * (a / 2)
    cells = np.array(list(itertools.product(range(k), repeat=3)), dtype=float) * a
    pos = (cells[:, None, :] + basis[None, :, :]).reshape(-1, 3) + o
    return Packing(pos, np.full(len(pos), float(radius)), [k * a] * 3,
                   metadata={"lattice": "fcc", "cell": a, "k": k})


def cubic_crystal(k: int = 3, *, spacing: float = 0.96875, radius: float = 0.5,
                  origin: ArrayLike = (0.125, 0.125, 0.125)) -> Packing:
    """Equal spheres on a compressed simple cubic lattice filling a periodic cube: ``k^3``
    grains at ``spacing * (x, y, z) + origin`` (index ``x k^2 + y k + z``), box ``k a``.

    Every grain touches its 6 axis neighbours (``a < 2 radius < a sqrt 2``): ``3 N``
    contacts, exact force balance by symmetry. The contacts form ``3 k^2`` closed straight
    lines of ``k`` contacts, and a grain's force balance along a line only says that the
    line's forces are equal, so the whole system's force-row rank is ``3 k^2 (k - 1)``; the
    stress rows ``xx, yy, zz`` add three (the others are zero), so ``dn = 3 k^2 - 3``. The
    solutions are one force per line, the lines along each axis summing to ``k^2 f0``: the
    force polytope is a product of three ``(k^2 - 1)``-simplices, and under the flat measure
    each line force is ``k^2 f0`` times a Dirichlet(1, ..., 1) coordinate (mean ``f0``,
    variance ``f0^2 (k^2 - 1) / (k^2 + 1)``). It is not a jammed packing (shear is floppy);
    it is an exact case for the sampler.

    Parameters
    ----------
    k : int
        Grains per side (>= 3: with 2 the two neighbours along an axis are one grain).
    spacing : float
        Lattice spacing ``a``.
    radius : float
        Radius of every sphere.
    origin : (float, float, float)
        Position of grain 0.

    Returns
    -------
    Packing

    Examples
    --------
    >>> net = ContactNetwork.from_packing(cubic_crystal(3))
    >>> net.packing.n, net.n_contacts, sorted(set(net.degree.tolist())), net.residual < 1e-14
    (27, 81, [6], True)
    >>> from rigidpts.nullity import sweep_nullity
    >>> int(sweep_nullity(net, [net.packing.box.max()]).nullities[0])    # 3 k^2 - 3
    24
    """
    k = check_count("k", k, 3)
    a = float(spacing)
    if not a < 2 * radius < a * np.sqrt(2):
        raise ParameterError(f"spacing {a!r} must satisfy a < 2 radius < a sqrt 2 for"
                             " axis contacts only")
    o = np.asarray(origin, dtype=float).ravel()[:3]
    pos = np.array(list(itertools.product(range(k), repeat=3)), dtype=float) * a + o
    return Packing(pos, np.full(len(pos), float(radius)), [k * a] * 3,
                   metadata={"lattice": "simple cubic", "spacing": a, "k": k})


def fcc_sites(name: str) -> list[tuple[int, int, int]]:
    """The lattice sites of a motif, in units of ``a / 2`` (integer points with an even
    coordinate sum): ``"tetrahedron"``, ``"octahedron"``, ``"cuboctahedron"`` or ``"wheel"``
    (the cuboctahedron and its centre, listed first).

    Examples
    --------
    >>> len(fcc_sites("wheel")), fcc_sites("wheel")[0]
    (13, (0, 0, 0))
    """
    if name not in _MOTIFS:
        raise ParameterError(f"motif must be one of {sorted(_MOTIFS)}, got {name!r}")
    return list(_MOTIFS[name])


def motif_bars(sites: list[tuple[int, int, int]]) -> list[tuple[int, int]]:
    """Nearest-neighbour pairs ``(i, j)``, ``i < j``, among lattice sites (units ``a/2``).

    Examples
    --------
    >>> len(motif_bars(fcc_sites("wheel"))), len(motif_bars(fcc_sites("octahedron")))
    (36, 12)
    """
    index = {tuple(s): n for n, s in enumerate(sites)}
    out = []
    for n, s in enumerate(sites):
        for v in FCC_NEIGHBOURS:
            m = index.get((s[0] + v[0], s[1] + v[1], s[2] + v[2]))
            if m is not None and m > n:
                out.append((n, m))
    return sorted(out)


def fcc_motif(name: str = "wheel", *, jitter: float = 0.0, seed: int = 0,
              cell: float = FCC_CELL, radius: float = 0.5) -> Packing:
    """A finite fcc motif (:func:`fcc_sites`) alone in a periodic cube of side 8.

    Site ``s`` sits at ``4 + s a / 2`` on every axis, plus, for ``jitter > 0``, a uniform
    displacement in ``[-jitter, jitter]^3`` from ``numpy.random.default_rng(seed)`` (generic
    positions; any float64 is still an exact dyadic rational). The contacts are exactly the
    nearest-neighbour bonds of :func:`motif_bars` as long as ``jitter`` stays below
    ``(2 radius - a / sqrt 2) / (2 sqrt 3)`` (``0.008`` with the defaults). The motif's
    self-stress counts are :data:`MOTIF_STRESSES`; the springs are not in force balance.

    Parameters
    ----------
    name : str
        ``"tetrahedron"``, ``"octahedron"``, ``"cuboctahedron"`` or ``"wheel"``.
    jitter : float
        Half-width of the random displacement per axis (0: exact fcc positions).
    seed : int
        Seed of the displacement.
    cell, radius : float
        As in :func:`fcc_crystal`.

    Returns
    -------
    Packing

    Examples
    --------
    >>> from rigidpts.analysis import RegionAnalysis
    >>> net = ContactNetwork.from_packing(fcc_motif("wheel"))
    >>> a = RegionAnalysis(net, 4.0, (4.0, 4.0, 4.0))
    >>> a.nullity, a.nominal_nullity, a.terms
    (4, -3, {'local': 0, 'isostatic': 0, 'clusters': 6, 'glue': 0, 'special': 1})
    >>> net = ContactNetwork.from_packing(fcc_motif("wheel", jitter=0.005))
    >>> a = RegionAnalysis(net, 4.0, (4.0, 4.0, 4.0))
    >>> a.nullity, a.terms["special"], a.identity_residual
    (3, 0, 0)
    """
    sites = np.array(fcc_sites(name), dtype=float)
    a = float(cell)
    limit = (2 * radius - a / np.sqrt(2)) / (2 * np.sqrt(3))
    if not 0 <= jitter < limit:
        raise ParameterError(f"jitter must lie in [0, {limit:.4g}) to keep the contacts,"
                             f" got {jitter!r}")
    pos = 4.0 + sites * (a / 2)
    if jitter > 0:
        pos = pos + np.random.default_rng(seed).uniform(-jitter, jitter, pos.shape)
    return Packing(pos, np.full(len(pos), float(radius)), [8.0, 8.0, 8.0],
                   metadata={"lattice": f"fcc {name}", "jitter": float(jitter)})

