"""GSD trajectories (HOOMD-blue schema), one frame per packing, float64 kept losslessly.

The standard HOOMD chunks are written for other tools (box-centred float32 positions,
``diameter = 2 R``, types ``A`` small / ``B`` large; disks with Lz = 0, ``dimensions = 2``
and z = 0, spheres with ``dimensions = 3`` and the box ``Lx, Ly, Lz``). Because float32
destroys mechanical equilibrium near jamming, every frame also carries the exact float64
state in ``log/rigidpts/*`` chunks, which the reader prefers. Frames without them (files from
HOOMD) are read from the float32 chunks with a :class:`PrecisionWarning`.

**Ellipses** (2D) add float32 quaternions, ``Ellipsoid`` type shapes and the float64
``log/rigidpts/aspect_ratios`` and ``angles``; that part of the format lives in
:mod:`rigidpts.packing.io_gsd_ellipse`. Disk and sphere frames are written exactly as before.
See ``docs/files.md``.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import Any

import gsd.fl
import gsd.hoomd
import numpy as np
from numpy.typing import NDArray

from rigidpts.errors import PackingFormatError
from rigidpts.packing._io_common import (
    CONTACT_KEYS,
    ELLIPSE_KEYS,
    FORMAT_VERSION,
    GRAIN_MODEL_KEY,
    OPTIONAL_CONTACT_KEYS,
    PrecisionWarning,
    atomic_write,
    check_packings,
    contact_force_values,
    contact_forces_from,
    decode_scalar,
    encode_scalar,
    make_packing,
    resolve_frame,
    storable_metadata,
    stored_model_name,
    warn_force_balance,
)
from rigidpts.packing.io_gsd_ellipse import (
    clear_ellipse_types,
    ellipse_log,
    ellipse_shapes,
    ellipses_agree,
    set_ellipse_types,
    z_rotation_quaternions,
)
from rigidpts.packing.model import Packing

__all__ = [
    "PrecisionWarning",
    "box_centred_float32",
    "z_rotation_quaternions",
    "load_gsd_packing",
    "load_gsd_packings",
    "save_gsd_packing",
    "save_gsd_packings",
]

_NS = "log/rigidpts/"  # chunk-name prefix of the float64 state
_META = "meta/"  # metadata values live under log/rigidpts/meta/<key>
_POSITION_TOL = 1e-6  # float32 vs float64 agreement, relative to max(L)


def box_centred_float32(positions: NDArray, box: NDArray) -> NDArray[np.float32]:
    """Positions in ``[0, L)`` as HOOMD float32 coordinates in ``[-L32/2, L32/2)``.

    ``L32`` is the float32 box written to ``configuration/box``; a coordinate that rounds
    onto the upper face is moved to the lower one, so HOOMD accepts every particle.

    Examples
    --------
    >>> box_centred_float32(np.array([[0.0, 2.999999999]]), np.array([3.0, 3.0])).tolist()
    [[-1.5, -1.5]]
    """
    box32 = np.asarray(box, dtype=np.float32)
    half = box32 / np.float32(2)
    c32 = (np.asarray(positions, dtype=np.float64) - box / 2.0).astype(np.float32)
    c32 = np.where(c32 >= half, c32 - box32, c32)
    return np.where(c32 < -half, c32 + box32, c32).astype(np.float32)


def _has_orientations(p: Packing) -> bool:
    """The packing carries aspect ratios and angles: HOOMD type shapes and orientations."""
    return p.grains.grain_arrays == ELLIPSE_KEYS


def _frame(p: Packing, step: int, after_ellipse: bool = False) -> gsd.hoomd.Frame:
    """The GSD frame of ``p``; ``after_ellipse``: frame 0 of the file is an ellipse frame, so
    a round frame states its (absent) shapes and orientations instead of inheriting them."""
    frame = gsd.hoomd.Frame()
    frame.configuration.step = step
    frame.configuration.dimensions = p.dim
    lz = p.box[2] if p.dim == 3 else 0.0
    frame.configuration.box = [p.box[0], p.box[1], lz, 0.0, 0.0, 0.0]
    frame.particles.N = p.n
    position = np.zeros((p.n, 3), dtype=np.float32)
    position[:, :p.dim] = box_centred_float32(p.positions, p.box)
    frame.particles.position = position
    frame.particles.diameter = (2.0 * p.reach).astype(np.float32)  # 2 R for disks, spheres
    sizes = np.unique(p.radii)
    oriented = _has_orientations(p)
    if oriented:
        set_ellipse_types(frame, p)
    elif len(sizes) <= 2:
        frame.particles.types = ["A", "B"][: len(sizes)]
        frame.particles.typeid = np.searchsorted(sizes, p.radii).astype(np.uint32)
    else:  # polydisperse: one type, the sizes live in the diameters
        frame.particles.types = ["A"]
        frame.particles.typeid = np.zeros(p.n, dtype=np.uint32)
    if after_ellipse and not oriented:  # the schema would fall back to frame 0's
        clear_ellipse_types(frame, p.n)
    log: dict[str, NDArray] = {
        "rigidpts/format_version": np.array([FORMAT_VERSION], dtype=np.int64),
        "rigidpts/positions": np.ascontiguousarray(p.positions, dtype=np.float64),
        "rigidpts/radii": np.ascontiguousarray(p.radii, dtype=np.float64),
        "rigidpts/box": np.ascontiguousarray(p.box, dtype=np.float64),
    }
    if oriented:
        log.update(ellipse_log(p))
    for key, arr in contact_force_values(p).items():  # GSD has no bool chunks: uint8
        arr = arr.astype(np.uint8) if arr.dtype.kind == "b" else arr
        log["rigidpts/" + key] = np.ascontiguousarray(arr.reshape(-1))
    log["rigidpts/k"] = np.array([p.k], dtype=np.float64)
    model = stored_model_name(p)
    if model is not None:
        log["rigidpts/" + GRAIN_MODEL_KEY] = np.frombuffer(model.encode("utf-8"), dtype=np.uint8)
    types: dict[str, str] = {}
    for key, value in storable_metadata(p).items():
        arr = encode_scalar(key, value)
        if arr.dtype.kind == "U":
            types[key], chunk = "str", np.frombuffer(str(arr).encode("utf-8"), dtype=np.uint8)
        elif arr.dtype.kind == "b":
            types[key], chunk = "bool", arr.astype(np.uint8).reshape(1)
        else:
            native = arr.astype(arr.dtype.newbyteorder("="))
            types[key], chunk = native.dtype.name, native.reshape(1)
        log["rigidpts/" + _META + key] = chunk
    log["rigidpts/metadata"] = np.frombuffer(json.dumps(types).encode("utf-8"), dtype=np.uint8)
    frame.log = log
    return frame


def save_gsd_packings(path: str | os.PathLike[str], packings: Sequence[Packing]) -> None:
    """Write packings as the frames of a HOOMD GSD file (atomically).

    Examples
    --------
    >>> import tempfile, os
    >>> p = Packing([[0.5, 0.5], [1.5, 0.5]], [0.5, 0.7], [3.0, 3.0], metadata={"dphi": 1e-3})
    >>> with tempfile.TemporaryDirectory() as d:
    ...     save_gsd_packings(os.path.join(d, "t.gsd"), [p, p])
    ...     with gsd.hoomd.open(os.path.join(d, "t.gsd")) as t:
    ...         len(t), t[0].particles.types, t[0].log["rigidpts/meta/dphi"].tolist()
    (2, ['A', 'B'], [0.001])
    """
    packings = check_packings(packings)
    after_ellipse = _has_orientations(packings[0])
    frames = [_frame(p, i, after_ellipse and i > 0) for i, p in enumerate(packings)]

    def write(tmp: Path) -> None:
        with gsd.hoomd.open(os.fspath(tmp), mode="w") as traj:
            for frame in frames:
                traj.append(frame)

    atomic_write(path, write)


def save_gsd_packing(path: str | os.PathLike[str], packing: Packing) -> None:
    """Write one packing as a one-frame GSD file (atomically)."""
    save_gsd_packings(path, [packing])


class _Trajectory:
    """An open GSD file (read with :mod:`gsd.fl`); frames are built on demand.

    ``gsd.hoomd`` is not used for reading: it substitutes frame 0's log chunks for missing
    ones (so a HOOMD frame appended to a rigidpts file would inherit stale float64 state) and
    fails on log chunks present in a later frame only. The few standard chunks needed are
    read here with the schema's fallback rules (this frame, else frame 0, else the default).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = os.fspath(path)
        with open(self.path, "rb"):  # FileNotFoundError etc. propagate unchanged
            pass
        try:
            self.file = gsd.fl.open(self.path, mode="r")
        except (RuntimeError, ValueError, OSError) as exc:
            raise PackingFormatError(
                f"{self.path} is not a readable HOOMD GSD file: {exc}"
            ) from exc
        version = tuple(self.file.schema_version)
        if self.file.schema != "hoomd" or not (1, 0) <= version < (3, 0):
            self.file.close()
            raise PackingFormatError(
                f"{self.path} is not a readable HOOMD GSD file: schema {self.file.schema!r}"
                f" version {version}"
            )
        if self.file.nframes == 0:
            self.file.close()
            raise PackingFormatError(f"{self.path} holds no frames")
        self.imprecise: list[int] = []

    def __len__(self) -> int:
        return int(self.file.nframes)

    def __enter__(self) -> _Trajectory:
        return self

    def __exit__(self, *exc: object) -> None:
        self.file.close()

    def _read(self, index: int, name: str) -> NDArray:
        try:
            return self.file.read_chunk(frame=index, name=name)
        except Exception as exc:
            raise PackingFormatError(
                f"{self.path}, frame {index}: chunk {name} cannot be read: {exc}"
            ) from exc

    def _standard(self, index: int, name: str, per_particle_n: int | None = None) -> Any:
        """A standard chunk of frame ``index``, else of frame 0 (same N), else None."""
        if self.file.chunk_exists(frame=index, name=name):
            return self._read(index, name)
        if index and self.file.chunk_exists(frame=0, name=name):
            if per_particle_n is None or per_particle_n == self._n(0):
                return self._read(0, name)
        return None

    def _scalar(self, index: int, name: str, default: int) -> int:
        chunk = self._standard(index, name)
        if chunk is None:
            return default
        if chunk.shape != (1,) or chunk.dtype.kind not in "iu":
            raise PackingFormatError(f"{self.path}, frame {index}: malformed chunk {name}")
        return int(chunk[0])

    def _n(self, index: int) -> int:
        return self._scalar(index, "particles/N", 0)

    def _has(self, index: int, name: str) -> bool:
        return bool(self.file.chunk_exists(frame=index, name=_NS + name))

    def _chunk(self, index: int, name: str) -> NDArray:
        return self._read(index, _NS + name)

    def packing(self, index: int) -> Packing:
        where = f"{self.path}, frame {index}"
        box = self._standard(index, "configuration/box")
        box6 = np.array([1, 1, 1, 0, 0, 0] if box is None else box, dtype=np.float64)
        if box6.shape != (6,):
            raise PackingFormatError(f"{where}: configuration/box must have 6 entries")
        dim = self._scalar(index, "configuration/dimensions", 3)  # schema default 3
        if dim not in (2, 3):
            raise PackingFormatError(
                f"{where}: configuration/dimensions is {dim}; rigidpts reads 2D and 3D"
                " packings"
            )
        if dim == 3 and not box6[2] > 0.0:
            raise PackingFormatError(
                f"{where}: configuration/dimensions is 3 but Lz = {box6[2]:g}; a 2D frame"
                " needs dimensions = 2, a 3D one Lz > 0"
            )
        tilts = box6[3:] if dim == 3 else box6[3:4]  # xz, yz act on z only
        if np.any(tilts != 0.0):
            raise PackingFormatError(
                f"{where}: tilted box (xy, xz, yz = {box6[3:].tolist()}) is not supported")
        n = self._n(index)
        position = self._standard(index, "particles/position", n)
        position = np.zeros((n, 3), np.float32) if position is None else position
        if position.shape != (n, 3):
            raise PackingFormatError(f"{where}: particles/position must be (N, 3)")
        if dim == 2 and np.any(position[:, 2] != 0):
            raise PackingFormatError(
                f"{where}: particles/position must have z = 0 in a 2D frame")
        diameter = self._standard(index, "particles/diameter", n)
        diameter = np.ones(n, np.float32) if diameter is None else diameter
        if diameter.shape != (n,):
            raise PackingFormatError(f"{where}: particles/diameter must have N = {n} entries")
        shapes = ellipse_shapes(partial(self._standard, index), where, n, dim, diameter)
        if self._has(index, "format_version") or self._has(index, "positions"):
            return self._exact(index, where, box6[:dim], position, diameter, shapes)
        self.imprecise.append(index)
        box = box6[:dim]
        positions = position[:, :dim].astype(np.float64) + box / 2.0
        if shapes is None:
            return make_packing(where, positions, diameter.astype(np.float64) / 2.0, box, None,
                                {})
        major, minor, angles = shapes
        return make_packing(where, positions, minor, box, None, {}, major / minor, angles)

    def _exact(
        self, index: int, where: str, box32: NDArray, position: NDArray, diameter: NDArray,
        shapes: tuple[NDArray, NDArray, NDArray] | None,
    ) -> Packing:
        required = ("format_version", "positions", "radii", "box")
        missing = [name for name in required if not self._has(index, name)]
        if missing:
            raise PackingFormatError(f"{where}: incomplete rigidpts state, missing {missing}")
        version = self._chunk(index, "format_version")
        if version.shape != (1,) or version.dtype.kind not in "iu":
            raise PackingFormatError(f"{where}: malformed {_NS}format_version")
        if int(version[0]) != FORMAT_VERSION:
            raise PackingFormatError(
                f"{where}: unknown format_version {int(version[0])}; this rigidpts reads"
                f" version {FORMAT_VERSION}"
            )
        k = self._chunk(index, "k") if self._has(index, "k") else None
        if k is not None:
            k = k.reshape(()) if k.shape == (1,) else k
        extra = [self._chunk(index, n) if self._has(index, n) else None for n in ELLIPSE_KEYS]
        model = None
        if self._has(index, GRAIN_MODEL_KEY):
            try:
                model = self._chunk(index, GRAIN_MODEL_KEY).tobytes().decode("utf-8")
            except UnicodeDecodeError as exc:
                raise PackingFormatError(f"{where}: malformed {_NS}{GRAIN_MODEL_KEY}") from exc
        listed = {key: self._chunk(index, key)
                  for key in (*CONTACT_KEYS, *OPTIONAL_CONTACT_KEYS) if self._has(index, key)}
        if "contact_sliding" in listed:
            listed["contact_sliding"] = listed["contact_sliding"].astype(bool)
        if "contact_slide_tol" in listed:
            listed["contact_slide_tol"] = listed["contact_slide_tol"].reshape(())
        packing = make_packing(
            where,
            self._chunk(index, "positions"),
            self._chunk(index, "radii"),
            self._chunk(index, "box"),
            k,
            self._metadata(index, where),
            *extra,
            model,
            contact_forces_from(where, listed),
        )
        self._check_agreement(where, packing, box32, position, diameter, shapes)
        return packing

    def _metadata(self, index: int, where: str) -> dict[str, Any]:
        if not self._has(index, "metadata"):
            return {}
        try:
            types = json.loads(self._chunk(index, "metadata").tobytes().decode("utf-8"))
        except ValueError as exc:  # includes UnicodeDecodeError and JSONDecodeError
            raise PackingFormatError(f"{where}: malformed {_NS}metadata: {exc}") from exc
        if not isinstance(types, dict):
            raise PackingFormatError(f"{where}: {_NS}metadata must be a JSON object")
        metadata: dict[str, Any] = {}
        for key, tag in types.items():
            name = _META + key
            if not self._has(index, name):
                raise PackingFormatError(f"{where}: missing metadata chunk {_NS}{name}")
            chunk = self._chunk(index, name)
            if tag == "str" and chunk.dtype == np.uint8:
                try:
                    arr = np.array(chunk.tobytes().decode("utf-8"), dtype=np.str_)
                except UnicodeDecodeError as exc:
                    raise PackingFormatError(f"{where}: {_NS}{name} is not UTF-8") from exc
            elif tag == "bool" and chunk.shape == (1,) and chunk[0] in (0, 1):
                arr = chunk.astype(np.bool_).reshape(())
            elif chunk.shape == (1,) and chunk.dtype.name == tag:
                arr = chunk.reshape(())
            else:
                raise PackingFormatError(
                    f"{where}: metadata chunk {_NS}{name} ({chunk.dtype}, {chunk.shape}) does"
                    f" not match its declared type {tag!r}"
                )
            metadata[key] = decode_scalar(where, key, arr)
        return metadata

    @staticmethod
    def _check_agreement(
        where: str, p: Packing, box32: NDArray, position: NDArray, diameter: NDArray,
        shapes: tuple[NDArray, NDArray, NDArray] | None,
    ) -> None:
        """The float64 state must describe the same packing as the standard chunks."""
        diameter = diameter.astype(np.float64)
        if p.dim != len(box32):
            raise PackingFormatError(
                f"{where}: the float64 state {_NS}* is {p.dim}D but configuration/dimensions"
                f" says {len(box32)}D; the frame was modified by another program after"
                " rigidpts wrote it"
            )
        ok = position.shape[0] == p.n and diameter.shape == (p.n,)
        ok = ok and bool(np.all(np.abs(box32 - p.box) <= _POSITION_TOL * p.box))
        ok = ok and bool(np.all(np.abs(diameter - 2 * p.reach) <= _POSITION_TOL * 2 * p.reach))
        ok = ok and ellipses_agree(p, shapes, _POSITION_TOL)
        if ok:
            delta = position[:, :p.dim].astype(np.float64) + p.box / 2.0 - p.positions
            delta -= np.round(delta / p.box) * p.box
            ok = bool(np.all(np.abs(delta) <= _POSITION_TOL * p.box.max()))
        if not ok:
            raise PackingFormatError(
                f"{where}: the float64 chunks {_NS}* disagree with the standard particle chunks"
                " (N, box, diameter, position or the ellipses' type shapes and orientations);"
                " the frame was modified by another program"
                " after rigidpts wrote it"
            )

    def warn(self, stacklevel: int) -> None:
        if self.imprecise:
            n_bad = len(self.imprecise)
            frames = self.imprecise if n_bad <= 10 else f"{n_bad} frames"
            warnings.warn(
                f"{self.path}: frame(s) {frames} carry no float64 state ({_NS}*), e.g. a file"
                " written by HOOMD-blue; the packing was built from the float32 chunks, so"
                " positions, radii and box are rounded at the 1e-7 level and mechanical"
                " equilibrium is lost. Re-minimise it before rigidity analysis.",
                PrecisionWarning,
                stacklevel=stacklevel + 1,
            )


def load_gsd_packings(path: str | os.PathLike[str], *, _stacklevel: int = 1) -> list[Packing]:
    """Every frame of a GSD file as a packing.

    Warns :class:`PrecisionWarning` if some frame lacks the float64 ``log/rigidpts/*`` state,
    and :class:`~rigidpts.packing.ForceBalanceWarning` if a frame's force-balance
    residual exceeds :data:`~rigidpts.packing.io.FORCE_BALANCE_TOL`.

    Examples
    --------
    >>> import tempfile, os
    >>> p = Packing([[0.5, 0.5], [1.5, 0.5]], [0.5, 0.5], [3.0, 3.0])
    >>> frames = [p, p.scaled_to_phi(0.1)]
    >>> with tempfile.TemporaryDirectory() as d:
    ...     save_gsd_packings(os.path.join(d, "t.gsd"), frames)
    ...     back = load_gsd_packings(os.path.join(d, "t.gsd"))
    >>> [np.array_equal(q.box, f.box) for q, f in zip(back, frames)]
    [True, True]

    Spheres: a 3D frame (``configuration/dimensions = 3``) comes back 3D, bit for bit.

    >>> s = Packing([[0.5, 0.5, 0.5], [1.5, 0.5, 2.5]], [0.5, 0.7], [3.0, 3.0, 4.0])
    >>> with tempfile.TemporaryDirectory() as d:
    ...     save_gsd_packings(os.path.join(d, "s.gsd"), [s])
    ...     (back3,) = load_gsd_packings(os.path.join(d, "s.gsd"))
    >>> back3.dim, np.array_equal(back3.positions, s.positions), back3.box.tolist()
    (3, True, [3.0, 3.0, 4.0])
    """
    with _Trajectory(path) as traj:
        packings = [traj.packing(i) for i in range(len(traj))]
        traj.warn(_stacklevel + 1)
        warn_force_balance(traj.path, packings, list(range(len(packings))), _stacklevel + 1)
    return packings


def load_gsd_packing(
    path: str | os.PathLike[str], frame: int | None = None, *, _stacklevel: int = 1
) -> Packing:
    """One frame of a GSD file; ``frame`` is required if the file holds several.

    Examples
    --------
    >>> import tempfile, os
    >>> p = Packing([[0.5, 0.5], [1.5, 0.5]], [0.5, 0.5], [3.0, 3.0])
    >>> with tempfile.TemporaryDirectory() as d:
    ...     save_gsd_packing(os.path.join(d, "p.gsd"), p)
    ...     np.array_equal(load_gsd_packing(os.path.join(d, "p.gsd")).positions, p.positions)
    True
    """
    with _Trajectory(path) as traj:
        k = resolve_frame(traj.path, len(traj), frame)
        packing = traj.packing(k)
        traj.warn(_stacklevel + 1)
        warn_force_balance(traj.path, [packing], [k], _stacklevel + 1)
    return packing
