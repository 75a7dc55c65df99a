"""A time-budgeted correlation sweep is replayed exactly from the steps it recorded."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from rigidpts.cli.main import main
from rigidpts.errors import ParameterError
from rigidpts.network import ContactNetwork
from rigidpts.packing import save_packing
from rigidpts.sampling import correlate
from rigidpts.serialize import to_jsonable
from tests.conftest import banked_packing

SIZES = [3.0, 5.0, 7.0]


@pytest.fixture(scope="module")
def packing():

    return banked_packing(100, 0.05, seed=3)


def _same(a, b) -> bool:
    return a == b or (np.isnan(a) and np.isnan(b))


def test_timed_sweep_replays_bit_for_bit(packing):
    """chr on the 100-grain whole system is not reliable in 0.1 s: q0's budget is extended
    (two runs of the sampler) and the replay's one run of the recorded steps is the same."""
    net = ContactNetwork.from_packing(packing)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        timed = correlate(net, SIZES, centers_random=2, seconds=0.1, seed=5, method="chr")
        again = json.loads(json.dumps(to_jsonable(timed.to_dict())))  # as read from --json
        replay = correlate(net, SIZES, centers_random=2, seed=5, method="chr", replay=again)
    assert timed.q0[0]["extended"] and not replay.q0[0]["extended"]
    assert replay.q0[0]["C"] == timed.q0[0]["C"] and replay.q0[0]["C_se"] == timed.q0[0]["C_se"]
    assert len(replay.records) == len(timed.records)
    sampled = 0
    for a, b in zip(timed.records, replay.records, strict=True):
        assert (a.size, a.center, a.steps) == (b.size, b.center, b.steps)
        assert _same(a.C, b.C) and _same(a.C_se, b.C_se) and _same(a.eta2, b.eta2)
        sampled += a.steps > 0
    assert sampled >= 2
    for a, b in zip(timed.summary, replay.summary, strict=True):
        assert _same(a["connected_se_total"], b["connected_se_total"])


def test_replay_refuses_a_budget_or_another_sweep(packing):
    net = ContactNetwork.from_packing(packing)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sweep = correlate(net, [5.0], steps=50, seed=1)
        with pytest.raises(ParameterError, match="give no seconds"):
            correlate(net, [5.0], seed=1, replay=sweep, seconds=1.0)
        with pytest.raises(ParameterError, match="no R = 7 at"):
            correlate(net, [7.0], seed=1, replay=sweep)
        with pytest.raises(ParameterError, match="not a correlation sweep"):
            correlate(net, [5.0], seed=1, replay={"records": [{"size": 5}], "q0": []})


def test_cli_replay(packing, tmp_path, capsys):
    path = tmp_path / "p.npz"
    save_packing(path, packing)
    args = ["correlate", str(path), "--sizes", "5", "7", "--centers-random", "2",
            "--seed", "5", "--json"]
    assert main([*args, "--seconds", "0.1"]) == 0
    first = capsys.readouterr().out
    (tmp_path / "first.json").write_text(first)
    assert main([*args, "--replay", str(tmp_path / "first.json")]) == 0
    a, b = json.loads(first), json.loads(capsys.readouterr().out)
    assert [r["C"] for r in a["records"]] == [r["C"] for r in b["records"]]
    assert a["q0"][0]["C"] == b["q0"][0]["C"]
    assert main([*args, "--replay", str(tmp_path / "first.json"), "--steps", "5"]) == 2
    assert "give no --seconds" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text("[1, 2]")
    assert main([*args, "--replay", str(tmp_path / "bad.json")]) == 2
    assert "not the --json output" in capsys.readouterr().err
