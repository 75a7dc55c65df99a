"""The store's manifest and its check: which file holds which task, and is it still whole.

``DIR/manifest.json`` lists every data file of a store (``tables/<table>/<task>.parquet``,
``retired/<table>/<task>.parquet`` and ``packings/<task>.<fmt>``) with its row count (frames
for a trajectory), byte size, SHA-256 and the task ids it holds::

    {"format": 1, "files": {"tables/nullity/22ec02c139464aa0.parquet":
        {"table": "nullity", "tasks": ["22ec02c139464aa0"], "rows": 12, "bytes": 10954,
         "sha256": "9f86d0..."}, ...}}

The run writes it: each file is written atomically (a temporary name, then ``os.replace``),
its entry is taken from the very bytes written (after parsing them back), and the manifest
is rewritten atomically at most every :data:`SAVE_SECONDS` during a run and at its end (a
rewrite per task would cost O(tasks^2) on a large store). A file written after the last
rewrite of a killed run is simply *unlisted*: :func:`verify_store` reads it in full and adds
it (``adopted``), as it does for every file of a store written before manifests existed.

:func:`verify_store` checks every file: listed files against their entry (missing, byte
size, SHA-256, then the Parquet footer and its row count), unlisted ones by reading them in
full (a Parquet file with the table's schema, its task id and table in its metadata; a
trajectory that loads); a packing task whose trajectory is gone is damaged too. With
``repair=True`` each damaged file is moved to ``DIR/damaged/<its path>`` (a packing
task's rows go with its trajectory) and dropped from the manifest, so the tasks it held
are no longer finished and the next ``study run`` computes them again. ``study run`` does
this itself before it skips finished tasks.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from rigidpts.errors import StudyError
from rigidpts.study.columns import schema, with_added_columns
from rigidpts.study.writer import StoreLock, atomic_write

__all__ = ["MANIFEST", "SAVE_SECONDS", "DamagedFile", "Manifest", "VerifyResult",
           "check_store", "damaged_error", "damaged_message", "set_aside", "verify_store"]

MANIFEST = "manifest.json"
"""The manifest's name in the store root."""
FORMAT = 1
SAVE_SECONDS = 2.0
"""A run rewrites the manifest at most this often (and always at its end)."""
_KEYS = {"table": str, "tasks": list, "rows": int, "bytes": int, "sha256": str}
_NAME = r"(?!\.)[\w.-]+"  # one path component, not hidden (so neither . nor ..)
_DATA_PATH = re.compile(rf"(tables|retired)/{_NAME}/{_NAME}\.parquet|packings/{_NAME}\.(npz|gsd)")
"""The relative paths of data files (a manifest key of any other form is refused)."""


def sha256(data: bytes) -> str:
    """Hex SHA-256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


def entry(table: str, tasks: list[str], rows: int, data: bytes) -> dict[str, Any]:
    """The manifest entry of a file with content ``data``."""
    return {"table": table, "tasks": list(tasks), "rows": int(rows), "bytes": len(data),
            "sha256": sha256(data)}


def read_manifest(root: str | Path) -> tuple[dict[str, dict[str, Any]], str]:
    """The manifest's entries by relative path, and ``""``, ``"missing"`` or what is wrong
    with it (then the entries are ``{}``)."""
    path = Path(root) / MANIFEST
    try:
        data = json.loads(path.read_bytes())
    except FileNotFoundError:
        return {}, "missing"
    except (OSError, ValueError) as exc:  # JSONDecodeError and UnicodeDecodeError included
        return {}, f"not JSON ({type(exc).__name__}: {exc})"
    if not isinstance(data, dict) or data.get("format") != FORMAT or not isinstance(
            data.get("files"), dict):
        return {}, f"not a manifest of format {FORMAT}"
    for rel, e in data["files"].items():
        if not _DATA_PATH.fullmatch(rel) or not isinstance(e, dict) or any(
                not isinstance(e.get(k), t) for k, t in _KEYS.items()):
            return {}, f"bad entry {rel[:80]!r}"
    return data["files"], ""


class Manifest:
    """The manifest of a store, held in memory by the one process that writes the store.

    :meth:`add` records a file just written, :meth:`rename` a file moved, :meth:`save`
    rewrites ``manifest.json`` atomically (:meth:`save_if_due`: at most every
    :data:`SAVE_SECONDS`).
    """

    def __init__(self, root: str | Path, files: dict[str, dict[str, Any]] | None = None
                 ) -> None:
        self.root = Path(root)
        self.files: dict[str, dict[str, Any]] = dict(files or {})
        self.dirty = False
        self._saved = time.monotonic()

    @classmethod
    def open(cls, root: str | Path) -> Manifest:
        """The store's manifest (empty if it has none or it cannot be read)."""
        return cls(root, read_manifest(root)[0])

    def __repr__(self) -> str:
        return f"Manifest({str(self.root)!r}: {len(self.files)} files)"

    def add(self, rel: str, table: str, tasks: list[str], rows: int, data: bytes) -> None:
        """Record the file ``rel`` (relative to the root) with content ``data``."""
        self.files[rel] = entry(table, tasks, rows, data)
        self.dirty = True

    def rename(self, old: str, new: str) -> None:
        """A listed file moved from ``old`` to ``new`` (nothing if it was not listed)."""
        if old in self.files:
            self.files[new] = self.files.pop(old)
            self.dirty = True

    def drop(self, rel: str) -> None:
        """Forget ``rel``."""
        if self.files.pop(rel, None) is not None:
            self.dirty = True

    def save(self) -> None:
        """Rewrite ``manifest.json`` (atomic) if anything changed."""
        if self.dirty or not (self.root / MANIFEST).exists():
            lines = ",\n".join(f" {json.dumps(rel)}: {json.dumps(e)}"
                                for rel, e in sorted(self.files.items()))
            text = f'{{"format": {FORMAT}, "files": {{\n{lines}\n}}}}\n'  # a file a line
            atomic_write(self.root / MANIFEST, lambda f: f.write(text.encode()))
        self.dirty = False
        self._saved = time.monotonic()

    def save_if_due(self) -> None:
        """:meth:`save`, if the last one is more than :data:`SAVE_SECONDS` ago."""
        if self.dirty and time.monotonic() - self._saved > SAVE_SECONDS:
            self.save()


@dataclass
class DamagedFile:
    """A damaged file: ``path`` relative to the store, its ``table`` (a table name,
    ``"packings"`` or ``"manifest"``), the ``tasks`` it held, the ``problem`` and, after a
    repair, where it and the files that went with it were moved (``moved_to``)."""

    path: str
    table: str
    tasks: list[str]
    problem: str
    moved_to: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.problem = " ".join(self.problem.split())  # one line, whatever pyarrow said


@dataclass
class VerifyResult:
    """What :func:`verify_store` found; :meth:`to_dict` is the ``--json`` object.

    ``files``: data files checked; ``damaged``: the damaged ones; ``adopted``: files the
    manifest did not list, read in full and added; ``manifest``: ``"ok"``, ``"built"``
    (the store had none) or ``"rebuilt"`` (it could not be read: it is one of the damaged
    files); ``repaired``: damaged files were moved to ``damaged/``; ``rows``: rows (frames)
    of every whole file, by relative path; ``written``: ``manifest.json`` was (re)written
    (not in the JSON).
    """

    dir: str
    files: int
    damaged: list[DamagedFile]
    adopted: int
    manifest: str
    repaired: bool
    rows: dict[str, int] = field(default_factory=dict, repr=False)
    written: bool = field(default=False, repr=False)

    @property
    def ok(self) -> bool:
        """No damaged file."""
        return not self.damaged

    @property
    def tasks(self) -> list[str]:
        """Every task held by a damaged file (those a run computes again), sorted."""
        return sorted({t for d in self.damaged for t in d.tasks})

    def __repr__(self) -> str:
        shown = ", ".join(d.path for d in self.damaged[:3])
        more = ", ..." if len(self.damaged) > 3 else ""
        bad = f"{len(self.damaged)} damaged [{shown}{more}]" if self.damaged else "ok"
        return (f"VerifyResult({self.dir!r}: {self.files} files, {bad}, manifest "
                f"{self.manifest}{', repaired' if self.repaired else ''})")

    def to_dict(self) -> dict[str, Any]:
        """The fixed keys ``dir, ok, files, damaged, tasks, adopted, manifest, repaired``
        (each of ``damaged``: ``path, table, tasks, problem, moved_to``)."""
        return {"dir": self.dir, "ok": self.ok, "files": self.files,
                "damaged": [asdict(d) for d in self.damaged], "tasks": self.tasks,
                "adopted": self.adopted, "manifest": self.manifest,
                "repaired": self.repaired}


def _data_files(root: Path) -> list[str]:
    """Relative paths of the store's data files (temporary files left out)."""
    out = []
    for top in ("tables", "retired"):
        if (root / top).is_dir():
            out += [f"{top}/{d.name}/{p.name}" for d in (root / top).iterdir() if d.is_dir()
                    for p in d.glob("*.parquet") if not p.name.startswith(".")]
    if (root / "packings").is_dir():
        out += [f"packings/{p.name}" for p in (root / "packings").iterdir()
                if p.is_file() and p.suffix in (".npz", ".gsd") and not p.name.startswith(".")]
    return sorted(out)


def _table_of(rel: str) -> str:
    parts = rel.split("/")
    return "packings" if parts[0] == "packings" else parts[1]


def _task_of(rel: str) -> str:
    return rel.rsplit("/", 1)[-1].split(".", 1)[0]


def _parse(root: Path, rel: str, data: bytes) -> int:
    """Read a whole unlisted file; its rows (frames). Raises on anything wrong."""
    if rel.startswith("packings/"):
        from rigidpts.packing.io import load_packings

        return len(load_packings(root / rel))
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pq.read_table(pa.BufferReader(data))
    meta = table.schema.metadata or {}
    for key, want in ((b"task_id", _task_of(rel)), (b"kind", _table_of(rel))):
        got = meta.get(key, b"").decode()
        if got != want:
            raise ValueError(f"its metadata says {key.decode()} {got!r}, not {want!r}")
    if not rel.startswith("tables/"):
        return table.num_rows  # retired: it may be of an earlier schema of its table
    try:
        want_schema = schema(_table_of(rel))
    except ValueError:
        return table.num_rows  # a table this rigidpts does not know: readable is enough
    # a file written before the added columns is sound: the next run writes them in
    with_added_columns(table, want_schema)
    return table.num_rows


def _check_listed(rel: str, e: dict[str, Any], data: bytes) -> tuple[str, int]:
    """What is wrong with a listed file (``""``: nothing) and its rows."""
    if len(data) != e["bytes"]:
        return f"size {len(data)} bytes, the manifest says {e['bytes']}", 0
    if sha256(data) != e["sha256"]:
        return "checksum (SHA-256) differs from the manifest's", 0
    if rel.endswith(".parquet"):
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            rows = pq.read_metadata(pa.BufferReader(data)).num_rows
        except (OSError, ValueError, pa.ArrowException) as exc:
            return f"not readable as Parquet ({exc})", 0
        if rows != e["rows"]:
            return f"{rows} rows, the manifest says {e['rows']}", 0
    return "", e["rows"]


def check_store(root: str | Path) -> tuple[VerifyResult, Manifest]:
    """Check every data file of a store; change nothing.

    Returns the result (``repaired`` False) and the manifest with the adopted files added
    and nothing dropped.
    """
    root = Path(root)
    if not root.is_dir() or not ((root / "study.toml").exists() or (root / "tables").is_dir()):
        raise StudyError(f"{root}: not a study directory (no study.toml)")
    listed, problem = read_manifest(root)
    manifest = Manifest(root, listed)
    damaged: list[DamagedFile] = []
    state = "ok"
    if problem == "missing":
        state = "built"
    elif problem:
        state = "rebuilt"
        damaged.append(DamagedFile(MANIFEST, "manifest", [], f"unreadable: {problem}"))
    on_disk = _data_files(root)
    rows: dict[str, int] = {}
    adopted = 0
    for rel in sorted(set(on_disk) | set(listed)):
        e = listed.get(rel)
        tasks = list(e["tasks"]) if e else [_task_of(rel)]
        try:
            data = (root / rel).read_bytes()
        except FileNotFoundError:
            damaged.append(DamagedFile(rel, _table_of(rel), tasks, "missing"))
            continue
        except OSError as exc:
            damaged.append(DamagedFile(rel, _table_of(rel), tasks, f"cannot be read ({exc})"))
            continue
        if e is not None:
            bad, n = _check_listed(rel, e, data)
        else:
            try:
                bad, n = "", _parse(root, rel, data)
            except Exception as exc:  # noqa: BLE001 - any failure to read is damage
                bad, n = f"unreadable, not in the manifest: {type(exc).__name__}: {exc}", 0
        if bad:
            damaged.append(DamagedFile(rel, _table_of(rel), tasks, bad))
            continue
        rows[rel] = n
        if e is None:
            manifest.add(rel, _table_of(rel), tasks, n, data)
            adopted += 1
    trajectories = {_task_of(r) for r in on_disk if r.startswith("packings/")}
    seen = {d.tasks[0] for d in damaged if d.table == "packings" and d.tasks}
    fmt = _format(root)
    for rel in on_disk:
        task = _task_of(rel)
        if rel.startswith("tables/packing/") and task not in trajectories:
            if task not in seen:
                damaged.append(DamagedFile(f"packings/{task}.{fmt}", "packings", [task],
                                           "missing (the trajectory of a finished packing"
                                           " task)"))
    damaged.sort(key=lambda d: d.path)
    return VerifyResult(str(root), len(on_disk), damaged, adopted, state, False, rows), manifest


def _format(root: Path) -> str:
    try:
        from rigidpts.study.spec import load_spec

        return load_spec(root / "study.toml").format
    except (OSError, ValueError):
        return "npz"


def _move_aside(root: Path, rel: str) -> str | None:
    """Move ``rel`` to ``damaged/<rel>`` (a free name); the new relative path."""
    src = root / rel
    if not src.exists():
        return None
    dst = root / "damaged" / rel
    k = 1
    while dst.exists():
        dst = root / "damaged" / f"{rel}.{k}"
        k += 1
    dst.parent.mkdir(parents=True, exist_ok=True)
    os.replace(src, dst)
    return dst.relative_to(root).as_posix()


def set_aside(result: VerifyResult, manifest: Manifest) -> None:
    """Move the damaged files of ``result`` aside and drop them from ``manifest`` (saved).

    A damaged trajectory takes its packing task's rows with it (the task must run again);
    a damaged manifest is moved aside and ``manifest`` (rebuilt) replaces it. The caller
    holds the store lock.
    """
    root = manifest.root
    for d in result.damaged:
        also = [f"tables/packing/{d.tasks[0]}.parquet"] if d.table == "packings" else []
        for rel in [d.path, *also]:
            moved = _move_aside(root, rel)
            if moved:
                d.moved_to.append(moved)
            manifest.drop(rel)
            result.rows.pop(rel, None)
    manifest.dirty = True
    manifest.save()
    result.repaired = bool(result.damaged)


def verify_store(path: str | Path, repair: bool = False) -> VerifyResult:
    """Check every file of a study store against its manifest; optionally set the damaged
    ones aside so that the next run recomputes their tasks.

    Parameters
    ----------
    path : path
        The store (a ``study run`` output directory).
    repair : bool
        Move each damaged file to ``DIR/damaged/`` and forget it (holding the store lock):
        its tasks are no longer finished. Without it nothing damaged is touched.

    Returns
    -------
    VerifyResult
        ``ok``, the damaged files with the tasks they held, ``adopted`` files (not listed
        before; the whole manifest of a store written before manifests existed, then
        ``manifest == "built"``). The manifest is written with the adopted files unless it
        is damaged and ``repair`` is False, a run holds the store or it is read-only
        (``written`` says whether it was).

    Raises
    ------
    StudyError
        ``path`` is not a study store, or (``repair``) a run holds it.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     verify_store(d)
    Traceback (most recent call last):
    ...
    rigidpts.errors.StudyError: ...: not a study directory (no study.toml)
    """
    if repair:
        with StoreLock(path):
            return _verify_locked(path)
    result, manifest = check_store(path)
    if result.manifest != "rebuilt" and (manifest.dirty or result.manifest == "built"):
        try:
            with StoreLock(path):
                manifest.save()
            result.written = True
        except StudyError:
            pass  # a run holds the store: it keeps the manifest itself
        except OSError:
            pass  # a read-only store is checked all the same
    return result


def _verify_locked(path: str | Path) -> VerifyResult:
    """:func:`verify_store` with ``repair=True`` by a caller that holds the store lock."""
    result, manifest = check_store(path)
    if result.damaged:
        set_aside(result, manifest)
    else:
        manifest.save()
    result.written = True
    return result


def damaged_error(root: str | Path, damaged: list[DamagedFile]) -> StudyError:
    """The error of a store with damaged files (naming the first three)."""
    if len(damaged) == 1:
        return StudyError(damaged_message(root, damaged[0].path, damaged[0].problem))
    shown = "; ".join(f"{Path(root) / d.path} ({d.problem})" for d in damaged[:3])
    return StudyError(f"{root}: {len(damaged)} damaged files: {shown}"
                      f"{'; ...' if len(damaged) > 3 else ''}; run `rigidpts study verify"
                      f" {root} --repair`, then `rigidpts study run` to compute their tasks"
                      " again")


def damaged_message(root: str | Path, rel: str, problem: str) -> str:
    """The one-line error of a damaged file, with what to do about it."""
    return (f"{Path(root) / rel}: damaged ({problem}); run `rigidpts study verify {root}"
            " --repair`, then `rigidpts study run` to compute its task(s) again")
