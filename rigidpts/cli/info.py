"""``rigidpts info``: the summary of every packing in a file."""

from __future__ import annotations

import argparse

from rigidpts.cli.common import INFO_COLUMNS, print_json, print_table, summary_row

__all__ = ["add_parser", "run"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="summarise a packing file",
                       description="phi_J, phi, P, z, rattlers, residual, whether the"
                       " minimiser converged, and the box side L of every packing (the"
                       " default --center of the other commands is L/2).")
    p.add_argument("file", help="a .npz or .gsd packing file")
    p.add_argument("--json", action="store_true",
                   help="print a JSON list instead of a table; each row also gives the"
                   " packing's dimension dim (2 or 3)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigidpts.packing.io import load_packings

    rows = [summary_row(p) for p in load_packings(args.file)]
    if args.json:
        print_json({"file": args.file, "packings": rows})
        return 0
    print(f"# {args.file}: {len(rows)} packing(s); frames 0..{len(rows) - 1};"
          " box = side L (the box centre L/2 is the default --center)")
    friction = ("friction", "n_sliding") if any("friction" in r for r in rows) else ()
    print_table([r | {"frame": k} for k, r in enumerate(rows)],
                ("frame", *INFO_COLUMNS, *friction))
    unconverged = [k for k, r in enumerate(rows) if r["converged"] is False]
    if unconverged:
        print(f"# frame(s) {', '.join(map(str, unconverged))}: the minimiser did not reach"
              " its tolerance (see residual)")
    return 0
