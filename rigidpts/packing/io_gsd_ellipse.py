"""The ellipse parts of the GSD format (:mod:`rigidpts.packing.io_gsd`).

Writing
-------
An ellipse packing (2D, ``dimensions = 2``) is written like a disk packing plus, for viewers:

- ``particles/orientation``: float32 quaternions ``(w, x, y, z) = (cos t/2, 0, 0, sin t/2)``,
  the rotation by the angle ``t`` about z, which takes the body x axis onto the major axis
  (:func:`z_rotation_quaternions`);
- one type per distinct (semi-minor axis, aspect ratio), named ``A``, ``B``, ..., ``Z``,
  ``AA``, ... , with ``particles/type_shapes`` ``{"type": "Ellipsoid", "a": major,
  "b": minor, "c": minor}`` (:func:`set_ellipse_types`);
- ``particles/diameter = 2 * major`` (the bounding circle; ``2 R`` for disks).

The exact state gains the float64 chunks ``log/rigidpts/aspect_ratios`` and
``log/rigidpts/angles`` (:func:`ellipse_log`), which the reader prefers. In a file whose
frame 0 is an ellipse frame, a disk frame states empty shapes and identity orientations
(:func:`clear_ellipse_types`), since the schema would otherwise inherit frame 0's.

Reading
-------
A frame whose used types have ``Ellipsoid`` shapes is an ellipse frame
(:func:`ellipse_shapes`); without the float64 state it is read from the float32 chunks.
With it, the float32 shapes and orientations must agree with the exact state
(:func:`ellipses_agree`). See ``docs/files.md``, section "Ellipses".
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import gsd.hoomd
import numpy as np
from numpy.typing import NDArray

from rigidpts.errors import PackingFormatError
from rigidpts.packing.model import Packing

__all__ = [
    "z_rotation_quaternions",
    "set_ellipse_types",
    "clear_ellipse_types",
    "ellipse_log",
    "ellipse_shapes",
    "decode_shapes",
    "z_angles",
    "ellipses_agree",
]

_ANGLE_TOL = 1e-6  # float32 quaternion vs float64 angle (radians); x, y parts relative to |q|

#: ``standard(name, per_particle_n=None)``: a standard chunk of the frame being read (with
#: the schema's fallback to frame 0), or None if absent.
StandardChunk = Callable[..., Any]


def z_rotation_quaternions(angles: NDArray) -> NDArray[np.float32]:
    """HOOMD orientations ``(w, x, y, z) = (cos(t/2), 0, 0, sin(t/2))``, float32, (N, 4).

    The rotation by ``t`` about the z axis: it takes the body x axis (the ``a`` semi-axis of
    an ``Ellipsoid`` type shape) onto ``(cos t, sin t)``, the major axis of the ellipse.

    Examples
    --------
    >>> z_rotation_quaternions(np.array([0.0, np.pi])).round(6).tolist()
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    """
    half = 0.5 * np.asarray(angles, dtype=np.float64)
    q = np.zeros((half.shape[0], 4))
    q[:, 0], q[:, 3] = np.cos(half), np.sin(half)
    return q.astype(np.float32)


def _type_name(i: int) -> str:
    """``A``, ``B``, ..., ``Z``, ``AA``, ``AB``, ... (spreadsheet columns).

    Examples
    --------
    >>> [_type_name(i) for i in (0, 1, 25, 26, 27, 701, 702)]
    ['A', 'B', 'Z', 'AA', 'AB', 'ZZ', 'AAA']
    """
    name = ""
    i += 1
    while i:
        i, r = divmod(i - 1, 26)
        name = chr(ord("A") + r) + name
    return name


def set_ellipse_types(frame: gsd.hoomd.Frame, p: Packing) -> None:
    """One type per distinct (semi-minor axis, aspect ratio), with its Ellipsoid shape.

    Sets ``types``, ``typeid``, ``type_shapes`` and ``orientation`` of ``frame.particles``
    for the ellipse packing ``p``.

    Parameters
    ----------
    frame : gsd.hoomd.Frame
        The frame being built.
    p : Packing
        An ellipse packing.

    Examples
    --------
    >>> frame = gsd.hoomd.Frame()
    >>> set_ellipse_types(frame, overlapping_ellipse_packing(6, 6.0, seed=0, aspect=2.0))
    >>> frame.particles.types, frame.particles.type_shapes[1]
    (['A', 'B'], {'type': 'Ellipsoid', 'a': 1.4, 'b': 0.7, 'c': 0.7})
    """
    kinds, typeid = np.unique(
        np.column_stack([p.radii, p.aspect_ratios]), axis=0, return_inverse=True
    )
    frame.particles.types = [_type_name(i) for i in range(len(kinds))]
    frame.particles.typeid = typeid.reshape(-1).astype(np.uint32)
    frame.particles.type_shapes = [
        {"type": "Ellipsoid", "a": float(b * ratio), "b": float(b), "c": float(b)}
        for b, ratio in kinds
    ]
    frame.particles.orientation = z_rotation_quaternions(p.angles)


def clear_ellipse_types(frame: gsd.hoomd.Frame, n: int) -> None:
    """Empty type shapes and identity orientations for a round frame after an ellipse one.

    The schema would otherwise fall back to frame 0's shapes and orientations. Call after
    ``frame.particles.types`` is set.

    Parameters
    ----------
    frame : gsd.hoomd.Frame
        The frame being built.
    n : int
        The number of particles.
    """
    frame.particles.type_shapes = [{} for _ in frame.particles.types]
    frame.particles.orientation = z_rotation_quaternions(np.zeros(n))


def ellipse_log(p: Packing) -> dict[str, NDArray]:
    """The float64 log chunks of the ellipse state: ``rigidpts/aspect_ratios``, ``/angles``.

    Parameters
    ----------
    p : Packing
        An ellipse packing.

    Returns
    -------
    dict
        Chunk name (without the ``log/`` prefix) to contiguous float64 array, in this order.
    """
    return {
        "rigidpts/aspect_ratios": np.ascontiguousarray(p.aspect_ratios, dtype=np.float64),
        "rigidpts/angles": np.ascontiguousarray(p.angles, dtype=np.float64),
    }


def ellipse_shapes(
    standard: StandardChunk, where: str, n: int, dim: int, diameter: NDArray
) -> tuple[NDArray, NDArray, NDArray] | None:
    """``(semi-major, semi-minor, angle)`` per particle from the type shapes and the
    orientations, if some type in use has an ``Ellipsoid`` shape; else None.

    In such a frame a type without a shape (``{}``) is a circle of the particle's
    diameter and a ``Sphere`` one a circle of the shape's diameter (aspect ratio 1); any
    other shape is refused. An Ellipsoid with ``b > a`` has its major axis along the
    body y axis: the angle is then the quaternion's plus pi/2. ``c`` is not used.

    Parameters
    ----------
    standard : callable
        ``standard(name, per_particle_n=None)``: the frame's standard chunk ``name`` (with
        the schema's fallback to frame 0), or None.
    where : str
        ``"<path>, frame <i>"``, the prefix of error messages.
    n : int
        The number of particles.
    dim : int
        ``configuration/dimensions``.
    diameter : ndarray
        ``particles/diameter``, shape (N,).

    Raises
    ------
    PackingFormatError
        Malformed shapes, type ids or orientations, Ellipsoids in 3D, or other shapes.
    """
    chunk = standard("particles/type_shapes")
    if chunk is None:
        return None
    shapes = decode_shapes(where, chunk)
    typeid = standard("particles/typeid", n)
    typeid = np.zeros(n, np.uint32) if typeid is None else typeid
    if typeid.shape != (n,) or typeid.dtype.kind not in "iu":
        raise PackingFormatError(f"{where}: particles/typeid must have N = {n} entries")
    used = [int(t) for t in np.unique(typeid)]
    shape_of = {t: shapes[t] if t < len(shapes) else {} for t in used}
    if not any(shape.get("type") == "Ellipsoid" for shape in shape_of.values()):
        return None
    if dim != 2:
        raise PackingFormatError(
            f"{where}: a {dim}D frame with Ellipsoid type shapes; rigidpts has ellipses"
            " (2D) but no ellipsoids"
        )
    major = diameter.astype(np.float64) / 2.0
    minor = major.copy()
    angles = z_angles(standard("particles/orientation", n), where, n)
    for t, shape in shape_of.items():
        sel = typeid == t
        kind = shape.get("type")
        if kind == "Ellipsoid":
            a, b = (_length(where, t, shape, key) for key in ("a", "b"))
            major[sel], minor[sel] = max(a, b), min(a, b)
            if b > a:
                angles[sel] += np.pi / 2
        elif kind == "Sphere":
            major[sel] = minor[sel] = _length(where, t, shape, "diameter") / 2.0
        elif shape:
            raise PackingFormatError(
                f"{where}: type {t} has shape {kind!r}; a frame with Ellipsoid type shapes"
                " may mix only Ellipsoid, Sphere and shapeless types"
            )
    return major, minor, angles


def decode_shapes(where: str, chunk: NDArray) -> list[dict[str, Any]]:
    """The ``particles/type_shapes`` chunk (NUL-padded JSON rows) as a list of dicts.

    Examples
    --------
    >>> decode_shapes("f", np.array([list(b'{"type": "Sphere"}\\0'), [0] * 19], np.int8))
    [{'type': 'Sphere'}, {}]
    """
    if chunk.ndim != 2 or chunk.dtype.itemsize != 1:
        raise PackingFormatError(f"{where}: malformed chunk particles/type_shapes")
    shapes = []
    for row in chunk.view(np.uint8):
        try:
            text = row.tobytes().split(b"\0", 1)[0].decode("utf-8")
            shape = json.loads(text) if text else {}
        except ValueError as exc:  # UnicodeDecodeError, JSONDecodeError
            raise PackingFormatError(
                f"{where}: malformed chunk particles/type_shapes: {exc}") from exc
        if not isinstance(shape, dict):
            raise PackingFormatError(
                f"{where}: particles/type_shapes entries must be JSON objects")
        shapes.append(shape)
    return shapes


def _length(where: str, t: int, shape: dict[str, Any], key: str) -> float:
    """The positive finite length ``shape[key]`` of type ``t``'s shape."""
    value = shape.get(key)
    real = isinstance(value, int | float) and not isinstance(value, bool)
    if not real or not np.isfinite(value) or value <= 0:
        raise PackingFormatError(
            f"{where}: the {shape.get('type')} shape of type {t} needs a positive {key!r},"
            f" got {value!r}"
        )
    return float(value)


def z_angles(q: NDArray | None, where: str, n: int) -> NDArray:
    """Rotation angles about z of ``particles/orientation`` (schema default: identity).

    Parameters
    ----------
    q : ndarray or None
        The orientation chunk, (N, 4) floats, or None if absent.
    where : str
        The prefix of error messages.
    n : int
        The number of particles.

    Examples
    --------
    >>> z_angles(z_rotation_quaternions(np.array([0.5, -1.0])), "f", 2).round(6).tolist()
    [0.5, -1.0]
    """
    if q is None:
        return np.zeros(n)
    if q.shape != (n, 4) or q.dtype.kind != "f":
        raise PackingFormatError(f"{where}: particles/orientation must be (N, 4) floats")
    q = q.astype(np.float64)
    norm = np.linalg.norm(q, axis=1)
    if not np.all(np.isfinite(norm)) or np.any(norm == 0):
        raise PackingFormatError(
            f"{where}: particles/orientation holds zero or non-finite quaternions")
    tilted = np.flatnonzero(np.hypot(q[:, 1], q[:, 2]) > _ANGLE_TOL * norm)
    if len(tilted):
        raise PackingFormatError(
            f"{where}: particles/orientation of particle {tilted[0]} is not a rotation about"
            " z; a 2D ellipse needs (cos t/2, 0, 0, sin t/2)"
        )
    return 2.0 * np.arctan2(q[:, 3], q[:, 0])


def ellipses_agree(
    p: Packing, shapes: tuple[NDArray, NDArray, NDArray] | None, rel_tol: float
) -> bool:
    """Whether the float32 shapes (from :func:`ellipse_shapes`) match the exact packing.

    ``shapes`` must be None exactly when ``p`` is not an ellipse packing; otherwise the
    semi-axes must agree to ``rel_tol`` and the angles (modulo pi) to 1e-6 rad.
    """
    if (shapes is None) != (p.aspect_ratios is None):
        return False
    if shapes is None:
        return True
    major, minor, angles = shapes
    return bool(np.all(np.abs(major - p.reach) <= rel_tol * p.reach)
                and np.all(np.abs(minor - p.radii) <= rel_tol * p.radii)
                and np.all(np.abs(np.sin(angles - p.angles)) <= _ANGLE_TOL))
