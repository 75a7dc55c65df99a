"""The native ``.npz`` packing format (lossless float64), single packings and trajectories.

A **single packing** is an archive with the keys ``positions`` (N, d), ``radii`` (N,),
``box`` (d,), ``k`` (0-d) and ``format_version`` (0-d, = 1), plus one 0-d array per
metadata entry; d = 2 for disks, 3 for spheres (the dimension is the data's, and a box
whose length differs from the positions' width is refused on loading). A **trajectory**
holds ``n_frames`` (0-d) and ``format_version`` at the top level and the same keys per
frame under the prefix ``frame{k}/`` (``frame0/positions``, ...), so frames may differ in
box, N, dimension and metadata. **Ellipse** packings (2D) add two float64 (N,) arrays,
``aspect_ratios`` and ``angles`` (``frame{k}/aspect_ratios``, ... in a trajectory); disk and
sphere packings have neither, so their files are unchanged. See ``docs/files.md``.
"""

from __future__ import annotations

import os
import re
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rigidpts.errors import PackingFormatError
from rigidpts.packing._io_common import (
    CONTACT_KEYS,
    ELLIPSE_KEYS,
    FORMAT_VERSION,
    GRAIN_MODEL_KEY,
    OPTIONAL_CONTACT_KEYS,
    STRUCTURAL_KEYS,
    atomic_write,
    check_packings,
    contact_force_values,
    contact_forces_from,
    decode_scalar,
    encode_scalar,
    grain_array_values,
    make_packing,
    resolve_frame,
    storable_metadata,
    stored_model_name,
    warn_force_balance,
)
from rigidpts.packing.model import Packing

__all__ = ["load_npz_packing", "load_npz_packings", "save_npz_packing", "save_npz_packings"]

_FRAME_KEY = re.compile(r"frame(0|[1-9][0-9]*)/(.+)\Z")
_REQUIRED = ("positions", "radii", "box")


def _packing_arrays(p: Packing, prefix: str) -> dict[str, np.ndarray]:
    arrays = {
        prefix + "positions": np.asarray(p.positions, dtype=np.float64),
        prefix + "radii": np.asarray(p.radii, dtype=np.float64),
        prefix + "box": np.asarray(p.box, dtype=np.float64),
    }
    # the grain model's own arrays (ellipses: aspect ratios, angles; disks, spheres: none)
    arrays.update({prefix + name: arr for name, arr in grain_array_values(p).items()})
    arrays.update({prefix + name: arr for name, arr in contact_force_values(p).items()})
    arrays[prefix + "k"] = np.array(p.k, dtype=np.float64)
    name = stored_model_name(p)
    if name is not None:
        arrays[prefix + GRAIN_MODEL_KEY] = np.array(name)
    for key, value in storable_metadata(p).items():
        arrays[prefix + key] = encode_scalar(key, value)
    return arrays


def _write(path: str | os.PathLike[str], arrays: dict[str, np.ndarray]) -> None:
    def write(tmp: Path) -> None:
        # np.savez(**arrays) would clash with its own parameters ("file", "allow_pickle").
        with open(tmp, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_STORED) as zf:
            for key, arr in arrays.items():
                with zf.open(key + ".npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, arr, allow_pickle=False)

    atomic_write(path, write)


def save_npz_packing(path: str | os.PathLike[str], packing: Packing) -> None:
    """Write one packing to ``path`` in the single-packing ``.npz`` layout (atomically).

    Examples
    --------
    >>> import tempfile, os
    >>> p = Packing([[0.5, 0.5], [1.5, 0.5]], [0.5, 0.5], [3.0, 3.0], metadata={"seed": 1})
    >>> with tempfile.TemporaryDirectory() as d:
    ...     save_npz_packing(os.path.join(d, "p.npz"), p)
    ...     sorted(np.load(os.path.join(d, "p.npz")).files)
    ['box', 'format_version', 'k', 'positions', 'radii', 'seed']
    """
    (packing,) = check_packings([packing])
    arrays = {"format_version": np.array(FORMAT_VERSION, dtype=np.int64)}
    arrays.update(_packing_arrays(packing, ""))
    _write(path, arrays)


def save_npz_packings(path: str | os.PathLike[str], packings: Sequence[Packing]) -> None:
    """Write packings as frames ``frame0/``, ``frame1/``, ... of one ``.npz`` (atomically).

    Examples
    --------
    >>> import tempfile, os
    >>> p = Packing([[0.5, 0.5], [1.5, 0.5]], [0.5, 0.5], [3.0, 3.0])
    >>> with tempfile.TemporaryDirectory() as d:
    ...     save_npz_packings(os.path.join(d, "t.npz"), [p, p.scaled_to_phi(0.1)])
    ...     int(np.load(os.path.join(d, "t.npz"))["n_frames"])
    2
    """
    packings = check_packings(packings)
    arrays = {
        "format_version": np.array(FORMAT_VERSION, dtype=np.int64),
        "n_frames": np.array(len(packings), dtype=np.int64),
    }
    for i, p in enumerate(packings):
        arrays.update(_packing_arrays(p, f"frame{i}/"))
    _write(path, arrays)


class _Archive:
    """An open ``.npz`` file, its layout checked, frames read on demand."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = os.fspath(path)
        with open(self.path, "rb") as fh:  # FileNotFoundError etc. propagate unchanged
            head = fh.read(4)
        if head[:2] != b"PK":
            raise PackingFormatError(
                f"{self.path} is not an .npz archive (it does not start with the zip signature)"
            )
        try:
            npz = np.load(self.path, allow_pickle=False)
        except Exception as exc:
            raise PackingFormatError(f"{self.path} is not a readable .npz archive: {exc}") from exc
        if not isinstance(npz, np.lib.npyio.NpzFile):  # pragma: no cover - guarded by "PK"
            raise PackingFormatError(f"{self.path} is not an .npz archive")
        self.npz = npz
        try:
            self._parse_layout()
        except BaseException:
            npz.close()
            raise

    def close(self) -> None:
        self.npz.close()

    def __enter__(self) -> _Archive:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def get(self, key: str) -> np.ndarray:
        try:
            value = self.npz[key]
        except Exception as exc:
            raise PackingFormatError(f"{self.path}: key {key!r} cannot be read: {exc}") from exc
        if not isinstance(value, np.ndarray):
            raise PackingFormatError(f"{self.path}: member {key!r} is not a NumPy .npy array")
        return value

    def _int_scalar(self, key: str) -> int:
        arr = self.get(key)
        if arr.ndim != 0 or arr.dtype.kind not in "iu":
            raise PackingFormatError(
                f"{self.path}: {key} must be a 0-d integer, got dtype {arr.dtype} shape"
                f" {arr.shape}"
            )
        return int(arr)

    def _parse_layout(self) -> None:
        keys = list(self.npz.files)
        if "format_version" in keys:
            version = self._int_scalar("format_version")
            if version != FORMAT_VERSION:
                raise PackingFormatError(
                    f"{self.path}: unknown format_version {version}; this rigidpts reads"
                    f" version {FORMAT_VERSION}"
                )
        self.frames: list[tuple[str, list[str]]] = []  # (key prefix, names) per frame
        if "n_frames" not in keys:
            for key in keys:
                if "/" in key:
                    raise PackingFormatError(
                        f"{self.path}: key {key!r} looks like a trajectory key, but the file has"
                        " no n_frames"
                    )
            self.framed = False
            self.frames.append(("", [key for key in keys if key != "format_version"]))
            return
        self.framed = True
        n_frames = self._int_scalar("n_frames")
        if n_frames < 1:
            raise PackingFormatError(f"{self.path}: n_frames must be >= 1, got {n_frames}")
        if n_frames > len(keys):  # each frame needs keys of its own
            raise PackingFormatError(
                f"{self.path}: n_frames is {n_frames}, but the file has only {len(keys)} keys"
            )
        names: list[list[str]] = [[] for _ in range(n_frames)]
        for key in keys:
            if key in ("format_version", "n_frames"):
                continue
            match = _FRAME_KEY.match(key)
            if match is None:
                raise PackingFormatError(
                    f"{self.path}: unexpected key {key!r} in a trajectory file (one with"
                    " n_frames); keys must be 'frame<k>/<name>'"
                )
            index = int(match[1])
            if index >= n_frames:
                raise PackingFormatError(
                    f"{self.path}: key {key!r} refers to frame {index}, but n_frames is"
                    f" {n_frames}"
                )
            names[index].append(match[2])
        self.frames = [(f"frame{i}/", frame_names) for i, frame_names in enumerate(names)]

    def packing(self, index: int) -> Packing:
        prefix, names = self.frames[index]
        where = f"{self.path}, frame {index}" if self.framed else self.path
        missing = [name for name in _REQUIRED if name not in names]
        if missing:
            raise PackingFormatError(
                f"{where}: missing required key(s) {missing} (found {sorted(names)})"
            )
        metadata: dict[str, Any] = {}
        for name in names:
            if name in STRUCTURAL_KEYS and name not in (*_REQUIRED, *ELLIPSE_KEYS, "k",
                                                          GRAIN_MODEL_KEY, *CONTACT_KEYS,
                                                          *OPTIONAL_CONTACT_KEYS):
                raise PackingFormatError(f"{where}: key {name!r} is not allowed inside a frame")
            if name not in STRUCTURAL_KEYS:
                if "/" in name:
                    raise PackingFormatError(f"{where}: invalid metadata key {name!r}")
                metadata[name] = decode_scalar(where, name, self.get(prefix + name))
        data = {name: self.get(prefix + name) for name in _REQUIRED}
        k = self.get(prefix + "k") if "k" in names else None
        extra = [self.get(prefix + name) if name in names else None for name in ELLIPSE_KEYS]
        model = None
        if GRAIN_MODEL_KEY in names:
            arr = self.get(prefix + GRAIN_MODEL_KEY)
            if arr.ndim != 0 or arr.dtype.kind != "U":
                raise PackingFormatError(f"{where}: {GRAIN_MODEL_KEY} must be a 0-d string")
            model = str(arr)
        table = contact_forces_from(where, {key: self.get(prefix + key)
                                            for key in (*CONTACT_KEYS, *OPTIONAL_CONTACT_KEYS)
                                            if key in names})
        return make_packing(
            where, data["positions"], data["radii"], data["box"], k, metadata, *extra, model,
            table,
        )


def load_npz_packings(path: str | os.PathLike[str], *, _stacklevel: int = 1) -> list[Packing]:
    """Every packing in an ``.npz`` file (a single-packing file gives a list of one).

    Warns :class:`~rigidpts.packing.ForceBalanceWarning` if a packing's force-balance
    residual exceeds :data:`~rigidpts.packing.io.FORCE_BALANCE_TOL`.

    Examples
    --------
    >>> import tempfile, os
    >>> p = Packing([[0.5, 0.5], [1.5, 0.5]], [0.5, 0.5], [3.0, 3.0])
    >>> with tempfile.TemporaryDirectory() as d:
    ...     save_npz_packings(os.path.join(d, "t.npz"), [p, p])
    ...     [q.n for q in load_npz_packings(os.path.join(d, "t.npz"))]
    [2, 2]
    """
    with _Archive(path) as archive:
        packings = [archive.packing(i) for i in range(len(archive.frames))]
        warn_force_balance(archive.path, packings, list(range(len(packings))), _stacklevel + 1)
    return packings


def load_npz_packing(path: str | os.PathLike[str], frame: int | None = None, *,
                     _stacklevel: int = 1) -> Packing:
    """One packing of an ``.npz`` file; ``frame`` is required if the file holds several.

    Warns :class:`~rigidpts.packing.ForceBalanceWarning` as :func:`load_npz_packings`.

    Examples
    --------
    >>> import tempfile, os
    >>> p = Packing([[0.5, 0.5], [1.5, 0.5]], [0.5, 0.5], [3.0, 3.0])
    >>> with tempfile.TemporaryDirectory() as d:
    ...     save_npz_packing(os.path.join(d, "p.npz"), p)
    ...     np.array_equal(load_npz_packing(os.path.join(d, "p.npz")).positions, p.positions)
    True
    """
    with _Archive(path) as archive:
        k = resolve_frame(archive.path, len(archive.frames), frame)
        packing = archive.packing(k)
        warn_force_balance(archive.path, [packing], [k], _stacklevel + 1)
    return packing
