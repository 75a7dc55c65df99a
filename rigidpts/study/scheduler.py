"""The scheduler of a study run: which task goes next, what to do with each result.

Packing tasks have no inputs from other tasks; a measurement task needs its packing task's
trajectory, so it becomes *ready* when that task is finished (in this run or an earlier
one). Ready measurement tasks go first (they are short and give results early), then
packing tasks; the scheduler keeps ``backend.slots`` tasks in flight and stops submitting at
``max_tasks`` started tasks or after ``max_seconds`` (the tasks in flight finish).

The client alone writes the store: the packings of a packing task first, then its rows (the
rows file marks the task finished), so a kill between the two only repeats that task. Each
file's entry goes into the store's manifest (:mod:`rigidpts.study.manifest`), rewritten every
few seconds and when the run ends, however it ends. A task that raises is recorded in
``failed/`` with its traceback and the run goes on (the measurements of a failed packing task
wait for a rerun).
"""

from __future__ import annotations

import time
import traceback
from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rigidpts.study import store
from rigidpts.study.manifest import Manifest
from rigidpts.study.spec import StudySpec
from rigidpts.study.tasks import Task, TaskResult

__all__ = ["Limits", "Scheduler", "TRAJECTORY_CACHE", "table_of"]

TRAJECTORY_CACHE = 8  # trajectories kept in memory by the client for measurement tasks


def table_of(task: Task) -> str:
    """The table a task writes: ``"packing"`` or its measurement's name."""
    return task.kind


@dataclass(frozen=True)
class Limits:
    """When to stop submitting: after ``max_tasks`` started tasks or ``max_seconds`` since
    ``t_start`` (``time.perf_counter``); None: no limit."""

    max_tasks: int | None
    max_seconds: float | None
    t_start: float

    def reached(self, started: int) -> str:
        """The limit reached (``"max_tasks=5"``), or ``""``."""
        if self.max_tasks is not None and started >= self.max_tasks:
            return f"max_tasks={self.max_tasks}"
        if self.max_seconds is not None and time.perf_counter() - self.t_start > self.max_seconds:
            return f"max_seconds={self.max_seconds:g}"
        return ""


class Scheduler:
    """Runs the unfinished tasks of ``packs`` and ``meas`` on ``backend`` into ``out``.

    ``summary`` (a :class:`~rigidpts.study.runner.RunSummary`) is updated as results
    arrive; ``progress`` is a tqdm bar (or anything with ``update`` and ``set_postfix``);
    ``execute`` is the function shipped to the workers.
    """

    def __init__(self, out: Path, spec: StudySpec, packs: list[Task], meas: list[Task],
                 backend: Any, summary: Any, limits: Limits, progress: Any,
                 execute: Callable[..., TaskResult]) -> None:
        self.out, self.spec, self.backend = out, spec, backend
        self.summary, self.limits, self.progress = summary, limits, progress
        self.execute = execute
        self.children: dict[str, list[Task]] = {}
        for t in meas:
            self.children.setdefault(t.depends, []).append(t)
        self.done = store.done_ids(out)
        self.manifest = Manifest.open(out)
        self.ready: deque[Task] = deque()
        self.waiting: deque[Task] = deque()
        for p in packs:
            if self.finished(p):
                self._release(p)
            else:
                self.waiting.append(p)
        self.inflight: dict[Any, Task] = {}
        self.started = 0
        self._trajectories: OrderedDict[str, list[Any]] = OrderedDict()

    def finished(self, task: Task) -> bool:
        """The task's rows are in the store."""
        return task.id in self.done.get(table_of(task), set())

    def run(self) -> None:
        """Submit, collect and store until nothing is left to start or a limit is reached."""
        try:
            self._submit()
            while self.inflight:
                finished, _ = self.backend.wait(list(self.inflight))
                for fut in finished:
                    self._collect(fut, self.inflight.pop(fut))
                self._submit()
        finally:
            self.manifest.save()

    def _release(self, packing: Task) -> None:
        """A packing task is finished: its unfinished measurements become ready."""
        self.ready.extend(t for t in self.children.get(packing.id, []) if not self.finished(t))

    def _submit(self) -> None:
        while len(self.inflight) < self.backend.slots and (self.ready or self.waiting):
            reason = self.limits.reached(self.started)
            if reason:
                self.summary.stopped = self.summary.stopped or reason
                return
            task = self.ready.popleft() if self.ready else self.waiting.popleft()
            args = (task,) if task.kind == "packing" else (task, self._frame(task))
            self.inflight[self.backend.submit(self.execute, *args)] = task
            self.started += 1

    def _collect(self, fut: Any, task: Task) -> None:
        try:
            res = fut.result()
        except Exception as exc:
            self._record_failure(task, exc)
        else:
            self._store(task, res)

    def _record_failure(self, task: Task, exc: BaseException) -> None:
        store.write_failure(self.out, task.id, task.kind, task.label,
                            "".join(traceback.format_exception(exc)))
        self.summary.tasks_failed += 1
        if task.kind == "packing":
            self.summary.tasks_blocked += len(self.children.get(task.id, []))
        self.progress.set_postfix(failed=self.summary.tasks_failed)

    def _store(self, task: Task, res: TaskResult) -> None:
        if res.packings is not None:
            store.write_packings(self.out, task.id, res.packings, self.spec.format,
                                 self.manifest)
        store.write_rows(self.out, table_of(task), task.id, res.rows, task.inputs,
                         self.manifest)
        self.manifest.save_if_due()
        store.clear_failure(self.out, task.id)
        self.done.setdefault(table_of(task), set()).add(task.id)
        self.summary.tasks_run += 1
        seconds = self.summary.task_seconds
        seconds[task.kind] = seconds.get(task.kind, 0.0) + res.seconds
        if task.kind == "packing":
            self._release(task)
        self.progress.update(1)

    def _frame(self, task: Task) -> Any:
        """The packing a measurement task runs on (trajectories cached, least recent out)."""
        cache, pid = self._trajectories, task.depends
        if pid not in cache:
            cache[pid] = store.load_trajectory(self.out, pid, self.spec.format)
            while len(cache) > TRAJECTORY_CACHE:
                cache.popitem(last=False)
        cache.move_to_end(pid)
        return cache[pid][task.inputs["frame"]]
