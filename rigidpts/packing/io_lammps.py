"""Frictional packings from LAMMPS text dumps: an atom dump and a local dump of the contacts.

A user who ran LAMMPS's GRANULAR package (``pair_style granular``, 2D, periodic) brings two
files of the same timestep:

- an **atom dump** (``dump ... custom`` or ``write_dump all custom``) with the columns
  ``id``, ``x``, ``y`` and ``radius`` (or ``diameter``), in any order;
- a **local dump** of the pairs, written from ``compute ends all property/local patom1
  patom2`` and ``compute contacts all pair/local p1 p2 p3 force``, with the columns in this
  order: ``c_ends[1] c_ends[2] c_contacts[1] c_contacts[2] c_contacts[3] c_contacts[4]``
  (:data:`CONTACT_COLUMNS`; other names through ``columns=``).

In ``compute pair/local`` of a granular pair ``force`` is the normal force and ``p1, p2,
p3`` the tangential force on the *first* atom of the pair. :func:`lammps_contact_forces` turns
them into a :class:`~rigidpts.packing.ContactForces`: only touching pairs (the local dump
also lists neighbours within the cutoff, with zero force), the tangential force on the
second grain along ``t = (-n_y, n_x)``, the contact point in the middle of the overlap as
LAMMPS applies it (``arm = (R_i - delta / 2) / r``), and a contact at the Coulomb cone
(``|ft| >= mu fn (1 - 1e-9)``: LAMMPS cuts a sliding contact back to it) as sliding. A pair
listed twice must agree (the same ``fn``, opposite tangential forces) and is kept once;
otherwise, and for an atom id the atom dump does not have, a
:class:`~rigidpts.errors.PackingFormatError` says which.

Examples
--------
>>> import os, tempfile
>>> atoms = '''ITEM: TIMESTEP
... 100
... ITEM: NUMBER OF ATOMS
... 3
... ITEM: BOX BOUNDS pp pp pp
... 0 8
... 0 8
... -0.5 0.5
... ITEM: ATOMS id type x y z radius
... 1 1 2.0 2.0 0 0.5005
... 2 1 3.0 2.0 0 0.5005
... 3 1 2.5 2.8660254037844384 0 0.5005
... '''
>>> pairs = '''ITEM: TIMESTEP
... 100
... ITEM: NUMBER OF ENTRIES
... 3
... ITEM: BOX BOUNDS pp pp pp
... 0 8
... 0 8
... -0.5 0.5
... ITEM: ENTRIES c_ends[1] c_ends[2] c_contacts[1] c_contacts[2] c_contacts[3] c_contacts[4]
... 1 2 0 0 0 0.001
... 1 3 0 0 0 0.001
... 2 3 0 0 0 0.001
... '''
>>> with tempfile.TemporaryDirectory() as d:
...     for name, text in (("a.dump", atoms), ("c.dump", pairs)):
...         with open(os.path.join(d, name), "w") as fh:
...             _ = fh.write(text)
...     p = load_lammps_packing(os.path.join(d, "a.dump"), os.path.join(d, "c.dump"), mu=0.5)
>>> p.shape, p.contact_forces.n, p.metadata["timestep"]
('frictional-disk', 3, 100)
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rigidpts.errors import PackingFormatError
from rigidpts.grains import FrictionalDisks
from rigidpts.packing.contact_forces import ContactForces
from rigidpts.packing.model import Packing

__all__ = ["DumpFrame", "read_lammps_dump", "lammps_contact_forces", "load_lammps_packing",
           "CONTACT_COLUMNS", "SLIDE_TOL"]

CONTACT_COLUMNS = {"i": "c_ends[1]", "j": "c_ends[2]", "ftx": "c_contacts[1]",
                   "fty": "c_contacts[2]", "fn": "c_contacts[4]"}
"""The local dump's column of each quantity: the two atom ids, the tangential force on the
first atom (x, y) and the normal force."""

SLIDE_TOL = 1e-9
"""A contact with ``|ft| >= mu fn (1 - SLIDE_TOL)`` is at its cone: sliding."""


@dataclass(frozen=True)
class DumpFrame:
    """One frame of a LAMMPS text dump."""

    timestep: int
    bounds: NDArray[np.float64]
    """Box bounds, shape (3, 2): lo and hi per axis."""
    columns: dict[str, NDArray[np.float64]]
    """Column name -> values."""


def read_lammps_dump(path: str | os.PathLike[str]) -> list[DumpFrame]:
    """Every frame of a LAMMPS text dump (``ITEM: ATOMS`` or ``ITEM: ENTRIES``).

    Raises
    ------
    PackingFormatError
        A missing or malformed ``ITEM:`` section, a triclinic box, or rows whose length
        differs from the header's.
    """
    with open(path) as fh:
        lines = fh.read().splitlines()
    frames: list[DumpFrame] = []
    k = 0

    def fail(why: str) -> PackingFormatError:
        return PackingFormatError(f"{path}: line {k + 1}: {why}")

    while k < len(lines):
        if not lines[k].strip():
            k += 1
            continue
        if not lines[k].startswith("ITEM: TIMESTEP"):
            raise fail(f"expected 'ITEM: TIMESTEP', got {lines[k][:40]!r}")
        try:
            timestep = int(lines[k + 1])
            if not lines[k + 2].startswith("ITEM: NUMBER OF"):
                raise fail("expected 'ITEM: NUMBER OF ATOMS' or 'ENTRIES'")
            count = int(lines[k + 3])
        except (IndexError, ValueError) as exc:
            raise fail(f"malformed frame header ({exc})") from None
        k += 4
        if not lines[k].startswith("ITEM: BOX BOUNDS"):
            raise fail("expected 'ITEM: BOX BOUNDS'")
        if "xy" in lines[k].split():
            raise fail("a triclinic box is not supported")
        try:
            bounds = np.array([[float(v) for v in lines[k + a].split()[:2]] for a in (1, 2, 3)])
        except (IndexError, ValueError) as exc:
            raise fail(f"malformed box bounds ({exc})") from None
        k += 4
        head = lines[k].split()
        if len(head) < 3 or head[1] not in ("ATOMS", "ENTRIES"):
            raise fail("expected 'ITEM: ATOMS ...' or 'ITEM: ENTRIES ...' with column names")
        names = head[2:]
        rows = lines[k + 1:k + 1 + count]
        try:
            data = np.array([[float(v) for v in row.split()] for row in rows], dtype=float)
        except ValueError as exc:
            raise fail(f"a non-numeric value ({exc})") from None
        data = data.reshape(len(rows), -1) if len(rows) else np.zeros((0, len(names)))
        if len(rows) != count or data.shape[1] != len(names):
            raise fail(f"{count} rows of {len(names)} columns expected, got {data.shape}")
        frames.append(DumpFrame(timestep, bounds, {n: data[:, c] for c, n in enumerate(names)}))
        k += 1 + count
    if not frames:
        raise PackingFormatError(f"{path}: no frame")
    return frames


ZERO_FORCE_TOL = 1e-9
"""A pair with ``-ZERO_FORCE_TOL * mean(fn) <= fn < 0`` (damping on a pair separating at
rest) carries nothing: ``fn = ft = 0``; more tensile is a :class:`PackingFormatError`."""


def lammps_contact_forces(positions: NDArray, radii: NDArray, box: NDArray, i: NDArray,
                          j: NDArray, tangential_on_i: NDArray, fn: NDArray, mu: float,
                          where: str = "the LAMMPS pairs") -> ContactForces:
    """The contact table of LAMMPS granular pairs (grain indices ``i, j``; the tangential
    force on ``i``, shape (n, 2); the normal force): touching pairs only, ``ft`` on ``j``
    along ``t``, LAMMPS's contact point, contacts at the cone sliding (module docstring); a
    pair tensile within :data:`ZERO_FORCE_TOL` of the mean normal force carries nothing."""
    i = np.asarray(i, np.int64)
    j = np.asarray(j, np.int64)
    d = positions[j] - positions[i]
    d -= np.round(d / box) * box
    r = np.hypot(d[:, 0], d[:, 1])
    overlap = radii[i] + radii[j] - r
    touch = overlap > 0  # neighbours within the cutoff are listed too
    i, j, d, r, overlap = i[touch], j[touch], d[touch], r[touch], overlap[touch]
    tangential_on_i = np.asarray(tangential_on_i, float)[touch]
    fn = np.asarray(fn, float)[touch]
    n = d / r[:, None]
    ft = -(tangential_on_i[:, 0] * -n[:, 1] + tangential_on_i[:, 1] * n[:, 0])
    arm = (radii[i] - overlap / 2) / r
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    key = lo * (int(max(hi.max(initial=0), 0)) + 1) + hi
    _, first, count = np.unique(key, return_index=True, return_counts=True)
    if np.any(count > 2):
        raise PackingFormatError(f"{where}: a pair is listed more than twice")
    keep = np.zeros(len(key), bool)
    keep[first] = True
    for c in np.flatnonzero(~keep):  # a pair listed from both sides must agree
        o = int(np.flatnonzero((key == key[c]) & keep)[0])
        scale = max(abs(fn[o]), abs(fn[c]), 1e-300)
        if abs(fn[c] - fn[o]) > 1e-9 * scale or abs(ft[c] - ft[o]) > 1e-9 * scale:
            raise PackingFormatError(
                f"{where}: the pair ({lo[c]}, {hi[c]}) is listed twice with different forces"
                f" (fn {fn[o]:.6g} and {fn[c]:.6g}, ft {ft[o]:.6g} and {ft[c]:.6g})")
    i, j, fn, ft, arm = i[keep], j[keep], fn[keep], ft[keep], arm[keep]
    # the normal damping of a pair separating at rest can leave fn a hair below zero: a
    # touching pair that carries nothing, to LAMMPS's precision; beyond it, an error
    scale = float(np.mean(np.abs(fn))) if len(fn) else 1.0
    if np.any(fn < -ZERO_FORCE_TOL * scale):
        c = int(np.argmin(fn))
        raise PackingFormatError(f"{where}: the pair ({i[c]}, {j[c]}) has a tensile normal"
                                 f" force fn = {fn[c]:.6g} (the mean is {scale:.6g})")
    faint = fn < 0
    fn, ft = np.where(faint, 0.0, fn), np.where(faint, 0.0, ft)
    sliding = np.abs(ft) >= mu * fn * (1.0 - SLIDE_TOL)
    ft = np.where(sliding, np.where(ft < 0, -1.0, 1.0) * mu * fn, ft)  # on the cone exactly
    return ContactForces(i, j, fn, ft, mu, sliding=sliding & (fn > 0), arm=arm)


def _frame_at(frames: list[DumpFrame], timestep: int | None, path: Any) -> DumpFrame:
    if timestep is None:
        return frames[-1]
    for f in frames:
        if f.timestep == timestep:
            return f
    raise PackingFormatError(f"{path}: no frame at timestep {timestep} (has"
                             f" {[f.timestep for f in frames][:10]})")


def _column(frame: DumpFrame, name: str, path: Any) -> NDArray[np.float64]:
    if name not in frame.columns:
        raise PackingFormatError(f"{path}: no column {name!r} (has {list(frame.columns)})")
    return frame.columns[name]


def load_lammps_packing(atoms: str | os.PathLike[str], contacts: str | os.PathLike[str],
                        mu: float, *, timestep: int | None = None,
                        columns: dict[str, str] | None = None) -> Packing:
    """A frictional packing from a LAMMPS atom dump and local dump of one timestep.

    Parameters
    ----------
    atoms, contacts : path
        The two text dumps (module docstring).
    mu : float
        The friction coefficient of the run (dumps do not record it).
    timestep : int, optional
        Which frame (default: the last of the atom dump, and the contacts' frame of the
        same timestep).
    columns : dict, optional
        Local-dump column names for ``i``, ``j``, ``ftx``, ``fty``, ``fn`` if they differ
        from :data:`CONTACT_COLUMNS`.

    Raises
    ------
    PackingFormatError
        Malformed dumps, missing columns, no frame at the timestep, atom ids the atom dump
        does not have, a 3D box, or a pair listed twice with different forces.
    InvalidPackingError
        Forces the model refuses (``fn < 0``, outside the cone by more than the tolerance).
    """
    names = {**CONTACT_COLUMNS, **(columns or {})}
    frame = _frame_at(read_lammps_dump(atoms), timestep, atoms)
    local = _frame_at(read_lammps_dump(contacts), frame.timestep, contacts)
    ids = _column(frame, "id", atoms).astype(np.int64)
    order = np.argsort(ids)
    ids = ids[order]
    if "radius" in frame.columns:
        radii = frame.columns["radius"][order]
    else:
        radii = _column(frame, "diameter", atoms)[order] / 2.0
    lo, hi = frame.bounds[:2, 0], frame.bounds[:2, 1]
    pos = np.column_stack([_column(frame, "x", atoms), _column(frame, "y", atoms)])[order]
    if "z" in frame.columns and np.any(frame.columns["z"] != frame.columns["z"][0]):
        raise PackingFormatError(f"{atoms}: the atoms are not in one plane (a 3D dump)")
    pair_ids = [_column(local, names[k], contacts).astype(np.int64) for k in ("i", "j")]
    index = []
    for col in pair_ids:
        at = np.searchsorted(ids, col)
        bad = (at >= len(ids)) | (ids[np.minimum(at, len(ids) - 1)] != col)
        if np.any(bad):
            raise PackingFormatError(f"{contacts}: atom id {int(col[bad][0])} is not in"
                                     f" {atoms}")
        index.append(at)
    tangential = np.column_stack([_column(local, names["ftx"], contacts),
                                  _column(local, names["fty"], contacts)])
    box = hi - lo
    table = lammps_contact_forces(pos - lo, radii, box, index[0], index[1], tangential,
                                  _column(local, names["fn"], contacts), float(mu),
                                  where=str(contacts))
    metadata = {"protocol": "lammps-dump", "mu": float(mu), "timestep": frame.timestep,
                "atoms_file": os.fspath(atoms), "contacts_file": os.fspath(contacts)}
    return Packing(pos - lo, radii, box, 1.0, metadata, grain_model=FrictionalDisks(),
                   contact_forces=table)
