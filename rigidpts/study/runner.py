"""Run a study: expand it into tasks, skip the finished ones, execute the rest, write each
result as it arrives; and report a store's status.

Scheduling. Packing tasks have no inputs from other tasks; a measurement task needs its
packing task's trajectory, so it becomes ready when that task is finished (in this run or
an earlier one). Ready measurement tasks go first (they are short and give results early),
then packing tasks; the runner keeps ``backend.slots`` tasks in flight. The client alone
writes the store: the packings of a packing task first, then its rows (the rows file marks
the task finished), so a kill between the two only repeats that task.

Failures. A task that raises is recorded in ``failed/`` with its traceback and the run goes
on (its measurements are skipped); a rerun retries it.
"""

from __future__ import annotations

import sys
import time
import traceback
from collections import OrderedDict, deque
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from rigidpts.study import store
from rigidpts.study.spec import StudySpec, load_spec
from rigidpts.study.tasks import Task, execute, expand

__all__ = ["RunSummary", "run_study", "study_status", "load_study", "table_of"]

TRAJECTORY_CACHE = 8  # trajectories kept in memory by the client for measurement tasks


@dataclass
class RunSummary:
    """What one call of :func:`run_study` did."""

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

    @property
    def tasks_done(self) -> int:
        """Finished tasks in the store after the run."""
        return self.tasks_done_before + self.tasks_run

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict."""
        return asdict(self) | {"tasks_done": self.tasks_done}


def table_of(task: Task) -> str:
    """The table a task writes: ``"packing"`` or its measurement's name."""
    return task.kind


def load_study(out: str | Path) -> StudySpec:
    """The spec of the last run into the store ``out`` (its ``study.toml``)."""
    path = Path(out) / "study.toml"
    if not path.exists():
        raise FileNotFoundError(f"{out}: not a study directory (no study.toml)")
    return load_spec(path)


def _write_spec(out: Path, spec_text: str | None, spec: StudySpec) -> bool:
    """Store the study file; True when it differs from the one of the previous run."""
    import json
    import tomllib

    from rigidpts import __version__
    from rigidpts.study.tasks import COMPAT

    out.mkdir(parents=True, exist_ok=True)
    path = out / "study.toml"
    old = path.read_text() if path.exists() else None
    if spec_text is None:
        spec_text = _dump_toml(spec.source)
    tomllib.loads(spec_text)  # must round-trip
    changed = old is not None and old != spec_text
    if old != spec_text:
        store._atomic_write(path, lambda f: f.write(spec_text.encode()))
    info = {"name": spec.name, "rigidpts_version": __version__, "compat": COMPAT,
            "updated": time.strftime("%Y-%m-%dT%H:%M:%S")}
    store._atomic_write(out / "study.json", lambda f: f.write(json.dumps(info).encode()))
    return changed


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
) -> RunSummary:
    """Run every unfinished task of a study into the store ``out``.

    Parameters
    ----------
    spec : StudySpec or path
        The study (a path is parsed with :func:`~rigidpts.study.spec.load_spec`).
    out : path
        The store; created if missing. Finished tasks already in it are skipped.
    workers, dask
        Back-end choice, as for :func:`~rigidpts.study.backends.make_backend`.
    backend : optional
        A ready back-end object (then ``workers`` and ``dask`` are ignored; not closed).
    progress : bool
        A tqdm bar on stderr: tasks done, rate, time left.
    max_tasks, max_seconds : optional
        Stop submitting after this many tasks have been started / this many seconds; the
        tasks in flight finish and are written. The rest stays for the next run.

    Raises
    ------
    ValueError
        A measurement whose back-end is not available, or a store held by another run.
    """
    from tqdm import tqdm

    from rigidpts.study.backends import make_backend
    from rigidpts.study.measurements import available

    spec, text = _spec_and_text(spec)
    for m in spec.measurements:
        ok, why = available(m.name)
        if not ok:
            raise ValueError(f"study {spec.name}: measurement {m.name!r} unavailable: {why}")
    out = Path(out)
    t_start = time.perf_counter()
    with store.StoreLock(out):
        changed = _write_spec(out, text, spec)
        if changed and progress:
            print(f"rigidpts: {out}/study.toml changed; finished tasks with the same inputs "
                  "are kept", file=sys.stderr)
        packs, meas = expand(spec)
        children: dict[str, list[Task]] = {}
        for t in meas:
            children.setdefault(t.depends, []).append(t)
        done = store.done_ids(out)

        def finished(t: Task) -> bool:
            return t.id in done.get(table_of(t), set())

        total = len(packs) + len(meas)
        before = sum(finished(t) for t in packs) + sum(finished(t) for t in meas)
        ready: deque[Task] = deque()
        waiting: deque[Task] = deque()
        for p in packs:
            if finished(p):
                ready.extend(t for t in children.get(p.id, []) if not finished(t))
            else:
                waiting.append(p)
        own = backend is None
        backend = make_backend(workers, dask) if own else backend
        summary = RunSummary(spec.name, str(out), backend.describe(), total, before, 0, 0, 0,
                             0.0)
        cache: OrderedDict[str, list[Any]] = OrderedDict()
        inflight: dict[Any, Task] = {}
        started = 0
        bar = tqdm(total=total, initial=before, desc=spec.name, unit="task", file=sys.stderr,
                   disable=not progress, dynamic_ncols=True, smoothing=0.05)
        cancel = False
        try:
            while True:
                while len(inflight) < backend.slots and (ready or waiting):
                    if max_tasks is not None and started >= max_tasks:
                        summary.stopped = summary.stopped or f"max_tasks={max_tasks}"
                        break
                    if max_seconds is not None and time.perf_counter() - t_start > max_seconds:
                        summary.stopped = summary.stopped or f"max_seconds={max_seconds:g}"
                        break
                    task = ready.popleft() if ready else waiting.popleft()
                    args = (task,) if task.kind == "packing" else \
                        (task, _frame(out, spec, task, cache))
                    inflight[backend.submit(execute, *args)] = task
                    started += 1
                if not inflight:
                    break
                finished_now, _ = backend.wait(list(inflight))
                for fut in finished_now:
                    task = inflight.pop(fut)
                    try:
                        res = fut.result()
                    except Exception as exc:
                        text_tb = "".join(traceback.format_exception(exc))
                        store.write_failure(out, task.id, task.kind, task.label, text_tb)
                        summary.tasks_failed += 1
                        if task.kind == "packing":
                            summary.tasks_blocked += len(children.get(task.id, []))
                        bar.set_postfix(failed=summary.tasks_failed)
                        continue
                    if res.packings is not None:
                        store.write_packings(out, task.id, res.packings, spec.format)
                    store.write_rows(out, table_of(task), task.id, res.rows, task.inputs)
                    store.clear_failure(out, task.id)
                    done.setdefault(table_of(task), set()).add(task.id)
                    summary.tasks_run += 1
                    summary.task_seconds[task.kind] = \
                        summary.task_seconds.get(task.kind, 0.0) + res.seconds
                    if task.kind == "packing":
                        ready.extend(t for t in children.get(task.id, []) if not finished(t))
                    bar.update(1)
        except BaseException:
            cancel = True
            summary.stopped = "interrupted"
            raise
        finally:
            bar.close()
            if own:
                backend.close(cancel=cancel)
            summary.seconds = time.perf_counter() - t_start
            store.append_run(out, {"time": time.strftime("%Y-%m-%dT%H:%M:%S"),
                                   **summary.to_dict()})
    return summary


def _frame(out: Path, spec: StudySpec, task: Task, cache: OrderedDict) -> Any:
    pid = task.depends
    if pid not in cache:
        cache[pid] = store.load_trajectory(out, pid, spec.format)
        while len(cache) > TRAJECTORY_CACHE:
            cache.popitem(last=False)
    cache.move_to_end(pid)
    return cache[pid][task.inputs["frame"]]


def study_status(out: str | Path) -> dict[str, Any]:
    """Tasks total / done / failed per table, rows per table, and the recorded runs.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     study_status(d)
    Traceback (most recent call last):
    ...
    FileNotFoundError: ...: not a study directory (no study.toml)
    """
    import pyarrow.parquet as pq

    spec = load_study(out)
    packs, meas = expand(spec)
    done = store.done_ids(out)
    failed = {f["task_id"] for f in store.failures(out)}
    tables: dict[str, dict[str, int]] = {}
    for t in packs + meas:
        row = tables.setdefault(table_of(t), {"total": 0, "done": 0, "failed": 0, "rows": 0})
        row["total"] += 1
        if t.id in done.get(table_of(t), set()):
            row["done"] += 1
            f = Path(out) / "tables" / table_of(t) / f"{t.id}.parquet"
            row["rows"] += pq.ParquetFile(f).metadata.num_rows
        elif t.id in failed:
            row["failed"] += 1
    total = sum(r["total"] for r in tables.values())
    n_done = sum(r["done"] for r in tables.values())
    return {"study": spec.name, "dir": str(out), "tasks_total": total, "tasks_done": n_done,
            "tasks_failed": sum(r["failed"] for r in tables.values()),
            "rows": sum(r["rows"] for k, r in tables.items() if k != "packing"),
            "tables": tables, "runs": store.runs(out)}

