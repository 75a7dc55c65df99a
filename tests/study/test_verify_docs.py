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
    # task ids, counts and byte sizes exactly: the store is deterministic, except that a
    # parquet file's size depends on the pyarrow version that wrote it (its footer)
    says = re.compile(r"the manifest says (\d+)")
    got = out.getvalue().splitlines()
    assert [says.sub("the manifest says N", g) for g in got] == \
        [says.sub("the manifest says N", w) for w in printed.splitlines()]
    stated = [int(m[1]) for g in got if (m := says.search(g))]
    rerun = sorted((tmp_path / "out/tiny/tables/nullity").glob("22ec02c139464aa0*.parquet"))
    assert stated == [rerun[0].stat().st_size]  # the size the undamaged file has
    assert (tmp_path / "out/tiny/damaged/tables/nullity").is_dir()
