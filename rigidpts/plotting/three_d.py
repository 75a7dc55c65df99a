"""Pictures of a sphere packing: a slab (grains cut by a plane) and a 3D scatter view.

Both draw the layers of :func:`~rigidpts.plotting.draw_packing` (:data:`LAYERS`)
with its colours (``FILL``, ``LINE``, the cluster shades) and rules: only what a layer needs
is computed (:func:`required_analysis`), rattlers are white, the legend names the classes
drawn. :func:`draw_slab` draws the cross-sections (radius ``sqrt(r^2 - h^2)``) of the grains
that meet a plane, at every periodic image in view; :func:`draw_scatter` is an ``mplot3d``
scatter of the grain centres with the region's cube.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.patches import Circle
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import InvalidPackingError, ParameterError, RegionError, show
from rigidpts.network import ContactNetwork
from rigidpts.packing.model import Packing
from rigidpts.plotting.packing import (
    LAYERS,
    LINE,
    _add_legend,
    _check_layers,
    _colours,
    _draw_squares,
    _images,
    _plane_window,
    _region_of,
    required_analysis,
)

if TYPE_CHECKING:
    from rigidpts.analysis import RegionAnalysis

__all__ = ["AXES", "SCATTER_LAYERS", "Section", "slab_section", "draw_slab", "draw_scatter"]

AXES = ("x", "y", "z")
"""Axis names; ``axis=k`` cuts normal to ``AXES[k]``."""
SCATTER_LAYERS = tuple(layer for layer in LAYERS if layer != "forces")
"""The default layers of :func:`draw_scatter`: all but ``forces`` (in 3D the contact lines
of a whole region hide the grains)."""

_EDGE = "#555555"


@dataclass(frozen=True)
class Section:
    """The grains cut by the plane ``x_axis = position``.

    ``grains`` (sorted packing indices), their signed minimum-image distances ``height`` from
    the plane and cross-section radii ``radius = sqrt(r^2 - h^2)``; ``plane`` is the pair of
    in-plane axes (increasing), the picture's horizontal and vertical.
    """

    axis: int
    position: float
    plane: tuple[int, int]
    grains: NDArray[np.int64]
    height: NDArray[np.float64]
    radius: NDArray[np.float64]


def _check_axis(axis: Any) -> int:
    if isinstance(axis, bool) or not isinstance(axis, int | np.integer) or not 0 <= axis < 3:
        raise ParameterError(f"axis must be 0, 1 or 2 (x, y or z), got {show(axis)}")
    return int(axis)


def slab_section(packing: Packing, axis: int = 2, position: float | None = None) -> Section:
    """The grains whose sphere meets the plane ``x_axis = position`` (default ``L/2``).

    Raises
    ------
    InvalidPackingError
        A packing that is not 3D.
    ParameterError
        ``axis`` not 0, 1 or 2; ``position`` not a finite number in ``[0, L_axis]``.

    Examples
    --------
    >>> p = Packing([[1, 1, 1.0], [3, 3, 2.4], [2, 1, 3.5]], [0.5, 0.5, 0.5], [4.0, 4, 4])
    >>> s = slab_section(p, axis=2, position=2.0)
    >>> s.grains.tolist(), s.height.round(3).tolist(), s.radius.round(3).tolist(), s.plane
    ([1], [0.4], [0.3], (0, 1))
    """
    if packing.dim != 3:
        raise InvalidPackingError(f"a slab needs a 3D packing; this one is {packing.dim}D:"
                                  " draw it with rigidpts.plotting.draw_packing")
    axis = _check_axis(axis)
    side = float(packing.box[axis])
    position = side / 2 if position is None else position
    if not (isinstance(position, int | float | np.number) and math.isfinite(position)
            and 0.0 <= position <= side):
        raise ParameterError(f"the slab position along {AXES[axis]} must be a finite number"
                             f" in the box [0, {side:g}], got {show(position)}")
    h = packing.positions[:, axis] - float(position)
    h -= side * np.round(h / side)
    r = packing.radii
    grains = np.flatnonzero(np.abs(h) < r)
    plane = tuple(k for k in range(3) if k != axis)
    return Section(axis, float(position), plane, grains, h[grains],  # type: ignore[arg-type]
                   np.sqrt(r[grains] ** 2 - h[grains] ** 2))


def _prepare(network: ContactNetwork, size: float | None, center: ArrayLike | None,
             layers: Sequence[str], analysis: RegionAnalysis | None, view: str, what: str
             ) -> tuple[float | None, NDArray, bool]:
    """Checks shared by both pictures; the size, the centre, and whether a layer needs an
    analysis."""
    _check_layers(layers)
    if view not in ("region", "box"):
        raise ParameterError(f"view must be 'region' or 'box', got {view!r}")
    if network.packing.dim != 3:
        raise InvalidPackingError(f"{what} needs a 3D packing; this one is"
                                  f" {network.packing.dim}D: draw it with"
                                  " rigidpts.plotting.draw_packing")
    size, center = _region_of(network, size, center, analysis)
    if center.shape != (3,) or not np.all(np.isfinite(center)):
        raise RegionError(f"the centre must be three finite numbers, got {show(center)}")
    needs = required_analysis(layers)
    if (needs or "boundary" in layers) and size is None:
        raise RegionError("the boundary and colour layers need a size R (or an analysis)")
    return size, center, needs


def _analyse(network: ContactNetwork, size: float | None, center: NDArray, needs: bool,
             analysis: RegionAnalysis | None) -> RegionAnalysis | None:
    if needs and analysis is None:
        from rigidpts.analysis import RegionAnalysis

        analysis = RegionAnalysis(network, size, center)
    return analysis if needs else None


def _legend_items(items: dict[str, str], fills: Sequence[str], lines: Sequence[str]
                  ) -> dict[str, str]:
    """The legend entries of the classes actually drawn (fill or contact colour shown)."""
    shown_fill, shown_line = set(fills), set(lines)
    keep = {}
    for label, colour in items.items():
        key = "wheel" if label == "wheel move" else label
        if colour in shown_fill or LINE.get(key) in shown_line:
            keep[label] = colour
    return keep


def draw_slab(
    network: ContactNetwork,
    size: float | None = None,
    center: ArrayLike | None = None,
    *,
    axis: int = 2,
    position: float | None = None,
    layers: Sequence[str] = LAYERS,
    ax: Axes | None = None,
    analysis: RegionAnalysis | None = None,
    view: str = "region",
    margin: float = 1.0,
    force_width: float = 1.0,
    legend: bool = True,
    title: str | None = None,
) -> Axes:
    """Draw the cross-sections of the grains cut by a plane, coloured by class.

    Parameters
    ----------
    network : ContactNetwork
        A 3D contact network.
    size, center : float, (float, float, float)
        The region cube, as in :func:`~rigidpts.plotting.draw_packing` (defaults
        from ``analysis``; ``center`` otherwise the box centre).
    axis : {0, 1, 2}
        The plane is normal to x, y or z; the picture's axes are the other two, in order.
    position : float, optional
        Where the plane cuts ``axis``, in ``[0, L_axis]`` (default: the centre's
        coordinate, through the middle of the region).
    layers : sequence of str
        Any of :data:`LAYERS` (default: all). ``forces`` draws the contacts between two cut
        grains (centre to centre); ``boundary`` the region's square cross-section, if the
        plane cuts the cube; boundary grains have a dashed outline.
    ax, analysis, view, margin, force_width, legend, title
        As in :func:`~rigidpts.plotting.draw_packing`.

    Returns
    -------
    matplotlib.axes.Axes

    Raises
    ------
    InvalidPackingError
        A 2D network.
    ParameterError
        An unknown layer or view, a bad ``axis`` or ``position``.
    RegionError
        Colour or boundary layers without a size, or an analysis that disagrees.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> rng = np.random.default_rng(0)
    >>> p = Packing(rng.uniform(0, 4.5, (120, 3)), np.full(120, 0.6), [4.5] * 3)
    >>> net = ContactNetwork.from_packing(p)
    >>> ax = draw_slab(net, 3.5, axis=2, layers=("grains", "forces", "boundary", "classes"))
    >>> sorted(t.get_text() for t in ax.get_legend().get_texts())
    ['boundary grain', 'isostatic', 'local', 'rattler', 'undetermined']
    >>> ax.get_xlabel(), ax.get_ylabel()
    ('x', 'y')
    """
    import matplotlib.pyplot as plt

    size, center, needs = _prepare(network, size, center, layers, analysis, view,
                                   "draw_slab")
    packing = network.packing
    box = packing.box
    pos_axis = float(center[_check_axis(axis)] % box[axis]) if position is None else position
    sec = slab_section(packing, axis, pos_axis)
    analysis = _analyse(network, size, center, needs, analysis)
    u, v = sec.plane
    box2, center2 = box[[u, v]], center[[u, v]]
    win = _plane_window(box2, float(box.max()), size, center2, view, margin)
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 6))
    fill, dashed, line, legend_items = _colours(network, analysis, layers)
    drawn_fill: list[str] = []
    drawn_line: list[str] = []
    if ("grains" in layers or needs) and len(sec.grains):
        idx, pos = _images(packing.positions[sec.grains][:, [u, v]], box2, win,
                           2 * float(packing.radii.max()))
        grains, radii = sec.grains[idx], sec.radius[idx]
        for style, sel in (("solid", ~dashed[grains]), ("dashed", dashed[grains])):
            if sel.any():
                ax.add_collection(PatchCollection(
                    [Circle(p, r) for p, r in zip(pos[sel], radii[sel], strict=True)],
                    facecolors=list(fill[grains[sel]]), edgecolors=_EDGE, linewidths=0.5,
                    linestyles=style, zorder=1))
        drawn_fill = list(fill[grains])
    if "forces" in layers and network.n_contacts:
        cut = np.zeros(packing.n, dtype=bool)
        cut[sec.grains] = True
        chosen = np.flatnonzero(cut[network.i] & cut[network.j])
        if len(chosen):
            reach = float(np.max(network.distance))
            idx, start = _images(packing.positions[network.i[chosen]][:, [u, v]], box2, win,
                                 reach)
            contacts = chosen[idx]
            end = start + network.vector[contacts][:, [u, v]]
            widths = force_width * network.force[contacts] / max(float(network.force.mean()),
                                                                 1e-300)
            ax.add_collection(LineCollection(
                np.stack([start, end], axis=1), colors=list(line[contacts]),
                linewidths=np.clip(widths, 0.15, 5.0), zorder=2, capstyle="round"))
            drawn_line = list(line[contacts])
    if "boundary" in layers and size is not None and size < box.max():
        offset = sec.position - center[axis]
        offset -= box[axis] * np.round(offset / box[axis])
        if abs(offset) < size / 2:  # the plane cuts the cube
            _draw_squares(ax, center2, size, box2, win)
    ax.set_xlim(win[0], win[1])
    ax.set_ylim(win[2], win[3])
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_xlabel(AXES[u])
    ax.set_ylabel(AXES[v])
    items = _legend_items(legend_items, drawn_fill, drawn_line)
    if legend and items:
        shown = np.zeros(packing.n, dtype=bool)
        shown[sec.grains] = True
        _add_legend(ax, items, bool(np.any(dashed & shown)))
    if title:
        ax.set_title(title)
    return ax


def _cube_edges(corner: NDArray, sides: NDArray) -> list[NDArray]:
    """The 12 edges of an axis-aligned box, as (2, 3) arrays."""
    edges = []
    for a in range(3):
        b, c = (k for k in range(3) if k != a)
        for sb in (0, 1):
            for sc in (0, 1):
                p = np.array(corner, dtype=float)
                p[b] += sb * sides[b]
                p[c] += sc * sides[c]
                q = p.copy()
                q[a] += sides[a]
                edges.append(np.stack([p, q]))
    return edges


def draw_scatter(
    network: ContactNetwork,
    size: float | None = None,
    center: ArrayLike | None = None,
    *,
    layers: Sequence[str] = SCATTER_LAYERS,
    ax: Any = None,
    analysis: RegionAnalysis | None = None,
    view: str = "region",
    margin: float = 1.0,
    force_width: float = 1.0,
    legend: bool = True,
    title: str | None = None,
    outside_alpha: float = 0.15,
    marker_scale: float = 0.5,
) -> Any:
    """A 3D scatter view of the grain centres, coloured by class, with the region cube.

    Parameters
    ----------
    network : ContactNetwork
        A 3D contact network.
    layers : sequence of str
        Any of :data:`LAYERS` (default :data:`SCATTER_LAYERS`, all but ``forces``).
    size, center, analysis, view, margin, force_width, legend, title
        As in :func:`draw_slab`. ``view="region"`` shows the grains whose centre lies within
        ``margin`` of the cube, each at its periodic image nearest the centre; ``"box"``
        (or no size, or the whole system) every grain in ``[0, L)``.
    ax : mpl_toolkits.mplot3d.Axes3D, optional
        Draw into it (default: a new figure).
    outside_alpha : float
        Opacity of the grains outside the region when a colour layer is drawn, so that
        the region's classes show through (1 when no colour layer is drawn).
    marker_scale : float
        Marker diameter over the grain diameter, roughly (the projection is not exact);
        below 1 the grains are drawn apart so that the inside of the region shows.

    Returns
    -------
    mpl_toolkits.mplot3d.Axes3D
        Its first collection is the scatter (one point per grain in view).

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> rng = np.random.default_rng(0)
    >>> p = Packing(rng.uniform(0, 4.5, (120, 3)), np.full(120, 0.6), [4.5] * 3)
    >>> net = ContactNetwork.from_packing(p)
    >>> ax = draw_scatter(net, 3.5, view="box", layers=("grains", "boundary", "classes"))
    >>> ax.figure.canvas.draw()
    >>> ax.name, len(ax.collections[0].get_facecolors())
    ('3d', 120)
    """
    import matplotlib.pyplot as plt

    size, center, needs = _prepare(network, size, center, layers, analysis, view,
                                   "draw_scatter")
    packing = network.packing
    box = packing.box
    whole = view == "box" or size is None or size >= box.max()
    analysis = _analyse(network, size, center, needs, analysis)
    if ax is None:
        fig = plt.figure(figsize=(6, 6))
        ax = fig.add_subplot(projection="3d")
    if whole:
        pos = np.mod(packing.positions, box)
        lo, hi = np.zeros(3), box.astype(float)
    else:
        d = packing.positions - center
        pos = center + d - box * np.round(d / box)
        lo, hi = center - size / 2 - margin, center + size / 2 + margin
    shown = np.flatnonzero(np.all((pos >= lo) & (pos <= hi), axis=1))
    fill, dashed, line, legend_items = _colours(network, analysis, layers)
    drawn_fill: list[str] = []
    drawn_line: list[str] = []
    if "grains" in layers or needs:
        from matplotlib.colors import to_rgba

        inside = np.zeros(packing.n, dtype=bool)
        if analysis is not None:
            inside[analysis.region.grains] = True
        alpha = np.where(inside[shown] | (analysis is None), 1.0, outside_alpha)
        colours = [to_rgba(c, a) for c, a in zip(fill[shown], alpha, strict=True)]
        width_pt = ax.get_position().width * ax.figure.get_figwidth() * 72
        # points per unit length, roughly: the projected cube spans ~0.6 of the axes
        scale = 0.6 * marker_scale * width_pt / float(np.max(hi - lo))
        ax.scatter(*pos[shown].T, s=(2 * packing.radii[shown] * scale) ** 2, c=colours,
                   edgecolors=[_EDGE if dashed[g] else (0.33, 0.33, 0.33, a)
                               for g, a in zip(shown, alpha, strict=True)],
                   linewidths=np.where(dashed[shown], 1.0, 0.3), depthshade=False)
        drawn_fill = list(fill[shown])
    if "forces" in layers and network.n_contacts:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        on = np.zeros(packing.n, dtype=bool)
        on[shown] = True
        chosen = np.flatnonzero(on[network.i] & on[network.j])
        start = pos[network.i[chosen]]
        segs = np.stack([start, start + network.vector[chosen]], axis=1)
        widths = force_width * network.force[chosen] / max(float(network.force.mean()), 1e-300)
        ax.add_collection3d(Line3DCollection(list(segs), colors=list(line[chosen]),
                                             linewidths=np.clip(widths, 0.15, 5.0)))
        drawn_line = list(line[chosen])
    if "boundary" in layers:
        region_cube = size is not None and size < box.max()
        corner, sides = ((center - size / 2, np.full(3, float(size))) if region_cube
                         else (np.zeros(3), box.astype(float)))
        colour = LINE["boundary"] if region_cube else LINE["outside"]
        for e in _cube_edges(corner, sides):
            ax.plot(*e.T, color=colour, linewidth=1.5)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo))
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    items = _legend_items(legend_items, drawn_fill, drawn_line)
    if legend and items:  # boundary grains: a thicker outline (no dashes at marker size)
        _add_legend(ax, items, False)
    if title:
        ax.set_title(title)
    return ax

