"""Shared helpers for CLI commands: loading, tables, JSON, messages, and the arguments
every command shares (the region arguments, budgets, counts, seeds, output paths).

The ``check_*`` helpers run before any work starts and raise a typed error (exit code 2):
:class:`~rigidpts.errors.RegionError` for a bad size or centre,
:class:`~rigidpts.errors.ParameterError` for everything else.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import tempfile
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import ParameterError, RegionError, RigidptsError, show
from rigidpts.network import ContactNetwork, summarize
from rigidpts.packing import Packing
from rigidpts.serialize import to_jsonable

__all__ = ["fraction", "load_frame", "print_json", "summary_row", "print_table", "fail",
           "warn", "show_warning", "plain", "SUMMARY_COLUMNS", "INFO_COLUMNS",
           "add_region_args", "check_region_args", "resolve_center", "check_output",
           "check_budget_flags", "check_count", "check_dphi", "check_seed", "check_positive"]


def fraction(text: str) -> float:
    """Parse ``0.5``, ``1/3`` or ``.25`` as a float (argparse type)."""
    try:
        return float(Fraction(text))
    except (ValueError, ZeroDivisionError) as exc:
        raise ValueError(f"not a number or fraction: {text!r}") from exc


def load_frame(path: str, frame: int | None) -> Packing:
    """One packing from a file; a multi-frame file needs ``--frame`` (error otherwise)."""
    from rigidpts.packing.io import load_packing

    return load_packing(path, frame)


def print_json(obj: dict) -> None:
    """Print one JSON object (via :func:`rigidpts.serialize.to_jsonable`: non-finite
    floats become null / "inf")."""
    json.dump(to_jsonable(obj), sys.stdout, indent=None)
    sys.stdout.write("\n")


SUMMARY_COLUMNS = ("n", "phi_J", "dphi", "phi", "pressure", "z", "dz", "rattlers", "residual",
                   "seconds")
INFO_COLUMNS = (*SUMMARY_COLUMNS[:-1], "converged", "box", SUMMARY_COLUMNS[-1])
"""The summary table of ``info``, ``generate`` and ``run``: the summary, the minimiser's
convergence and the box side(s) ``L`` (the default ``--center`` is ``L/2``)."""


def _box_text(box: np.ndarray) -> str:
    box = np.asarray(box, float)
    if np.all(box == box[0]):
        return f"{box[0]:.6g}"
    return " x ".join(f"{b:.6g}" for b in box)


def friction_keys(network: ContactNetwork) -> dict[str, Any]:
    """``{"friction": mu, "n_sliding": ...}`` for a frictional packing (``mu`` one number,
    or ``{"min", "max"}`` when contacts differ), ``{}`` otherwise: the keys ``--json`` adds
    after the fixed ones. ``n_sliding`` counts the network's sliding contacts (rattlers'
    contacts left out)."""
    table = network.packing.contact_forces
    if table is None:
        return {}
    rows = network.grains.table_rows(network)
    mu = table.mu[rows] if len(rows) else table.mu
    lo, hi = (float(mu.min()), float(mu.max())) if len(mu) else (0.0, 0.0)
    return {"friction": lo if lo == hi else {"min": lo, "max": hi},
            "n_sliding": int(np.count_nonzero(table.sliding[rows]))}


def summary_row(packing: Packing, seconds: float | None = None) -> dict[str, Any]:
    """The per-packing summary: ``n``, the dimension ``dim`` (2 or 3), phi_J, phi, P, z,
    rattlers, residual, seconds, then the minimiser's ``converged`` flag (None for a file
    without it), ``box`` (``L``, d lengths) and the grain ``shape``."""
    network = ContactNetwork.from_packing(packing)
    summary = summarize(network)
    row = {"n": summary.pop("n"), "dim": packing.dim, **summary}
    row["seconds"] = seconds if seconds is not None else packing.metadata.get("seconds")
    converged = packing.metadata.get("converged")
    row["converged"] = None if converged is None else bool(converged)
    row["box"] = [float(b) for b in packing.box]
    row["shape"] = packing.shape
    row.update(friction_keys(network))
    return row


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        v = float(value)
        if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
            return f"{v:.3e}"
        return f"{v:.6g}"
    if isinstance(value, list | tuple | np.ndarray) and len(value) and all(
            isinstance(v, float | int | np.number) for v in value):
        return _box_text(np.asarray(value, float))
    return str(value)


def print_table(rows: list[dict[str, Any]], columns: tuple[str, ...] | list[str],
                file: TextIO | None = None) -> None:
    """A plain aligned text table (``-`` for a missing value, ``yes``/``no`` for flags)."""
    file = file or sys.stdout
    cells = [[_fmt(r.get(c)) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[k]) for row in cells)) if cells else len(c)
              for k, c in enumerate(columns)]
    print("  ".join(c.rjust(w) for c, w in zip(columns, widths, strict=True)), file=file)
    for row in cells:
        print("  ".join(v.rjust(w) for v, w in zip(row, widths, strict=True)), file=file)


_NUMPY_SCALAR = re.compile(r"np\.(?:float|int|uint|complex)\d*\(([^()]*)\)")


def plain(text: str) -> str:
    """``text`` with NumPy scalar reprs (``np.float64(-0.5)``) shown as plain numbers.

    Examples
    --------
    >>> plain("radii must be positive (min np.float64(-0.5))")
    'radii must be positive (min -0.5)'
    """
    return _NUMPY_SCALAR.sub(r"\1", text)


def _one_line(text: str) -> str:
    return " ".join(plain(str(text)).split())


def fail(exc: BaseException) -> int:
    """One-line message on stderr (``rigidpts: TypeName: message``), exit code 2."""
    kind = type(exc).__name__ if isinstance(exc, RigidptsError) else "error"
    print(f"rigidpts: {kind}: {_one_line(exc)}", file=sys.stderr)
    return 2


def warn(message: str) -> None:
    """One ``rigidpts: warning: ...`` line on stderr (the result is still produced)."""
    print(f"rigidpts: warning: {_one_line(message)}", file=sys.stderr)


def show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                 file: TextIO | None = None, line: str | None = None) -> None:
    """A :func:`warnings.showwarning` for the command line: one line, no source line.

    ``rigidpts: warning: PrecisionWarning: ...`` instead of Python's
    ``path:line: PrecisionWarning: ...`` followed by the line of code that warned.
    """
    name = getattr(category, "__name__", "Warning")
    text = f"{name}: {message}" if name not in ("UserWarning", "Warning") else str(message)
    print(f"rigidpts: warning: {_one_line(text)}", file=file or sys.stderr)


# -- arguments every command shares ------------------------------------------------------

FILE_HELP = "a .npz or .gsd packing file"
FRAME_HELP = "frame of a multi-packing file (0-based; negative counts from the end)"
CENTER_HELP = ("centre of the square (default: the box centre L/2; `rigidpts info FILE`"
               " prints L)")


def add_region_args(parser: argparse.ArgumentParser, *, sizes: bool = False,
                    size_words: tuple[str, ...] = (),
                    size_required: bool = False, size_help: str | None = None,
                    centers_random: bool = False, file_help: str = FILE_HELP,
                    frame_help: str = FRAME_HELP, center_help: str = CENTER_HELP) -> None:
    """Add the arguments that choose a region: ``file``, ``--frame``, ``--center X Y`` and
    either ``--size R`` or ``--sizes R [R ...]``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        A sub-command's parser.
    sizes : bool
        ``--sizes`` (several, optional) instead of ``--size`` (one).
    size_words : tuple of str
        Words ``--sizes`` also takes, alone, instead of numbers (e.g. ``"events"``).
    size_required : bool
        ``--size`` is required (ignored with ``sizes``).
    size_help : str, optional
        Help of ``--size`` / ``--sizes`` (a generic one by default).
    centers_random : bool
        Also ``--centers-random K``, mutually exclusive with ``--center``.
    file_help, frame_help, center_help : str
        Help texts, for commands whose meaning differs (e.g. every frame is a packing).

    Check the values with :func:`check_region_args` before any work, and get the centre
    with :func:`resolve_center` once the packing (its box) is loaded.
    """
    parser.add_argument("file", help=file_help)
    parser.add_argument("--frame", type=int, help=frame_help)
    where: Any = parser.add_mutually_exclusive_group() if centers_random else parser
    where.add_argument("--center", type=float, nargs="+", metavar="X",
                       help=center_help + " (X Y for disks, X Y Z for spheres; any finite"
                       " numbers, wrapped into the periodic box: -5 is L - 5)")
    if centers_random:
        where.add_argument("--centers-random", type=int, metavar="K",
                           help="K >= 1 uniformly random centres per packing instead of"
                           " --center (seeded by --seed)")
    if sizes:
        def size_or_word(text: str) -> float | str:
            if text in size_words:
                return text
            try:
                return float(text)
            except ValueError:
                words = "".join(f" or {w!r}" for w in size_words)
                raise argparse.ArgumentTypeError(f"expected numbers{words}, got {text!r}"
                                                 ) from None

        parser.add_argument("--sizes", type=size_or_word, nargs="+", metavar="R",
                            help=size_help or "sizes R of the squares")
    else:
        parser.add_argument("--size", type=float, required=size_required, metavar="R",
                            help=size_help or "side R of the square; R >= max(L) is the"
                            " whole periodic system")




def check_region_args(args: argparse.Namespace) -> None:
    """Refuse a bad ``--size``/``--sizes``/``--center``/``--centers-random`` up front.

    Raises
    ------
    RegionError
        A size that is not a positive finite number, a centre that is not finite (any
        finite centre is accepted: regions compare grains with it by minimum image, so
        it is in effect wrapped into the periodic box).
    ParameterError
        ``--centers-random`` below 1.
    """
    for name in ("size", "sizes"):
        values = getattr(args, name, None)
        if values is None:
            continue
        values = values if isinstance(values, list) else [values]
        words = [v for v in values if isinstance(v, str)]
        if words and len(values) > 1:
            raise RegionError(f"--{name} {words[0]} stands alone: give it or numbers, not"
                              " both")
        bad = [v for v in values if not isinstance(v, str)
               and not (math.isfinite(v) and v > 0)]
        if bad:
            raise RegionError(f"--{name}: every size R must be a positive finite number,"
                              f" got {', '.join(map(show, bad))}")
    center = getattr(args, "center", None)
    if center is not None and (len(center) not in (2, 3)
                               or not all(math.isfinite(c) for c in center)):
        raise RegionError(f"--center must be two (2D) or three (3D) finite numbers, got"
                          f" ({', '.join(map(show, center))})")
    k = getattr(args, "centers_random", None)
    if k is not None:
        check_count("--centers-random", k, what="K")


def resolve_center(center: Sequence[float] | None, box: ArrayLike) -> NDArray[np.float64]:
    """The ``--center`` as an array, or the box centre ``L/2`` when it is not given.

    Raises
    ------
    RegionError
        A centre that is not one finite number per dimension of the box.

    Examples
    --------
    >>> resolve_center(None, [19.1, 19.1]).tolist(), resolve_center([1, 2], [5, 5]).tolist()
    ([9.55, 9.55], [1.0, 2.0])
    >>> resolve_center([1, 2], [5, 5, 5])
    Traceback (most recent call last):
    ...
    rigidpts.errors.RegionError: --center needs 3 numbers for this 3D packing (X Y Z), got 2
    """
    box = np.asarray(box, dtype=float)
    if center is None:
        return box / 2
    c = np.asarray(center, dtype=float).ravel()
    if c.shape != box.shape:
        names = " ".join("XYZ"[: len(box)])
        raise RegionError(f"--center needs {len(box)} numbers for this {len(box)}D packing"
                          f" ({names}), got {c.size}")
    if not np.all(np.isfinite(c)):
        raise RegionError("--center must be finite numbers, got "
                          f"({', '.join(map(show, c))})")
    return c


def check_count(flag: str, value: int, minimum: int = 1, what: str = "a count") -> int:
    """``value`` if it is an integer ``>= minimum``, else :class:`ParameterError` naming
    ``flag``."""
    if value < minimum:
        raise ParameterError(f"{flag} needs {what} >= {minimum}, got {value}")
    return value


def check_seed(flag: str, value: int) -> int:
    """``value`` if it is a valid random seed (a non-negative integer)."""
    if value < 0:
        raise ParameterError(f"{flag} must be a non-negative integer, got {value}")
    return value


def check_positive(flag: str, value: float | None) -> float | None:
    """``value`` if it is None or a positive finite number."""
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ParameterError(f"{flag} must be a positive finite number, got {show(value)}")
    return value


def check_dphi(flag: str, values: float | Sequence[float],
               grain_aspect: float | None = None) -> None:
    """Every distance to jamming in the generator's range, ``(0, 0.3]`` (ellipses, with a
    ``grain_aspect``: ``(0, 1]``; :func:`rigidpts.generate.jamming.dphi_limit`), else
    :class:`ParameterError` naming ``flag``."""
    from rigidpts.generate.jamming import dphi_limit

    top = dphi_limit(grain_aspect)
    for v in np.atleast_1d(np.asarray(values, dtype=float)).tolist():
        if not (math.isfinite(v) and 0 < v <= top):
            raise ParameterError(f"{flag} must lie in (0, {top:g}], got {show(v)}")


def check_budget_flags(seconds: float | None = None, steps: int | None = None,
                       target_se: float | None = None, *,
                       flags: dict[str, str] | None = None) -> None:
    """Check a sampling budget with the API's own check
    (:func:`rigidpts.sampling.check_budget`), its messages naming the options.

    ``flags`` renames the options in messages, e.g. ``{"seconds": "--sampler-seconds"}``.
    """
    from rigidpts.sampling import check_budget

    names = {"seconds": "--seconds", "steps": "--steps", "target_se": "--target-se",
             **(flags or {})}
    check_budget(seconds, steps, target_se, names=names)


def check_output(path: str | os.PathLike[str], flag: str, *,
                 suffixes: Sequence[str] | None = None, directory: bool = False) -> Path:
    """Refuse an output path that cannot be written, before any work starts.

    Parameters
    ----------
    path : path
        The file (or, with ``directory``, the directory) to be written.
    flag : str
        The option that gave it, for the message (``-o``, ``--figure``, ``--out``).
    suffixes : sequence of str, optional
        The allowed extensions (lower case, with the dot), e.g. ``(".png", ".svg")``.
    directory : bool
        ``path`` is a directory, created if missing: it must be a directory if it exists,
        and its nearest existing ancestor must be a writable directory.

    Returns
    -------
    Path

    Raises
    ------
    ParameterError
        A wrong extension, a directory where a file is wanted (or the reverse), a missing
        parent directory, or a place the process cannot write to.
    """
    text = os.fspath(path)
    p = Path(text)
    if not text:
        raise ParameterError(f"{flag}: an empty path")
    if directory:
        if p.exists() and not p.is_dir():
            raise ParameterError(f"{flag} {text}: exists and is not a directory")
        where = p
        while not where.exists():
            where = where.parent
        if not where.is_dir():
            raise ParameterError(f"{flag} {text}: {where} is not a directory")
    else:
        if suffixes is not None and p.suffix.lower() not in suffixes:
            raise ParameterError(f"{flag} {text}: the file name must end in "
                                 f"{', '.join(suffixes)}")
        if p.is_dir():
            raise ParameterError(f"{flag} {text}: is a directory, not a file")
        where = p.parent
        if not where.exists():
            raise ParameterError(f"{flag} {text}: directory {where} does not exist")
        if not where.is_dir():
            raise ParameterError(f"{flag} {text}: {where} is not a directory")
        if p.exists() and not os.access(p, os.W_OK):
            raise ParameterError(f"{flag} {text}: the file is read-only")
    if not os.access(where, os.W_OK | os.X_OK):
        raise ParameterError(f"{flag} {text}: cannot write in {where} (permission denied)")
    try:  # a real probe: os.access says yes to root even on a read-only file system
        with tempfile.TemporaryFile(dir=where):
            pass
    except OSError as exc:
        raise ParameterError(f"{flag} {text}: cannot write in {where}"
                             f" ({exc.strerror or exc})") from None
    return p
