"""examples/quick.toml, reduced to seconds, end to end: run, report, figures."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from rigidpts.cli.main import main
from rigidpts.study.runner import _dump_toml

QUICK = Path(__file__).parents[2] / "examples" / "quick.toml"


def reduced_quick() -> dict:
    """quick.toml with every measurement kept, on two small N, two seeds, three dphi."""
    data = tomllib.loads(QUICK.read_text())
    data["packings"] |= {"n": [16, 24], "seeds": 2, "dphi": [0.005, 0.02, 0.1],
                         "jamming_tol": 1e-4}
    data["measure"]["terms"]["n"] = [16]
    data["measure"]["correlation"] |= {"n": [24], "seconds": 0.2}
    return data


def test_reduced_quick_end_to_end(tmp_path, capsys):
    study = tmp_path / "quick.toml"
    study.write_text(_dump_toml(reduced_quick()))
    out = tmp_path / "store"
    assert main(["study", "run", str(study), "--out", str(out), "--workers", "1",
                 "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["study", "report", str(out), "--json", "--figures", str(tmp_path / "fig"),
                 "--boot", "20"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["tasks_done"] == rep["tasks_total"] > 0
    q = {x["name"]: x for x in rep["quantities"]}
    assert q["nu"]["paper"] == 0.461 and q["mu"]["paper"] == 0.25
    assert q["alpha"]["paper"] == 0.86 and "no correlation rows" not in q["alpha"].get(
        "reason", "")
    assert q["dz_exponent"]["value"] is not None
    for name in ("correlation", "counting_model", "eta_collapse", "r0_vs_pressure"):
        assert (tmp_path / "fig" / f"{name}.png").exists(), name


@pytest.mark.slow
def test_full_quick_example(tmp_path, capsys):
    """The preset itself (~30-60 s on 2 cores): every quantity of the contract estimated."""
    out = tmp_path / "quick"
    assert main(["study", "run", str(QUICK), "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["study", "report", str(out), "--json", "--boot", "100"]) == 0
    q = {x["name"]: x for x in json.loads(capsys.readouterr().out)["quantities"]}
    for name in ("nu", "nu_nominal", "dz_exponent", "mu", "nu_fss"):
        assert q[name]["value"] is not None and q[name]["ci_low"] <= q[name]["ci_high"], name
