"""``rigidpts info``: the summary of every packing in a file."""

from __future__ import annotations

import argparse

from rigidpts.cli.common import SUMMARY_COLUMNS, print_json, print_table, summary_row


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="summarise a packing file",
                       description="phi_J, phi, P, z, rattlers and residual of every packing.")
    p.add_argument("file", help="a .npz or .gsd packing file")
    p.add_argument("--json", action="store_true", help="print a JSON list instead of a table")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigidpts.packing.io import load_packings

    rows = [summary_row(p) for p in load_packings(args.file)]
    if args.json:
        print_json({"file": args.file, "packings": rows})
    else:
        print(f"# {args.file}: {len(rows)} packing(s)")
        print_table(rows, SUMMARY_COLUMNS)
    return 0
