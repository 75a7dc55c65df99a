"""Running studies: resumption after a kill or a failure, back-ends agree, CLI."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rigidpts.cli.main import main
from rigidpts.study import run_study, study_status, tasks
from rigidpts.study.store import done_ids

from .conftest import TINY_TASKS, assert_same_store


def n_done(root: Path) -> int:
    return sum(len(v) for v in done_ids(root).values())


def test_run_writes_every_task_and_rerun_skips(tiny_store, tiny_file):
    st = study_status(tiny_store)
    assert st["tasks_total"] == st["tasks_done"] == TINY_TASKS and st["tasks_failed"] == 0
    assert st["tables"]["nullity"]["rows"] > 0 and (tiny_store / "study.toml").exists()
    again = run_study(tiny_store / "study.toml", tiny_store, workers=1, progress=False)
    assert again.tasks_run == 0 and again.tasks_done_before == TINY_TASKS
    assert len(list((tiny_store / "packings").glob("*.npz"))) == 4


def test_killed_run_resumes_to_the_same_rows(tiny_store, tiny_file, tmp_path):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "rigidpts.cli.main", "study", "run", str(tiny_file),
           "--out", str(out), "--workers", "1", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    try:
        while n_done(out) < 3 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    partial = n_done(out)
    assert partial >= 3, "the subprocess did not get going"
    if partial == TINY_TASKS:
        pytest.skip("the run finished before it could be killed")
    summary = run_study(tiny_file, out, workers=1, progress=False)  # takes over the stale lock
    assert summary.tasks_done_before == partial
    assert summary.tasks_run == TINY_TASKS - partial
    assert_same_store(out, tiny_store)


def test_failures_are_recorded_and_retried(tiny_store, tiny_file, tmp_path, monkeypatch):
    out = tmp_path / "flaky"
    real = tasks.execute
    calls = {"n": 0}

    def flaky(task, packing=None):
        calls["n"] += 1
        if calls["n"] in (2, 7):  # a packing task and a measurement task
            raise RuntimeError("injected failure")
        return real(task, packing)

    import rigidpts.study.runner as runner

    monkeypatch.setattr(runner, "execute", flaky)
    first = run_study(tiny_file, out, workers=1, progress=False)
    assert first.tasks_failed == 2 and first.tasks_done < TINY_TASKS
    assert study_status(out)["tasks_failed"] == 2
    monkeypatch.setattr(runner, "execute", real)
    second = run_study(tiny_file, out, workers=1, progress=False)
    assert second.tasks_failed == 0 and second.tasks_done == TINY_TASKS
    assert study_status(out)["tasks_failed"] == 0
    assert_same_store(out, tiny_store)


def test_max_tasks_stops_and_resumes(tiny_store, tiny_file, tmp_path):
    out = tmp_path / "steps"
    s1 = run_study(tiny_file, out, workers=1, progress=False, max_tasks=5)
    assert s1.tasks_run == 5 and s1.stopped == "max_tasks=5"
    s2 = run_study(tiny_file, out, workers=1, progress=False)
    assert s2.tasks_done == TINY_TASKS
    assert_same_store(out, tiny_store)


def test_process_pool_and_dask_localcluster_agree(tiny_store, tiny_file, tmp_path):
    from rigidpts.study.backends import DaskBackend

    pool = run_study(tiny_file, tmp_path / "pool", workers=2, progress=False)
    assert pool.backend.startswith("process pool")
    backend = DaskBackend("local", workers=1, processes=False)
    try:
        dask = run_study(tiny_file, tmp_path / "dask", backend=backend, progress=False)
    finally:
        backend.close()
    assert dask.backend.startswith("dask") and dask.tasks_done == TINY_TASKS
    assert_same_store(tmp_path / "pool", tmp_path / "dask")
    assert_same_store(tmp_path / "pool", tiny_store)


def test_unavailable_measurement_is_refused(tmp_path, monkeypatch):
    from rigidpts.study import measurements

    monkeypatch.setitem(measurements.MEASUREMENTS, "terms", measurements.MEASUREMENTS[
        "terms"].__class__(**{**measurements.MEASUREMENTS["terms"].__dict__,
                              "requires": "rigidpts.not_there:thing"}))
    path = tmp_path / "s.toml"
    path.write_text('[packings]\nn = [16]\nseeds = 1\ndphi = [0.1]\n[measure.terms]\n')
    with pytest.raises(ValueError, match="unavailable"):
        run_study(path, tmp_path / "out", workers=1, progress=False)


def test_cli_run_status_report(tiny_store, tiny_file, tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["study", "run", str(tiny_file), "--out", str(out), "--workers", "1",
                 "--no-progress", "--max-tasks", "3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["tasks_run"] == 3
    assert main(["study", "status", str(out), "--json"]) == 0
    st = json.loads(capsys.readouterr().out)
    assert st["tasks_done"] == 3 and st["tasks_total"] == TINY_TASKS
    assert main(["study", "status", str(out)]) == 0
    assert "3/" in capsys.readouterr().out
    assert main(["study", "report", str(tiny_store), "--json", "--boot", "20"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert list(rep)[:5] == ["study", "rows", "tasks_done", "tasks_total", "headline_n"]
    names = {q["name"] for q in rep["quantities"]}
    assert {"nu", "nu_nominal", "dz_exponent", "mu"} <= names
    for q in rep["quantities"]:
        assert {"name", "value", "ci_low", "ci_high", "paper", "n_points"} <= set(q)
    absent = {q["name"]: q for q in rep["quantities"] if q["value"] is None}
    assert "no correlation rows" in absent["alpha"]["reason"]
    # user errors: one line, exit 2
    assert main(["study", "status", str(tmp_path / "nowhere")]) == 2
    assert "not a study directory" in capsys.readouterr().err
    assert main(["study", "run", str(tmp_path / "missing.toml"), "--out", str(out)]) == 2
    assert main(["study", "run", str(tiny_file), "--out", str(out), "--workers", "0"]) == 2
    assert main(["study", "report", str(tiny_store), "--boot", "1"]) == 2
    # analysis choices: in the JSON; a protocol the study lacks is a one-line error
    assert main(["study", "report", str(tiny_store), "--json", "--boot", "20", "--r0", "grid",
                 "--average", "states", "--mu-sizes", "1", "L", "--no-systematics"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["choices"]["r0"] == "grid" and rep["choices"]["average"] == "states"
    assert rep["choices"]["mu_sizes"] == [1.0, None] and rep["systematics"] == []
    assert main(["study", "report", str(tiny_store), "--choices", "paper"]) == 2
    assert "decompress" in capsys.readouterr().err
    assert os.path.exists(out / "runs.jsonl")


def test_report_figures(tiny_store, tmp_path, capsys):
    figs = tmp_path / "figs"
    assert main(["study", "report", str(tiny_store), "--figures", str(figs), "--boot",
                 "20"]) == 0
    table = capsys.readouterr().out
    assert "| nu |" in table and "| quantity |" in table
    for name in ("r0_vs_pressure", "dz", "counting_model"):
        assert (figs / f"{name}.png").stat().st_size > 0
        assert (figs / f"{name}.pdf").stat().st_size > 0
    assert (figs / "report.json").exists() and (figs / "r0_per_packing.csv").exists()


def test_status_of_a_store_being_written(tiny_store, monkeypatch):
    """A running study writes a task's Parquet file before its manifest entry; status then
    counts that task as not done yet instead of failing (it raised KeyError)."""
    from rigidpts.study import manifest

    real = manifest.check_store

    def manifest_behind(out, *a, **kw):  # one finished file not yet in the manifest
        result = real(out, *a, **kw)
        rel = sorted(k for k in result[0].rows if k.startswith("tables/nullity/"))[0]
        del result[0].rows[rel]
        return result

    monkeypatch.setattr(manifest, "check_store", manifest_behind)
    st = study_status(tiny_store)
    assert st["tables"]["nullity"]["done"] == st["tables"]["nullity"]["total"] - 1
    assert st["tasks_done"] == TINY_TASKS - 1
