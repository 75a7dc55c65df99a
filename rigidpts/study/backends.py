"""Execution back-ends: in-process, a local process pool, Dask distributed.

Every back-end has the same three operations, which is all the runner uses:
``submit(fn, *args) -> future``, ``wait(futures) -> (done, pending)`` (returns when at
least one future is done) and ``close()``; ``slots`` is how many tasks the runner keeps in
flight. Futures have ``result()`` (which raises the task's exception).

- :class:`SerialBackend` runs each task in the calling process when it is submitted
  (``--workers 1``: no start-up cost, easy to profile).
- :class:`ProcessBackend` is a ``concurrent.futures.ProcessPoolExecutor`` with the
  ``spawn`` start method (the same on Linux, macOS and Windows, and safe with threads in the
  parent). Worker processes inherit ``OMP_NUM_THREADS=1`` and friends so that K workers do
  not each start K BLAS threads. Workers end when their parent dies, however it dies (a
  ``SIGKILL`` included): :func:`exit_with_parent` runs in each worker at start-up; with the
  workers gone, multiprocessing's resource tracker sees its pipe close and ends too.
- :class:`DaskBackend` is a ``dask.distributed.Client`` connected to a scheduler address,
  or to a ``LocalCluster`` it starts (``--dask local``). Results travel back to the client,
  which alone writes the store, so workers need rigidpts installed but no shared file
  system.

Examples
--------
>>> b = make_backend(workers=1)
>>> f = b.submit(pow, 2, 10)
>>> done, pending = b.wait([f])
>>> f.result(), len(pending)
(1024, 0)
>>> b.close()
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import re
import sys
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

from rigidpts.errors import ParameterError, StudyError

__all__ = ["SerialBackend", "ProcessBackend", "DaskBackend", "make_backend", "THREAD_ENV",
           "exit_with_parent"]

THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
              "NUMBA_NUM_THREADS")
"""Environment variables set to 1 (unless already set) for pool worker processes."""

PR_SET_PDEATHSIG = 1  # linux/prctl.h
PARENT_POLL = 0.5  # seconds between two checks of the parent by the watch thread


def _watch_parent(parent: int, interval: float) -> None:
    while True:
        if os.getppid() != parent:  # re-parented: the parent is gone
            os._exit(1)
        time.sleep(interval)


def exit_with_parent(parent: int, interval: float = PARENT_POLL) -> None:
    """Make this process end when process ``parent`` (its parent) dies.

    The pool's worker initializer. On Linux, ``prctl(PR_SET_PDEATHSIG, SIGTERM)`` (through
    ``ctypes``) has the kernel send ``SIGTERM`` the moment the parent dies; everywhere, a
    daemon thread checks ``os.getppid()`` every ``interval`` seconds and exits the process
    once it has been re-parented. A parent that died before this ran is caught at once.
    """
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        except (OSError, AttributeError):  # no libc prctl: the watch thread does it
            pass
    if os.getppid() != parent:
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent, interval), daemon=True,
                     name="rigidpts-exit-with-parent").start()


class SerialBackend:
    """Run tasks in this process, at submission."""

    name = "serial"

    def __init__(self) -> None:
        self.slots = 1
        self.workers = 1

    def submit(self, fn: Callable[..., Any], *args: Any) -> cf.Future:
        """Run ``fn(*args)`` now; the future holds its result or exception."""
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args))
        except Exception as exc:  # the runner records it like a worker failure
            fut.set_exception(exc)
        return fut

    def wait(self, futures: Iterable[Any]) -> tuple[set, set]:
        """Every future is already done."""
        return set(futures), set()

    def close(self, cancel: bool = False) -> None:
        """Nothing to release."""

    def describe(self) -> str:
        """One line for logs."""
        return "serial (in-process)"


class ProcessBackend:
    """A local pool of ``workers`` spawned processes."""

    name = "process"

    def __init__(self, workers: int | None = None) -> None:
        import multiprocessing as mp

        self.workers = int(workers or _cpu_count())
        if self.workers < 1:
            raise ParameterError(f"workers must be >= 1, got {workers}")
        self.slots = 2 * self.workers  # one queued behind each running task: no idle gaps
        self._saved = {k: os.environ.get(k) for k in THREAD_ENV}
        for k in THREAD_ENV:  # children read these at start-up; restored on close
            os.environ.setdefault(k, "1")
        self.pool = cf.ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"),
                                           initializer=exit_with_parent,
                                           initargs=(os.getpid(),))

    def submit(self, fn: Callable[..., Any], *args: Any) -> cf.Future:
        """Queue ``fn(*args)`` on the pool."""
        return self.pool.submit(fn, *args)

    def wait(self, futures: Iterable[Any]) -> tuple[set, set]:
        """Block until at least one is done."""
        done, pending = cf.wait(list(futures), return_when=cf.FIRST_COMPLETED)
        return set(done), set(pending)

    def close(self, cancel: bool = False) -> None:
        """Shut the pool down (``cancel``: drop queued tasks) and restore the environment."""
        self.pool.shutdown(wait=True, cancel_futures=cancel)
        for k, v in self._saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v

    def describe(self) -> str:
        """One line for logs."""
        return f"process pool, {self.workers} workers"


_DASK_ADDRESS = re.compile(r"^((tcp|tls|ucx|inproc)://)?[^\s:/]+(:\d{1,5})$")


def check_dask_address(address: str) -> str:
    """``"local"`` or a scheduler address ``[tcp://]host:port``, else ParameterError.

    Examples
    --------
    >>> check_dask_address("tcp://10.0.0.5:8786")
    'tcp://10.0.0.5:8786'
    >>> check_dask_address("foo")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rigidpts.errors.ParameterError: --dask needs 'local' or a scheduler address ..., got 'foo'
    """
    if address == "local" or _DASK_ADDRESS.match(str(address)):
        return address
    raise ParameterError("--dask needs 'local' or a scheduler address like tcp://host:8786,"
                         f" got {address!r}")


class DaskBackend:
    """A Dask distributed client: ``address`` of a running scheduler, or ``"local"``.

    ``"local"`` starts a ``LocalCluster(n_workers=workers, threads_per_worker=1,
    processes=processes)``; the client closes it on :meth:`close`.
    """

    name = "dask"

    def __init__(self, address: str = "local", workers: int | None = None,
                 processes: bool = True) -> None:
        from dask.distributed import Client, LocalCluster

        self.cluster = None
        if address == "local":
            n = int(workers or _cpu_count())
            self.cluster = LocalCluster(n_workers=n, threads_per_worker=1,
                                        processes=processes, dashboard_address=None)
            self.client = Client(self.cluster)
        else:
            check_dask_address(address)
            try:
                self.client = Client(address, timeout=30)
            except (OSError, TimeoutError) as exc:
                raise StudyError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
        self.address = address
        threads = sum(self.client.nthreads().values()) or 1
        self.workers = threads
        # a new worker joining an HPC cluster raises the count at the next submit round
        self.slots = 2 * threads

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        """``client.submit`` (not pure: every task is submitted once)."""
        self.slots = 2 * max(sum(self.client.nthreads().values()), 1)
        return self.client.submit(fn, *args, pure=False)

    def wait(self, futures: Iterable[Any]) -> tuple[set, set]:
        """``distributed.wait(..., return_when="FIRST_COMPLETED")``."""
        from dask.distributed import wait

        res = wait(list(futures), return_when="FIRST_COMPLETED")
        return set(res.done), set(res.not_done)

    def close(self, cancel: bool = False) -> None:
        """Close the client (and the LocalCluster it started)."""
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def describe(self) -> str:
        """One line for logs."""
        where = "LocalCluster" if self.cluster is not None else self.address
        return f"dask ({where}), {self.workers} threads"


def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def make_backend(workers: int | None = None, dask: str | None = None,
                 processes: bool = True) -> Any:
    """The back-end for ``--workers K`` / ``--dask ADDRESS`` (``"local"``: a LocalCluster).

    ``workers=1`` without Dask runs in-process; otherwise a process pool of ``workers``
    (default: the CPUs this process may use).

    Raises
    ------
    ParameterError
        ``workers < 1``.
    """
    if dask is not None:
        return DaskBackend(dask, workers, processes)
    if workers is not None and workers < 1:
        raise ParameterError(f"workers must be >= 1, got {workers}")
    if workers == 1:
        return SerialBackend()
    return ProcessBackend(workers)
