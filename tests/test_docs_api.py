"""The worked example of docs/api.md runs and prints what the page says it prints."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

from ._docs import same_line

DOC = Path(__file__).resolve().parents[1] / "docs" / "api.md"


@pytest.fixture(scope="module")
def worked_example():
    section = DOC.read_text().split("## A worked example", 1)[1]
    code, printed = re.search(r"```python\n(.*?)```.*?```text\n(.*?)```", section,
                              flags=re.S).groups()
    out, namespace = io.StringIO(), {}
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(DOC), "exec"), namespace)
    return out.getvalue().splitlines(), printed.splitlines(), namespace


def _results(lines: list[str]) -> list[str]:
    """The printed results, without the ``[stage: seconds]`` timing lines."""
    return [line for line in lines if not line.startswith("[")]


def test_worked_example_prints_what_the_page_says(worked_example):
    got, want, _ = worked_example
    got, want = _results(got), _results(want)
    assert len(got) == len(want), got
    for g, w in zip(got, want, strict=True):
        # counts exactly; the seeded, fixed-step samples to 0.2 % (round-off across BLAS)
        # residuals are round-off (~1e-12): equal below 1e-10 whatever the BLAS
        assert same_line(g, w, rel=0.002, floor=1e-10), (g, w)


def test_whole_system_row_is_q0(worked_example):
    res = worked_example[2]["res"]
    whole = res.summary[-1]
    assert whole["C"] == res.q0[0]["C"] and whole["connected"] == 0.0
