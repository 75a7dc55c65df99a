"""The store: atomic Parquet files with fixed schemas, failures, the lock."""

from __future__ import annotations

import json
import socket

import pandas as pd
import pyarrow.parquet as pq
import pytest

from rigidpts.study import store, writer


def packing_row(task="t1", frame=0):
    row = {c: 0 for c, t in store.PACKING_COLUMNS if t == "int"}
    row |= {c: 0.5 for c, t in store.PACKING_COLUMNS if t == "float"}
    row |= {c: True for c, t in store.PACKING_COLUMNS if t == "bool"}
    row |= {c: "x" for c, t in store.PACKING_COLUMNS if t == "str"}
    return row | {"task_id": task, "frame": frame}


def test_roundtrip_and_readers(tmp_path):
    store.write_rows(tmp_path, "packing", "t1", [packing_row("t1", 0), packing_row("t1", 1)],
                     {"kind": "packing"})
    store.write_rows(tmp_path, "packing", "t2", [packing_row("t2")], {"kind": "packing"})
    assert store.done_ids(tmp_path) == {"packing": {"t1", "t2"}}
    table = store.read_table(tmp_path, "packing")
    assert table.num_rows == 3 and table.schema.equals(store.schema("packing"))
    assert store.read_table(tmp_path, "packing", {"t2"}).num_rows == 1
    assert store.read_table(tmp_path, "nullity").num_rows == 0
    # pandas reads the folder directly; the file carries its inputs
    df = pd.read_parquet(tmp_path / "tables" / "packing")
    assert len(df) == 3
    meta = pq.read_schema(tmp_path / "tables" / "packing" / "t1.parquet").metadata
    assert json.loads(meta[b"inputs"]) == {"kind": "packing"}
    assert not list((tmp_path / "tables" / "packing").glob(".*"))  # no temp files left


def test_row_columns_are_checked(tmp_path):
    bad = packing_row()
    del bad["phi"]
    with pytest.raises(ValueError, match="missing \\['phi'\\]"):
        store.write_rows(tmp_path, "packing", "t1", [bad], {})
    assert store.done_ids(tmp_path) == {}
    with pytest.raises(ValueError, match="unknown table"):
        store.table_columns("nope")


def test_failed_write_leaves_nothing(tmp_path):
    def boom(f):
        f.write(b"partial")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        writer.atomic_write(tmp_path / "x.parquet", boom)
    assert list(tmp_path.iterdir()) == []


def test_failures_and_runs(tmp_path):
    store.write_failure(tmp_path, "t9", "nullity", "label", "Traceback ...")
    assert [f["task_id"] for f in store.failures(tmp_path)] == ["t9"]
    store.clear_failure(tmp_path, "t9")
    assert store.failures(tmp_path) == []
    store.append_run(tmp_path, {"a": 1})
    with open(tmp_path / "runs.jsonl", "a") as f:
        f.write('{"cut sho')                       # a line killed mid-write
    assert store.runs(tmp_path) == [{"a": 1}]


def test_lock(tmp_path):
    with store.StoreLock(tmp_path):
        with pytest.raises(ValueError, match="another run"):
            store.StoreLock(tmp_path).__enter__()
    assert not (tmp_path / ".lock").exists()
    # a lock left by a dead process is taken over
    (tmp_path / ".lock").write_text(json.dumps({"pid": 2**22 + 12345,
                                                "host": socket.gethostname()}))
    with store.StoreLock(tmp_path):
        pass


def test_read_cache_follows_the_files(tmp_path):
    for k in range(3):
        store.write_rows(tmp_path, "packing", f"t{k}", [packing_row(f"t{k}")], {})
    assert store.read_table(tmp_path, "packing").num_rows == 3
    assert (tmp_path / "cache" / "packing.parquet").exists()
    (tmp_path / "tables" / "packing" / "t1.parquet").unlink()            # gone: dropped
    store.write_rows(tmp_path, "packing", "t2", [packing_row("t2", 0), packing_row("t2", 1)],
                     {})                                                   # rewritten: reread
    store.write_rows(tmp_path, "packing", "t3", [packing_row("t3")], {})  # new: read
    cached = store.read_table(tmp_path, "packing")
    plain = store.read_table(tmp_path, "packing", cache=False)
    assert cached.equals(plain) and cached.column("task_id").to_pylist() == \
        ["t0", "t2", "t2", "t3"]
    (tmp_path / "cache" / "packing.parquet").write_bytes(b"garbage")       # rebuilt
    assert store.read_table(tmp_path, "packing").equals(plain)
