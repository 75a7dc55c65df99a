"""The worked examples of docs/extending.md run and print what the page says they print."""

from __future__ import annotations

import re
from pathlib import Path

from rigidpts.nullity import rank_methods

from ._docs import run_worked_example, same_line

DOC = Path(__file__).resolve().parents[1] / "docs" / "extending.md"


def _blocks(section: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_grain_model_example_prints_what_the_page_says():
    got, want = run_worked_example(DOC, "### Worked example")
    assert len(got) == len(want), got
    for g, w in zip(got, want, strict=True):
        assert same_line(g, w, rel=1e-9), (g, w)  # counts and sizes: exact


def test_rank_backend_example_registers_and_unregisters():
    code = _blocks(DOC.read_text().split("## 4. A rank back-end", 1)[1])[0]
    before = rank_methods()
    exec(compile(code, str(DOC), "exec"), {})
    assert rank_methods() == before
