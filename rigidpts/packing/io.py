"""Read and write packing files; the format follows the extension (case-insensitive).

- ``.npz``: the native, lossless float64 format (:mod:`rigidpts.packing.io_npz`).
- ``.gsd``: HOOMD-blue trajectories with the float64 state in extra chunks
  (:mod:`rigidpts.packing.io_gsd`).

Both formats hold disk (2D) and sphere (3D) packings: the dimension is read from the
file (the positions' width, which must match the number of box lengths; GSD also records
``configuration/dimensions``).
Ellipse packings (2D) add ``aspect_ratios`` and ``angles``, stored exactly in both formats
(GSD also writes quaternions and ``Ellipsoid`` type shapes for viewers); disk and sphere
files are unchanged. See ``docs/files.md``, section "Ellipses".

A file holds one packing or a trajectory of several (frames). :func:`load_packings` always
returns a list; :func:`load_packing` returns one packing and needs ``frame=`` when the file
holds more than one (it raises :class:`~rigidpts.errors.PackingFormatError` listing the frames
otherwise). Writes are atomic: a temporary file in the target directory is renamed over it.

Errors
------
- :class:`~rigidpts.errors.InvalidPackingError`: the data does not describe a valid packing
  (NaN/inf, wrong shape or dtype, positions of dimension d with a box of another length,
  non-positive radii/box/k, N < 2, coincident centres).
- :class:`~rigidpts.errors.PackingFormatError`: not a packing file rigidpts can read (unknown
  extension, missing keys, unknown ``format_version``, corrupted or foreign bytes), a frame
  index out of range, or metadata that cannot be stored (non-scalars, reserved keys).
- :class:`FileNotFoundError` (and other :class:`OSError`): the file cannot be opened.

Only positions are changed on reading: they are wrapped into ``[0, L)``.

Warnings: every reader computes the packing's force-balance residual (the largest net
contact force on a non-rattler over the mean contact force, as ``rigidpts info`` prints) and
warns :class:`ForceBalanceWarning` above :data:`FORCE_BALANCE_TOL` = 1e-6: the packing is
not an equilibrium and its rigidity analysis is not meaningful until it is relaxed
(``rigidpts minimize FILE -o OUT``). A GSD frame without the float64 state also warns
:class:`PrecisionWarning`.

Examples
--------
>>> import os, tempfile
>>> import numpy as np
>>> from rigidpts.packing import Packing
>>> rng = np.random.default_rng(0)
>>> p = Packing(rng.uniform(0, 8, (10, 2)), np.full(10, 0.5), [8.0, 8.0], metadata={"seed": 0})
>>> with tempfile.TemporaryDirectory() as d:
...     for name in ("p.npz", "p.gsd"):
...         save_packing(os.path.join(d, name), p)
...         q = load_packing(os.path.join(d, name))
...         print(name, np.array_equal(q.positions, p.positions), q.metadata)
p.npz True {'seed': 0}
p.gsd True {'seed': 0}
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from rigidpts.errors import PackingFormatError
from rigidpts.packing._io_common import FORCE_BALANCE_TOL, ForceBalanceWarning, PrecisionWarning
from rigidpts.packing.io_gsd import (
    load_gsd_packing,
    load_gsd_packings,
    save_gsd_packing,
    save_gsd_packings,
)
from rigidpts.packing.io_npz import (
    load_npz_packing,
    load_npz_packings,
    save_npz_packing,
    save_npz_packings,
)
from rigidpts.packing.model import Packing

__all__ = [
    "FORCE_BALANCE_TOL",
    "ForceBalanceWarning",
    "PrecisionWarning",
    "load_packing",
    "load_packings",
    "save_packing",
    "save_packings",
    "file_format",
]

_FORMATS = {".npz": "npz", ".gsd": "gsd"}


def file_format(path: str | os.PathLike[str]) -> str:
    """``"npz"`` or ``"gsd"`` from the extension of ``path`` (case-insensitive).

    Raises
    ------
    PackingFormatError
        Any other extension.

    Examples
    --------
    >>> file_format("run/Packing.NPZ"), file_format("traj.gsd")
    ('npz', 'gsd')
    >>> file_format("packing.txt")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rigidpts.errors.PackingFormatError: packing.txt: unknown packing file extension '.txt'...
    """
    suffix = Path(path).suffix.lower()
    try:
        return _FORMATS[suffix]
    except KeyError:
        raise PackingFormatError(
            f"{os.fspath(path)}: unknown packing file extension {suffix or '(none)'!r};"
            " use .npz or .gsd"
        ) from None


def load_packings(path: str | os.PathLike[str]) -> list[Packing]:
    """Every packing in a ``.npz`` or ``.gsd`` file, in frame order.

    A single-packing file gives a list of one. Reading a GSD frame that lacks the float64
    state warns :class:`PrecisionWarning`; a packing whose force-balance residual exceeds
    :data:`FORCE_BALANCE_TOL` (1e-6) warns :class:`ForceBalanceWarning` (relax it with
    :func:`rigidpts.generate.minimize`, ``rigidpts minimize FILE -o OUT``).
    """
    if file_format(path) == "npz":
        return load_npz_packings(path, _stacklevel=2)
    return load_gsd_packings(path, _stacklevel=2)


def load_packing(path: str | os.PathLike[str], frame: int | None = None) -> Packing:
    """One packing from a ``.npz`` or ``.gsd`` file.

    Parameters
    ----------
    path : path-like
        The file.
    frame : int, optional
        Which frame of a trajectory (0-based; negative counts from the end). Required when
        the file holds more than one packing.

    Raises
    ------
    PackingFormatError
        The file is not a readable packing file, holds several frames and ``frame`` is None,
        or ``frame`` is out of range.
    InvalidPackingError
        The stored data is not a valid packing.

    Warns
    -----
    ForceBalanceWarning
        The packing's force-balance residual exceeds :data:`FORCE_BALANCE_TOL`.
    PrecisionWarning
        A GSD frame without rigidpts' float64 state.
    """
    if file_format(path) == "npz":
        return load_npz_packing(path, frame, _stacklevel=2)
    return load_gsd_packing(path, frame, _stacklevel=2)


def save_packings(path: str | os.PathLike[str], packings: Sequence[Packing]) -> None:
    """Write a trajectory (a non-empty sequence of packings) as one file, atomically.

    The ``.npz`` layout uses ``n_frames`` and ``frame{k}/`` keys, even for one packing; a
    ``.gsd`` file gets one frame per packing.
    """
    fmt = file_format(path)
    if fmt == "npz":
        save_npz_packings(path, packings)
    else:
        save_gsd_packings(path, packings)


def save_packing(path: str | os.PathLike[str], packing: Packing) -> None:
    """Write one packing, atomically (``.npz``: the single-packing layout)."""
    fmt = file_format(path)
    if fmt == "npz":
        save_npz_packing(path, packing)
    else:
        save_gsd_packing(path, packing)
