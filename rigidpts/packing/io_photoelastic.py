"""Measured frictional packings: photoelastic contact lists and adjacency matrices.

Photoelastic experiments (annular and planar shear cells) solve every grain's contact forces
from its fringe pattern and publish them in two layouts (the ones of the RigidLibrary
datasets of Henkes et al.):

- a **contact list**: ``particle_positions.txt`` with rows ``frame, id, x, y, r, flag`` and
  ``Adjacency_list.txt`` with rows ``frame, id1, id2, ft, fn`` (comma separated; positions
  and radii in pixels). ``flag`` is 0 in the bulk and names the wall a grain touches:
  ``-1`` the inner and ``+1`` the outer ring of an annulus, or ``-2`` bottom, ``-1`` left,
  ``+1`` right, ``+2`` top of a square cell (``cell=``). A row with ``id2 = -1`` is a contact
  with a wall whose forces were measured (square cells);
- **adjacency matrices** (shear cells): ``ParticleData.dlm`` rows ``id, x, y, r, ...`` and
  dense ``N x N`` matrices of ``fn[i, j]`` and ``ft[i, j]`` (``NormWeighted...`` and
  ``TanWeighted...``), non-zero where ``i`` and ``j`` touch.

Both list each contact from both grains. The two readings must agree (``directions=
"agree"``, to ``direction_tol`` of the mean normal force) or are averaged (``"mean"``, the
largest disagreement and the one-sided contacts recorded in the metadata); a contact read
from one grain only is an error under ``"agree"``. ``fn < 0`` is an error, or dropped and
counted with ``tensile="drop"``; ``|ft| > mu fn`` is an error, or the contact slides with
``|ft|`` cut back to ``mu fn`` (``over_cone="slide"``, counted with the largest excess).
Nothing else is changed; every count lands in ``packing.metadata``.

The tangential force is taken in rigidpts' convention (on ``id2`` along ``t = (-n_y,
n_x)``, ``n`` from ``id1`` to ``id2``). The data list ``ft`` unchanged under swapping the
ends, as that convention does; its global sign is not stated, and changes no count and no
rank (a column changes sign; a sliding contact's tie ``fn + sign(ft) mu ft`` does not).

Walls (``walls="fixed"``, the default where the data name them): every grain that touches a
wall gets a contact with a *wall grain* of its own radius, mirrored across the wall (so the
normal is the wall's: radial from the annulus centre, or the square's axis), and every wall
grain is fixed (:class:`~rigidpts.packing.ContactForces` ``fixed``: no rows, one ground
body). Measured wall forces are used; where the data have none (annuli) the wall force is
the grain's missing balance, ``-sum`` of its listed forces projected on the wall normal and
tangent, cut into the Coulomb cone (a tensile or over-cone remainder is counted in the
metadata). A wall contact sticks (two unknowns). The annulus centre is fitted to the
flagged grains (two concentric circles, least squares; ``annulus_center_x``, ``_y``, the
ring radii ``annulus_radius_inner``, ``_outer`` and the fit's ``annulus_fit_rms`` in the
metadata, in the data's coordinates) unless given. ``walls="none"`` reads the grains alone.

The packing is open, not periodic: it is placed in the middle of a box twice its extent
plus a margin (minimum images are then plain differences), shifted by ``-(origin_x,
origin_y)`` from the data's coordinates, with ``metadata["open_boundary"] = True``.

Examples
--------
>>> import os, tempfile
>>> positions = "1,1,100,100,10,0\\n1,2,120,100,10,0\\n1,3,110,117.3,10,0\\n"
>>> contacts = "".join(f"1,{a},{b},0.01,1.0\\n" for a, b in
...                    [(1, 2), (2, 1), (1, 3), (3, 1), (2, 3), (3, 2)])
>>> with tempfile.TemporaryDirectory() as d:
...     for name, text in (("p.txt", positions), ("c.txt", contacts)):
...         with open(os.path.join(d, name), "w") as fh:
...             _ = fh.write(text)
...     p = read_contact_list(os.path.join(d, "p.txt"), os.path.join(d, "c.txt"), mu=0.3)
>>> p.shape, p.n, p.contact_forces.n, p.metadata["open_boundary"]
('frictional-disk', 3, 3, True)
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import InvalidPackingError, PackingFormatError
from rigidpts.packing.contact_forces import ContactForces
from rigidpts.packing.model import Packing

__all__ = ["read_contact_list", "read_adjacency_matrices", "SQUARE_WALLS", "ANNULUS_WALLS"]

SQUARE_WALLS = {-2: (0.0, -1.0), -1: (-1.0, 0.0), 1: (1.0, 0.0), 2: (0.0, 1.0)}
"""Flag of a square cell's wall and its outward normal: bottom, left, right, top."""
ANNULUS_WALLS = {-1: "inner", 1: "outer"}
"""Flag of an annulus ring."""

INSIDE = 1.0 - 1e-9
"""A computed wall force is cut to ``INSIDE * mu fn``: inside the cone, so it sticks."""

PathLike = str | os.PathLike[str]


def _table(path: PathLike, columns: int, what: str) -> NDArray[np.float64]:
    try:
        data = np.loadtxt(path, delimiter=",", ndmin=2)
    except ValueError as exc:
        raise PackingFormatError(f"{path}: not a comma-separated table of numbers ({exc})"
                                 ) from None
    if data.shape[1] != columns:
        raise PackingFormatError(f"{path}: {what} rows have {columns} columns, got"
                                 f" {data.shape[1]}")
    return data


def read_contact_list(positions: PathLike, contacts: PathLike, *, mu: float, frame: int = 1,
                      cell: str = "annulus", walls: str = "fixed",
                      directions: str = "agree", direction_tol: float = 1e-9,
                      tensile: str = "error", over_cone: str = "error",
                      annulus_center: ArrayLike | None = None) -> Packing:
    """One frame of a measured contact list as a frictional packing (module docstring).

    Parameters
    ----------
    positions, contacts : path
        ``frame, id, x, y, r, flag`` and ``frame, id1, id2, ft, fn`` rows.
    mu : float
        Friction coefficient of the material (the data do not carry it).
    frame : int
        The frame to read.
    cell : {"annulus", "square"}
        What the wall flags mean (:data:`ANNULUS_WALLS`, :data:`SQUARE_WALLS`).
    walls : {"fixed", "none"}
        Wall grains as fixed boundary bodies, or the grains alone (measured wall contacts
        then left out and counted, ``metadata["wall_rows_left_out"]``).
    directions : {"agree", "mean"}
        The two readings of a contact must agree, or are averaged.
    direction_tol : float
        Largest disagreement under ``"agree"``, relative to the mean normal force.
    tensile, over_cone : {"error", "drop"}, {"error", "slide"}
        What to do with ``fn < 0`` and with ``|ft| > mu fn``.
    annulus_center : (float, float), optional
        Centre of the rings (fitted to the flagged grains by default).

    Raises
    ------
    PackingFormatError
        Malformed tables, a missing frame, an unknown id, a flag the cell does not have, or
        (``"agree"``) readings that disagree or a contact read from one grain only.
    InvalidPackingError
        ``fn < 0`` or ``|ft| > mu fn`` under ``"error"``.
    ParameterError
        An unknown option.
    """
    _options(cell=(cell, ("annulus", "square")), walls=(walls, ("fixed", "none")),
             directions=(directions, ("agree", "mean")), tensile=(tensile, ("error", "drop")),
             over_cone=(over_cone, ("error", "slide")))
    grains = _table(positions, 6, "particle")
    grains = grains[grains[:, 0] == frame]
    rows = _table(contacts, 5, "contact")
    rows = rows[rows[:, 0] == frame]
    if not len(grains):
        raise PackingFormatError(f"{positions}: no particle of frame {frame}")
    ids = grains[:, 1].astype(np.int64)
    if len(np.unique(ids)) != len(ids):
        raise PackingFormatError(f"{positions}: frame {frame} lists a particle id twice")
    xy, radii, flag = grains[:, 2:4], grains[:, 4], grains[:, 5].astype(np.int64)
    allowed = ANNULUS_WALLS if cell == "annulus" else SQUARE_WALLS
    bad = ~np.isin(flag, [0, *allowed])
    if bad.any():
        raise PackingFormatError(f"{positions}: wall flag {int(flag[bad][0])} is not one of an"
                                 f" {cell} cell ({sorted(allowed)})")
    index = {int(k): n for n, k in enumerate(ids)}
    wall_rows = rows[rows[:, 2] == -1]
    pair_rows = rows[rows[:, 2] != -1]

    def grain_of(values: NDArray) -> NDArray[np.int64]:
        try:
            return np.array([index[int(v)] for v in values], dtype=np.int64)
        except KeyError as exc:
            raise PackingFormatError(f"{contacts}: frame {frame} names particle {exc}, which"
                                     f" {positions} does not list") from None

    a, b = grain_of(pair_rows[:, 1]), grain_of(pair_rows[:, 2])
    meta: dict[str, Any] = {"source": "photoelastic", "frame": int(frame),
                            "units": "pixel", "cell": cell}
    i, j, fn, ft = _merge_directions(a, b, pair_rows[:, 4], pair_rows[:, 3], directions,
                                     direction_tol, str(contacts), meta)
    wall_i = wall_fn = wall_ft = wall_normal = None
    touching = np.flatnonzero(flag != 0)
    if walls == "none":
        meta["wall_rows_left_out"] = int(len(wall_rows))
    elif len(wall_rows) and not len(touching):
        raise PackingFormatError(f"{contacts}: frame {frame} has wall contacts (id2 = -1)"
                                 " but no grain has a wall flag")
    if walls == "fixed" and len(touching):
        measured = {}
        for g, t_, n_ in zip(grain_of(wall_rows[:, 1]), wall_rows[:, 3], wall_rows[:, 4],
                             strict=True):
            if flag[g] == 0 or int(g) in measured:
                raise PackingFormatError(
                    f"{contacts}: particle {int(ids[g])} has a wall contact (id2 = -1) but"
                    f" {'no wall flag' if flag[g] == 0 else 'more than one'} in {positions}")
            measured[int(g)] = (float(n_), float(t_))
        if cell == "annulus":
            center = _annulus_center(xy, flag, annulus_center, meta)
            radial = xy[touching] - center
            radial /= np.linalg.norm(radial, axis=1)[:, None]
            wall_normal = np.where((flag[touching] == 1)[:, None], radial, -radial)
        else:
            wall_normal = np.array([SQUARE_WALLS[int(f)] for f in flag[touching]]).reshape(-1, 2)
        wall_i = touching
        wall_fn, wall_ft = _wall_forces(xy, radii, i, j, fn, ft, touching, wall_normal,
                                        measured, mu, meta)
    return _assemble(xy, radii, i, j, fn, ft, mu, wall_i, wall_normal, wall_fn, wall_ft,
                     tensile, over_cone, meta)


def read_adjacency_matrices(particles: PathLike, normal: PathLike, tangential: PathLike, *,
                            mu: float, directions: str = "mean", direction_tol: float = 1e-9,
                            tensile: str = "error", over_cone: str = "error") -> Packing:
    """A shear-cell frame from its particle table and its ``fn`` and ``ft`` matrices.

    ``particles``: rows ``id, x, y, r, ...`` (comma separated); ``normal``, ``tangential``:
    dense ``N x N`` comma-separated matrices, row ``a`` the forces read at grain ``a``. The
    data carry no walls, and none are added. Options as :func:`read_contact_list`; the
    published matrices disagree between the two readings (``directions="mean"`` by
    default, the disagreement recorded).
    """
    _options(directions=(directions, ("agree", "mean")), tensile=(tensile, ("error", "drop")),
             over_cone=(over_cone, ("error", "slide")))
    table = np.loadtxt(particles, delimiter=",", ndmin=2)
    if table.shape[1] < 4:
        raise PackingFormatError(f"{particles}: rows need id, x, y, r")
    n = len(table)
    Fn = np.loadtxt(normal, delimiter=",", ndmin=2)
    Ft = np.loadtxt(tangential, delimiter=",", ndmin=2)
    for path, M in ((normal, Fn), (tangential, Ft)):
        if M.shape != (n, n):
            raise PackingFormatError(f"{path}: a {n} x {n} matrix expected, got {M.shape}")
    a, b = np.nonzero((Fn != 0) | (Ft != 0))
    meta: dict[str, Any] = {"source": "photoelastic", "units": "pixel", "cell": "shear"}
    i, j, fn, ft = _merge_directions(a, b, Fn[a, b], Ft[a, b], directions, direction_tol,
                                     str(normal), meta)
    return _assemble(table[:, 1:3], table[:, 3], i, j, fn, ft, mu, None, None, None, None,
                     tensile, over_cone, meta)


def _options(**given: tuple[str, tuple[str, ...]]) -> None:
    from rigidpts.errors import ParameterError

    for name, (value, allowed) in given.items():
        if value not in allowed:
            raise ParameterError(f"{name} must be one of {list(allowed)}, got {value!r}")


def _merge_directions(a: NDArray, b: NDArray, fn: NDArray, ft: NDArray, directions: str,
                      tol: float, where: str, meta: dict[str, Any]
                      ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """One ``(i < j, fn, ft)`` per contact from readings at both grains."""
    if np.any(a == b):
        raise PackingFormatError(f"{where}: a grain touches itself (id {int(a[a == b][0])})")
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * (max(int(hi.max(initial=0)), 0) + 1) + hi
    uniq, first, inverse, count = np.unique(key, return_index=True, return_inverse=True,
                                            return_counts=True)
    if np.any(count > 2):
        raise PackingFormatError(f"{where}: a pair is read more than twice")
    # read from both grains: one reading with a < b and one with a > b
    forward = np.bincount(inverse, weights=a < b, minlength=len(uniq))
    if np.any((count == 2) & (forward != 1)):
        raise PackingFormatError(f"{where}: a pair is read twice from the same grain")
    one_sided = int(np.count_nonzero(count == 1))
    mean_fn = np.bincount(inverse, weights=fn, minlength=len(uniq)) / count
    mean_ft = np.bincount(inverse, weights=ft, minlength=len(uniq)) / count
    # the difference of two readings is twice either one's distance from their mean
    spread = 2.0 * max(float(np.max(np.abs(fn - mean_fn[inverse]), initial=0.0)),
                       float(np.max(np.abs(ft - mean_ft[inverse]), initial=0.0)))
    scale = float(np.mean(np.abs(mean_fn))) if len(uniq) else 1.0
    if directions == "agree":
        if one_sided:
            raise PackingFormatError(f"{where}: {one_sided} contact(s) read from one grain"
                                     " only (directions='mean' takes them as read)")
        if spread > tol * scale:
            raise PackingFormatError(
                f"{where}: the two readings of a contact differ by up to {spread:.3g}"
                f" ({spread / scale:.3g} of the mean fn); directions='mean' averages them")
    meta["one_sided_contacts"] = one_sided
    meta["direction_disagreement"] = spread / scale if scale else 0.0
    return lo[first], hi[first], mean_fn, mean_ft


def _annulus_center(xy: NDArray, flag: NDArray, given: ArrayLike | None,
                    meta: dict[str, Any]) -> NDArray[np.float64]:
    """The rings' centre: given, or the least-squares centre of two concentric circles
    through the inner- and outer-flagged grains (residual in the metadata)."""
    if given is not None:
        center = np.asarray(given, dtype=float).reshape(2)
        meta["annulus_center_x"], meta["annulus_center_y"] = center.tolist()
        meta["annulus_center_fitted"] = False
        return center
    groups = [xy[flag == f] for f in (-1, 1) if np.any(flag == f)]
    if not groups or sum(len(g) for g in groups) < 3:
        raise PackingFormatError("fewer than 3 grains touch the rings: give annulus_center")
    # |x - c|^2 = R_g^2  ->  2 x.c + (R_g^2 - |c|^2) = |x|^2: linear in c and one offset per ring
    rows, rhs = [], []
    for g, pts in enumerate(groups):
        off = np.zeros((len(pts), len(groups)))
        off[:, g] = 1.0
        rows.append(np.column_stack([2 * pts, off]))
        rhs.append(np.sum(pts**2, axis=1))
    sol = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    center = sol[:2]
    ring = [np.linalg.norm(pts - center, axis=1) for pts in groups]
    meta["annulus_center_x"], meta["annulus_center_y"] = center.tolist()
    meta["annulus_center_fitted"] = True
    for name, r in zip(("inner", "outer") if len(groups) == 2 else
                       (("inner",) if np.any(flag == -1) else ("outer",)), ring, strict=True):
        meta[f"annulus_radius_{name}"] = float(np.mean(r))
    meta["annulus_fit_rms"] = float(np.sqrt(np.mean(np.concatenate(
        [r - r.mean() for r in ring]) ** 2)))
    return center


def _wall_forces(xy: NDArray, radii: NDArray, i: NDArray, j: NDArray, fn: NDArray,
                 ft: NDArray, touching: NDArray, normal: NDArray, measured: dict[int, tuple],
                 mu: float, meta: dict[str, Any]) -> tuple[NDArray, NDArray]:
    """``(fn, ft)`` of every wall contact: measured, or the grain's missing balance (cut
    into the cone, the cuts counted)."""
    d = xy[j] - xy[i]
    n = d / np.linalg.norm(d, axis=1)[:, None]
    t = np.column_stack([-n[:, 1], n[:, 0]])
    force = np.zeros_like(xy)
    f = fn[:, None] * n + ft[:, None] * t
    np.add.at(force, j, f)
    np.add.at(force, i, -f)
    w_fn = np.empty(len(touching))
    w_ft = np.empty(len(touching))
    tensile = cut = 0
    for k, g in enumerate(touching.tolist()):
        nw = normal[k]
        tw = np.array([-nw[1], nw[0]])
        if g in measured:
            w_fn[k], w_ft[k] = measured[g]
            continue
        # the wall (end j of the contact, along nw) pushes the grain with -(fn nw + ft tw)
        w_fn[k], w_ft[k] = float(force[g] @ nw), float(force[g] @ tw)
        if w_fn[k] < 0:
            tensile += 1
            w_fn[k] = w_ft[k] = 0.0
        elif abs(w_ft[k]) >= INSIDE * mu * w_fn[k]:
            cut += 1  # just inside the cone: a wall contact with a computed force sticks
            w_ft[k] = np.sign(w_ft[k]) * INSIDE * mu * w_fn[k]
    meta["wall_contacts"] = len(touching)
    meta["wall_forces_measured"] = int(sum(int(g) in measured for g in touching.tolist()))
    meta["wall_forces_tensile"] = tensile
    meta["wall_forces_cut_to_cone"] = cut
    return w_fn, w_ft


def _assemble(xy: NDArray, radii: NDArray, i: NDArray, j: NDArray, fn: NDArray, ft: NDArray,
              mu: float, wall_i: NDArray | None, wall_normal: NDArray | None,
              wall_fn: NDArray | None, wall_ft: NDArray | None, tensile: str, over_cone: str,
              meta: dict[str, Any]) -> Packing:
    from rigidpts.grains import FrictionalDisks

    pos, rad = np.asarray(xy, float), np.asarray(radii, float)
    fixed = None
    if wall_i is not None and len(wall_i):  # measured wall forces meet the same checks
        mirror = pos[wall_i] + 2.0 * rad[wall_i, None] * wall_normal
        n0 = len(pos)
        fixed = np.arange(n0, n0 + len(wall_i))
        pos = np.vstack([pos, mirror])
        rad = np.concatenate([rad, rad[wall_i]])
        i = np.concatenate([i, wall_i])
        j = np.concatenate([j, fixed])
        fn = np.concatenate([fn, wall_fn])
        ft = np.concatenate([ft, wall_ft])
    neg = fn < 0
    if neg.any():
        if tensile == "error":
            c = int(np.flatnonzero(neg)[0])
            raise InvalidPackingError(f"{int(neg.sum())} contact(s) with fn < 0, e.g. grains"
                                      f" {int(i[c])}-{int(j[c])}: fn = {fn[c]:g}"
                                      " (tensile='drop' leaves them out, counted)")
        i, j, fn, ft = i[~neg], j[~neg], fn[~neg], ft[~neg]
    meta["dropped_tensile"] = int(neg.sum())
    over = np.abs(ft) > mu * fn
    meta["over_cone"] = int(over.sum())
    meta["over_cone_max"] = float(np.max(np.abs(ft[over]) / (mu * fn[over]), initial=0.0)) \
        if over.any() and mu > 0 else 0.0
    if over.any():
        if over_cone == "error":
            c = int(np.flatnonzero(over)[0])
            raise InvalidPackingError(
                f"{int(over.sum())} contact(s) outside the Coulomb cone, e.g. grains"
                f" {int(i[c])}-{int(j[c])}: |ft| / fn = {abs(ft[c]) / fn[c]:.3g} > mu = {mu:g}"
                " (over_cone='slide' takes them as sliding, |ft| cut to mu fn)")
        ft = np.where(over, np.sign(ft) * mu * fn, ft)
    margin = 4.0 * float(rad.max())
    extent = pos.max(axis=0) - pos.min(axis=0) + 2.0 * margin
    box = 2.0 * extent  # every pair within half the box: minimum images are differences
    low = pos.min(axis=0) - margin - 0.5 * extent  # the data in the middle of the box
    meta.update(open_boundary=True, mu=float(mu), n_particles=int(len(xy)),
                origin_x=float(low[0]), origin_y=float(low[1]))
    # slide_tol = 0: a contact slides at |ft| >= mu fn, the cut ones exactly there
    table = ContactForces(i, j, fn, ft, float(mu), slide_tol=0.0, fixed=fixed)
    return Packing(pos - low, rad, box, 1.0, meta, grain_model=FrictionalDisks(),
                   contact_forces=table)
