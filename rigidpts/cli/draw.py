"""``rigidpts draw``: picture of a packing and the classification inside a boundary."""

from __future__ import annotations

import argparse

from rigidpts.cli.common import (
    add_region_args,
    check_count,
    check_output,
    check_region_args,
    load_frame,
    resolve_center,
)

__all__ = ["FIGURE_SUFFIXES", "add_parser", "run"]

FIGURE_SUFFIXES = (".png", ".svg", ".pdf")
"""The picture formats ``draw`` and ``run --figure`` write."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    from rigidpts.plotting.packing import LAYERS

    p = sub.add_parser(
        "draw", help="draw the packing, boundary and cluster classification",
        description="Draw grains, contact forces, the boundary square and the classes"
        " (red local, yellow isostatic, green undetermined, blue wheel moves). Only the"
        " computation the chosen layers need is run.")
    add_region_args(p, size_help="side R of the square (needed by the boundary and colour"
                    " layers)")
    p.add_argument("--layers", nargs="+", choices=LAYERS, default=list(LAYERS),
                   metavar="LAYER", help=f"any of {', '.join(LAYERS)} (default: all)")
    p.add_argument("--view", choices=("region", "box"), default="region",
                   help="frame the square (default) or the whole box")
    p.add_argument("--dpi", type=int, default=150,
                   help="resolution of a .png in dots per inch (default 150)")
    p.add_argument("-o", "--output", required=True, help="output image (.png, .svg, .pdf)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_region_args(args)
    check_count("--dpi", args.dpi, what="DPI")
    check_output(args.output, "-o", suffixes=FIGURE_SUFFIXES)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rigidpts.network import ContactNetwork
    from rigidpts.plotting.packing import draw_packing

    packing = load_frame(args.file, args.frame)
    network = ContactNetwork.from_packing(packing)
    center = resolve_center(args.center, packing.box).tolist()
    fig, ax = plt.subplots(figsize=(7, 7))
    title = None if args.size is None else \
        f"R = {args.size:g} at ({center[0]:.3g}, {center[1]:.3g})"
    try:
        draw_packing(network, size=args.size, center=center, layers=args.layers, ax=ax,
                     view=args.view, title=title)
        fig.savefig(args.output, dpi=args.dpi, bbox_inches="tight")
    finally:
        plt.close(fig)
    print(args.output)
    return 0
