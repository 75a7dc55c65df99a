"""The worked example of docs/friction.md runs and prints what the page says it prints."""

from __future__ import annotations

from pathlib import Path

from ._docs import run_worked_example, same_line

DOC = Path(__file__).resolve().parents[1] / "docs" / "friction.md"


def test_worked_example_prints_what_the_page_says():
    got, want = run_worked_example(DOC, "## Worked example")
    assert len(got) == len(want), got
    for g, w in zip(got, want, strict=True):
        assert same_line(g, w, rel=0.0), (g, w)  # counts and ranks: exact
