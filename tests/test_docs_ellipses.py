"""The worked example of docs/ellipses.md runs and prints what the page says."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "ellipses.md"


def _tokens(line: str) -> list[str]:
    return re.findall(r"[-+]?\d[\d.e+-]*|[A-Za-z_]+", line)


def _same(a: str, b: str) -> bool:
    try:
        x, y = float(a), float(b)
    except ValueError:
        return a == b
    if abs(x) < 1e-9 and abs(y) < 1e-9:  # residuals: at the round-off floor, not a value
        return True
    return x == y if x.is_integer() and y.is_integer() else abs(x - y) <= 0.02 * abs(y)


def test_worked_example_prints_what_the_page_says():
    text = DOC.read_text()
    block = re.search(r"## Worked example\n\n```python\n(.*?)```", text, flags=re.S).group(1)
    expected = [line[2:] for line in block.splitlines() if line.startswith("# ")]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(block, str(DOC), "exec"), {})
    printed = out.getvalue().splitlines()
    assert len(printed) == len(expected), printed
    for got, want in zip(printed, expected, strict=True):
        g, w = _tokens(got), _tokens(want)
        assert len(g) == len(w) and all(_same(a, b) for a, b in zip(g, w, strict=True)), \
            (got, want)


@pytest.mark.parametrize("section", ["## Definitions", "## Exact cases", "## Generation",
                                     "## The measurement"])
def test_page_has_its_sections(section):
    assert section in DOC.read_text()
