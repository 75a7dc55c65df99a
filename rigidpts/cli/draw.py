"""``rigidpts draw``: picture of a packing and the classification inside a boundary."""

from __future__ import annotations

import argparse

from rigidpts.cli.common import load_frame


def add_parser(sub: argparse._SubParsersAction) -> None:
    from rigidpts.plotting.packing import DEFAULT_LAYERS, LAYERS

    p = sub.add_parser(
        "draw", help="draw the packing, boundary and cluster classification",
        description="Draw grains, contact forces, the boundary square and the classes"
        " (red local, yellow isostatic, green undetermined, blue wheel moves). Only the"
        " computation the chosen layers need is run.")
    p.add_argument("file", help="a .npz or .gsd packing file")
    p.add_argument("--center", type=float, nargs=2, metavar=("X", "Y"),
                   help="centre of the square (default: the box centre)")
    p.add_argument("--size", type=float, metavar="R",
                   help="side R (needed by the boundary and colour layers)")
    p.add_argument("--layers", nargs="+", choices=LAYERS, default=list(DEFAULT_LAYERS),
                   metavar="LAYER", help=f"any of {', '.join(LAYERS)} (default: all)")
    p.add_argument("--view", choices=("region", "box"), default="region",
                   help="frame the square (default) or the whole box")
    p.add_argument("--frame", type=int, help="frame of a multi-packing file")
    p.add_argument("--dpi", type=int, default=150)
    p.add_argument("-o", "--output", required=True, help="output image (.png, .svg, .pdf)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rigidpts.network import ContactNetwork
    from rigidpts.plotting.packing import draw_packing

    if not str(args.output).lower().endswith((".png", ".svg", ".pdf")):
        raise ValueError(f"output must end in .png, .svg or .pdf: {args.output!r}")
    packing = load_frame(args.file, args.frame)
    network = ContactNetwork.from_packing(packing)
    center = args.center if args.center else (packing.box / 2).tolist()
    fig, ax = plt.subplots(figsize=(7, 7))
    title = None if args.size is None else \
        f"R = {args.size:g} at ({center[0]:.3g}, {center[1]:.3g})"
    draw_packing(network, size=args.size, center=center, layers=args.layers, ax=ax,
                 view=args.view, title=title)
    fig.savefig(args.output, dpi=args.dpi, bbox_inches="tight")
    plt.close(fig)
    print(args.output)
    return 0
