"""Helpers shared by the ``.npz`` and ``.gsd`` readers and writers (internal).

Metadata values are scalars: ``bool``, ``int`` (stored as int64), ``float`` (float64), ``str``,
or a NumPy scalar / 0-d array of kind bool, signed or unsigned integer (8 to 64 bits),
float32/float64 or unicode string. They are stored with their dtype and come back bit-identical;
values whose dtype is the Python-native one (bool, int64, float64, str) come back as Python
scalars, the others as NumPy scalars of their dtype.
"""

from __future__ import annotations

import os
import secrets
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rigidpts.errors import InvalidPackingError, PackingFormatError
from rigidpts.grains import default_grain_model, grain_model
from rigidpts.packing.contact_forces import CONTACT_FORCE_KEYS, ContactForces
from rigidpts.packing.model import DIMENSIONS, Packing

__all__ = [
    "ELLIPSE_KEYS",
    "FORCE_BALANCE_TOL",
    "FORMAT_VERSION",
    "ForceBalanceWarning",
    "STRUCTURAL_KEYS",
    "PrecisionWarning",
    "atomic_write",
    "check_metadata_key",
    "check_packings",
    "decode_scalar",
    "encode_scalar",
    "make_packing",
    "resolve_frame",
    "storable_metadata",
    "warn_force_balance",
    "GRAIN_MODEL_KEY",
    "stored_model_name",
    "grain_array_values",
    "CONTACT_KEYS",
    "contact_force_values",
    "contact_forces_from",
]

FORMAT_VERSION = 1
"""The rigidpts file-format version written to every file."""

ELLIPSE_KEYS = ("aspect_ratios", "angles")
"""The per-grain arrays stored for ellipse packings only (both or neither)."""

GRAIN_MODEL_KEY = "grain_model"
"""The name of a registered grain model (:mod:`rigidpts.grains`), stored only for a model the
arrays do not imply (disks, spheres and ellipses never need it, so their files are as before)."""

CONTACT_KEYS = tuple(f"contact_{key}" for key in CONTACT_FORCE_KEYS) + ("contact_slide_tol",)
"""The listed contact forces (:class:`~rigidpts.packing.ContactForces`) of a frictional
packing: ``contact_i``, ``contact_j``, ``contact_fn``, ``contact_ft``, ``contact_mu``,
``contact_sliding`` and the scalar ``contact_slide_tol``; all of them or none (and the
optional ``contact_arm`` and ``contact_fixed``: :data:`OPTIONAL_CONTACT_KEYS`)."""

OPTIONAL_CONTACT_KEYS = ("contact_arm", "contact_fixed")
"""Listed-contact arrays a file may carry or not: contact points and fixed grains."""

STRUCTURAL_KEYS = frozenset(
    {"positions", "radii", "box", "k", "format_version", "n_frames", *ELLIPSE_KEYS,
     GRAIN_MODEL_KEY, *CONTACT_KEYS, *OPTIONAL_CONTACT_KEYS}
)
"""Names that carry the packing itself and cannot be used as metadata keys."""

_INT64 = np.iinfo(np.int64)
_KEY_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.+-")


class PrecisionWarning(UserWarning):
    """A packing was read from float32 data: equilibrium is lost at the 1e-7 level.

    Raised (as a warning) when a ``.gsd`` frame has no float64 ``log/rigidpts/*`` chunks, e.g.
    a file written by HOOMD-blue. Re-minimise such a packing before any rigidity analysis.
    """


FORCE_BALANCE_TOL = 1e-6
"""Force-balance residual above which reading a packing warns :class:`ForceBalanceWarning`.

The residual is :attr:`rigidpts.network.ContactNetwork.residual` (what ``rigidpts info`` and
``generate`` print): the largest net contact force on a non-rattler over the mean contact
force. Why 1e-6: ``rigidpts generate`` polishes every state to 1e-12, or, where the float64
round-off floor (about ``2e-16 L / dphi``, ``L`` the box side) is higher, stops at that
floor, at most about 2e-8 for boxes up to ``L = 10^4`` (10^8 disks) at ``dphi >= 1e-4``;
and 1e-6 is the residual at which the phi_J bisection already counts a trial as force
balanced. A file above it was not made, or not finished, by such a minimisation: its contact
forces ``f0`` are not an equilibrium, so ``A f0 = b``, ``R0`` and ``C(R)`` describe a state
that is not the packing's. Rounding a jammed N = 300 packing's positions to float32 (a
foreign GSD frame, :class:`PrecisionWarning`) gives 9e-4; displacing every grain by
1e-9 (in small-grain diameters) gives 2.5e-6.
"""


class ForceBalanceWarning(UserWarning):
    """A packing read from a file is out of force balance (residual above
    :data:`FORCE_BALANCE_TOL`): its rigidity analysis is not meaningful until it is relaxed,
    e.g. by ``rigidpts minimize FILE -o OUT`` (:func:`rigidpts.generate.minimize` in scripts).

    Raised (as a warning) by every reader (``.npz`` and ``.gsd``; disks, spheres, ellipses),
    once per call, naming the frames and their largest residual.
    """


def warn_force_balance(where: str, packings: list[Packing], frames: list[int],
                       stacklevel: int) -> None:
    """Warn :class:`ForceBalanceWarning` if a packing's residual exceeds
    :data:`FORCE_BALANCE_TOL` (``frames`` are their indices in the file, for the message)."""
    from rigidpts.packing.contacts import ContactNetwork

    bad = []
    for k, p in zip(frames, packings, strict=True):
        residual = ContactNetwork.from_packing(p).residual
        if residual > FORCE_BALANCE_TOL:
            bad.append((k, residual))
    if not bad:
        return
    worst = max(r for _, r in bad)
    if len(frames) == 1:
        which = f"{where}: out of force balance: residual {worst:.3g}"
    else:
        listed = [k for k, _ in bad]
        shown = listed if len(listed) <= 10 else f"{len(listed)} frames"
        which = f"{where}: frame(s) {shown} out of force balance: largest residual {worst:.3g}"
    listed = any(p.contact_forces is not None for p in packings)
    advice = ("its listed contact forces (fn, ft) must balance every grain's force and torque"
              if listed else "relax it first with `rigidpts minimize FILE -o OUT`"
              " (rigidpts.minimize)")
    warnings.warn(
        f"{which} (max net force per grain over the mean contact force) >"
        f" {FORCE_BALANCE_TOL:g}, so its contact forces are not an equilibrium and its rigidity"
        f" analysis (R0, C(R)) is not meaningful; {advice}",
        ForceBalanceWarning, stacklevel=stacklevel + 1)


def check_metadata_key(key: object) -> str:
    """Return ``key`` if it can name a metadata entry, else raise :class:`PackingFormatError`.

    Keys are non-empty strings of letters, digits and ``_ . + -``, other than the structural
    names ``positions, radii, box, k, format_version, n_frames, aspect_ratios, angles``.

    Examples
    --------
    >>> check_metadata_key("phi_J")
    'phi_J'
    >>> check_metadata_key("box")
    Traceback (most recent call last):
    ...
    rigidpts.errors.PackingFormatError: metadata key 'box' is reserved for the packing itself
    """
    if not isinstance(key, str) or not key or not set(key) <= _KEY_CHARS:
        raise PackingFormatError(
            f"metadata key {key!r} is not allowed: use a non-empty string of letters, digits"
            " and '_.+-'"
        )
    if key in STRUCTURAL_KEYS:
        raise PackingFormatError(f"metadata key {key!r} is reserved for the packing itself")
    return key


def _check_dtype(key: str, dtype: np.dtype) -> None:
    kind, size = dtype.kind, dtype.itemsize
    if kind in "biuU" or (kind == "f" and size in (4, 8)):
        return
    raise PackingFormatError(
        f"metadata {key!r} has dtype {dtype}; metadata must be bool, integer, float32/float64"
        " or str"
    )


def encode_scalar(key: str, value: Any) -> NDArray:
    """Metadata value as a 0-d array of its dtype, or :class:`PackingFormatError`.

    Examples
    --------
    >>> encode_scalar("seed", 7).dtype, encode_scalar("dphi", np.float32(1e-3)).dtype
    (dtype('int64'), dtype('float32'))
    """
    if isinstance(value, np.ndarray | np.generic):
        arr = np.asarray(value)
        if arr.ndim != 0:
            raise PackingFormatError(
                f"metadata {key!r} is an array of shape {arr.shape}; only scalars are stored"
            )
    elif isinstance(value, bool):
        arr = np.array(value, dtype=np.bool_)
    elif isinstance(value, int):
        if not _INT64.min <= value <= _INT64.max:
            raise PackingFormatError(
                f"metadata {key!r} = {value} does not fit in int64; store it as a string"
            )
        arr = np.array(value, dtype=np.int64)
    elif isinstance(value, float):
        arr = np.array(value, dtype=np.float64)
    elif isinstance(value, str):
        arr = np.array(value, dtype=np.str_)
    else:
        raise PackingFormatError(
            f"metadata {key!r} has type {type(value).__name__}; metadata values must be"
            " scalars (bool, int, float, str, or a NumPy scalar of those kinds)"
        )
    _check_dtype(key, arr.dtype)
    if arr.dtype.kind == "U":
        text = value if isinstance(value, str) else str(arr[()])
        if "\x00" in text:  # NumPy strips trailing NULs: refuse rather than alter the value
            raise PackingFormatError(f"metadata {key!r} contains a NUL character")
        try:
            text.encode("utf-8")
        except UnicodeEncodeError as exc:
            raise PackingFormatError(f"metadata {key!r} is not valid Unicode: {exc}") from None
    return arr


def decode_scalar(where: str, key: str, arr: Any) -> Any:
    """The metadata value held by a 0-d array read from a file.

    Python scalars for bool, int64, float64 and str; NumPy scalars for other dtypes.

    Examples
    --------
    >>> decode_scalar("f.npz", "seed", np.array(7)), decode_scalar("f.npz", "x", np.array(7, "i4"))
    (7, np.int32(7))
    """
    if not isinstance(arr, np.ndarray):
        raise PackingFormatError(f"{where}: metadata {key!r} is not a NumPy array")
    if arr.ndim != 0:
        raise PackingFormatError(
            f"{where}: metadata {key!r} has shape {arr.shape}; metadata must be scalars (0-d)"
        )
    try:
        _check_dtype(key, arr.dtype)
    except PackingFormatError as exc:
        raise PackingFormatError(f"{where}: {exc}") from None
    value = arr[()]
    kind, size = arr.dtype.kind, arr.dtype.itemsize
    if kind == "b":
        return bool(value)
    if kind == "U":
        return str(value)
    if (kind, size) == ("i", 8):
        return int(value)
    if (kind, size) == ("f", 8):
        return float(value)
    return value


def stored_model_name(p: Packing) -> str | None:
    """The grain model's name if a file must store it (a model its arrays do not imply:
    registered models beyond disks, spheres and ellipses), else None."""
    implied = default_grain_model(p.dim, bool(p.grains.grain_arrays))
    return None if p.grains == implied else p.grains.name


def grain_array_values(p: Packing) -> dict[str, NDArray[np.float64]]:
    """The grain model's per-grain arrays (ellipses: ``aspect_ratios``, ``angles``)."""
    return {name: np.asarray(getattr(p, name), dtype=np.float64)
            for name in p.grains.grain_arrays}


def contact_force_values(p: Packing) -> dict[str, NDArray]:
    """The packing's listed contact forces as file arrays (:data:`CONTACT_KEYS`), or {}."""
    table = p.contact_forces
    if table is None:
        return {}
    out = {f"contact_{key}": arr for key, arr in table.arrays().items()}
    out["contact_slide_tol"] = np.array(table.slide_tol, dtype=np.float64)
    return out


def contact_forces_from(where: str, values: dict[str, Any]) -> ContactForces | None:
    """:class:`~rigidpts.packing.ContactForces` from the file arrays (all of
    :data:`CONTACT_KEYS` or none; a partial set is a :class:`PackingFormatError`)."""
    present = [key for key in CONTACT_KEYS if values.get(key) is not None]
    for key in OPTIONAL_CONTACT_KEYS:
        if not present and values.get(key) is not None:
            raise PackingFormatError(f"{where}: {key} without the contact forces")
    if not present:
        return None
    if len(present) != len(CONTACT_KEYS):
        missing = sorted(set(CONTACT_KEYS) - set(present))
        raise PackingFormatError(f"{where}: listed contact forces need every one of"
                                 f" {list(CONTACT_KEYS)}; missing {missing}")
    arm, fixed = (values.get(key) for key in OPTIONAL_CONTACT_KEYS)
    try:
        return ContactForces(*(np.asarray(values[f"contact_{key}"])
                               for key in CONTACT_FORCE_KEYS),
                             slide_tol=float(np.asarray(values["contact_slide_tol"])),
                             arm=None if arm is None else np.asarray(arm),
                             fixed=None if fixed is None else np.asarray(fixed))
    except InvalidPackingError as exc:
        raise InvalidPackingError(f"{where}: {exc}") from exc


def make_packing(
    where: str,
    positions: Any,
    radii: Any,
    box: Any,
    k: Any,
    metadata: dict[str, Any],
    aspect_ratios: Any = None,
    angles: Any = None,
    model_name: str | None = None,
    contact_forces: ContactForces | None = None,
) -> Packing:
    """Build a :class:`Packing` from file data; errors name ``where`` (file and frame).

    2D or 3D: the positions' width must match the number of box lengths, else
    :class:`~rigidpts.errors.InvalidPackingError`. Ellipses: ``aspect_ratios`` and
    ``angles`` both given (one without the other is a :class:`PackingFormatError`, a
    malformed file rather than an invalid packing); their lengths, values and the
    dimension are checked by :class:`Packing` (:class:`~rigidpts.errors.InvalidPackingError`).
    ``model_name``: a registered grain model (:func:`rigidpts.grains.grain_model`; an
    unknown name is an :class:`~rigidpts.errors.InvalidPackingError`).

    Examples
    --------
    >>> pos = [[0.5, 0.5, 0.5], [1.5, 0.5, 0.5]]
    >>> make_packing("p.npz", pos, [0.5, 0.5], [3.0, 3.0], None, {})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rigidpts.errors.InvalidPackingError: p.npz: the positions are 3D (shape (2, 3)) but ...
    """
    if (aspect_ratios is None) != (angles is None):
        present, absent = ELLIPSE_KEYS if angles is None else ELLIPSE_KEYS[::-1]
        raise PackingFormatError(
            f"{where}: an ellipse packing needs both {ELLIPSE_KEYS[0]} and {ELLIPSE_KEYS[1]};"
            f" the file has {present} but no {absent}"
        )
    arrays = [("positions", positions), ("radii", radii), ("box", box)]
    arrays += [("aspect_ratios", aspect_ratios), ("angles", angles)]
    for name, arr in arrays:
        if isinstance(arr, np.ndarray) and arr.dtype.kind == "f" and arr.dtype.itemsize > 8:
            raise InvalidPackingError(
                f"{where}: {name} has dtype {arr.dtype}; rigidpts works in float64 and will not"
                " round it silently"
            )
    if k is None:
        k_value = 1.0
    else:
        k_arr = np.asarray(k)
        if k_arr.ndim != 0 or k_arr.dtype.kind not in "fiu" or k_arr.dtype.itemsize > 8:
            raise InvalidPackingError(
                f"{where}: k must be a real scalar, got dtype {k_arr.dtype} shape {k_arr.shape}"
            )
        k_value = float(k_arr)
    pos_shape, box_shape = np.shape(positions), np.shape(box)
    if len(pos_shape) == 2 and pos_shape[1] not in DIMENSIONS:
        raise InvalidPackingError(
            f"{where}: positions must have shape (N, 2) or (N, 3), got {pos_shape}")
    if len(pos_shape) == 2 and len(box_shape) == 1 and box_shape[0] != pos_shape[1]:
        raise InvalidPackingError(
            f"{where}: the positions are {pos_shape[1]}D (shape {pos_shape}) but the box has"
            f" {box_shape[0]} lengths; a {pos_shape[1]}D packing needs a box of"
            f" {pos_shape[1]}")
    try:
        model = None
        if model_name is not None:
            model = grain_model(str(model_name), pos_shape[1] if len(pos_shape) == 2 else 2)
        return Packing(positions, radii, box, k_value, metadata, aspect_ratios, angles, model,
                       contact_forces)
    except InvalidPackingError as exc:
        raise InvalidPackingError(f"{where}: {exc}") from exc


def check_packings(packings: Iterable[Packing]) -> list[Packing]:
    """A non-empty list of :class:`Packing` with storable metadata, or raise."""
    if isinstance(packings, Packing):
        raise TypeError("save_packings takes a sequence of packings; use save_packing for one")
    result = list(packings)
    if not result:
        raise PackingFormatError("cannot save an empty list of packings")
    for i, p in enumerate(result):
        if not isinstance(p, Packing):
            raise TypeError(f"item {i} is a {type(p).__name__}, not a Packing")
        storable_metadata(p)
    return result


def storable_metadata(p: Packing) -> dict[str, Any]:
    """``p.metadata`` as it is written: validated, without a redundant ``"k"`` entry.

    The spring constant lives in ``Packing.k`` (the file key ``k``). A metadata entry
    ``"k"`` is accepted only if it equals ``p.k``; it is then not stored a second time, so it
    is absent from the metadata read back. A different value raises
    :class:`PackingFormatError`.

    Examples
    --------
    >>> p = Packing([[0.5, 0.5], [1.5, 0.5]], [0.5, 0.5], [3.0, 3.0], 2.0, {"k": 2, "seed": 1})
    >>> storable_metadata(p)
    {'seed': 1}
    """
    metadata = dict(p.metadata)
    if "k" in metadata:
        value = metadata.pop("k")
        real = isinstance(value, int | float | np.integer | np.floating) and not isinstance(
            value, bool | np.bool_
        )
        if not real or float(value) != p.k:
            raise PackingFormatError(
                f"metadata 'k' = {value!r} conflicts with the spring constant Packing.k ="
                f" {p.k!r}; the file key 'k' stores Packing.k"
            )
    for key, value in metadata.items():
        encode_scalar(check_metadata_key(key), value)
    return metadata


def resolve_frame(where: str, n_frames: int, frame: int | None) -> int:
    """The frame index (0-based, negative counts from the end) ``load_packing`` reads.

    Examples
    --------
    >>> resolve_frame("t.gsd", 3, -1), resolve_frame("p.npz", 1, None)
    (2, 0)
    """
    if frame is None:
        if n_frames == 1:
            return 0
        raise PackingFormatError(
            f"{where} holds {n_frames} packings (frames 0..{n_frames - 1}); pass frame=k to"
            " choose one, or call load_packings to read them all"
        )
    if isinstance(frame, bool) or not isinstance(frame, int | np.integer):
        raise TypeError(f"frame must be an integer or None, got {type(frame).__name__}")
    if not -n_frames <= frame < n_frames:
        raise PackingFormatError(
            f"frame {frame} is out of range: {where} holds {n_frames} packing(s)"
            f" (frames 0..{n_frames - 1})"
        )
    return int(frame) % n_frames


def atomic_write(path: str | os.PathLike[str], write: Callable[[Path], None]) -> None:
    """Call ``write(tmp)`` on a fresh temporary file next to ``path``, then rename it.

    The temporary file sits in the same directory (so :func:`os.replace` is atomic); it is
    removed if ``write`` fails, and ``path`` is then left untouched.
    """
    path = Path(path)
    while True:
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # umask applies
        except FileExistsError:  # pragma: no cover - a 48-bit collision
            continue
        os.close(fd)
        break
    try:
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
