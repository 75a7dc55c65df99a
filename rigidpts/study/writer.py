"""How a store is written: one writer at a time, and every file replaced whole.

- :class:`StoreLock`: ``DIR/.lock``, held by one ``run`` (or ``verify --repair``) at a
  time; a lock left by a dead process on this host is taken over.
- :func:`atomic_write`: a file written to a temporary name in its directory, flushed and
  renamed over the target, so a killed run leaves either the whole file or none.

The tables (:mod:`rigidpts.study.store`) and the manifest (:mod:`rigidpts.study.manifest`)
are both written through these.
"""

from __future__ import annotations

import json
import os
import socket
import tempfile
from pathlib import Path
from typing import Any

from rigidpts.errors import StudyError

__all__ = ["StoreLock", "atomic_write"]


def atomic_write(path: Path, write: Any) -> None:
    """Write ``path`` by calling ``write(f)`` on a temporary file beside it, flushed to disk
    and renamed over ``path`` (``os.replace``): readers see the whole old file or the whole
    new one, never a part, and a failure leaves no temporary file behind."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())  # the rename must not land before the data
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class StoreLock:
    """``DIR/.lock`` held by one ``run`` at a time (two writers would duplicate work).

    A lock left by a process that no longer exists on this host is taken over.
    """

    def __init__(self, root: str | Path) -> None:
        self.path = Path(root) / ".lock"

    def __enter__(self) -> StoreLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        me = {"pid": os.getpid(), "host": socket.gethostname()}
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                try:
                    owner = json.loads(self.path.read_text())
                except (OSError, json.JSONDecodeError):
                    owner = {}
                if owner.get("host") == me["host"] and not _alive(owner.get("pid", -1)):
                    self.path.unlink(missing_ok=True)  # stale: its run was killed
                    continue
                raise StudyError(f"{self.path.parent}: another run holds the store "
                                 f"({owner}); remove {self.path} if it is stale") from None
            with os.fdopen(fd, "w") as f:
                json.dump(me, f)
            return self
        raise StudyError(f"{self.path}: could not take the store lock")

    def __exit__(self, *exc: Any) -> None:
        self.path.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
