"""Progress inside the phi_J search (``on_trial``): called after the quench and every
trial with the bracket, which halves to ``tol``; the search is bit-identical with or
without it."""

from __future__ import annotations

import numpy as np

from rigidpts.cli.main import main
from rigidpts.generate import find_jamming, generate_trajectory


def test_find_jamming_reports_a_halving_bracket_and_is_unchanged():
    calls: list[dict] = []
    tol = 1e-4
    res = find_jamming(16, seed=3, tol=tol, on_trial=calls.append)
    ref = find_jamming(16, seed=3, tol=tol)
    assert (res.phi_J, res.phi_lo, res.phi_hi, res.steps, res.bisections) == (
        ref.phi_J, ref.phi_lo, ref.phi_hi, ref.steps, ref.bisections)
    assert np.array_equal(res.packing.positions, ref.packing.positions)

    assert calls[0]["stage"] == "quench" and calls[0]["jammed"]
    trials = [c for c in calls if c["stage"] == "bisection"]
    assert len(trials) == res.bisections and [c["trials"] for c in trials] == list(
        range(1, res.bisections + 1))
    # steps: cumulative FIRE steps; the final polish comes after the last report
    assert sum(c["trial_steps"] for c in calls) == calls[-1]["steps"]
    assert calls[-1]["steps"] + res.packing.metadata["fire_steps"] == res.steps
    # each trial moves the bracket end its verdict says
    prev_hi = calls[0]["phi_hi"]
    for c in trials:
        if c["jammed"]:
            assert c["phi_hi"] == c["phi"]
        else:
            assert c["phi_lo"] == c["phi"] and c["phi_hi"] == prev_hi
        prev_hi = c["phi_hi"]
    bracketed = [c for c in trials if c["width"] is not None]
    widths = np.array([c["width"] for c in bracketed])
    assert np.allclose(widths[1:], widths[:-1] / 2, rtol=1e-9, atol=0)  # halves each trial
    assert widths[-1] <= tol < widths[-2]
    assert (bracketed[-1]["phi_lo"], bracketed[-1]["phi_hi"]) == (res.phi_lo, res.phi_hi)


def test_trajectory_passes_it_to_both_searches_of_decompress():
    calls: list[dict] = []
    kw = {"jamming_tol": 1e-4, "protocol": "decompress"}
    t = generate_trajectory(16, [0.01, 0.05], seed=2, on_trial=calls.append, **kw)
    ref = generate_trajectory(16, [0.01, 0.05], seed=2, **kw)
    assert t.phi_J == ref.phi_J
    for p, q in zip(t.packings, ref.packings, strict=True):
        assert np.array_equal(p.positions, q.positions)
    stages = [c["stage"] for c in calls]
    assert stages[0] == "quench" and "bisection" in stages and stages[-1] == "rebisection"
    re = [c for c in calls if c["stage"] == "rebisection"]
    assert re[-1]["width"] <= 1e-4
    assert (re[-1]["phi_lo"], re[-1]["phi_hi"]) == (t.jamming.phi_lo, t.jamming.phi_hi)


def test_generate_prints_the_bracket_on_stderr(tmp_path, capsys):
    assert main(["generate", "--n", "16", "--dphi", "0.05", "--seed", "2", "-o",
                 str(tmp_path / "t.npz")]) == 0
    err = capsys.readouterr().err
    assert "quench: minimising the random start of N=16" in err
    assert "bisection phi in [" in err and "FIRE steps" in err
    assert main(["generate", "--n", "16", "--dphi", "0.05", "--seed", "2", "-o",
                 str(tmp_path / "q.npz"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""
