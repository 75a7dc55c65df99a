"""Pictures of a packing and of the classification inside a boundary (the paper's figures).

:func:`draw_packing` draws chosen *layers* on a matplotlib ``Axes``:

====================  ==============================================  =====================
layer                 what is drawn                                   computation it runs
====================  ==============================================  =====================
``grains``            every disk (rattlers white), periodic images    none
``forces``            every contact, line width proportional to f0    none
``boundary``          the red square of side R                        none
``classes``           grains/contacts of the region coloured red      local determination,
                      (local), yellow (isostatic), green (undet.)     exact determined set
``clusters``          one shade per (isostatic, underdetermined)      + clusters
                      cluster
``wheels``            wheel-move blocks in blue                       + matroid blocks
====================  ==============================================  =====================

Colour layers colour the grains, and the contacts when ``forces`` is drawn too. Boundary
grains of the region have a dashed outline; rattlers are white. Both appear in the legend.
Periodic images are drawn correctly: a disk near the box edge appears at each image that
meets the view, and a contact across the edge is drawn from each image of its first end
along its minimum-image vector.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.patches import Circle, Ellipse, Patch, Rectangle
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import InvalidPackingError, ParameterError, RegionError
from rigidpts.network import ContactNetwork
from rigidpts.packing.model import Packing

if TYPE_CHECKING:
    from rigidpts.analysis import RegionAnalysis

__all__ = [
    "LAYERS",
    "EXTRA_LAYERS",
    "RIGID_SHADES",
    "FILL",
    "LINE",
    "GREEN_SHADES",
    "YELLOW_SHADES",
    "draw_packing",
    "required_analysis",
]

LAYERS = ("grains", "forces", "boundary", "classes", "clusters", "wheels")
"""The default layers, in drawing order."""
EXTRA_LAYERS = ("rigid",)
"""Layers drawn only when asked for: ``rigid`` colours the rigid clusters of a frictional
network (:func:`rigidpts.analysis.rigid_clusters`), over the class colours."""
RIGID_SHADES = ("#4575b4", "#74add1", "#313695", "#abd9e9", "#5e3c99", "#b2abd2")
"""One shade per rigid cluster of two or more grains, largest first (cycled)."""

FILL = {"local": "#f08080", "isostatic": "#ffd92f", "undetermined": "#66c2a5",
        "wheel": "#6baed6", "outside": "#e6e6e6", "rattler": "#ffffff"}
"""Grain fill colours per class."""
LINE = {"local": "#b2182b", "isostatic": "#b8860b", "undetermined": "#1b7837",
        "wheel": "#08519c", "outside": "#404040", "boundary": "#e31a1c"}
"""Contact (and boundary square) colours per class."""
GREEN_SHADES = ("#66c2a5", "#a6d96a", "#1a9850", "#d9ef8b", "#b8e186", "#4dac26")
"""One shade per underdetermined cluster (cycled)."""
YELLOW_SHADES = ("#ffd92f", "#fdae61", "#fee08b", "#e6ab02")
"""One shade per isostatic cluster (cycled)."""

_CLASS = ("local", "isostatic", "undetermined")


def required_analysis(layers: Sequence[str]) -> bool:
    """Whether any layer needs a :class:`~rigidpts.analysis.RegionAnalysis`."""
    _check_layers(layers)
    return any(layer in ("classes", "clusters", "wheels") for layer in layers)


def _check_layers(layers: Sequence[str]) -> None:
    bad = [layer for layer in layers if layer not in LAYERS + EXTRA_LAYERS]
    if bad:
        raise ParameterError(f"unknown layer(s) {', '.join(bad)}; choose from"
                             f" {', '.join(LAYERS + EXTRA_LAYERS)}")


def _window(network: ContactNetwork, size: float | None, center, view: str,
            margin: float) -> tuple[float, float, float, float]:
    box = network.packing.box
    return _plane_window(box[:2], float(box.max()), size, center, view, margin)


def _plane_window(box: NDArray, box_max: float, size: float | None, center, view: str,
                  margin: float) -> tuple[float, float, float, float]:
    """The drawn window ``(x0, x1, y0, y1)`` of a plane with periodic sides ``box``: the
    whole plane for ``view="box"``, no size or the whole system (``size >= box_max``), else
    the square around ``center`` plus ``margin``."""
    if view == "box" or size is None or size >= box_max:
        return 0.0, float(box[0]), 0.0, float(box[1])
    if view != "region":
        raise ParameterError(f"view must be 'region' or 'box', got {view!r}")
    half = size / 2 + margin
    cx, cy = float(center[0]), float(center[1])
    return cx - half, cx + half, cy - half, cy + half


def _images(points: NDArray, box: NDArray, win: tuple, pad: float) -> tuple[NDArray, NDArray]:
    """Indices and positions of every periodic image of ``points`` within ``pad`` of the
    window."""
    x0, x1, y0, y1 = win
    idx, pos = [], []
    kx = range(int(np.floor((x0 - pad) / box[0])) - 1, int(np.ceil((x1 + pad) / box[0])) + 1)
    ky = range(int(np.floor((y0 - pad) / box[1])) - 1, int(np.ceil((y1 + pad) / box[1])) + 1)
    for sx in kx:
        for sy in ky:
            p = points + np.array([sx, sy]) * box
            on = (p[:, 0] > x0 - pad) & (p[:, 0] < x1 + pad) & (p[:, 1] > y0 - pad) \
                & (p[:, 1] < y1 + pad)
            idx.append(np.flatnonzero(on))
            pos.append(p[on])
    return np.concatenate(idx), np.concatenate(pos)


def _colours(network: ContactNetwork, analysis: RegionAnalysis | None, layers: Sequence[str]):
    """Grain fills, grain edge styles and contact colours from the chosen colour layers."""
    N = network.packing.n
    fill = np.full(N, FILL["outside"], dtype=object)
    fill[network.rattler] = FILL["rattler"]
    line = np.full(network.n_contacts, LINE["outside"], dtype=object)
    dashed = np.zeros(N, dtype=bool)
    legend: dict[str, str] = {}
    if analysis is None:
        if "rigid" in layers:
            _rigid_colours(network, fill, line, legend)
        return fill, dashed, line, legend
    region = analysis.region
    # the analysis classifies unknowns (columns); a contact with several takes the class of
    # its least determined one (later classes overwrite earlier ones below)
    of_contact = np.repeat(np.arange(network.n_contacts), network.unknown_counts)
    grains, contacts = region.grains, of_contact[region.contacts]
    dashed[region.boundary_grains] = True
    gcol, ccls = analysis.grain_class, analysis.contact_class
    for k, name in enumerate(_CLASS):
        fill[grains[gcol == k]] = FILL[name]
        line[contacts[ccls == k]] = LINE[name]
        if np.any(gcol == k) or np.any(ccls == k):
            legend[name] = FILL[name]
    if "clusters" in layers:
        for shades, clusters in ((YELLOW_SHADES, analysis.isostatic_clusters),
                                 (GREEN_SHADES, analysis.underdetermined_clusters)):
            for k, cl in enumerate(clusters):
                if cl.n_grains:
                    fill[cl.grains[_only_class(analysis, cl.grains, shades is GREEN_SHADES)]] \
                        = shades[k % len(shades)]
    if "wheels" in layers:
        for b in analysis.wheel_blocks:
            line[of_contact[b.contacts]] = LINE["wheel"]
            own = _exclusive_grains(analysis, b)
            fill[own] = FILL["wheel"]
            legend["wheel move"] = FILL["wheel"]
    if "rigid" in layers:
        _rigid_colours(network, fill, line, legend)
    if network.rattler.any():
        legend["rattler"] = FILL["rattler"]
    return fill, dashed, line, legend


def _rigid_colours(network: ContactNetwork, fill: NDArray, line: NDArray,
                   legend: dict[str, str]) -> None:
    """Rigid clusters of two or more grains in :data:`RIGID_SHADES` (largest first), the
    contacts inside them dark blue; grains rigid with no other stay as they are."""
    from rigidpts.analysis.rigid_clusters import rigid_clusters

    result = rigid_clusters(network)  # InvalidPackingError unless frictional
    for k in np.flatnonzero(result.sizes >= 2):
        fill[result.grain_cluster == k] = RIGID_SHADES[k % len(RIGID_SHADES)]
    line[result.contact_cluster >= 0] = "#08306b"
    if np.any(result.sizes >= 2):
        legend["rigid cluster"] = RIGID_SHADES[0]


def _only_class(analysis: RegionAnalysis, grains: NDArray, green: bool) -> NDArray[np.bool_]:
    pos = np.searchsorted(analysis.region.grains, grains)
    return analysis.grain_class[pos] == (2 if green else 1)


def _exclusive_grains(analysis: RegionAnalysis, block) -> NDArray[np.int64]:
    """Grains of a block none of whose undetermined contacts lie outside it (not hinges)."""
    net = analysis.network
    others = np.setdiff1d(analysis.underdetermined_clusters[block.cluster].contacts,
                          block.contacts)
    hinge = np.union1d(net.i[others], net.j[others])
    return np.setdiff1d(block.grains, hinge)


def _region_of(network: ContactNetwork, size: float | None, center: ArrayLike | None,
               analysis: RegionAnalysis | None) -> tuple[float | None, NDArray]:
    """Size and centre of the drawing: from the arguments, else from ``analysis``; raise
    :class:`~rigidpts.errors.RegionError` when both are given and disagree."""
    box = network.packing.box
    if analysis is None:
        return size, box / 2 if center is None else np.asarray(center, dtype=float)
    if analysis.network is not network:
        raise RegionError("the analysis belongs to another contact network")
    a_center = np.asarray(analysis.center, dtype=float)
    if size is not None and float(size) != analysis.size:
        raise RegionError(f"size {float(size):g} disagrees with the analysis (R ="
                          f" {analysis.size:g}); pass one of them")
    if center is not None:
        offset = np.asarray(center, dtype=float) - a_center
        if np.any(np.abs(offset - box * np.round(offset / box)) > 1e-12 * box):
            raise RegionError(f"centre {[float(x) for x in np.ravel(center)]} disagrees with"
                              f" the analysis (centre {a_center.tolist()}); pass one of them")
    return analysis.size, a_center


def _draw_squares(ax: Axes, center: NDArray, size: float, box: NDArray, win: tuple) -> None:
    """The boundary square of side ``size`` (in the plane of ``box``) at every periodic image
    meeting the window: a square across the box edge shows wrapped."""
    corner = np.asarray(center, dtype=float) - size / 2
    for sx in (-1, 0, 1):
        for sy in (-1, 0, 1):
            c = corner + np.array([sx, sy]) * box
            if c[0] < win[1] and c[0] + size > win[0] and c[1] < win[3] \
                    and c[1] + size > win[2]:
                ax.add_patch(Rectangle(tuple(c), size, size, fill=False,
                                       edgecolor=LINE["boundary"], linewidth=2.0,
                                       zorder=3))


def _add_legend(ax: Axes, legend_items: dict[str, str], dashed: bool) -> None:
    """The legend: one patch per class drawn, and the dashed boundary-grain outline."""
    handles = [Patch(facecolor=c, edgecolor="#555555", label=k)
               for k, c in legend_items.items()]
    if dashed:
        handles.append(Patch(facecolor="none", edgecolor="#555555", linestyle="--",
                             label="boundary grain"))
    ax.legend(handles=handles, loc="upper right", fontsize="small", framealpha=0.9)


def _grain_patches(packing: Packing, idx: NDArray, pos: NDArray) -> list[Patch]:
    """Circles, or ellipses at their orientation, for grains ``idx`` drawn at ``pos``."""
    if not packing.grains.angular:  # round grains
        return [Circle(p, r) for p, r in zip(pos, packing.radii[idx], strict=True)]
    axes = packing.semi_axes[idx]
    degrees = np.degrees(packing.angles[idx])
    return [Ellipse(p, 2 * a, 2 * b, angle=t)
            for p, (a, b), t in zip(pos, axes, degrees, strict=True)]


def draw_packing(
    network: ContactNetwork,
    *,
    size: float | None = None,
    center: ArrayLike | None = None,
    layers: Sequence[str] = LAYERS,
    analysis: RegionAnalysis | None = None,
    ax: Axes | None = None,
    view: str = "region",
    margin: float = 1.0,
    force_width: float = 1.0,
    legend: bool = True,
    title: str | None = None,
) -> Axes:
    """Draw the packing with the chosen layers; only what a layer needs is computed.

    Parameters
    ----------
    network : ContactNetwork
    size, center : float, (float, float)
        The boundary square (needed by ``boundary`` and the colour layers). Both default to
        those of ``analysis`` when it is given (and must agree with it if given too);
        otherwise ``center`` defaults to the box centre.
    layers : sequence of str
        Any of :data:`LAYERS` (default: all of them) and :data:`EXTRA_LAYERS` (``rigid``:
        the rigid clusters of a frictional network).
    analysis : RegionAnalysis, optional
        Reuse an analysis of the region (else one is made if a layer needs it). It must be
        an analysis of ``network``.
    ax : matplotlib Axes, optional
        Draw into it (default: a new figure).
    view : {"region", "box"}
        Frame the square plus ``margin``, or the whole periodic box.
    force_width : float
        Line width of a contact carrying the mean force ``f0``.

    Returns
    -------
    matplotlib.axes.Axes

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> net = overlapping_network(50, 6, seed=0)
    >>> ax = draw_packing(net, size=3.0, center=(3, 3), layers=("grains", "boundary"))
    >>> len(ax.patches) > 0 or len(ax.collections) > 0
    True
    """
    import matplotlib.pyplot as plt

    _check_layers(layers)
    if network.packing.dim != 2:
        raise InvalidPackingError(
            f"draw_packing needs a 2D packing; this one is {network.packing.dim}D: draw a"
            " sphere packing with rigidpts.plotting.three_d.draw_slab (grains cut by a"
            " plane) or draw_scatter (a 3D scatter view)")
    box = network.packing.box
    size, center = _region_of(network, size, center, analysis)
    needs = required_analysis(layers)
    if (needs or "boundary" in layers) and size is None:
        raise RegionError("the boundary and colour layers need a size R (or an analysis)")
    if needs and analysis is None:
        from rigidpts.analysis import RegionAnalysis

        analysis = RegionAnalysis(network, size, center)
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 6))
    win = _window(network, size, center, view, margin)
    fill, dashed, line, legend_items = _colours(network, analysis if needs else None, layers)
    packing = network.packing
    if "grains" in layers or needs or "rigid" in layers:
        idx, pos = _images(packing.positions, box, win, 2 * packing.reach.max())
        for style, sel in (("solid", ~dashed[idx]), ("dashed", dashed[idx])):
            if not sel.any():
                continue
            patches = _grain_patches(packing, idx[sel], pos[sel])
            ax.add_collection(PatchCollection(
                patches, facecolors=list(fill[idx[sel]]), edgecolors="#555555",
                linewidths=0.5, linestyles=style, zorder=1))
    if "forces" in layers and network.n_contacts:
        reach = float(np.max(network.distance))
        idx, start = _images(network.packing.positions[network.i], box, win, reach)
        # contact c starts at an image of grain i[c]; idx runs over contacts here
        end = start + network.vector[idx]
        widths = force_width * network.force[idx] / max(float(network.force.mean()), 1e-300)
        ax.add_collection(LineCollection(np.stack([start, end], axis=1), colors=list(line[idx]),
                                         linewidths=np.clip(widths, 0.15, 5.0), zorder=2,
                                         capstyle="round"))
    if "boundary" in layers and size is not None and size < box.max():
        _draw_squares(ax, center, size, box, win)
    ax.set_xlim(win[0], win[1])
    ax.set_ylim(win[2], win[3])
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if legend and legend_items:
        _add_legend(ax, legend_items, bool(dashed.any()))
    if title:
        ax.set_title(title)
    return ax
