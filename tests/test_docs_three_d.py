"""The worked example of docs/three-d.md runs and prints, and sweeps, what the page says."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

from ._docs import same_line

DOC = Path(__file__).resolve().parents[1] / "docs" / "three-d.md"


@pytest.fixture(scope="module")
def worked_example():
    text = DOC.read_text()
    section = text.split("## Worked example", 1)[1]
    code, printed = re.search(r"```python\n(.*?)```\s*```text\n(.*?)```", section,
                              flags=re.S).groups()
    rows = re.search(r"one row per size:\n\n(.*?)\n\n", section, flags=re.S).group(1)
    out, namespace = io.StringIO(), {}
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(DOC), "exec"), namespace)
    return out.getvalue().splitlines(), printed.splitlines(), rows.splitlines()[2:], namespace


def test_worked_example_prints_what_the_page_says(worked_example):
    got_lines, want_lines, _, _ = worked_example
    assert len(got_lines) == len(want_lines), got_lines
    for got, want in zip(got_lines, want_lines, strict=True):
        # counts and sizes exactly; phi, P and R0 to the digits the page prints
        assert same_line(got, want, rel=0.002), (got, want)


def test_sweep_table_is_the_sweep(worked_example):
    _, _, rows, namespace = worked_example
    records = {round(r.size, 2): r for r in namespace["sweep"].records}
    assert rows
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        size = float(cells[0].split()[0])
        rec = records[size]
        assert rec.whole == ("whole" in cells[0])
        n, m, dn, dn_nom = map(int, cells[1:])
        assert (rec.n_contacts, rec.n_grains, rec.nullity, rec.nominal_nullity) == \
            (n, m, dn, dn_nom)
        # the count itself: n - 3m, less the 6 stress rows for the whole system
        assert dn_nom == n - 3 * m - (6 if rec.whole else 0)
