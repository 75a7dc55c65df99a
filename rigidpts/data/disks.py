"""Two-dimensional disk cases of :mod:`rigidpts.data`: random, jammed and crystalline.

Each function builds a packing (or a network) whose construction is written out in its
docstring. All of them are re-exported by :mod:`rigidpts.data`.

- :func:`overlapping_packing`, :func:`overlapping_network`,
  :func:`overlapping_bidisperse_packing`: uniformly random, heavily overlapping disks. Not
  in mechanical equilibrium; dense contact networks for statements about geometry and
  linear algebra (milliseconds).
- :func:`jammed_packing`, :func:`jammed_network`: a real mechanically stable packing from
  :func:`rigidpts.generate.generate_packing`, cached in memory.
- :func:`triangular_crystal`: equal disks on a compressed triangular lattice filling a
  periodic box, with exactly representable (dyadic) geometry, so that every lattice line is
  exactly straight and the special-position stresses are exact.
- :func:`hexagonal_patch`, :func:`glued_wheel`: finite pieces of that lattice with a known
  number of wheel moves; :func:`triangular_torus_bars` the lattice's periodic bar list.
- :func:`jittered_lattice`: a large polydisperse near-crystal (900 grains by default).
- :func:`k4_packing`: four mutually touching disks (a K4 with one self-stress).

Examples
--------
>>> net = overlapping_network(60, 6, seed=4)
>>> net.packing.n, net.n_contacts > 2 * net.n_nonrattlers
(60, True)
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.data._common import check_count
from rigidpts.errors import ParameterError
from rigidpts.network import ContactNetwork
from rigidpts.packing.model import Packing

__all__ = [
    "CRYSTAL_SPACING",
    "CRYSTAL_HEIGHT",
    "overlapping_packing",
    "overlapping_network",
    "overlapping_bidisperse_packing",
    "jammed_packing",
    "jammed_network",
    "triangular_crystal",
    "hexagonal_patch",
    "glued_wheel",
    "triangular_torus_bars",
    "jittered_lattice",
    "k4_packing",
]

CRYSTAL_SPACING = 0.96875
"""Lattice spacing ``a = 31/32`` of the example crystals (disk diameter 1): nearest
neighbours overlap by ``1 - a = 1/32``, next-nearest ones (``a sqrt 3``) are far apart."""

CRYSTAL_HEIGHT = 859 / 1024
"""Row height of :func:`triangular_crystal`: ``a sqrt(3) / 2 = 0.838956...`` rounded to a
multiple of ``2^-10`` (``0.8388671875``), so that every coordinate is exact in float64. The
lattice is isosceles to 1e-4 (diagonal bonds ``0.968668`` against ``a = 0.96875``)."""

_HEX_STEPS = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, -1), (-1, 1))
"""The six neighbours of a site ``(q, r)`` of the triangular lattice in axial coordinates."""


# -- random overlapping disks -------------------------------------------------------------


def overlapping_packing(n: int, side: float, radius: float = 0.6, seed: int = 0) -> Packing:
    """``n`` equal disks at uniformly random positions in a periodic square of side ``side``.

    Exactly ``Packing(np.random.default_rng(seed).uniform(0, side, (n, 2)),
    np.full(n, radius), [side, side])``. With the default radius 0.6 and a density of
    ``n / side^2 >= 1`` almost every grain overlaps several others, so the contact network
    is dense (``z`` well above 4) but not in force balance.

    Parameters
    ----------
    n : int
        Number of grains.
    side : float
        Box side ``L`` (must exceed ``4 radius``).
    radius : float
        Radius of every disk.
    seed : int
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    Packing

    Examples
    --------
    >>> p = overlapping_packing(60, 6, seed=4)
    >>> p.n, p.box.tolist(), float(p.radii[0])
    (60, [6.0, 6.0], 0.6)
    >>> rng = np.random.default_rng(4)    # the same packing, by hand
    >>> q = Packing(rng.uniform(0, 6, (60, 2)), np.full(60, 0.6), [6.0, 6.0])
    >>> bool(np.array_equal(p.positions, q.positions))
    True
    """
    n = check_count("n", n, 2)
    rng = np.random.default_rng(seed)
    return Packing(rng.uniform(0, side, (n, 2)), np.full(n, radius), [side, side])


def overlapping_network(n: int, side: float, radius: float = 0.6,
                        seed: int = 0) -> ContactNetwork:
    """The contact network of :func:`overlapping_packing` (same arguments), rattlers removed.

    Returns
    -------
    ContactNetwork

    Examples
    --------
    >>> net = overlapping_network(70, 7, seed=3)
    >>> net.packing.n, bool(net.z > 4)
    (70, True)
    """
    return ContactNetwork.from_packing(overlapping_packing(n, side, radius, seed))


def overlapping_bidisperse_packing(n: int, side: float, seed: int = 0,
                                   large_fraction: float = 1 / 3) -> Packing:
    """Random overlapping bidisperse disks: radius 0.7 with probability ``large_fraction``,
    else 0.5, at uniformly random positions in a periodic square of side ``side``.

    With ``rng = np.random.default_rng(seed)``: radii from ``rng.random(n)``, then positions
    ``rng.uniform(0, side, (n, 2))`` (the construction of the test suite's dense random
    packings). Not mechanically stable.

    Parameters
    ----------
    n : int
        Number of grains.
    side : float
        Box side ``L`` (must exceed 2.8, twice the largest contact distance).
    seed : int
        Seed of ``numpy.random.default_rng``.
    large_fraction : float
        Probability that a grain is large.

    Returns
    -------
    Packing

    Examples
    --------
    >>> p = overlapping_bidisperse_packing(80, 7.5, seed=11)
    >>> sorted(set(p.radii.tolist()))
    [0.5, 0.7]
    """
    n = check_count("n", n, 2)
    rng = np.random.default_rng(seed)
    radii = np.where(rng.random(n) < large_fraction, 0.7, 0.5)
    return Packing(rng.uniform(0, side, (n, 2)), radii, [side, side])


# -- a real jammed packing ----------------------------------------------------------------


@lru_cache(maxsize=16)
def _jammed(n: int, dphi: float, seed: int) -> Packing:
    from rigidpts.generate import generate_packing

    return generate_packing(n, dphi, seed)


def jammed_packing(n: int = 100, dphi: float = 0.01, seed: int = 1) -> Packing:
    """A mechanically stable bidisperse packing at ``phi_J + dphi``, generated once per process.

    ``rigidpts.generate.generate_packing(n, dphi, seed)``: a third of the grains large
    (size ratio 1.4), FIRE and Newton polish to a force-balance residual ``<= 1e-12``,
    rattlers included. The result is cached in memory (:func:`functools.lru_cache`, up to 16
    argument sets), so every doctest that asks for it reuses one generation. Each call
    returns a new, equal :class:`~rigidpts.packing.Packing` with its own copy of the
    metadata, so a caller that edits ``metadata`` does not change the cache.

    Cost: about 0.4 s for the default ``n = 100`` once the numba kernels of
    :mod:`rigidpts.generate` are compiled and cached on disk; the very first call on a
    machine also compiles them (about 15 s). Later calls with the same arguments take
    microseconds.

    Parameters
    ----------
    n : int
        Number of grains.
    dphi : float
        Distance above the jamming point, ``phi - phi_J > 0``.
    seed : int
        Seed of the random start and of the grain sizes.

    Returns
    -------
    Packing
        With ``metadata`` from the generator (``phi_J``, ``dphi``, ``pressure``,
        ``residual``, ...).

    Examples
    --------
    >>> p = jammed_packing()
    >>> p.n, p.metadata["dphi"], p.metadata["residual"] <= 1e-12
    (100, 0.01, True)
    >>> q = jammed_packing()                 # cached: no second generation
    >>> q is p, bool(np.array_equal(q.positions, p.positions))
    (False, True)
    """
    n = check_count("n", n, 2)
    p = _jammed(n, float(dphi), int(seed))
    return Packing(p.positions, p.radii, p.box, p.k, dict(p.metadata))


def jammed_network(n: int = 100, dphi: float = 0.01, seed: int = 1) -> ContactNetwork:
    """The contact network of :func:`jammed_packing` (same arguments), rattlers removed.

    Examples
    --------
    >>> net = jammed_network()
    >>> bool(net.z > net.z_iso), net.residual < 1e-9
    (True, True)
    """
    return ContactNetwork.from_packing(jammed_packing(n, dphi, seed))


# -- crystals and wheels ------------------------------------------------------------------


def triangular_crystal(k: int = 8, ny: int | None = None, *,
                       spacing: float = CRYSTAL_SPACING, height: float | None = None,
                       radius: float = 0.5,
                       origin: ArrayLike = (0.09375, 0.09375)) -> Packing:
    """Equal disks on a compressed triangular lattice filling a periodic box: ``k`` per row,
    ``ny`` rows (default ``k``).

    Grain ``(i, j)`` (row ``j``, ``i`` along it; index ``j k + i``) sits at
    ``((i + (j mod 2) / 2) a + x0, j h + y0)`` in the box ``(k a, ny h)``; odd rows are
    shifted by half a spacing, so ``ny`` must be even for the lattice to close on the torus.
    Every grain touches its six neighbours: ``3 N`` contacts, no rattlers, and every grain
    is in exact force balance by symmetry.

    With the defaults (``a = 31/32``, ``h =`` :data:`CRYSTAL_HEIGHT`, origin ``3/32``) every
    coordinate, box length and separation is a short dyadic fraction, exact in float64: the
    contact vectors are exactly ``(+-a, 0)`` and ``(+-a/2, +-h)``, every lattice line is
    exactly straight, and the exact rank sees the special-position stresses of closed lines
    (a region that wraps around the torus). Give ``height=a * np.sqrt(3) / 2`` for the
    equilateral lattice rounded to float64 (then only the rows are exactly straight).

    Known counts (see ``tests/test_data.py``): a window that does not wrap has exactly one
    self-stress per complete wheel (a grain whose six spokes and six rim bonds are all
    inside); the whole periodic system has force-row rank ``2N - 2``, stress rows included
    ``2N + 1``, so ``dn = N - 1``.

    Parameters
    ----------
    k : int
        Grains per row (>= 3).
    ny : int, optional
        Number of rows, even (default ``k``).
    spacing : float
        Lattice spacing ``a``, below ``2 radius`` so that neighbours overlap.
    height : float, optional
        Row spacing ``h`` (default: :data:`CRYSTAL_HEIGHT` for the default spacing, otherwise
        ``a sqrt(3) / 2`` rounded to a multiple of ``2^-10``).
    radius : float
        Radius of every disk.
    origin : (float, float)
        Position of grain 0.

    Returns
    -------
    Packing
        ``metadata`` holds ``lattice="triangular"``, ``spacing``, ``height``, ``nx`` and
        ``ny`` (scalars, so the packing can be saved to a file).

    Examples
    --------
    >>> net = ContactNetwork.from_packing(triangular_crystal(8))
    >>> net.packing.n, net.n_contacts, sorted(set(net.degree.tolist()))
    (64, 192, [6])
    >>> sorted({tuple(v) for v in np.abs(net.vector).tolist()})   # exact lattice vectors
    [(0.484375, 0.8388671875), (0.96875, 0.0)]
    """
    nx = check_count("k", k, 3)
    ny = nx if ny is None else check_count("ny", ny, 4)
    if ny % 2:
        raise ParameterError(f"the number of rows must be even to close on the torus, got {ny}")
    a = float(spacing)
    if not 0 < a < 2 * radius:
        raise ParameterError(f"spacing {a!r} must lie in (0, 2 radius) for contacts")
    if height is None:
        h = CRYSTAL_HEIGHT if a == CRYSTAL_SPACING else round(a * np.sqrt(3) / 2 * 1024) / 1024
    else:
        h = float(height)
    x0, y0 = (float(v) for v in np.asarray(origin, dtype=float).ravel()[:2])
    pts = [((i + 0.5 * (j % 2)) * a + x0, j * h + y0) for j in range(ny) for i in range(nx)]
    return Packing(np.array(pts), np.full(len(pts), float(radius)), [nx * a, ny * h],
                   metadata={"lattice": "triangular", "spacing": a, "height": h,
                             "nx": nx, "ny": ny})


def _hex_distance(q: int, r: int) -> int:
    return max(abs(q), abs(r), abs(q + r))


def _hex_sites(rings: int, center: tuple[int, int] = (0, 0)) -> list[tuple[int, int]]:
    """Axial sites within hex distance ``rings`` of ``center``, in row-major order."""
    cq, cr = center
    return [(cq + q, cr + r) for q in range(-rings, rings + 1) for r in range(-rings, rings + 1)
            if _hex_distance(q, r) <= rings]


def _hex_positions(sites: list[tuple[int, int]], spacing: float,
                   offset: ArrayLike) -> NDArray[np.float64]:
    e1 = np.array([spacing, 0.0])
    e2 = np.array([spacing / 2, spacing * np.sqrt(3) / 2])
    return np.array([q * e1 + r * e2 for q, r in sites]) + offset


def hexagonal_patch(rings: int = 2, *, spacing: float = CRYSTAL_SPACING,
                    radius: float = 0.5) -> Packing:
    """A hexagon of ``3 r^2 + 3 r + 1`` equal disks cut from the triangular lattice, alone in
    a periodic box (it does not touch its images).

    Sites ``q e1 + r e2`` (``e1 = (a, 0)``, ``e2 = (a/2, a sqrt(3)/2)``) with hex distance
    ``max(|q|, |r|, |q + r|) <= rings`` from the centre, in that order, centred in a square
    box of side ``2 rings + 4``. The patch is triangulated: ``9 r^2 + 3 r`` contacts, rigid
    (generic rank ``2N - 3``), so a square holding all of it has ``dn = 3 r^2 - 3 r + 1``,
    one self-stress per complete wheel (the grains at hex distance ``< rings``).

    Parameters
    ----------
    rings : int
        Hex radius ``r >= 1`` of the patch.
    spacing : float
        Lattice spacing ``a``.
    radius : float
        Radius of every disk.

    Returns
    -------
    Packing

    Examples
    --------
    >>> net = ContactNetwork.from_packing(hexagonal_patch(2))
    >>> net.packing.n, net.n_contacts, int(net.rattler.sum())
    (19, 42, 0)
    """
    rings = check_count("rings", rings, 1)
    side = float(2 * rings + 4)
    sites = _hex_sites(rings)
    pos = _hex_positions(sites, float(spacing), [side / 2, side / 2])
    return Packing(pos, np.full(len(sites), float(radius)), [side, side],
                   metadata={"lattice": "hexagonal patch", "rings": rings})


def glued_wheel() -> tuple[ContactNetwork, dict[str, Any]]:
    """A 19-grain hexagonal patch and a separate wheel, joined only by determined contacts.

    The patch (7 wheel stresses, one stressed block) has a hinge grain ``H = (2, 1)``
    touching two patch grains, and a complete wheel around ``(3, 1)`` contains ``H``. One rim
    grain of that wheel, ``(3, 0)``, also touches the patch grain ``(2, 0)``. The three
    contacts ``H-(1,1)``, ``H-(2,0)`` and ``(3,0)-(2,0)`` are coloops (determined), so the
    wheel's 12 bonds are their own stressed block, a second green cluster. Sites
    ``(q, r) -> q e1 + r e2 + (5, 5)`` with ``e1 = (a, 0)``, ``e2 = (a/2, a sqrt(3)/2)``,
    ``a = 31/32``, radius 0.5, box 12 x 12. The square of side 11 at ``(5.5, 5.5)`` holds
    everything: ``dn = 8`` (one per complete wheel), ``n - 2m = 5``.

    Returns
    -------
    network : ContactNetwork
    info : dict
        ``index`` (site -> grain), ``patch`` and ``wheel`` (grain lists), ``bridges`` (the
        three determined contacts as sorted grain pairs), ``center`` and ``size`` of the
        square that holds the whole configuration.

    Examples
    --------
    >>> net, info = glued_wheel()
    >>> net.n_contacts, len(info["patch"]), len(info["wheel"]), len(info["bridges"])
    (57, 19, 7, 3)
    """
    patch = _hex_sites(2)
    wheel_centre = (3, 1)
    wheel = [wheel_centre] + [(3 + dq, 1 + dr) for dq, dr in _HEX_STEPS]
    sites = patch + [s for s in wheel if s not in patch]
    pos = _hex_positions(sites, CRYSTAL_SPACING, [5.0, 5.0])
    net = ContactNetwork.from_packing(Packing(pos, np.full(len(sites), 0.5), [12.0, 12.0]))
    index = {s: k for k, s in enumerate(sites)}
    info = {
        "index": index,
        "patch": [index[s] for s in patch],
        "wheel": [index[s] for s in wheel],
        "bridges": [tuple(sorted((index[a], index[b])))
                    for a, b in (((2, 1), (1, 1)), ((2, 1), (2, 0)), ((3, 0), (2, 0)))],
        "center": (5.0 + 0.5, 5.0 + 0.5),
        "size": 11.0,
    }
    return net, info


def triangular_torus_bars(k: int) -> tuple[NDArray[np.int64], NDArray[np.int64],
                                           NDArray[np.int64]]:
    """The bars of the triangular lattice on a ``k x k`` torus, in lattice coordinates.

    Vertex ``v = a k + b`` is joined to ``(a + s) mod k, (b + t) mod k`` for the three steps
    ``(s, t) = (1, 0), (0, 1), (1, -1)``; ``shift`` is the winding ``((a + s) div k,
    (b + t) div k)`` of each bar (a periodic framework with lattice ``k x k``). Every vertex
    has degree 6 and there are ``3 k^2`` bars.

    Returns
    -------
    i, j : ndarray of int64, shape (3 k^2,)
    shift : ndarray of int64, shape (3 k^2, 2)

    Examples
    --------
    >>> i, j, shift = triangular_torus_bars(3)
    >>> len(i), np.bincount(np.r_[i, j]).tolist()
    (27, [6, 6, 6, 6, 6, 6, 6, 6, 6])
    """
    k = check_count("k", k, 1)
    a, b = np.divmod(np.arange(k * k), k)
    steps = [(1, 0), (0, 1), (1, -1)]
    i = np.tile(np.arange(k * k), 3)
    j = np.concatenate([((a + s) % k) * k + (b + t) % k for s, t in steps])
    shift = np.concatenate([np.stack([(a + s) // k, (b + t) // k], 1) for s, t in steps])
    return i, j, shift


def jittered_lattice(k: int = 30, seed: int = 0, *, jitter: float = 0.05) -> Packing:
    """``k x k`` polydisperse grains on a jittered triangular lattice (spacing 1).

    With ``rng = np.random.default_rng(seed)``: sites ``(i + (j mod 2)/2, j sqrt(3)/2)``,
    plus Gaussian displacements ``rng.normal(0, jitter, (k^2, 2))``, then radii
    ``rng.uniform(0.475, 0.595, k^2)``; box ``(k, k sqrt(3)/2)``. A large, sparse-ish,
    nearly crystalline network (about 2000 contacts among ~850 non-rattlers for the default
    900 grains) for timing and exactness tests of the rank back-ends. Not in force balance.

    Parameters
    ----------
    k : int
        Grains per row and number of rows (even, >= 4).
    seed : int
        Seed of ``numpy.random.default_rng``.
    jitter : float
        Standard deviation of the displacement per axis.

    Returns
    -------
    Packing

    Examples
    --------
    >>> p = jittered_lattice(10)
    >>> p.n, p.box.tolist() == [10.0, 5 * np.sqrt(3)]
    (100, True)
    """
    k = check_count("k", k, 4)
    if k % 2:
        raise ParameterError(f"k must be even for the rows to close on the torus, got {k}")
    rng = np.random.default_rng(seed)
    ii, jj = np.meshgrid(np.arange(k), np.arange(k))
    pos = np.c_[(ii + 0.5 * (jj % 2)).ravel(), (jj * np.sqrt(3) / 2).ravel()]
    pos = pos + rng.normal(0, jitter, (k * k, 2))
    radii = rng.uniform(0.475, 0.595, k * k)
    return Packing(pos, radii, [float(k), k * np.sqrt(3) / 2])


def k4_packing() -> Packing:
    """Four disks of radius 0.55 at the corners of a square of side 0.75 in a 4 x 4 box.

    Sides (0.75) and diagonals (``0.75 sqrt 2 = 1.06``) are all shorter than the contact
    distance 1.1: the complete graph K4, 6 bars on 4 joints. In the plane it is rigid with
    one redundant bar, so ``rank A = 5`` and there is one self-stress. The forces are all
    repulsive with every neighbour on one side, so it is not in force balance.

    Examples
    --------
    >>> net = ContactNetwork.from_packing(k4_packing())
    >>> net.n_contacts, net.degree.tolist()
    (6, [3, 3, 3, 3])
    """
    return Packing([[0.5, 0.5], [1.25, 0.5], [0.5, 1.25], [1.25, 1.25]], [0.55] * 4,
                   [4.0, 4.0])
