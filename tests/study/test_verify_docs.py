"""The worked example of docs/studies.md on the manifest runs and prints what the page says."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[2] / "docs" / "studies.md"


def test_verify_worked_example_prints_what_the_page_says(tmp_path, monkeypatch):
    section = DOC.read_text().split("### The manifest, `study verify` and `--repair`", 1)[1]
    code, printed = re.search(r"```python\n(.*?)```\s*```text\n(.*?)```", section,
                              flags=re.S).groups()
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(DOC), "exec"), {})
    # task ids, counts and byte sizes exactly: the store is deterministic
    assert out.getvalue().splitlines() == printed.splitlines()
    assert (tmp_path / "out/tiny/damaged/tables/nullity").is_dir()
