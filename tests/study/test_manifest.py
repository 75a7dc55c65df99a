"""The store's manifest: damaged files are found, named, set aside and computed again."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from rigidpts.cli.main import main
from rigidpts.errors import StudyError
from rigidpts.packing.io import load_packings
from rigidpts.study import VerifyResult, read_frame, run_study, study_status, verify_store
from rigidpts.study.manifest import MANIFEST, read_manifest
from rigidpts.study.store import done_ids

from .conftest import assert_same_store, run_once

NULLITY_ONLY = """\
name = "tiny-nullity"
[packings]
n = [16]
seeds = 2
dphi = [0.02, 0.1]
jamming_tol = 1e-4
[boundaries]
centers = 2
[measure.nullity]
"""
TASKS = 2 + 2 * 2 * 2  # packings, nullity sweeps (2 seeds x 2 dphi x 2 centres)
FILES = TASKS + 2  # a table file per task, a trajectory per packing task


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The nullity-only study run once (never modified: tests work on copies)."""
    return run_once(tmp_path_factory, "verify", NULLITY_ONLY)


@pytest.fixture
def store(reference, tmp_path) -> Path:
    shutil.copytree(reference, tmp_path / "store")
    return tmp_path / "store"


def rerun(store: Path):
    return run_study(store / "study.toml", store, workers=1, progress=False)


def a_nullity_file(store: Path) -> Path:
    return sorted((store / "tables" / "nullity").glob("*.parquet"))[3]


def truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def flip(path: Path) -> None:
    """Invert a run of bytes in the middle: the size stays, the checksum does not."""
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 8] = bytes(b ^ 0xFF for b in data[mid:mid + 8])
    path.write_bytes(bytes(data))


def delete(path: Path) -> None:
    path.unlink()


def test_manifest_lists_every_file_as_written(reference):
    files, problem = read_manifest(reference)
    assert problem == ""
    on_disk = sorted(p.relative_to(reference).as_posix()
                     for top in ("tables", "packings") for p in (reference / top).rglob("*")
                     if p.is_file())
    assert sorted(files) == on_disk and len(on_disk) == FILES
    for rel, e in files.items():
        data = (reference / rel).read_bytes()
        assert e["bytes"] == len(data)
        assert e["sha256"] == hashlib.sha256(data).hexdigest()
        assert e["tasks"] == [Path(rel).name.split(".")[0]]
        if rel.startswith("packings/"):
            assert e["table"] == "packings" and e["rows"] == len(load_packings(reference / rel))
        else:
            assert e["table"] == rel.split("/")[1]
            assert e["rows"] == pq.read_metadata(reference / rel).num_rows > 0
    assert verify_store(reference).ok


@pytest.mark.parametrize("damage", [truncate, flip, delete])
def test_verify_names_exactly_the_damaged_file_and_repair_reruns_it(store, reference,
                                                                    damage, capsys):
    bad = a_nullity_file(store)
    rel, task = bad.relative_to(store).as_posix(), bad.stem
    damage(bad)
    res = verify_store(store)
    assert not res.ok and [d.path for d in res.damaged] == [rel] and res.tasks == [task]
    assert res.damaged[0].table == "nullity" and not res.repaired
    assert main(["study", "verify", str(store)]) == 1
    out = capsys.readouterr().out
    assert [line.split(":")[0] for line in out.splitlines() if line.startswith("DAMAGED")] \
        == [f"DAMAGED {rel}"] and task in out
    if damage is not delete:
        assert bad.exists()  # without --repair nothing is touched

    fixed = verify_store(store, repair=True)
    assert fixed.repaired and fixed.tasks == [task]
    assert task not in done_ids(store)["nullity"] and not bad.exists()
    if damage is not delete:
        assert fixed.damaged[0].moved_to == [f"damaged/{rel}"]
        assert (store / "damaged" / rel).exists()
    assert verify_store(store).ok
    summary = rerun(store)
    assert summary.tasks_run == 1 and summary.tasks_done_before == TASKS - 1
    assert summary.damaged == []  # already set aside
    assert_same_store(store, reference)  # the rerun's rows are the original ones, exactly
    assert verify_store(store).ok


@pytest.mark.parametrize("damage", [truncate, flip])
def test_resume_reruns_a_damaged_task_instead_of_counting_it(store, reference, damage,
                                                             capsys):
    bad = a_nullity_file(store)
    rel = bad.relative_to(store).as_posix()
    damage(bad)
    summary = rerun(store)
    assert summary.damaged == [rel]
    assert summary.tasks_done_before == TASKS - 1 and summary.tasks_run == 1
    err = capsys.readouterr().err
    assert rel in err and bad.stem in err
    assert_same_store(store, reference)
    assert verify_store(store).ok and (store / "damaged" / rel).exists()


def test_a_damaged_trajectory_reruns_its_packing_task(store, reference):
    traj = sorted((store / "packings").glob("*.npz"))[0]
    task = traj.stem
    truncate(traj)
    res = verify_store(store)
    assert [(d.path, d.tasks) for d in res.damaged] == [(f"packings/{traj.name}", [task])]
    fixed = verify_store(store, repair=True)
    assert sorted(fixed.damaged[0].moved_to) == [f"damaged/packings/{traj.name}",
                                                 f"damaged/tables/packing/{task}.parquet"]
    summary = rerun(store)
    assert summary.tasks_run == 1  # the packing task; its sweeps' rows are whole
    assert_same_store(store, reference)
    for a, b in zip(load_packings(traj), load_packings(reference / "packings" / traj.name),
                    strict=True):
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.radii, b.radii)


def test_a_missing_trajectory_of_an_old_store_is_found(store):
    (store / MANIFEST).unlink()  # a store written before manifests
    traj = sorted((store / "packings").glob("*.npz"))[1]
    traj.unlink()
    res = verify_store(store)
    assert [(d.path, d.tasks) for d in res.damaged] == [(f"packings/{traj.name}",
                                                         [traj.stem])]
    assert res.manifest == "built"


OUTSIDE = {"table": "nullity", "tasks": ["x"], "rows": 1, "bytes": 1, "sha256": "0" * 64}


@pytest.mark.parametrize("text", [
    '{"format": 1, "files": {"tables/nul',                          # cut short
    json.dumps({"format": 1, "files": {"../outside.parquet": OUTSIDE}}),   # not a store path
    json.dumps({"format": 1, "files": {"tables/nullity/x.parquet": {"rows": 1}}}),
])
def test_a_corrupt_manifest_is_named_and_rebuilt(store, reference, text, capsys):
    (store.parent / "outside.parquet").write_bytes(b"y")  # a repair must not touch it
    (store / MANIFEST).write_text(text)
    res = verify_store(store)
    assert [(d.path, d.table, d.tasks) for d in res.damaged] == [(MANIFEST, "manifest", [])]
    assert res.manifest == "rebuilt" and res.adopted == res.files == FILES
    assert main(["study", "verify", str(store), "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["damaged"][0]["path"] == MANIFEST
    assert verify_store(store, repair=True).repaired
    assert (store / "damaged" / MANIFEST).exists()
    assert read_manifest(store) == read_manifest(reference)  # rebuilt = as written
    again = verify_store(store)
    assert again.ok and again.manifest == "ok" and again.adopted == 0
    assert (store.parent / "outside.parquet").read_bytes() == b"y"


def test_a_store_without_manifest_gets_the_one_a_run_writes(store, reference, capsys):
    (store / MANIFEST).unlink()
    assert main(["study", "verify", str(store)]) == 0
    assert "built the manifest" in capsys.readouterr().out
    assert read_manifest(store) == read_manifest(reference)


@pytest.mark.parametrize("damage", [truncate, flip])
def test_status_and_report_name_the_damaged_file(store, damage, capsys):
    read_frame(store, "nullity")  # a read cache of the whole table exists
    bad = a_nullity_file(store)
    damage(bad)
    for call in (lambda: study_status(store), lambda: read_frame(store, "nullity")):
        with pytest.raises(StudyError, match="verify .* --repair") as exc:
            call()
        assert str(bad) in str(exc.value)
    for cmd in ("status", "report"):
        assert main(["study", cmd, str(store)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"rigidpts: StudyError: {bad}: damaged") and "--repair" in err


def test_retired_files_keep_their_entries(store):
    one_seed = store.parent / "one.toml"
    one_seed.write_text(NULLITY_ONLY.replace("seeds = 2", "seeds = 1"))
    s = run_study(one_seed, store, workers=1, progress=False, extend=True)
    assert s.retired == TASKS // 2 and s.tasks_run == 0  # seed 2's packing rows and sweeps
    res = verify_store(store)
    assert res.ok and res.adopted == 0
    assert sum(r.startswith("retired/") for r in read_manifest(store)[0]) == s.retired


def test_result_object(store):
    truncate(a_nullity_file(store))
    res = verify_store(store)
    assert isinstance(res, VerifyResult) and len(repr(res)) < 200
    assert "1 damaged" in repr(res) and a_nullity_file(store).name in repr(res)
    assert set(res.to_dict()) == {"dir", "ok", "files", "damaged", "tasks", "adopted",
                                  "manifest", "repaired"}
    assert set(res.to_dict()["damaged"][0]) == {"path", "table", "tasks", "problem",
                                                "moved_to"}


def test_a_retired_file_of_an_earlier_schema_is_not_damage(store):
    import pyarrow as pa

    (store / MANIFEST).unlink()
    old = pa.table({"task_id": ["0123456789abcdef"], "nullity": [3]}).replace_schema_metadata(
        {"task_id": "0123456789abcdef", "kind": "nullity"})
    (store / "retired" / "nullity").mkdir(parents=True)
    pq.write_table(old, store / "retired" / "nullity" / "0123456789abcdef.parquet")
    res = verify_store(store)
    assert res.ok and res.adopted == res.files == FILES + 1 and res.written
    # the same file in tables/ is not a file of the nullity table any more
    (store / "retired" / "nullity" / "0123456789abcdef.parquet").rename(
        store / "tables" / "nullity" / "0123456789abcdef.parquet")
    (store / MANIFEST).unlink()
    res = verify_store(store)
    assert [d.path for d in res.damaged] == ["tables/nullity/0123456789abcdef.parquet"]
    assert "columns" in res.damaged[0].problem


def test_verify_while_a_run_holds_the_store(store):
    from rigidpts.study.store import StoreLock

    (store / MANIFEST).unlink()
    with StoreLock(store):
        res = verify_store(store)
        assert res.ok and res.manifest == "built" and not res.written
        with pytest.raises(StudyError, match="another run"):
            verify_store(store, repair=True)
    assert not (store / MANIFEST).exists()


def test_verify_refuses_a_directory_that_is_not_a_store(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("x")
    assert main(["study", "verify", str(tmp_path)]) == 2
    assert "not a study directory" in capsys.readouterr().err
    assert not (tmp_path / MANIFEST).exists()
