"""``rigidpts study run``: a store holds one study unless ``--extend`` says otherwise."""

from __future__ import annotations

import json

from rigidpts.cli.main import main

from .conftest import TINY


def test_a_different_study_needs_extend(tiny_file, tmp_path, capsys):
    out = tmp_path / "store"
    run = ["study", "run", "--out", str(out), "--workers", "1", "--no-progress",
           "--max-tasks", "1", "--json"]
    assert main([*run[:2], str(tiny_file), *run[2:]]) == 0
    capsys.readouterr()
    other = tmp_path / "other.toml"
    other.write_text(TINY.replace("seeds = 2", "seeds = 3"))  # the same study, grown
    before = (out / "study.toml").read_text()
    assert main([*run[:2], str(other), *run[2:]]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rigidpts: StudyError: ") and len(err.splitlines()) == 1
    assert "--extend" in err or "extend" in err
    assert (out / "study.toml").read_text() == before  # nothing replaced
    assert main([*run[:2], str(other), *run[2:], "--extend"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["tasks_run"] == 1 and summary["tasks_done_before"] == 1
