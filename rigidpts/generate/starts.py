"""The bidisperse mixture per dimension and the random starts of the generator.

The space dimension ``dim`` (2: disks, 3: spheres) is the one setting the generator takes
beyond the mixture itself; every later stage reads it from the data (``packing.dim``). The
defaults that depend on it:

========================  ======================  ==========================================
quantity                  d = 2                   d = 3
========================  ======================  ==========================================
``large_fraction``        1/3                     1/2 (O'Hern et al. 2003, the usual 3D mix)
``size_ratio``            1.4                     1.4
``phi_start`` (quench)    0.9                     0.72
``phi_low`` (first low)   0.8                     0.6
phi_J (measured)          ~0.84                   ~0.64-0.65
========================  ======================  ==========================================

The 2D values are those the generator always had, so a 2D call gives the same packing bit
for bit.

Names: ``box_aspect`` is the box's ``Lx / Ly``; ``grain_aspect`` the grains' semi-major over
semi-minor axis (ellipses); ``shape`` names the grain (``"disk"``, ``"sphere"``,
``"ellipse"``) and must agree with ``dim`` and ``grain_aspect``
(:func:`resolve_grains`). The earlier keywords ``aspect`` (the box) and ``ellipse_aspect``
(the grain) are aliases of ``box_aspect`` and ``grain_aspect``.

Ellipses (``grain_aspect=A``, 2D only): the same mixture, with ``radii`` the semi-minor
axes (0.5 and 0.7) and every semi-major axis ``A`` times that. Their phi_J rises from ~0.84
(A = 1) to ~0.90 near A = 1.5 and stays near there up to A = 2, so the quench starts at
:data:`PHI_START_ELLIPSE` = 0.95 (above every phi_J of that range) and the bisection's first
low trial is :data:`PHI_LOW_ELLIPSE` = 0.8 (below all of them; lowered by 0.05 if jammed).
"""

from __future__ import annotations

import math

import numpy as np

from rigidpts.errors import InvalidPackingError, ParameterError, renamed, show
from rigidpts.packing.model import DIMENSIONS, Packing

__all__ = [
    "DEFAULT_LARGE_FRACTION",
    "GenerateParameterError",
    "PHI_LOW",
    "PHI_LOW_ELLIPSE",
    "PHI_START",
    "PHI_START_ELLIPSE",
    "SHAPES",
    "check_dim",
    "check_grain_aspect",
    "check_shape",
    "min_grains",
    "random_packing",
    "resolve_grains",
    "resolve_large_fraction",
]

SHAPES = ("disk", "sphere", "ellipse")
"""The grain shapes the generator makes: disks (2D), spheres (3D), ellipses (2D)."""

SMALL_RADIUS = 0.5

DEFAULT_LARGE_FRACTION = {2: 1 / 3, 3: 1 / 2}
"""Fraction of large grains when ``large_fraction`` is not given, per dimension."""

PHI_START = {2: 0.9, 3: 0.72}
"""Density of the initial random quench of :func:`~rigidpts.generate.find_jamming`."""

PHI_LOW = {2: 0.8, 3: 0.6}
"""First lower trial of the phi_J bisection."""

PHI_START_ELLIPSE = 0.95
"""Density of the initial quench of an ellipse packing (phi_J <~ 0.91 for A <= 2)."""

PHI_LOW_ELLIPSE = 0.8
"""First lower trial of the phi_J bisection of an ellipse packing."""


class GenerateParameterError(ParameterError, InvalidPackingError):
    """A generation argument (``dphis``, ``tol``, ``jamming_tol``, ``protocol``, ``dim``,
    ``shape``, ``grain_aspect``) outside its documented domain: a
    :class:`~rigidpts.errors.ParameterError`, and also an
    :class:`~rigidpts.errors.InvalidPackingError`, which is what these checks raised before."""


def check_dim(dim: object) -> int:
    """``dim`` if it is a supported space dimension (2 or 3), else raise.

    Raises
    ------
    GenerateParameterError
        Anything but the integers 2 and 3.

    Examples
    --------
    >>> check_dim(3)
    3
    >>> check_dim(4)
    Traceback (most recent call last):
    ...
    rigidpts.generate.starts.GenerateParameterError: dim must be 2 or 3, got 4
    """
    if isinstance(dim, bool) or not isinstance(dim, int | np.integer) or dim not in DIMENSIONS:
        raise GenerateParameterError(f"dim must be 2 or 3, got {show(dim)}")
    return int(dim)


def check_grain_aspect(grain_aspect: float | None, dim: int) -> float | None:
    """``grain_aspect`` as a float (None stays None) if it is finite and >= 1 with
    ``dim == 2``, else raise :class:`GenerateParameterError`.

    Examples
    --------
    >>> check_grain_aspect(None, 3), check_grain_aspect(1.5, 2)
    (None, 1.5)
    >>> check_grain_aspect(1.5, 3)
    Traceback (most recent call last):
    ...
    rigidpts.generate.starts.GenerateParameterError: grain_aspect needs dim=2, got dim=3
    """
    if grain_aspect is None:
        return None
    if isinstance(grain_aspect, bool) or not isinstance(grain_aspect,
                                                        int | float | np.integer
                                                        | np.floating):
        raise GenerateParameterError(
            f"grain_aspect must be a number >= 1, got {show(grain_aspect)}")
    value = float(grain_aspect)
    if not (math.isfinite(value) and value >= 1.0):
        raise GenerateParameterError(
            f"grain_aspect must be finite and >= 1, got {show(grain_aspect)}")
    if dim != 2:
        raise GenerateParameterError(
            f"grain_aspect needs dim=2, got dim={dim}")
    return value


check_ellipse_aspect = check_grain_aspect  # its earlier name (not in __all__)


def check_shape(shape: str | None, dim: int, grain_aspect: float | None) -> None:
    """Raise :class:`GenerateParameterError` unless ``shape`` (None: not named) is the grain
    that ``dim`` and ``grain_aspect`` make: ``"ellipse"`` with a ``grain_aspect`` (2D),
    else ``"disk"`` in 2D and ``"sphere"`` in 3D.

    The shape only names the grain; ``dim`` (default 2) and ``grain_aspect`` make it, so
    ``shape="sphere"`` needs ``dim=3`` and ``shape="ellipse"`` a ``grain_aspect``, as
    ``rigidpts generate --shape`` and a study's ``shape`` key do.

    Examples
    --------
    >>> check_shape("ellipse", 2, 1.5), check_shape(None, 3, None)
    (None, None)
    >>> check_shape("sphere", 2, None)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rigidpts.generate.starts.GenerateParameterError: shape='sphere' does not go with dim=2: ...
    """
    if shape is None:
        return
    if shape not in SHAPES:
        raise GenerateParameterError(
            f"shape must be 'disk', 'sphere' or 'ellipse', got {show(shape)}")
    made = "ellipse" if grain_aspect is not None else "disk" if dim == 2 else "sphere"
    if shape == made:
        return
    if shape == "ellipse":
        raise GenerateParameterError(
            "shape='ellipse' is two-dimensional: it needs dim=2" if dim != 2 else
            "shape='ellipse' needs grain_aspect=A (semi-major over semi-minor axis, >= 1)")
    if grain_aspect is not None:
        raise GenerateParameterError(
            f"grain_aspect is the ellipse aspect ratio: it needs shape='ellipse', not"
            f" shape={show(shape)}")
    raise GenerateParameterError(
        f"shape={show(shape)} does not go with dim={dim}: disks are 2D, spheres 3D")


def resolve_grains(dim: int = 2, shape: str | None = None, box_aspect: float | None = None,
                   grain_aspect: float | None = None, *, aspect: float | None = None,
                   ellipse_aspect: float | None = None) -> tuple[int, float, float | None]:
    """The checked ``(dim, box_aspect, grain_aspect)`` of a generator call: the old names
    mapped to the new (:func:`rigidpts.errors.renamed`), ``box_aspect`` defaulted to 1,
    ``dim`` (:func:`check_dim`), ``grain_aspect`` (:func:`check_grain_aspect`) and
    ``shape`` (:func:`check_shape`) checked.

    Parameters
    ----------
    dim, shape, box_aspect, grain_aspect
        As in :func:`random_packing`.
    aspect : float, optional
        Alias of ``box_aspect`` (its earlier name).
    ellipse_aspect : float, optional
        Alias of ``grain_aspect`` (its earlier name).

    Returns
    -------
    tuple
        ``(dim, box_aspect, grain_aspect)``: an int, a float and a float or None.

    Raises
    ------
    GenerateParameterError
        An old and a new name given with different values, or a bad ``dim``,
        ``grain_aspect`` or ``shape``.

    Examples
    --------
    >>> resolve_grains(2, "ellipse", ellipse_aspect=1.5), resolve_grains(3, aspect=2)
    ((2, 1.0, 1.5), (3, 2, None))
    """
    box_aspect = renamed("box_aspect", box_aspect, "aspect", aspect,
                         error=GenerateParameterError)
    grain_aspect = renamed("grain_aspect", grain_aspect, "ellipse_aspect", ellipse_aspect,
                           error=GenerateParameterError)
    dim = check_dim(dim)
    grain_aspect = check_grain_aspect(grain_aspect, dim)
    check_shape(shape, dim, grain_aspect)
    return dim, 1.0 if box_aspect is None else box_aspect, grain_aspect


def resolve_large_fraction(large_fraction: float | None, dim: int) -> float:
    """``large_fraction``, or the default of ``dim`` (1/3 in 2D, 1/2 in 3D) if None.

    Examples
    --------
    >>> resolve_large_fraction(None, 2), resolve_large_fraction(None, 3)
    (0.3333333333333333, 0.5)
    >>> resolve_large_fraction(0.25, 3)
    0.25
    """
    return DEFAULT_LARGE_FRACTION[check_dim(dim)] if large_fraction is None else large_fraction


def check_common(n: int, large_fraction: float, size_ratio: float, box_aspect: float) -> None:
    """The checks every generator entry point makes on the mixture and the box shape."""
    if isinstance(n, bool) or not isinstance(n, int | np.integer):
        raise InvalidPackingError(f"n must be an integer, got {n!r}")
    if n < 2:
        raise InvalidPackingError(f"a packing needs at least 2 grains, got n={n}")
    if not (math.isfinite(large_fraction) and 0.0 <= large_fraction <= 1.0):
        raise InvalidPackingError(f"large_fraction must lie in [0, 1], got {large_fraction!r}")
    if not (math.isfinite(size_ratio) and size_ratio >= 1.0):
        raise InvalidPackingError(f"size_ratio must be >= 1, got {size_ratio!r}")
    if not (math.isfinite(box_aspect) and box_aspect > 0.0):
        raise InvalidPackingError(
            f"box_aspect (the box's Lx/Ly) must be positive, got {box_aspect!r}")


def _radii_and_box(n: int, phi: float, large_fraction: float, size_ratio: float,
                   box_aspect: float, dim: int, grain_aspect: float | None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The radii (small first) and the box of :func:`random_packing`."""
    n_large = round(n * large_fraction)
    radii = np.full(n, SMALL_RADIUS)
    radii[n - n_large:] = SMALL_RADIUS * size_ratio
    if grain_aspect is not None:
        area = math.pi * float(np.sum(radii * (radii * grain_aspect))) / phi
        ly = math.sqrt(area / box_aspect)
        box = np.array([box_aspect * ly, ly])
    elif dim == 2:
        area = math.pi * float(np.sum(radii**2)) / phi
        ly = math.sqrt(area / box_aspect)
        box = np.array([box_aspect * ly, ly])
    else:
        volume = 4.0 / 3.0 * math.pi * float(np.sum(radii**3)) / phi
        ly = math.cbrt(volume / box_aspect)
        box = np.array([box_aspect * ly, ly, ly])
    return radii, box


def min_grains(phi: float, large_fraction: float | None = None, size_ratio: float = 1.4,
               box_aspect: float | None = None, *, dim: int = 2,
               grain_aspect: float | None = None, shape: str | None = None,
               aspect: float | None = None, ellipse_aspect: float | None = None) -> int:
    """Smallest N from which :func:`random_packing` at density ``phi`` (and at every
    lower one) has a box that fits the grains: ``min(L) > 4 max(a)``, twice the largest
    contact distance, as :class:`~rigidpts.packing.Packing` requires for minimum-image
    contacts. Every larger N fits too (the box grows with N, the largest grain does not).

    Parameters
    ----------
    phi : float
        The densest packing fraction the grains must fit at.
    large_fraction, size_ratio, box_aspect, dim, grain_aspect, shape
        As in :func:`random_packing`.
    aspect : float, optional
        Alias of ``box_aspect`` (its earlier name).
    ellipse_aspect : float, optional
        Alias of ``grain_aspect`` (its earlier name).

    Returns
    -------
    int
        The smallest number of grains.

    Examples
    --------
    >>> min_grains(0.91), min_grains(0.73, dim=3), min_grains(0.96, grain_aspect=1.5)
    (8, 17, 11)
    >>> random_packing(8, 0.91, seed=0).n
    8
    """
    dim, box_aspect, grain_aspect = resolve_grains(dim, shape, box_aspect, grain_aspect,
                                                   aspect=aspect,
                                                   ellipse_aspect=ellipse_aspect)
    large_fraction = resolve_large_fraction(large_fraction, dim)
    check_common(2, large_fraction, size_ratio, box_aspect)
    widest = SMALL_RADIUS * (size_ratio if large_fraction > 0 else 1.0) * (grain_aspect or 1)
    n, last_bad = 2, 1
    while True:
        radii, box = _radii_and_box(n, phi, large_fraction, size_ratio, box_aspect, dim,
                                    grain_aspect)
        reach = float(radii.max()) * (grain_aspect or 1.0)
        if box.min() <= 4.0 * reach:
            last_bad = n
        elif reach >= widest:
            return last_bad + 1
        n += 1


def random_packing(
    n: int,
    phi: float,
    seed: int,
    large_fraction: float | None = None,
    size_ratio: float = 1.4,
    box_aspect: float | None = None,
    *,
    dim: int = 2,
    grain_aspect: float | None = None,
    shape: str | None = None,
    aspect: float | None = None,
    ellipse_aspect: float | None = None,
) -> Packing:
    """N bidisperse disks (``dim=2``) or spheres (``dim=3``) at uniformly random positions
    (overlapping, not minimised); ellipses with ``grain_aspect``.

    ``round(n * large_fraction)`` grains (Python rounding) have radius ``0.5 * size_ratio``
    and are the last indices; the rest have radius 0.5. ``large_fraction`` defaults to 1/3
    in 2D and 1/2 in 3D. The box has area ``pi sum R^2 / phi`` (2D) or volume
    ``(4 pi / 3) sum R^3 / phi`` (3D), ``Lx / Ly = box_aspect`` and, in 3D, ``Lz = Ly``.
    Positions come from ``numpy.random.default_rng(seed)``, so a seed gives the same packing
    bit for bit.

    With ``grain_aspect=A`` (2D only) the grains are ellipses: ``radii`` are the semi-minor
    axes (as above), every aspect ratio is ``A``, the box has area ``pi sum(a b) / phi``,
    and the angles are uniform in ``[0, pi)``, drawn from the same generator after the
    positions (so the positions are the disk start's, in units of the box).

    Parameters
    ----------
    n : int
        Number of grains, >= 2.
    phi : float
        Packing fraction, in (0, 2).
    seed : int
        Seed of ``numpy.random.default_rng``.
    large_fraction : float, optional
        Fraction of large grains, in [0, 1] (default 1/3 in 2D, 1/2 in 3D).
    size_ratio : float
        Large over small radius, >= 1.
    box_aspect : float, optional
        The box's ``Lx / Ly`` (> 0; default None: 1).
    dim : {2, 3}
        Space dimension: disks or ellipses (2), spheres (3).
    grain_aspect : float, optional
        Ellipses of this aspect ratio (semi-major over semi-minor axis, >= 1, ``dim=2``
        only); None (the default): disks and spheres.
    shape : {"disk", "sphere", "ellipse"}, optional
        Names the grain; it must agree with ``dim`` and ``grain_aspect``
        (:func:`check_shape`). None (the default): whatever they make.
    aspect : float, optional
        Alias of ``box_aspect`` (its earlier name).
    ellipse_aspect : float, optional
        Alias of ``grain_aspect`` (its earlier name).

    Returns
    -------
    Packing
        Metadata ``seed``, ``k``, ``large_fraction``, ``size_ratio``, ``aspect`` (the box's
        ``Lx / Ly``) and, for ellipses, ``ellipse_aspect`` (the grains'): the keys files
        have always held.

    Raises
    ------
    InvalidPackingError
        ``n < 2``, ``phi`` not in (0, 2), ``large_fraction`` outside [0, 1],
        ``size_ratio < 1``, ``box_aspect <= 0``, or a box too small for the grains.
    GenerateParameterError
        ``dim`` not 2 or 3, ``grain_aspect`` not finite and >= 1 or with ``dim=3``, a
        ``shape`` that disagrees with them, or an old and a new name given with different
        values (also an ``InvalidPackingError``).

    Examples
    --------
    >>> p = random_packing(16, 0.84, seed=1)
    >>> p.n, int((p.radii > 0.5).sum()), round(p.phi, 12)
    (16, 5, 0.84)
    >>> q = random_packing(64, 0.64, seed=1, dim=3)
    >>> q.dim, int((q.radii > 0.5).sum()), round(q.phi, 12), q.box.shape
    (3, 32, 0.64, (3,))
    >>> e = random_packing(16, 0.9, seed=1, shape="ellipse", grain_aspect=1.5)
    >>> e.shape, float(e.aspect_ratios[0]), round(e.phi, 12)
    ('ellipse', 1.5, 0.9)
    """
    dim, box_aspect, grain_aspect = resolve_grains(dim, shape, box_aspect, grain_aspect,
                                                   aspect=aspect,
                                                   ellipse_aspect=ellipse_aspect)
    large_fraction = resolve_large_fraction(large_fraction, dim)
    check_common(n, large_fraction, size_ratio, box_aspect)
    if not (math.isfinite(phi) and 0.0 < phi < 2.0):
        raise InvalidPackingError(f"phi must lie in (0, 2), got {phi!r}")
    n = int(n)
    radii, box = _radii_and_box(n, phi, large_fraction, size_ratio, box_aspect, dim,
                                grain_aspect)
    rng = np.random.default_rng(seed)
    pos = rng.random((n, dim)) * box
    # the stored keys keep their names (files and stores of earlier versions read the same)
    meta = {"seed": seed, "k": 1.0, "large_fraction": float(large_fraction),
            "size_ratio": float(size_ratio), "aspect": float(box_aspect)}
    if grain_aspect is None:
        return Packing(pos, radii, box, 1.0, meta)
    angles = rng.random(n) * math.pi
    meta["ellipse_aspect"] = grain_aspect
    return Packing(pos, radii, box, 1.0, meta, np.full(n, grain_aspect), angles)
