"""The study store: one Parquet file per finished task, packings beside them.

Layout of a study directory::

    DIR/
      study.toml                 the study file of the last run (verbatim)
      study.json                 name, rigidpts version, times of the last run
      runs.jsonl                 one line per run: backend, workers, tasks done, seconds
      packings/<task>.npz        one trajectory per packing task (.gsd if asked)
      tables/packing/<task>.parquet      one row per (packing, dphi)
      tables/<measurement>/<task>.parquet   one row per (packing, dphi, centre, size)
      failed/<task>.json         the traceback of a task that raised (cleared on success)
      cache/<table>.parquet      all rows of a table in one file (rebuilt on read; optional)
      retired/<table>/<task>.parquet   finished tasks that are not part of the store's study
                                 (set aside by an extended study; moved back when wanted)
      manifest.json              every data file: rows, bytes, SHA-256, the tasks it holds
                                 (:mod:`rigidpts.study.manifest`)
      damaged/<path>             files found damaged, set aside by a repair

A task is finished exactly when its Parquet file exists. Files are written to a temporary
name in the same directory, flushed to disk and renamed over the target (``os.replace``
is atomic on POSIX and Windows; :func:`rigidpts.study.writer.atomic_write`), so a killed run
leaves either the whole file or none. The Parquet schema of each table is fixed (columns and
types, :mod:`rigidpts.study.columns`), so every file of a
table has the same schema and ``pandas.read_parquet("DIR/tables/nullity")``,
``polars.read_parquet("DIR/tables/nullity/*.parquet")`` and :func:`read_table` all read a
table in one call. Each file's schema metadata carries the task id and inputs.

A file that no longer is what was written (cut short, changed, gone) is found by
:func:`~rigidpts.study.verify_store` against the manifest; :func:`read_table`
checks each file it opens against it too and raises a :class:`StudyError` naming the file.

``tables/`` holds the finished tasks of the store's study and nothing else
(:func:`sync_tables`, called by every run): so the runner's status, the report,
:func:`read_table` and a plain ``pandas.read_parquet`` of a table folder see the same rows.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from rigidpts.errors import ConsistencyError, StudyError
from rigidpts.study.columns import (
    COMMON_COLUMNS,
    PACKING_COLUMNS,
    earlier_names,
    schema,
    table_columns,
    with_added_columns,
)
from rigidpts.study.manifest import Manifest, _check_listed, damaged_message, read_manifest
from rigidpts.study.writer import StoreLock, atomic_write

__all__ = ["COMMON_COLUMNS", "PACKING_COLUMNS", "schema", "table_columns", "write_rows",
           "write_packings", "load_trajectory", "read_table", "read_frame", "done_ids",
           "write_failure", "clear_failure", "failures", "append_run", "runs", "StoreLock",
           "sync_tables", "retired_ids", "upgrade_tables"]

# COMMON_COLUMNS, PACKING_COLUMNS, schema, table_columns (defined in rigidpts.study.columns)
# and StoreLock (rigidpts.study.writer) stay part of the store's API, as before


def write_rows(root: str | Path, kind: str, task_id: str, rows: list[dict[str, Any]],
               inputs: dict[str, Any], manifest: Any = None) -> Path:
    """Write one finished task's rows as ``tables/<kind>/<task_id>.parquet`` (atomic).

    Rows must have exactly the table's columns (a mismatch is a ``ValueError``: a bug). The
    file's bytes are parsed back before they are written; with ``manifest`` (a
    :class:`~rigidpts.study.manifest.Manifest`) their entry is recorded in it.
    """
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    from rigidpts import __version__
    from rigidpts.study.tasks import canonical_json

    names = [c for c, _ in table_columns(kind)]
    for r in rows:
        if set(r) != set(names):
            raise ValueError(f"{kind} row of task {task_id}: missing "
                             f"{sorted(set(names) - set(r))}, extra {sorted(set(r) - set(names))}")
    meta = {"task_id": task_id, "kind": kind, "inputs": canonical_json(inputs),
            "rigidpts_version": __version__}
    table = pa.Table.from_pylist(rows, schema=schema(kind, meta))
    buf = io.BytesIO()
    pq.write_table(table, buf)
    data = buf.getvalue()
    if pq.read_metadata(pa.BufferReader(data)).num_rows != len(rows):
        raise ConsistencyError(f"{kind} rows of task {task_id}: the Parquet bytes do not "
                               f"read back as {len(rows)} rows")
    path = Path(root) / "tables" / kind / f"{task_id}.parquet"
    atomic_write(path, lambda f: f.write(data))
    if manifest is not None:
        manifest.add(f"tables/{kind}/{task_id}.parquet", kind, [task_id], len(rows), data)
    return path


def write_packings(root: str | Path, task_id: str, packings: list[Any], fmt: str,
                   manifest: Any = None) -> Path:
    """Write a trajectory to ``packings/<task_id>.<fmt>`` (atomic, lossless float64); with
    ``manifest``, record its entry (from the bytes on disk)."""
    from rigidpts.packing.io import save_packings

    path = Path(root) / "packings" / f"{task_id}.{fmt}"
    path.parent.mkdir(parents=True, exist_ok=True)
    save_packings(path, packings)
    if manifest is not None:
        manifest.add(f"packings/{path.name}", "packings", [task_id], len(packings),
                     path.read_bytes())
    return path


def load_trajectory(root: str | Path, task_id: str, fmt: str = "npz") -> list[Any]:
    """Every packing of a packing task, in the study's dphi order."""
    from rigidpts.packing.io import load_packings

    return load_packings(Path(root) / "packings" / f"{task_id}.{fmt}")


def done_ids(root: str | Path) -> dict[str, set[str]]:
    """Finished task ids per table, from the Parquet files present."""
    return _ids(Path(root) / "tables")


def retired_ids(root: str | Path) -> dict[str, set[str]]:
    """Task ids per table set aside in ``retired/`` (finished, not in the store's study)."""
    return _ids(Path(root) / "retired")


def _ids(folder: Path) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    if folder.is_dir():
        for d in folder.iterdir():
            if d.is_dir():
                out[d.name] = {p.stem for p in d.glob("*.parquet")}
    return out


def sync_tables(root: str | Path, study_ids: dict[str, set[str]]) -> tuple[int, int]:
    """Make ``tables/`` hold exactly the finished tasks of the study whose task ids per table
    are ``study_ids``: move other task files to ``retired/<table>/`` and move retired files
    the study wants back. Nothing is deleted; ``os.replace`` keeps every file whole.

    Returns
    -------
    (retired, restored) : the number of files moved each way.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     for t in ("a", "b"):
    ...         _ = Path(d, "tables", "nullity").mkdir(parents=True, exist_ok=True)
    ...         _ = Path(d, "tables", "nullity", f"{t}.parquet").write_bytes(b"")
    ...     moved = sync_tables(d, {"nullity": {"a"}}), done_ids(d), retired_ids(d)
    ...     back = sync_tables(d, {"nullity": {"a", "b"}}), sorted(done_ids(d)["nullity"])
    >>> moved
    ((1, 0), {'nullity': {'a'}}, {'nullity': {'b'}})
    >>> back
    ((0, 1), ['a', 'b'])
    """
    root = Path(root)
    moves = [(root / "tables" / kind / f"{i}.parquet", root / "retired" / kind)
             for kind, ids in done_ids(root).items()
             for i in sorted(ids - study_ids.get(kind, set()))]
    n_retired = len(moves)
    moves += [(root / "retired" / kind / f"{i}.parquet", root / "tables" / kind)
              for kind, ids in retired_ids(root).items()
              for i in sorted(ids & study_ids.get(kind, set()))]
    if not moves:
        return 0, 0
    listed, problem = read_manifest(root)
    manifest = Manifest(root, listed)
    for src, folder in moves:
        folder.mkdir(parents=True, exist_ok=True)
        os.replace(src, folder / src.name)
        manifest.rename(src.relative_to(root).as_posix(),
                        (folder / src.name).relative_to(root).as_posix())
    if not problem:  # a missing or unreadable manifest is verify_store's to build
        manifest.save()
    return n_retired, len(moves) - n_retired


def read_table(root: str | Path, kind: str, ids: set[str] | None = None, *,
               cache: bool = True) -> Any:
    """One table as a ``pyarrow.Table`` (only tasks in ``ids`` when given), rows ordered by
    task id then as written.

    With ``cache``, the rows of all task files are kept in ``cache/<kind>.parquet`` with
    the name, size and mtime of every file they came from; a later read opens only the
    files that are new or changed (opening thousands of small files is the slow part) and
    drops rows of files that are gone. The cache is only an accelerator: it is rewritten
    atomically, never trusted for a file whose size or mtime changed, and a store that
    cannot be written to is simply read without it.

    Each file opened is checked against its manifest entry (size, SHA-256) and must read
    as Parquet with the table's schema.

    Raises
    ------
    StudyError
        A task file is damaged: the message names it and says to run ``rigidpts study
        verify DIR --repair``.
    """
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    folder = Path(root) / "tables" / kind
    sch = schema(kind)
    stamps: dict[str, str] = {}
    if folder.is_dir():
        for f in folder.glob("*.parquet"):
            st = f.stat()
            stamps[f.stem] = f"{st.st_size}:{st.st_mtime_ns}"
    cached, old = None, {}
    cache_path = Path(root) / "cache" / f"{kind}.parquet"
    if cache and cache_path.exists():
        try:
            if not pq.read_schema(cache_path).remove_metadata().equals(sch):
                raise ValueError("a cache of another schema")
            cached = pq.read_table(cache_path, schema=sch)
            old = json.loads(pq.read_schema(cache_path).metadata[b"stamps"])
        except (OSError, KeyError, ValueError, TypeError, pa.ArrowException):
            cached, old = None, {}  # unreadable or from another schema: rebuild
    fresh = sorted(k for k, v in stamps.items() if old.get(k) != v)
    keep = sorted(k for k, v in stamps.items() if old.get(k) == v)
    parts = []
    if cached is not None and keep:
        parts.append(cached.filter(pc.is_in(cached["task_id"], pa.array(keep))))
    if fresh:
        listed = read_manifest(root)[0]
        parts += [_read_task_file(Path(root), f"tables/{kind}/{k}.parquet", sch, listed)
                  for k in fresh]
    table = pa.concat_tables(parts).replace_schema_metadata(None) if parts else \
        sch.empty_table()
    if table.num_rows:
        table = table.take(pc.sort_indices(table, [("task_id", "ascending")]))
    if cache and (fresh or set(old) - set(stamps)):
        meta = {"stamps": json.dumps({k: stamps[k] for k in keep + fresh})}
        try:
            atomic_write(cache_path, lambda f: pq.write_table(
                table.replace_schema_metadata(meta), f))
        except OSError:
            pass  # a read-only store: no cache
    if ids is not None:
        table = table.filter(pc.is_in(table["task_id"], pa.array(sorted(ids), pa.string())))
    return table


def _read_task_file(root: Path, rel: str, sch: Any, listed: dict[str, Any]) -> Any:
    """One task file as a table, checked against its manifest entry (when listed); a
    damaged file is a :class:`StudyError` naming it."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        data = (root / rel).read_bytes()
    except OSError as exc:
        raise StudyError(damaged_message(root, rel, f"cannot be read: {exc}")) from None
    if rel in listed:
        problem = _check_listed(rel, listed[rel], data)[0]
        if problem:
            raise StudyError(damaged_message(root, rel, problem))
    try:
        return with_added_columns(pq.read_table(pa.BufferReader(data)), sch)
    except (OSError, ValueError, pa.ArrowException) as exc:
        raise StudyError(damaged_message(root, rel, f"not readable as Parquet: {exc}")
                         ) from None


def upgrade_tables(root: str | Path, manifest: Any = None) -> int:
    """Rewrite every task file of ``tables/`` written before :data:`ADDED_COLUMNS` with
    those columns (atomic; manifest entries updated): afterwards every file of a table has
    its schema again, for ``pandas.read_parquet`` of a folder. The number of files
    rewritten. The runner calls it under the store's lock, after the verification has set
    damaged files aside; rows are unchanged but for the added columns, which hold the value
    they had in those stores."""
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    root = Path(root)
    folder = root / "tables"
    if not folder.is_dir():
        return 0
    todo = []
    for d in sorted(p for p in folder.iterdir() if p.is_dir()):
        try:
            sch = schema(d.name)
        except ValueError:
            continue  # a table this rigidpts does not know: left as it is
        old = earlier_names(d.name)
        for f in sorted(d.glob("*.parquet")):
            try:
                if pq.read_schema(f).names == old:
                    todo.append((f, sch))
            except (OSError, pa.ArrowException):
                continue  # damaged: the verification's to set aside
    if not todo:
        return 0
    own = manifest is None
    if own:
        listed, problem = read_manifest(root)
        manifest = Manifest(root, listed)
    for f, sch in todo:
        table = pq.read_table(f)
        meta = table.schema.metadata
        table = with_added_columns(table, sch).replace_schema_metadata(meta)
        buf = io.BytesIO()
        pq.write_table(table, buf)
        data = buf.getvalue()
        atomic_write(f, lambda out, data=data: out.write(data))
        rel = f.relative_to(root).as_posix()
        manifest.add(rel, f.parent.name, [f.stem], table.num_rows, data)
    if own and not problem:
        manifest.save()
    return len(todo)


def read_frame(root: str | Path, kind: str, ids: set[str] | None = None) -> Any:
    """:func:`read_table` as a ``pandas.DataFrame``."""
    return read_table(root, kind, ids).to_pandas()


def write_failure(root: str | Path, task_id: str, kind: str, label: str, error: str) -> None:
    """Record a task that raised (``failed/<task_id>.json``); a rerun retries it."""
    data = {"task_id": task_id, "kind": kind, "label": label, "error": error,
            "time": time.strftime("%Y-%m-%dT%H:%M:%S")}
    atomic_write(Path(root) / "failed" / f"{task_id}.json",
                  lambda f: f.write(json.dumps(data, indent=1).encode()))


def clear_failure(root: str | Path, task_id: str) -> None:
    """Forget a recorded failure (the task has now finished)."""
    (Path(root) / "failed" / f"{task_id}.json").unlink(missing_ok=True)


def failures(root: str | Path) -> list[dict[str, Any]]:
    """Recorded failures, by task id."""
    folder = Path(root) / "failed"
    if not folder.is_dir():
        return []
    return [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))]


def append_run(root: str | Path, record: dict[str, Any]) -> None:
    """Append one line to ``runs.jsonl``."""
    with open(Path(root) / "runs.jsonl", "a") as f:
        f.write(json.dumps(record) + "\n")


def runs(root: str | Path) -> list[dict[str, Any]]:
    """Every run recorded in ``runs.jsonl`` (a line cut short by a kill is skipped)."""
    path = Path(root) / "runs.jsonl"
    out = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return out
