"""``rigidpts draw``: picture of a packing and the classification inside a boundary.

A 2D file is drawn with :func:`~rigidpts.plotting.draw_packing`. A 3D file is drawn
as a slab (:func:`~rigidpts.plotting.three_d.draw_slab`: the grains cut by the plane
``--slab-axis`` = ``--slab-position``, default z through the centre) or, with
``--view scatter``, as a 3D scatter view (:func:`~rigidpts.plotting.three_d.draw_scatter`).
``--gsd-classes OUT.gsd`` also writes the per-grain classes of the region as a GSD file for
OVITO (:func:`~rigidpts.plotting.export.save_gsd_classes`), from the same analysis.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from rigidpts.cli.common import (
    add_region_args,
    check_count,
    check_output,
    check_region_args,
    load_frame,
    resolve_center,
)
from rigidpts.errors import ParameterError, RegionError, show

__all__ = ["FIGURE_SUFFIXES", "SLAB_AXES", "add_parser", "run"]

FIGURE_SUFFIXES = (".png", ".svg", ".pdf")
"""The picture formats ``draw`` and ``run --figure`` write."""
SLAB_AXES = ("x", "y", "z")
"""The values of ``--slab-axis``: the plane is normal to this axis."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    from rigidpts.plotting.packing import EXTRA_LAYERS, LAYERS

    p = sub.add_parser(
        "draw", help="draw the packing, boundary and cluster classification",
        description="Draw grains, contact forces, the boundary square and the classes"
        " (red local, yellow isostatic, green undetermined, blue wheel moves). Only the"
        " computation the chosen layers need is run. A 3D packing is drawn as a slab (the"
        " grains cut by a plane, as circles) or, with --view scatter, as a 3D scatter view.")
    add_region_args(p, size_help="side R of the square (needed by the boundary and colour"
                    " layers)")
    p.add_argument("--layers", nargs="+", choices=LAYERS + EXTRA_LAYERS, default=None,
                   metavar="LAYER", help=f"any of {', '.join(LAYERS)} (default: all; all"
                   " but forces for --view scatter), and rigid (frictional packings: the"
                   " rigid clusters of the (3,3) pebble game)")
    p.add_argument("--view", choices=("region", "box", "scatter"), default="region",
                   help="frame the square (default) or the whole box; scatter (3D only): a"
                   " 3D scatter view of the grain centres instead of a slab (the region and"
                   " its margin, or the whole box without --size)")
    p.add_argument("--slab-axis", choices=SLAB_AXES, default=None,
                   help="3D only: the slab's plane is normal to this axis (default z)")
    p.add_argument("--slab-position", type=float, default=None, metavar="X",
                   help="3D only: where the plane cuts --slab-axis, in [0, L] (default: the"
                   " centre's coordinate)")
    p.add_argument("--gsd-classes", default=None, metavar="OUT.gsd",
                   help="also write the packing with the class of every grain as the GSD"
                   " particle type (outside, rattler, local, isostatic, undetermined), for"
                   " OVITO; needs --size")
    p.add_argument("--dpi", type=int, default=150,
                   help="resolution of a .png in dots per inch (default 150)")
    p.add_argument("-o", "--output", required=True, help="output image (.png, .svg, .pdf)")
    p.set_defaults(func=run)


def _check_3d_options(args: argparse.Namespace, dim: int) -> None:
    """Slab and scatter options apply to 3D packings only; refuse them on a 2D file."""
    if dim == 3:
        return
    given = [flag for flag, value in (("--slab-axis", args.slab_axis),
                                      ("--slab-position", args.slab_position))
             if value is not None]
    if args.view == "scatter":
        given.append("--view scatter")
    if given:
        raise ParameterError(f"{', '.join(given)}: for 3D packings only; this one is 2D")


def run(args: argparse.Namespace) -> int:
    check_region_args(args)
    check_count("--dpi", args.dpi, what="DPI")
    check_output(args.output, "-o", suffixes=FIGURE_SUFFIXES)
    if args.gsd_classes is not None:
        check_output(args.gsd_classes, "--gsd-classes", suffixes=(".gsd",))
        if args.size is None:
            raise RegionError("--gsd-classes needs --size R: the classes are those of a region")
    if args.slab_position is not None and not math.isfinite(args.slab_position):
        raise ParameterError(f"--slab-position must be a finite number, got"
                             f" {show(args.slab_position)}")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rigidpts.network import ContactNetwork
    from rigidpts.plotting.packing import LAYERS, draw_packing, required_analysis

    packing = load_frame(args.file, args.frame)
    _check_3d_options(args, packing.dim)
    center = resolve_center(args.center, packing.box).tolist()
    if packing.dim == 3:
        return _run_3d(args, packing, center)
    layers = list(LAYERS) if args.layers is None else args.layers
    network = ContactNetwork.from_packing(packing)
    analysis = None
    if args.gsd_classes is not None:
        from rigidpts.analysis import RegionAnalysis

        analysis = RegionAnalysis(network, args.size, center)
    fig, ax = plt.subplots(figsize=(7, 7))
    title = None if args.size is None else \
        f"R = {args.size:g} at ({center[0]:.3g}, {center[1]:.3g})"
    try:
        draw_packing(network, size=args.size, center=center, layers=layers, ax=ax,
                     view=args.view, title=title,
                     analysis=analysis if required_analysis(layers) else None)
    except BaseException:
        plt.close(fig)
        raise
    return _save(args, fig, network, analysis)


def _save(args: argparse.Namespace, fig: Any, network: Any, analysis: Any) -> int:
    """Write the picture and, with ``--gsd-classes``, the class export; print both names."""
    import matplotlib.pyplot as plt

    try:
        fig.savefig(args.output, dpi=args.dpi, bbox_inches="tight")
    finally:
        plt.close(fig)
    print(args.output)
    _export(args, network, analysis)
    return 0


def _export(args: argparse.Namespace, network: Any, analysis: Any) -> None:
    """Write ``--gsd-classes`` (if given) from the analysis the picture used."""
    if args.gsd_classes is not None:
        from rigidpts.plotting.export import save_gsd_classes

        save_gsd_classes(args.gsd_classes, network, analysis=analysis)
        print(args.gsd_classes)


def _run_3d(args: argparse.Namespace, packing: Any, center: list[float]) -> int:
    """A slab (default) or, with ``--view scatter``, a 3D scatter view of a sphere packing."""
    import matplotlib.pyplot as plt

    from rigidpts.network import ContactNetwork
    from rigidpts.plotting.packing import LAYERS, required_analysis
    from rigidpts.plotting.three_d import (
        SCATTER_LAYERS,
        draw_scatter,
        draw_slab,
        slab_section,
    )

    axis = SLAB_AXES.index(args.slab_axis or "z")
    scatter = args.view == "scatter"
    if scatter and (args.slab_axis is not None or args.slab_position is not None):
        raise ParameterError("--slab-axis and --slab-position draw a slab; --view scatter"
                             " draws none")
    position = args.slab_position
    cut = center[axis] % packing.box[axis] if position is None else position
    if not scatter:  # refuse a plane outside the box before the analysis runs
        slab_section(packing, axis, cut)
    layers = args.layers or list(SCATTER_LAYERS if scatter else LAYERS)
    network = ContactNetwork.from_packing(packing)
    analysis = None
    if args.size is not None and (args.gsd_classes is not None
                                  or required_analysis(layers)):
        from rigidpts.analysis import RegionAnalysis

        analysis = RegionAnalysis(network, args.size, center)
    where = f"({center[0]:.3g}, {center[1]:.3g}, {center[2]:.3g})"
    if scatter:
        fig = plt.figure(figsize=(7, 7))
        ax = fig.add_subplot(projection="3d")
        title = None if args.size is None else f"R = {args.size:g} at {where}"
    else:
        fig, ax = plt.subplots(figsize=(7, 7))
        title = (f"{SLAB_AXES[axis]} = {cut:.3g}" if args.size is None
                 else f"R = {args.size:g} at {where}, slab {SLAB_AXES[axis]} = {cut:.3g}")
    try:
        use = analysis if required_analysis(layers) else None
        if scatter:
            draw_scatter(network, args.size, center, layers=layers, ax=ax, analysis=use,
                         view="region", title=title)
        else:
            draw_slab(network, args.size, center, axis=axis, position=position,
                      layers=layers, ax=ax, analysis=use, view=args.view, title=title)
    except BaseException:
        plt.close(fig)
        raise
    return _save(args, fig, network, analysis)
