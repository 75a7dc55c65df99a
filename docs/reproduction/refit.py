"""Recompute the R0 rows of a committed report's systematics table from its compact table.

The Parquet stores behind ``docs/reproduction/`` are not in git; each report folder has
``report.json`` and ``r0_per_packing.csv`` (per state: ``R0``, ``R0_nominal``, exact and
grid, the saturated fractions, the pressure and ``dphi_realised``, averaged over the
sweep centres: :func:`rigidpts.scaling.data.per_packing`). That table is all ``nu`` and
``nu_nominal`` need under every choice but ``centers = "first"``, so this script refits
those rows through the library's own :func:`rigidpts.scaling.choices.r0_exponent`, with
the report's bootstrap (1000 resamples, seed 0). It first refits the baseline and checks
that it equals the committed one (the compact table is enough).

- ``mu`` needs the nullity rows: a recomputed row keeps the committed ``mu`` of its
  protocol (``mu`` does not depend on how R0 is read, averaged or selected).
- ``centers = "first"`` needs per-sweep R0: that row is kept as committed.
- The other protocol's table is read from ``DIR/decompress/`` (a compress report) or
  ``DIR/..`` (a decompress report) when it is there.

Usage::

    python docs/reproduction/refit.py docs/reproduction docs/reproduction/decompress
    python docs/reproduction/refit.py docs/reproduction --write   # update report.json/md

``--write`` replaces the ``systematics`` rows of ``report.json`` (each recomputed row
gains ``"recomputed": "r0_per_packing.csv"``; the report gains ``systematics_recomputed``,
the note) and the systematics section of ``report.md``. Rerunning it on written reports
changes nothing.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import pandas as pd

from rigidpts.scaling.choices import Choices, r0_exponent
from rigidpts.scaling.systematics import _fit_entry, systematics_markdown, variants

__all__ = ["load_report", "refit_rows", "write_back", "main"]

NOTE = ("nu and nu_nominal of every row but the box-centre one were refitted from "
        "`r0_per_packing.csv` by `docs/reproduction/refit.py` (the store is not in git; "
        "its refit of the baseline equals the committed one exactly); mu is the committed "
        "value of the row's protocol, and the box-centre row is as committed.")


def load_report(folder: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(report.json, {protocol: per-state table})`` of a report folder."""
    folder = Path(folder)
    rep = json.loads((folder / "report.json").read_text())
    mine = rep["choices"]["protocol"]
    tables = {mine: pd.read_csv(folder / "r0_per_packing.csv")}
    other = {"compress": folder / "decompress", "decompress": folder.parent}[mine]
    if (other / "report.json").exists() and (other / "r0_per_packing.csv").exists():
        proto = json.loads((other / "report.json").read_text())["choices"]["protocol"]
        if proto != mine:
            tables[proto] = pd.read_csv(other / "r0_per_packing.csv")
    return rep, tables


def _choices(d: dict[str, Any]) -> Choices:
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}
    return Choices(**kw)


def _protocols(rep: dict[str, Any], tables: dict[str, Any]) -> tuple[str, ...]:
    """The study's protocols: those with a table, and any with a committed row."""
    mine = rep["choices"]["protocol"]
    out = [mine]
    for r in rep["systematics"]:
        p = r.get("protocol")
        if p and p not in out:
            out.append(p)
    out += [p for p in tables if p not in out]
    return tuple(out)


def refit_rows(rep: dict[str, Any], tables: dict[str, Any], *, n_boot: int = 1000,
               seed: int = 0) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The systematics rows under the current library's choices, and a check of the
    baseline: ``{"baseline": (committed nu, refitted nu), "equal": bool}``."""
    base = _choices(rep["choices"])
    n = int(rep["systematics"][0]["N"])
    old = {r["choice"]: r for r in rep["systematics"]}
    mu_of = {r["protocol"]: r["mu"] for r in rep["systematics"]
             if r.get("protocol") and r.get("changed", "").startswith(("baseline",
                                                                       "protocol ="))}
    rows = []
    for label, ch, reason in variants(base, _protocols(rep, tables)):
        row: dict[str, Any] = {"choice": label, "changed": "" if ch is None
                               else ch.describe(base)}
        if ch is None:
            rows.append(row | {"reason": reason})
            continue
        if ch.centers != "all":  # per-sweep R0 is not in the compact table
            rows.append(old[label] | {"changed": row["changed"]})
            continue
        if ch.protocol not in tables:
            rows.append(row | {"reason": f"the {ch.protocol} table is not committed"})
            continue
        avg = tables[ch.protocol]
        nu, _ = r0_exponent(avg, n, ch, n_boot=n_boot, seed=seed)
        nom, _ = r0_exponent(avg, n, ch, nominal=True, n_boot=n_boot, seed=seed)
        rows.append(row | {"N": n, "protocol": ch.protocol, "nu": _fit_entry(nu),
                           "nu_nominal": _fit_entry(nom), "mu": mu_of.get(ch.protocol),
                           "recomputed": "r0_per_packing.csv"})
    was, now = old["baseline"]["nu"], rows[0]["nu"]
    equal = all(math.isclose(was[k], now[k], rel_tol=1e-9) for k in ("value", "ci_low",
                                                                      "ci_high"))
    return rows, {"baseline": (was["value"], now["value"]), "equal": equal}


def _cell(e: dict[str, Any] | None) -> str:
    if not e or e.get("value") is None:
        return "-"
    ci = "" if e.get("ci_low") is None else f" [{e['ci_low']:.3f}, {e['ci_high']:.3f}]"
    return f"{e['value']:.3f}{ci}"


def comparison(rep: dict[str, Any], rows: list[dict[str, Any]]) -> str:
    """Markdown: each row's nu and nu_nominal, committed and refitted."""
    old = {r["choice"]: r for r in rep["systematics"]}
    lines = ["| choice | nu committed | nu now | nu_nominal committed | nu_nominal now |"
             " points (nu) |", "|---|---|---|---|---|---|"]
    for r in rows:
        o = old.get(r["choice"], {})
        lines.append(f"| {r['choice']} | {_cell(o.get('nu'))} | {_cell(r.get('nu'))} | "
                     f"{_cell(o.get('nu_nominal'))} | {_cell(r.get('nu_nominal'))} | "
                     f"{(r.get('nu') or {}).get('n_points', r.get('reason', '-'))} |")
    gone = [label for label in old if label not in {r["choice"] for r in rows}]
    if gone:
        lines.append("")
        lines += [f"Committed row no longer computed: {label} = "
                  f"{_cell(old[label].get('nu'))} ({old[label].get('changed', '')})"
                  for label in gone]
    return "\n".join(lines) + "\n"


def write_back(folder: str | Path, rep: dict[str, Any], rows: list[dict[str, Any]]) -> None:
    """Replace the systematics rows of ``report.json`` and the systematics section of
    ``report.md`` (everything from its heading on: the table and mu's windows)."""
    folder = Path(folder)
    rep = rep | {"systematics": rows, "systematics_recomputed": NOTE}
    (folder / "report.json").write_text(json.dumps(rep, indent=1) + "\n")
    md = (folder / "report.md").read_text()
    head = md.index("## Systematics")
    section = systematics_markdown(rows, rep.get("mu_windows", []))
    first, rest = section.split("\n", 1)
    (folder / "report.md").write_text(md[:head] + first + "\n\n" + NOTE + "\n" + rest)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", help="report folders (report.json + CSV)")
    ap.add_argument("--boot", type=int, default=1000)
    ap.add_argument("--write", action="store_true", help="update report.json and .md")
    args = ap.parse_args(argv)
    ok = True
    for folder in args.folders:
        rep, tables = load_report(folder)
        rows, check = refit_rows(rep, tables, n_boot=args.boot)
        was, now = check["baseline"]
        print(f"## {folder} ({rep['choices']['protocol']}, N = {rows[0]['N']}; tables: "
              f"{', '.join(tables)})\n\nbaseline nu committed {was:.6f}, refitted "
              f"{now:.6f}: {'equal' if check['equal'] else 'DIFFERENT'}\n")
        print(comparison(rep, rows))
        ok &= check["equal"]
        if args.write and check["equal"]:
            write_back(folder, rep, rows)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
