"""Ensemble studies: a TOML study file, tasks with stable ids, a Parquet store, back-ends.

A study (:mod:`rigidpts.study.spec`) declares system sizes, packings per size, the dphi
list, boundary sizes and centres, and the measurements to take. :func:`run_study` splits it
into tasks (:mod:`rigidpts.study.tasks`: one trajectory, one sweep at one centre), skips
those already in the store (:mod:`rigidpts.study.store`), and the scheduler
(:mod:`rigidpts.study.scheduler`) runs the rest on a back-end
(:mod:`rigidpts.study.backends`: in-process, a process pool, or Dask). The store's manifest
(:mod:`rigidpts.study.manifest`) lists every file with its checksum; :func:`verify_store`
finds damaged files and sets them aside so that a run computes their tasks again. A store holds one
study (:func:`canonical_study`); another is refused unless ``extend=True``. The analysis of a
store is :mod:`rigidpts.scaling`. See ``docs/studies.md``.
"""

from rigidpts.study.manifest import VerifyResult, verify_store
from rigidpts.study.runner import RunSummary, load_study, run_study, study_status
from rigidpts.study.spec import (
    MeasureSpec,
    StudySpec,
    canonical_study,
    load_spec,
    parse_spec,
    study_differences,
)
from rigidpts.study.store import read_frame, read_table
from rigidpts.study.tasks import Task, TaskResult, execute, expand, task_id

__all__ = [
    "MeasureSpec",
    "RunSummary",
    "StudySpec",
    "Task",
    "TaskResult",
    "VerifyResult",
    "canonical_study",
    "execute",
    "expand",
    "load_spec",
    "load_study",
    "parse_spec",
    "read_frame",
    "read_table",
    "run_study",
    "study_differences",
    "study_status",
    "task_id",
    "verify_store",
]
