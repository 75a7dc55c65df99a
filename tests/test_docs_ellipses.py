"""The worked example of docs/ellipses.md runs and prints what the page says."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

from ._docs import same_line

DOC = Path(__file__).resolve().parents[1] / "docs" / "ellipses.md"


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
        # residuals below 1e-9 are at the round-off floor, not a value
        assert same_line(got, want, rel=0.02, floor=1e-9), (got, want)


@pytest.mark.parametrize("section", ["## Definitions", "## Exact cases", "## Generation",
                                     "## The measurement"])
def test_page_has_its_sections(section):
    assert section in DOC.read_text()
