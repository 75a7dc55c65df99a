"""Absurd budgets are refused before any work; a tiny target never overflows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rigidpts.cli.main import main
from rigidpts.errors import ParameterError, StudyError
from rigidpts.sampling import Sampler, check_budget
from rigidpts.sampling.budget import (
    MAX_CHAINS,
    MAX_SECONDS,
    MAX_STEPS,
    TARGET_SE_FLOOR,
    Budget,
    check_options,
)
from rigidpts.study.measurements import measurement_params
from tests.conftest import banked_packing


@pytest.mark.parametrize("kw", [{"seconds": 1e12}, {"seconds": MAX_SECONDS * 1.01},
                                {"steps": MAX_STEPS + 1}, {"target_se": 1e-300},
                                {"target_se": 1e-200}, {"target_se": TARGET_SE_FLOOR / 2}])
def test_budget_beyond_its_limit_is_refused(kw):
    with pytest.raises(ParameterError, match="must be at"):
        check_budget(**kw)


def test_limits_themselves_are_accepted():
    b = check_budget(seconds=MAX_SECONDS, steps=MAX_STEPS, target_se=TARGET_SE_FLOOR)
    assert (b.seconds, b.steps, b.target_se) == (MAX_SECONDS, MAX_STEPS, TARGET_SE_FLOOR)
    # the floor is far below any error a run reaches: 1e6 eps
    assert TARGET_SE_FLOOR == pytest.approx(1e6 * np.finfo(float).eps)


def test_chains_beyond_the_cap_are_refused(tmp_path, capsys):
    with pytest.raises(ParameterError, match="at most 256"):
        check_options("auto", MAX_CHAINS + 1, 0.05, "dikin", 0.1, "sokal", "C")
    with pytest.raises(ParameterError, match="at most 256"):
        Sampler.from_arrays(np.ones((1, 3)), [1.0], chains=100000)
    # the command line refuses before it reads the file (which does not exist)
    assert main(["sample", str(tmp_path / "none.npz"), "--size", "4", "--chains", "100000",
                 "--seconds", "1"]) == 2
    assert "--chains must be at most 256" in capsys.readouterr().err
    assert main(["sample", str(tmp_path / "none.npz"), "--size", "4",
                 "--target-se", "1e-300", "--seconds", "2"]) == 2
    assert "--target-se must be at least" in capsys.readouterr().err


@pytest.mark.parametrize("given", [{"seconds": 1e12}, {"target_se": 1e-300},
                                   {"chains": 100000}])
def test_study_correlation_budget_is_validated(given):
    with pytest.raises(StudyError):
        measurement_params("correlation", given)


def test_tiny_target_does_not_overflow():
    """The chunk rule squared se / target: 1e-300 overflowed (OverflowError) before any
    floor; the rule caps the ratio, so even a budget built past the validator runs."""
    s = Sampler.from_arrays(np.ones((1, 4)), [1.0], method="chr", seed=1)
    s.run(steps=200)  # set up the chains
    res = s._sample(Budget(seconds=s.seconds + 0.3, target_se=1e-300))
    assert not res.converged and res.C.se > 0


def test_sample_output_says_what_converged_and_reliable_mean(tmp_path, capsys):
    """A steps run can be reliable and not converged: the output explains both words."""
    from rigidpts.packing import save_packing

    path = tmp_path / "p.npz"
    save_packing(path, banked_packing(100, 0.05, seed=3))
    assert main(["sample", str(path), "--size", "6", "--steps", "3000", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    status = next(line for line in out.splitlines() if "reliable = " in line)
    assert "converged = False" in status  # no --target-se: a budget run never "converges"
    explained = out[out.index(status) + len(status):]
    assert "reliable = the error bar of C can be trusted" in explained
    assert "converged = the run stopped because it reached --target-se" in explained
    doc = (Path(__file__).resolve().parents[2] / "docs" / "sampling.md").read_text()
    assert "**`reliable` and `converged` are two different things.**" in doc
