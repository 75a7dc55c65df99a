"""A store holds one study: a different one is refused unless extended; bad run arguments
and unusable stores are refused before any work."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import pandas as pd
import pytest

from rigidpts.errors import ParameterError, StudyError
from rigidpts.study import read_frame, run_study, study_status
from rigidpts.study.spec import parse_spec, study_differences
from rigidpts.study.store import done_ids, retired_ids, write_rows

from .conftest import TINY, TINY_TASKS, assert_same_store


def files(root: Path) -> dict[str, int]:
    return {str(p.relative_to(root)): p.stat().st_mtime_ns for p in root.rglob("*")
            if p.is_file() and p.name != "runs.jsonl"}


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


@pytest.fixture
def store_copy(tiny_store, tmp_path) -> Path:
    out = tmp_path / "store"
    shutil.copytree(tiny_store, out)
    return out


def test_a_different_study_is_refused_naming_the_difference(store_copy, tmp_path):
    other = write(tmp_path, "other", TINY.replace("seeds = 2", "seeds = 3").replace(
        "[measure.nullity]", '[measure.nullity]\nmethod = "exact"'))
    before = files(store_copy)
    with pytest.raises(StudyError) as err:
        run_study(other, store_copy, workers=1, progress=False)
    msg = str(err.value)
    assert "packings.seeds: [1, 2] -> [1, 2, 3]" in msg
    assert 'measure.nullity.params.method: "auto" -> "exact"' in msg and "extend" in msg
    assert files(store_copy) == before  # study.toml and every table untouched


def test_the_same_study_in_other_words_is_accepted(store_copy, tmp_path):
    same = write(tmp_path, "same", "# the same, written differently\n" + TINY.replace(
        "seeds = 2", "seeds = [1, 2]").replace('name = "tiny"',
                                               'name = "tiny"\ndescription = "again"'))
    summary = run_study(same, store_copy, workers=1, progress=False)
    assert summary.tasks_run == 0 and summary.tasks_done_before == TINY_TASKS
    assert summary.differences == [] and summary.retired == 0


def test_extend_keeps_shared_tasks_sets_the_rest_aside_and_everything_agrees(
        store_copy, tiny_store, tmp_path):
    # new nullity sizes: the packings and terms sweeps are shared, the nullity sweeps not
    other = write(tmp_path, "other", TINY.replace("[measure.nullity]",
                                                  "[measure.nullity]\nsizes = [2, 3]"))
    s = run_study(other, store_copy, workers=1, progress=False, extend=True)
    n_nullity = 2 * 2 * 2 * 2
    assert s.differences == ["measure.nullity.sizes: \"all\" -> [2.0, 3.0]"]
    assert s.retired == n_nullity and s.restored == 0
    assert s.tasks_done_before == TINY_TASKS - n_nullity and s.tasks_run == n_nullity
    assert len(retired_ids(store_copy)["nullity"]) == n_nullity
    # status, read_frame, a plain pandas read and the report's tables see the same rows
    from rigidpts.scaling.data import load_tables

    st = study_status(store_copy)
    assert st["tasks_done"] == st["tasks_total"] == TINY_TASKS and st["tasks_retired"] == 16
    _, tables = load_tables(store_copy)
    for kind in ("nullity", "terms"):
        rows = st["tables"][kind]["rows"]
        assert rows == len(read_frame(store_copy, kind)) == len(tables[kind])
        assert rows == len(pd.read_parquet(store_copy / "tables" / kind))
    assert set(read_frame(store_copy, "nullity")["size"]) == {2.0, 3.0}
    # back to the first study: its sweeps come back from retired/, nothing is recomputed
    back = run_study(tiny_store / "study.toml", store_copy, workers=1, progress=False,
                     extend=True)
    assert back.restored == n_nullity and back.retired == n_nullity and back.tasks_run == 0
    assert_same_store(store_copy, tiny_store)


def test_stray_task_files_are_set_aside_by_a_run(store_copy):
    folder = store_copy / "tables" / "nullity"
    stray = next(iter(sorted(folder.glob("*.parquet"))))
    rows = pd.read_parquet(stray).assign(task_id="0123456789abcdef")  # another version's
    write_rows(store_copy, "nullity", "0123456789abcdef", rows.to_dict("records"), {})
    extra = len(rows)
    assert len(read_frame(store_copy, "nullity")) == \
        study_status(store_copy)["tables"]["nullity"]["rows"] + extra  # mixed: disagree
    s = run_study(store_copy / "study.toml", store_copy, workers=1, progress=False)
    assert s.retired == 1 and s.tasks_run == 0
    assert "0123456789abcdef" not in done_ids(store_copy)["nullity"]
    st = study_status(store_copy)
    assert st["tables"]["nullity"]["rows"] == len(read_frame(store_copy, "nullity"))


def test_out_must_be_a_usable_directory(tiny_file, tmp_path):
    afile = tmp_path / "a_file"
    afile.write_text("not a store")
    with pytest.raises(StudyError, match="not a directory"):
        run_study(tiny_file, afile, workers=1, progress=False)
    assert afile.read_text() == "not a store"
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(StudyError, match="not empty and not a study store"):
        run_study(tiny_file, foreign, workers=1, progress=False)
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]
    with pytest.raises(StudyError, match="not a writable directory"):
        run_study(tiny_file, afile / "below", workers=1, progress=False)


@pytest.mark.parametrize("kw", [{"max_tasks": 0}, {"max_tasks": -3}, {"max_tasks": 2.5},
                                {"max_tasks": True}, {"max_seconds": 0}, {"max_seconds": -5},
                                {"max_seconds": math.nan}, {"max_seconds": math.inf},
                                {"workers": 0}])
def test_bad_run_limits_are_refused_before_any_work(tiny_file, tmp_path, kw):
    out = tmp_path / "never"
    with pytest.raises(ParameterError, match=next(iter(kw))):
        run_study(tiny_file, out, progress=False, **kw)
    assert not out.exists()


def test_differences_are_plain_and_order_free():
    a = parse_spec({"packings": {"n": [30, 60], "seeds": 2, "dphi": [0.1, 0.01]}})
    b = parse_spec({"packings": {"n": [60, 30], "seeds": [1, 2], "dphi": [0.01, 0.1],
                                 "large_fraction": 0.5}})
    assert study_differences(a, a) == []
    assert study_differences(a, b) == ["packings.large_fraction: 0.3333333333333333 -> 0.5"]
