"""Shared helpers for CLI commands: loading, tables, JSON."""

from __future__ import annotations

import json
import math
import sys
from fractions import Fraction
from typing import Any

import numpy as np

from rigidpts.errors import RigidptsError
from rigidpts.network import ContactNetwork, summarize
from rigidpts.packing import Packing

__all__ = ["fraction", "load_frame", "print_json", "summary_row", "print_table", "SUMMARY_COLUMNS"]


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


def _clean(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def print_json(obj: dict) -> None:
    """Print one JSON object (non-finite floats become null / "inf")."""
    json.dump(_clean(obj), sys.stdout, indent=None)
    sys.stdout.write("\n")


SUMMARY_COLUMNS = ("n", "phi_J", "dphi", "phi", "pressure", "z", "dz", "rattlers", "residual",
                   "seconds")


def summary_row(packing: Packing, seconds: float | None = None) -> dict[str, Any]:
    """The per-packing summary (phi_J, phi, P, z, rattlers, residual, seconds)."""
    row = summarize(ContactNetwork.from_packing(packing))
    row["seconds"] = seconds if seconds is not None else packing.metadata.get("seconds")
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
    return str(value)


def print_table(rows: list[dict[str, Any]], columns: tuple[str, ...] | list[str],
                file=None) -> None:
    """A plain aligned text table."""
    file = file or sys.stdout
    cells = [[_fmt(r.get(c)) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[k]) for row in cells)) if cells else len(c)
              for k, c in enumerate(columns)]
    print("  ".join(c.rjust(w) for c, w in zip(columns, widths, strict=True)), file=file)
    for row in cells:
        print("  ".join(v.rjust(w) for v, w in zip(row, widths, strict=True)), file=file)


def fail(exc: BaseException) -> int:
    """One-line message on stderr, exit code 2."""
    kind = type(exc).__name__ if isinstance(exc, RigidptsError) else "error"
    print(f"rigidpts: {kind}: {exc}", file=sys.stderr)
    return 2
