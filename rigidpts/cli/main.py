"""Entry point of the ``rigidpts`` command: sub-commands and uniform error handling.

Errors a user can cause (a ``RigidptsError``, a missing file, a bad value) print one line
on stderr and exit with code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from rigidpts import __version__
from rigidpts.cli import clusters, correlate, draw, generate, info, nullity, run, sample, study
from rigidpts.cli.common import fail
from rigidpts.errors import RigidptsError

# one line per command module; each module has add_parser(sub) and run(args)
COMMANDS = (
    run,
    generate,
    info,
    nullity,
    clusters,
    draw,
    sample,
    correlate,
    study,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rigidpts",
        description="Rigidity analysis of jammed disk packings: A(R), true nullity, R0.")
    parser.add_argument("--version", action="version", version=f"rigidpts {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (RigidptsError, FileNotFoundError, IsADirectoryError, ValueError) as exc:
        return fail(exc)


if __name__ == "__main__":
    sys.exit(main())
