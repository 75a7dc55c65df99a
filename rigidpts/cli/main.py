"""Entry point of the ``rigidpts`` command: sub-commands and uniform error handling.

Errors a user can cause (a ``RigidptsError``, a missing file, a bad value) print one line
on stderr, ``rigidpts: TypeName: message``, and exit with code 2. Every command checks its
arguments (budgets, counts, seeds, sizes, centres, output paths) before it starts working.
Warnings print as one line each, ``rigidpts: warning: ...``.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Sequence

from rigidpts import __version__
from rigidpts.cli import (
    clusters,
    correlate,
    draw,
    generate,
    info,
    minimize,
    nullity,
    run,
    sample,
    study,
)
from rigidpts.cli.common import fail, show_warning
from rigidpts.errors import RigidptsError

__all__ = ["COMMANDS", "build_parser", "main"]

# one line per command module; each module has add_parser(sub) and run(args)
COMMANDS = (
    run,
    generate,
    info,
    minimize,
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
    sub = parser.add_subparsers(dest="command", required=True,
                                help="the command; `rigidpts COMMAND --help` lists its options")
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; returns the exit code (0 ok, 2 user error, others per command).

    A user error prints one line; set ``RIGIDPTS_TRACEBACK=1`` to see the full traceback.
    """
    args = build_parser().parse_args(argv)
    with warnings.catch_warnings():
        warnings.showwarning = show_warning
        try:
            return int(args.func(args) or 0)
        except BrokenPipeError:
            # the reader went away (``rigidpts ... | head``): stop quietly, as Unix tools do
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 141
        except (RigidptsError, OSError, ValueError) as exc:
            if os.environ.get("RIGIDPTS_TRACEBACK"):
                raise  # for bug reports: the full traceback instead of one line
            return fail(exc)


if __name__ == "__main__":
    sys.exit(main())
