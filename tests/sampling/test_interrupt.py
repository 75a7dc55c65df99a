"""``rigidpts sample`` under SIGTERM/SIGINT: progress on stderr, the result so far on
stdout marked partial, exit 128 + signal."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rigidpts.packing import save_packing
from tests.conftest import banked_packing

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def packing_file(tmp_path_factory):

    path = tmp_path_factory.mktemp("interrupt") / "p.npz"
    save_packing(path, banked_packing(100, 0.05, seed=3))
    return path


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_prints_the_partial_result(packing_file, sig, code):
    # an unreachable target (1e-9) with no time bound but the one-hour cap
    cmd = [sys.executable, "-m", "rigidpts.cli.main", "sample", str(packing_file),
           "--size", "8", "--target-se", "1e-9", "--seed", "3", "--json"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            text=True)
    try:
        line = proc.stderr.readline()  # the first progress line: sampling has started
        assert "states" in line and "C =" in line, line
        t0 = time.perf_counter()
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
        stopped_after = time.perf_counter() - t0
    finally:
        proc.kill()
    assert proc.returncode == code, err
    res = json.loads(out)
    assert res["partial"] is True and not res["converged"]
    assert res["samples"] == res["steps"] * res["chains"] > 0
    assert 0 < res["C"]["mean"] < 1 and res["C"]["se"] > 0
    assert "partial" in err
    assert stopped_after < 20  # at the next check, not at the one-hour cap
