"""Back-ends: pool workers end with their parent, and bad worker counts are refused."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rigidpts.errors import ParameterError
from rigidpts.study.backends import make_backend
from rigidpts.study.store import done_ids

BIGGER = """\
name = "bigger"
[packings]
n = [24, 32]
seeds = 6
dphi = [0.02, 0.1]
jamming_tol = 1e-4
[boundaries]
centers = 2
[measure.nullity]
[measure.terms]
"""


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (psutil when installed, else ``/proc``)."""
    try:
        import psutil
    except ImportError:
        parent_of = {}
        for entry in os.listdir("/proc"):
            if entry.isdigit():
                try:
                    stat = Path(f"/proc/{entry}/stat").read_text()
                except OSError:
                    continue
                parent_of[int(entry)] = int(stat.rsplit(")", 1)[1].split()[1])
        out, frontier = [], [pid]
        while frontier:
            p = frontier.pop()
            kids = [c for c, pp in parent_of.items() if pp == p]
            out += kids
            frontier += kids
        return out
    try:
        return [c.pid for c in psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def _alive(pid: int) -> bool:
    """Running (a zombie waiting to be reaped has ended)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_end_when_the_run_is_killed(tmp_path):
    study = tmp_path / "bigger.toml"
    study.write_text(BIGGER)
    out = tmp_path / "store"
    cmd = [sys.executable, "-m", "rigidpts.cli.main", "study", "run", str(study), "--out",
           str(out), "--workers", "2", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kids: list[int] = []
    try:
        deadline = time.monotonic() + 90
        while proc.poll() is None and time.monotonic() < deadline:
            kids = _descendants(proc.pid)
            if len(kids) >= 3 and sum(len(v) for v in done_ids(out).values()) >= 1:
                break  # two workers and the resource tracker, and results coming back
            time.sleep(0.05)
        kids = _descendants(proc.pid)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    if not kids:
        pytest.skip("the run ended before it could be killed")
    assert len(kids) >= 2, kids
    end = time.monotonic() + 10
    while any(_alive(k) for k in kids) and time.monotonic() < end:
        time.sleep(0.1)
    left = [k for k in kids if _alive(k)]
    for k in left:  # do not leave them behind even when the test fails
        os.kill(k, signal.SIGKILL)
    assert left == [], f"still running 10 s after the parent was killed: {left}"


def test_bad_worker_counts_are_parameter_errors():
    for bad in (0, -2):
        with pytest.raises(ParameterError, match="workers"):
            make_backend(workers=bad)
