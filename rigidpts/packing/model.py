"""The packing model: disks (d = 2), spheres (d = 3) or ellipses (d = 2) in a periodic box.

The dimension is a property of the data: ``positions`` has shape (N, d) and ``box`` shape
(d,). Every stage reads ``packing.dim``: the network, regions, ``A(R)``, the rank methods,
the nullity sweeps, the cluster analysis, the generator (FIRE, phi_J, trajectories) and
the files (npz, GSD) work in 2D and 3D; the pebble game and the pictures are
two-dimensional so far and say so when given d = 3 (:func:`require_dim`). Lengths are in
units of the small-grain diameter ``1``. The pair energy is harmonic,
``U_ij = (k/2) (1 - r_ij/s_ij)^2`` for ``r_ij < s_ij = R_i + R_j``, so the contact force
magnitude is ``f_ij = (k/s_ij) (1 - r_ij/s_ij) >= 0`` along the unit normal.

Ellipses are the same data plus two per-grain arrays: ``aspect_ratios`` (semi-major over
semi-minor axis, >= 1) and ``angles`` (of the major axis from x, radians). ``radii`` then
holds the semi-minor axes, so an ellipse packing with every aspect ratio 1 has exactly the
radii of the disk packing it equals. Their pair energy is ``(k/2) (1 - sqrt(F_ij))^2`` with
``F_ij`` the Perram-Wertheim contact function (:mod:`rigidpts.packing.ellipse`), which for
two disks is ``(r_ij/s_ij)^2``: the disk energy. ``packing.shape`` says which model a
packing uses; the force-balance rows follow from it (:attr:`rows_per_grain`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from rigidpts.errors import InvalidPackingError
from rigidpts.grains import GrainModel, default_grain_model
from rigidpts.packing.contact_forces import ContactForces

__all__ = ["Packing", "wrap_positions", "DIMENSIONS", "SHAPES", "require_dim", "require_shape",
           "require_grains"]

DIMENSIONS = (2, 3)
"""The space dimensions a :class:`Packing` can have."""

SHAPES = ("disk", "sphere", "ellipse")
"""The grain shapes: disks (2D) and spheres (3D) with central forces, ellipses (2D) with
forces and torques."""


def _as_real_array(name: str, value: ArrayLike, ndim: int) -> NDArray[np.float64]:
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu":
        raise InvalidPackingError(f"{name} must be a real numeric array, got dtype {arr.dtype}")
    if arr.ndim != ndim:
        raise InvalidPackingError(f"{name} must have {ndim} dimension(s), got shape {arr.shape}")
    arr = arr.astype(np.float64, copy=False)  # float16/32 and small ints convert exactly
    if not np.all(np.isfinite(arr)):
        raise InvalidPackingError(f"{name} contains NaN or inf")
    return arr


def wrap_positions(positions: NDArray[np.float64], box: NDArray[np.float64]) -> NDArray:
    """Wrap positions into ``[0, L)`` per axis.

    Already wrapped coordinates are returned bit-identical. ``np.mod`` can round a tiny
    negative coordinate up to exactly ``L``; that value is mapped to ``0.0`` (a shift far
    below one ulp of ``L``).

    Examples
    --------
    >>> wrap_positions(np.array([[-0.5, 3.25]]), np.array([2.0, 3.0])).tolist()
    [[1.5, 0.25]]
    """
    wrapped = np.mod(positions, box)
    wrapped[wrapped >= box] = 0.0
    return wrapped


@dataclass(frozen=True, eq=False)
class Packing:
    """Disks with ``positions`` (N, 2) and ``radii`` (N,) in a periodic ``box`` (Lx, Ly);
    spheres with positions (N, 3) in a box (Lx, Ly, Lz).

    Construction validates and wraps positions into ``[0, L)``; nothing else is changed.

    Parameters
    ----------
    positions : array_like, shape (N, d)
        Grain centres (d = 2 or 3); any real values, wrapped into the box.
    radii : array_like, shape (N,)
        Disk radii (the small grain has radius 0.5).
    box : array_like, shape (d,)
        Box side lengths ``(Lx, Ly)`` (or ``(Lx, Ly, Lz)``).
    k : float
        Spring constant of the harmonic repulsion.
    metadata : dict
        Free-form information carried along (``phi_J``, ``dphi``, ``seed``, ...).
    aspect_ratios : array_like, shape (N,), optional
        Ellipses only: semi-major over semi-minor axis, each >= 1 (``radii`` are then the
        semi-minor axes). Given together with ``angles`` or not at all.
    angles : array_like, shape (N,), optional
        Ellipses only: orientation of each major axis from the x axis, in radians (any real
        value; an ellipse is symmetric under ``angle + pi``, nothing is wrapped).
    grain_model : GrainModel, optional
        The kind of grain (:mod:`rigidpts.grains`); by default the one the arrays imply:
        :class:`~rigidpts.grains.Ellipses` with aspect ratios and angles, else
        :class:`~rigidpts.grains.CentralForces` in ``d`` dimensions. Available as
        :attr:`grains`.
    contact_forces : ContactForces, optional
        The listed contacts and their normal and tangential forces, for a model whose
        contacts are listed rather than detected (frictional disks,
        :mod:`rigidpts.grains.frictional`); given exactly when the model lists contacts.

    Raises
    ------
    InvalidPackingError
        NaN/inf, wrong shape or dtype, non-positive radii or box, ``N < 2``, coincident
        centres, or a box shorter than twice the largest contact distance (then a pair could
        touch through two periodic images, which the minimum-image contact model excludes);
        ellipse arrays given alone, of the wrong length, with aspect ratios below 1, or with
        3D positions; contact forces missing for a model that lists its contacts, given to one
        that does not, or naming grains that do not exist.

    Examples
    --------
    >>> p = Packing([[0.5, 0.5], [1.4, 0.5]], [0.5, 0.5], [3.0, 3.0])
    >>> p.n, round(p.phi, 4)
    (2, 0.1745)
    >>> e = Packing([[0.5, 0.5], [2.0, 0.5]], [0.5, 0.5], [4.0, 4.0],
    ...             aspect_ratios=[1.5, 1.5], angles=[0.0, 1.0])
    >>> e.shape, e.rows_per_grain, round(e.phi, 4)
    ('ellipse', 3, 0.1473)
    """

    positions: NDArray[np.float64]
    radii: NDArray[np.float64]
    box: NDArray[np.float64]
    k: float = 1.0
    metadata: dict[str, Any] = field(default_factory=dict)
    aspect_ratios: NDArray[np.float64] | None = None
    angles: NDArray[np.float64] | None = None
    grain_model: GrainModel | None = None
    contact_forces: ContactForces | None = None

    def __post_init__(self) -> None:
        pos = _as_real_array("positions", self.positions, 2)
        radii = _as_real_array("radii", self.radii, 1)
        box = _as_real_array("box", self.box, 1)
        if pos.shape[1] not in DIMENSIONS:
            raise InvalidPackingError(
                f"positions must have shape (N, 2) or (N, 3), got {pos.shape}")
        dim = pos.shape[1]
        if box.shape != (dim,):
            raise InvalidPackingError(
                f"box must have shape ({dim},) for {dim}D positions, got {box.shape}")
        if radii.shape[0] != pos.shape[0]:
            raise InvalidPackingError(
                f"radii has {radii.shape[0]} entries but positions has {pos.shape[0]} rows"
            )
        if pos.shape[0] < 2:
            raise InvalidPackingError(f"a packing needs at least 2 grains, got {pos.shape[0]}")
        if np.any(radii <= 0):
            raise InvalidPackingError(f"radii must be positive (min {float(radii.min()):g})")
        if np.any(box <= 0):
            raise InvalidPackingError(f"box lengths must be positive, got {box.tolist()}")
        if not (np.isfinite(self.k) and self.k > 0):
            raise InvalidPackingError(f"spring constant k must be positive, got {self.k!r}")
        extra = _ellipse_arrays(self.aspect_ratios, self.angles, pos.shape)
        model = self.grain_model
        if model is None:
            model = default_grain_model(dim, extra is not None)
        elif not isinstance(model, GrainModel):
            raise InvalidPackingError(f"grain_model must be a GrainModel, got"
                                      f" {type(model).__name__}")
        if model.dim != dim:
            raise InvalidPackingError(f"grain model {model.name!r} is {model.dim}D; the"
                                      f" positions are {dim}D")
        if (extra is not None) != bool(model.grain_arrays):
            raise InvalidPackingError(
                f"{model.name} grains need the arrays {list(model.grain_arrays)}; given:"
                f" {['aspect_ratios', 'angles'] if extra else []}")
        object.__setattr__(self, "grain_model", model)
        table = self.contact_forces
        if table is not None and not isinstance(table, ContactForces):
            raise InvalidPackingError(f"contact_forces must be a ContactForces, got"
                                      f" {type(table).__name__}")
        if (table is not None) != model.lists_contacts:
            raise InvalidPackingError(
                f"{model.name} grains {'need' if model.lists_contacts else 'take no'} listed"
                f" contact forces (contact_forces)")
        if table is not None and table.n and int(table.j.max()) >= pos.shape[0]:
            raise InvalidPackingError(f"contact_forces names grain {int(table.j.max())}; the"
                                      f" packing has {pos.shape[0]}")
        if table is not None and table.fixed is not None and len(table.fixed) \
                and int(table.fixed[-1]) >= pos.shape[0]:
            raise InvalidPackingError(f"contact_forces fixes grain {int(table.fixed[-1])};"
                                      f" the packing has {pos.shape[0]}")
        reach = radii * extra[0] if extra else radii
        if box.min() <= 4.0 * reach.max():
            raise InvalidPackingError(
                f"box {box.tolist()} is too small: min(L) must exceed twice the largest contact"
                f" distance ({4.0 * reach.max():g}) for minimum-image contacts"
            )
        pos = wrap_positions(pos, box)
        tree = cKDTree(pos, boxsize=box)
        same = tree.query_pairs(0.0, output_type="ndarray")
        if len(same):
            a, b = same[0]
            raise InvalidPackingError(
                f"{len(same)} pair(s) of coincident centres, e.g. grains {a} and {b}"
            )
        arrays = [("positions", pos), ("radii", radii), ("box", box)]
        if extra:
            arrays += [("aspect_ratios", extra[0]), ("angles", extra[1])]
        for name, arr in arrays:
            arr = np.ascontiguousarray(arr)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "k", float(self.k))
        object.__setattr__(self, "metadata", dict(self.metadata))
        model.validate(self)

    @property
    def n(self) -> int:
        """Number of grains N (rattlers included)."""
        return int(self.positions.shape[0])

    @property
    def dim(self) -> int:
        """Space dimension d (2: disks, 3: spheres)."""
        return int(self.positions.shape[1])

    @property
    def grains(self) -> GrainModel:
        """The grain model (:mod:`rigidpts.grains`): rows, unknowns, contact geometry."""
        return self.grain_model  # type: ignore[return-value]  # set in __post_init__

    @property
    def shape(self) -> str:
        """The grain model's name: ``"disk"``, ``"sphere"`` or ``"ellipse"`` (one of
        :data:`SHAPES`), or a registered model's."""
        return self.grains.name

    @property
    def rows_per_grain(self) -> int:
        """Force-balance rows of one grain in ``A``: ``d`` (central forces: x, y[, z]) for
        disks and spheres, 3 (x, y and the torque) for ellipses, even at aspect ratio 1,
        where the torque row is identically zero."""
        return self.grains.rows_per_grain

    @property
    def unknowns_per_contact(self) -> int:
        """Force unknowns per contact (columns of ``A`` per contact): 1 for normal forces."""
        return self.grains.unknowns_per_contact

    @property
    def semi_axes(self) -> NDArray[np.float64]:
        """Semi-major and semi-minor axis of each grain, shape (N, 2); ``(R, R)`` for
        disks and spheres."""
        return self.grains.semi_axes(self)

    @property
    def reach(self) -> NDArray[np.float64]:
        """Radius of the circle (sphere) that bounds each grain: the semi-major axis."""
        return self.semi_axes[:, 0]

    @property
    def volume(self) -> float:
        """Box volume: the area ``Lx * Ly`` in 2D, ``Lx * Ly * Lz`` in 3D."""
        return float(np.prod(self.box))

    @property
    def phi(self) -> float:
        """Packing fraction: total grain area (volume) over box area (volume)."""
        return self.grains.packing_fraction(self)

    def with_positions(self, positions: ArrayLike, **metadata: Any) -> Packing:
        """A packing with the same radii and box, new positions and updated metadata."""
        return Packing(positions, self.radii, self.box, self.k, {**self.metadata, **metadata},
                       self.aspect_ratios, self.angles, self.grain_model)

    def with_state(self, positions: ArrayLike, angles: ArrayLike | None,
                   **metadata: Any) -> Packing:
        """A packing with the same grains and box, new positions and (ellipses) angles."""
        return Packing(positions, self.radii, self.box, self.k, {**self.metadata, **metadata},
                       self.aspect_ratios, angles, self.grain_model)

    def scaled_to_phi(self, phi: float, **metadata: Any) -> Packing:
        """Affinely rescale positions and box (radii fixed) to packing fraction ``phi``."""
        if not (np.isfinite(phi) and phi > 0):
            raise InvalidPackingError(f"packing fraction must be positive, got {phi!r}")
        ratio = self.phi / phi
        factor = np.sqrt(ratio) if self.dim == 2 else np.cbrt(ratio)
        return Packing(
            self.positions * factor, self.radii, self.box * factor, self.k,
            {**self.metadata, **metadata}, self.aspect_ratios, self.angles, self.grain_model,
        )


def require_dim(packing: Packing, dim: int, what: str) -> None:
    """Raise :class:`InvalidPackingError` unless ``packing.dim == dim``.

    For the stages that exist in one dimension only so far (``what`` names the stage).

    Examples
    --------
    >>> p = Packing([[0.5, 0.5, 0.5], [1.4, 0.5, 0.5]], [0.5, 0.5], [3.0, 3.0, 3.0])
    >>> p.dim, round(p.phi, 4)
    (3, 0.0388)
    >>> require_dim(p, 2, "the pebble game")
    Traceback (most recent call last):
    ...
    rigidpts.errors.InvalidPackingError: the pebble game needs a 2D packing; this one is 3D
    """
    if packing.dim != dim:
        raise InvalidPackingError(f"{what} needs a {dim}D packing; this one is {packing.dim}D")


def require_shape(packing: Packing, shapes: tuple[str, ...], what: str) -> None:
    """Raise :class:`InvalidPackingError` unless ``packing.shape`` is one of ``shapes``.

    For the stages that exist for some grain shapes only (``what`` names the stage).

    Examples
    --------
    >>> e = Packing([[0.5, 0.5], [2.0, 0.5]], [0.5, 0.5], [4.0, 4.0],
    ...             aspect_ratios=[1.5, 1.5], angles=[0.0, 1.0])
    >>> require_shape(e, ("disk",), "the pebble game")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rigidpts.errors.InvalidPackingError: the pebble game needs disk grains; this packing has...
    """
    if packing.shape not in shapes:
        raise InvalidPackingError(f"{what} needs {' or '.join(shapes)} grains; this packing"
                                  f" has {packing.shape} grains")


def require_grains(packing: Packing, model: type[GrainModel], what: str) -> None:
    """Raise :class:`InvalidPackingError` unless the packing's grain model is a ``model``.

    For the stages that exist for one grain model only (``what`` names the stage).

    Examples
    --------
    >>> from rigidpts.grains import Ellipses
    >>> p = Packing([[0.5, 0.5], [1.4, 0.5]], [0.5, 0.5], [3.0, 3.0])
    >>> require_grains(p, Ellipses, "the ellipse energy")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rigidpts.errors.InvalidPackingError: the ellipse energy needs Ellipses grains; this ...
    """
    if not isinstance(packing.grains, model):
        raise InvalidPackingError(f"{what} needs {model.__name__} grains; this packing has"
                                  f" {packing.shape} grains")


def _ellipse_arrays(aspect_ratios: ArrayLike | None, angles: ArrayLike | None,
                    shape: tuple[int, int]) -> tuple[NDArray, NDArray] | None:
    """Validated ``(aspect_ratios, angles)`` of an ellipse packing, or None for round grains."""
    if aspect_ratios is None and angles is None:
        return None
    if aspect_ratios is None or angles is None:
        raise InvalidPackingError("ellipses need both aspect_ratios and angles (or neither)")
    if shape[1] != 2:
        raise InvalidPackingError(f"ellipses are two-dimensional; positions have shape {shape}")
    asp = _as_real_array("aspect_ratios", aspect_ratios, 1)
    ang = _as_real_array("angles", angles, 1)
    for name, arr in (("aspect_ratios", asp), ("angles", ang)):
        if arr.shape[0] != shape[0]:
            raise InvalidPackingError(f"{name} has {arr.shape[0]} entries but positions has"
                                      f" {shape[0]} rows")
    return asp, ang
