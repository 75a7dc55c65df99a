"""Run a study: check the arguments and the store, expand the study into tasks, hand the
unfinished ones to the scheduler (:mod:`rigidpts.study.scheduler`), and report a store's
status.

A store holds one study. *The same study* means the same :func:`canonical_study` (the name
and every parsed value that enters a task id; not the description, the file's formatting or
the run's options). Running a different study into a store is refused with
:class:`~rigidpts.errors.StudyError` naming the keys that differ, unless ``extend=True``:
then the new study becomes the store's study (its file replaces ``study.toml``), every
finished task the two share is kept, and the finished tasks of the old study that the new
one does not have are moved to ``retired/`` (moved back if a later study wants them).
``tables/`` therefore always holds exactly the finished tasks of the store's study, and
:func:`study_status`, the report and :func:`~rigidpts.study.read_frame` agree.
"""

from __future__ import annotations

import math
import numbers
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from rigidpts.errors import ParameterError, StudyError, show
from rigidpts.study import store
from rigidpts.study.columns import ADDED_COLUMNS
from rigidpts.study.scheduler import Limits, Scheduler, table_of
from rigidpts.study.spec import StudySpec, load_spec, study_differences
from rigidpts.study.tasks import Task, execute, expand
from rigidpts.study.writer import atomic_write

__all__ = ["RunSummary", "run_study", "study_status", "load_study", "table_of"]

STORE_ENTRIES = {"study.toml", "study.json", "runs.jsonl", "tables", "packings", "failed",
                 "cache", "retired", "manifest.json", "damaged"}
"""What a study store holds (besides hidden files such as ``.lock``)."""


@dataclass
class RunSummary:
    """What one call of :func:`run_study` did.

    ``differences`` lists how the study differs from the one the store held before (an
    extended store); ``retired`` / ``restored`` count finished task files moved out of /
    back into ``tables/`` to match the study; ``damaged`` lists the files found damaged
    before the run (:func:`~rigidpts.study.verify_store`), set aside in
    ``damaged/``: their tasks were not counted as done and ran again.
    """

    study: str
    out: str
    backend: str
    tasks_total: int
    tasks_done_before: int
    tasks_run: int
    tasks_failed: int
    tasks_blocked: int
    seconds: float
    task_seconds: dict[str, float] = field(default_factory=dict)
    stopped: str = ""
    differences: list[str] = field(default_factory=list)
    retired: int = 0
    restored: int = 0
    damaged: list[str] = field(default_factory=list)

    @property
    def tasks_done(self) -> int:
        """Finished tasks in the store after the run."""
        return self.tasks_done_before + self.tasks_run

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict."""
        return asdict(self) | {"tasks_done": self.tasks_done}


def load_study(out: str | Path) -> StudySpec:
    """The spec of the last run into the store ``out`` (its ``study.toml``)."""
    path = Path(out) / "study.toml"
    if not path.exists():
        raise StudyError(f"{out}: not a study directory (no study.toml)")
    return load_spec(path)


def _write_spec(out: Path, spec_text: str | None, spec: StudySpec) -> None:
    """Store the study file (verbatim when given as a file) and ``study.json``."""
    import json
    import tomllib

    from rigidpts import __version__
    from rigidpts.study.tasks import COMPAT

    path = out / "study.toml"
    old = path.read_text() if path.exists() else None
    if spec_text is None:
        spec_text = _dump_toml(spec.source)
    tomllib.loads(spec_text)  # must round-trip
    if old != spec_text:
        atomic_write(path, lambda f: f.write(spec_text.encode()))
    info = {"name": spec.name, "rigidpts_version": __version__, "compat": COMPAT,
            "updated": time.strftime("%Y-%m-%dT%H:%M:%S")}
    atomic_write(out / "study.json", lambda f: f.write(json.dumps(info).encode()))


def _dump_toml(data: dict[str, Any], prefix: str = "") -> str:
    """Minimal TOML writer for parsed study dicts (scalars, lists, nested tables)."""
    import json

    def val(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, str):
            return json.dumps(v)
        return repr(v)

    lines = [f"{k} = {val(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            name = f"{prefix}{k}"
            lines += ["", f"[{name}]", _dump_toml(v, name + ".").strip()]
    return "\n".join(lines).strip() + "\n"


def _spec_and_text(spec: StudySpec | str | Path) -> tuple[StudySpec, str | None]:
    if isinstance(spec, StudySpec):
        return spec, None
    path = Path(spec)
    return load_spec(path), path.read_text()


def _check_run_args(workers: Any, max_tasks: Any, max_seconds: Any) -> None:
    """``workers`` and ``max_tasks`` integers >= 1, ``max_seconds`` finite > 0."""
    for name, value in (("workers", workers), ("max_tasks", max_tasks)):
        if value is not None and (isinstance(value, bool) or not isinstance(
                value, numbers.Integral) or value < 1):
            raise ParameterError(f"{name} must be an integer >= 1, got {show(value)}")
    if max_seconds is not None and (isinstance(max_seconds, bool) or not isinstance(
            max_seconds, numbers.Real) or not (math.isfinite(max_seconds) and max_seconds > 0)):
        raise ParameterError(f"max_seconds must be a finite number > 0, got"
                             f" {show(max_seconds)}")


def _check_out(out: Path) -> None:
    """The store must be a directory (new, empty or a study store) we can write in."""
    if out.exists() and not out.is_dir():
        raise StudyError(f"{out}: exists and is not a directory (a study store is a directory)")
    if out.is_dir():
        foreign = sorted(e for e in os.listdir(out)
                         if e not in STORE_ENTRIES and not e.startswith("."))
        if foreign and not (out / "study.toml").exists():
            raise StudyError(f"{out}: not empty and not a study store (it holds"
                             f" {', '.join(foreign[:3])}{', ...' if len(foreign) > 3 else ''});"
                             " give a new or empty directory")
    probe = out
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise StudyError(f"{out}: cannot be written ({probe} is not a writable directory)")


def _check_same_study(out: Path, spec: StudySpec, extend: bool) -> list[str]:
    """How ``spec`` differs from the store's study; refused unless ``extend``."""
    if not (out / "study.toml").exists():
        return []
    try:
        old = load_study(out)
    except (ValueError, OSError) as exc:
        if extend:
            return [f"the store's study.toml could not be read ({exc})"]
        raise StudyError(f"{out}/study.toml cannot be read ({exc}); pass extend=True"
                         " (--extend) to replace it") from None
    diffs = study_differences(old, spec)
    if diffs and not extend:
        shown = "; ".join(diffs[:8]) + ("; ..." if len(diffs) > 8 else "")
        raise StudyError(
            f"{out} holds the study {old.name!r}, and {spec.name!r} differs from it in: "
            f"{shown}. Use another store, or pass extend=True (`rigidpts study run"
            " --extend`) to make it this store's study: finished tasks both share are kept,"
            " the others are set aside in retired/")
    return diffs


def _task_ids(tasks: list[Task]) -> dict[str, set[str]]:
    ids: dict[str, set[str]] = {}
    for t in tasks:
        ids.setdefault(table_of(t), set()).add(t.id)
    return ids


def run_study(
    spec: StudySpec | str | Path,
    out: str | Path,
    *,
    workers: int | None = None,
    dask: str | None = None,
    backend: Any = None,
    progress: bool = True,
    max_tasks: int | None = None,
    max_seconds: float | None = None,
    extend: bool = False,
) -> RunSummary:
    """Run every unfinished task of a study into the store ``out``.

    Parameters
    ----------
    spec : StudySpec or path
        The study (a path is parsed with :func:`~rigidpts.study.load_spec`).
    out : path
        The store: a new or empty directory (created if missing) or a store of this study.
        Finished tasks already in it are skipped.
    workers, dask
        Back-end choice, as for :func:`~rigidpts.study.backends.make_backend`.
    backend : optional
        A ready back-end object (then ``workers`` and ``dask`` are ignored; not closed).
    progress : bool
        A tqdm bar on stderr: tasks done, rate, time left.
    max_tasks, max_seconds : optional
        Stop submitting after this many tasks (an integer >= 1) have been started / this
        many seconds (finite, > 0); the tasks in flight finish and are written. The rest
        stays for the next run.
    extend : bool
        Allow a study that differs from the store's (see the module docstring): it becomes
        the store's study, shared finished tasks are kept, the others set aside.

    Raises
    ------
    ParameterError
        ``workers``, ``max_tasks`` or ``max_seconds`` out of their domain.
    StudyError
        An invalid study, a measurement whose back-end is not available, an ``out`` that is
        a file, a foreign non-empty directory or not writable, a store that holds a
        different study (without ``extend``), or a store held by another run. All before
        any task runs.
    """
    _check_run_args(workers, max_tasks, max_seconds)
    if dask is not None and backend is None:
        from rigidpts.study.backends import check_dask_address

        check_dask_address(dask)
    spec, text = _spec_and_text(spec)
    _check_available(spec)
    out = Path(out)
    _check_out(out)
    t_start = time.perf_counter()
    with store.StoreLock(out):
        diffs = _check_same_study(out, spec, extend)
        _write_spec(out, text, spec)
        packs, meas = expand(spec)
        retired, restored = store.sync_tables(out, _task_ids(packs + meas))
        if progress and (diffs or retired or restored):
            print(f"rigidpts: {out}: study {spec.name!r} ({len(diffs)} difference(s) from the"
                  f" store's study); {retired} finished task(s) set aside in retired/,"
                  f" {restored} taken back", file=sys.stderr)
        damaged = _verify_before_run(out, progress)
        upgraded = store.upgrade_tables(out)
        if progress and upgraded:
            print(f"rigidpts: {out}: {upgraded} task file(s) written before the columns"
                  f" {', '.join(ADDED_COLUMNS)} now hold them (frictionless: friction = 0,"
                  " no target pressure)", file=sys.stderr)
        return _run_tasks(out, spec, packs, meas, workers, dask, backend, progress,
                          Limits(max_tasks, max_seconds, t_start),
                          {"differences": diffs, "retired": retired, "restored": restored,
                           "damaged": damaged})


def _verify_before_run(out: Path, progress: bool) -> list[str]:
    """Check the store's files (the lock is held); set the damaged ones aside so that their
    tasks run again, with a line on stderr for each. The damaged files' paths."""
    from rigidpts.study.manifest import _verify_locked

    check = _verify_locked(out)
    for d in check.damaged:
        held = ("rebuilt" if not d.tasks else
                f"task(s) {', '.join(d.tasks)} not in this study (retired)"
                if d.path.startswith("retired/") else f"task(s) {', '.join(d.tasks)} run again")
        print(f"rigidpts: {out}: {d.path} is damaged ({d.problem}); moved to "
              f"{', '.join(d.moved_to) or 'nowhere (gone)'}; {held}", file=sys.stderr)
    if progress and check.manifest == "built" and check.adopted:
        print(f"rigidpts: {out}: built the store's manifest ({check.adopted} files checked"
              " and listed; the store was written before manifests)", file=sys.stderr)
    return [d.path for d in check.damaged]


def _check_available(spec: StudySpec) -> None:
    from rigidpts.study.measurements import available

    for m in spec.measurements:
        ok, why = available(m.name)
        if not ok:
            raise StudyError(f"study {spec.name}: measurement {m.name!r} unavailable: {why}")
    if spec.frictional:
        from rigidpts.errors import MissingDependencyError
        from rigidpts.generate.lammps import load_lammps

        try:
            load_lammps()
        except MissingDependencyError as exc:
            raise StudyError(f"study {spec.name}: frictional packings need LAMMPS: {exc}"
                             ) from None


def _run_tasks(out: Path, spec: StudySpec, packs: list[Task], meas: list[Task], workers: Any,
               dask: Any, backend: Any, progress: bool, limits: Limits,
               extra: dict[str, Any]) -> RunSummary:
    """Create the back-end (unless given), schedule the tasks, close it, record the run in
    ``runs.jsonl`` (also when interrupted); the summary (``extra``: fields to set)."""
    from tqdm import tqdm

    from rigidpts.study.backends import make_backend

    done = store.done_ids(out)
    before = sum(t.id in done.get(table_of(t), set()) for t in packs + meas)
    own = backend is None
    backend = make_backend(workers, dask) if own else backend
    summary = RunSummary(spec.name, str(out), backend.describe(), len(packs) + len(meas),
                         before, 0, 0, 0, 0.0, **extra)
    bar = tqdm(total=summary.tasks_total, initial=before, desc=spec.name, unit="task",
               file=sys.stderr, disable=not progress, dynamic_ncols=True, smoothing=0.05)
    cancel = False
    try:
        Scheduler(out, spec, packs, meas, backend, summary, limits, bar, execute).run()
    except BaseException:
        cancel = True
        summary.stopped = "interrupted"
        raise
    finally:
        bar.close()
        if own:
            backend.close(cancel=cancel)
        summary.seconds = time.perf_counter() - limits.t_start
        store.append_run(out, {"time": time.strftime("%Y-%m-%dT%H:%M:%S"),
                               **summary.to_dict()})
    return summary


def study_status(out: str | Path) -> dict[str, Any]:
    """Tasks total / done / failed per table, rows per table, and the recorded runs.

    The tasks are those of the store's study (``study.toml``); ``rows`` counts the rows of
    its finished measurement tasks, which after a run are exactly the rows of ``tables/``
    (what :func:`~rigidpts.study.read_frame` reads). ``tasks_retired`` counts the
    finished tasks of earlier studies set aside in ``retired/``. It may be called while a
    run writes to the store: a task counts as done once its file is in the manifest.

    Every file is checked first (:func:`~rigidpts.study.manifest.check_store`, nothing is
    changed): a damaged one is a :class:`~rigidpts.errors.StudyError` that names it and
    says to run ``rigidpts study verify DIR --repair``.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     study_status(d)
    Traceback (most recent call last):
    ...
    rigidpts.errors.StudyError: ...: not a study directory (no study.toml)
    """
    from rigidpts.study.manifest import check_store, damaged_error

    spec = load_study(out)
    packs, meas = expand(spec)
    check = check_store(out)[0]
    if check.damaged:
        raise damaged_error(out, check.damaged)
    done = store.done_ids(out)
    failed = {f["task_id"] for f in store.failures(out)}
    tables: dict[str, dict[str, int]] = {}
    for t in packs + meas:
        row = tables.setdefault(table_of(t), {"total": 0, "done": 0, "failed": 0, "rows": 0})
        row["total"] += 1
        rel = f"tables/{table_of(t)}/{t.id}.parquet"
        # a running study writes a task's file, then its manifest entry: a file not yet
        # listed (or listed after the check read the manifest) is still being written
        if t.id in done.get(table_of(t), set()) and rel in check.rows:
            row["done"] += 1
            row["rows"] += check.rows[rel]
        elif t.id in failed:
            row["failed"] += 1
    total = sum(r["total"] for r in tables.values())
    n_done = sum(r["done"] for r in tables.values())
    return {"study": spec.name, "dir": str(out), "tasks_total": total, "tasks_done": n_done,
            "tasks_failed": sum(r["failed"] for r in tables.values()),
            "rows": sum(r["rows"] for k, r in tables.items() if k != "packing"),
            "tables": tables, "runs": store.runs(out),
            "tasks_retired": sum(len(v) for v in store.retired_ids(out).values())}

