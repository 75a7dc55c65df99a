"""Studies of ellipse packings: ``aspect = [...]`` in ``[packings]``, and the phase report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rigidpts.cli.main import main
from rigidpts.errors import StudyError
from rigidpts.study import run_study
from rigidpts.study.spec import canonical_study, parse_spec
from rigidpts.study.tasks import expand

BASE = {"n": [32], "seeds": 2, "dphi": [0.01, 0.1], "jamming_tol": 1e-4}


def test_disk_studies_keep_their_ids_and_each_aspect_ratio_gets_its_own():
    disks = parse_spec({"packings": BASE, "measure": {"nullity": {}}})
    one = parse_spec({"packings": {**BASE, "aspect": 1.5}, "measure": {"nullity": {}}})
    two = parse_spec({"packings": {**BASE, "aspect": [1.5, 2]}, "measure": {"nullity": {}}})
    ids = [{t.id for t in sum(expand(s), [])} for s in (disks, one, two)]
    assert not ids[0] & ids[1] and ids[1] < ids[2]  # 1.5's tasks are the same in both
    assert "aspect" not in canonical_study(disks)["packings"]
    assert canonical_study(two)["packings"]["aspect"] == [1.5, 2.0]
    assert [t.inputs["ellipse_aspect"] for t in expand(two)[0]] == [1.5, 2.0] * 2
    assert all("ellipse_aspect" not in t.inputs for t in expand(disks)[0])


@pytest.mark.parametrize("bad", [0.5, -1, True, "1.5", [], [1.5, 1.5], float("nan")])
def test_bad_aspect_ratios_are_refused(bad):
    with pytest.raises(StudyError, match="packings.aspect"):
        parse_spec({"packings": {**BASE, "aspect": bad}})


def test_ellipses_are_two_dimensional():
    with pytest.raises(StudyError, match="two-dimensional"):
        parse_spec({"packings": {**BASE, "dim": 3, "aspect": 1.5}})


def test_an_ellipse_study_runs_and_reports_its_phase_diagram(tmp_path, capsys):
    path = tmp_path / "e.toml"
    path.write_text('name = "e"\n[packings]\nn = [32]\nseeds = 2\naspect = [1.0, 1.5]\n'
                    'dphi = [0.01, 0.1]\njamming_tol = 1e-4\n[boundaries]\ncenters = 2\n'
                    '[measure.nullity]\n')
    run_study(path, tmp_path / "s", workers=1, progress=False)
    from rigidpts.scaling.ellipses import claim_check, phase_states, phase_table

    states = phase_states(tmp_path / "s")
    assert len(states) == 2 * 2 * 2 and set(states["aspect"]) == {1.0, 1.5}
    # the whole system: nominal n - 3m - 3 per state, true nullity from the stress rows on
    assert (states["dn_whole"] >= 0).all() and (states["dn_nom_whole"] < 0).all()
    ell = states[states["aspect"] == 1.5]
    assert (ell["z"] < 6.2).all() and (ell["residual"] < 1e-10).all()
    check = claim_check(states)
    assert check["circle_states"] == 4 and check["states"] == 4
    positive = [e for e in check["exceptions"] if e["dn_whole"] > 0]
    assert check["below_6_dn_zero"] + len(positive) == check["states_below_6"]
    assert all(e["z"] < 6 for e in check["exceptions"])
    table = phase_table(states)
    assert table["packings"].tolist() == [2] * 4
    assert main(["study", "report", str(tmp_path / "s"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["kind"] == "ellipse phase diagram" and out["states"] == 4
    assert main(["study", "report", str(tmp_path / "s"), "--figures",
                 str(tmp_path / "fig")]) == 0
    assert "# Ellipse phase diagram" in capsys.readouterr().out
    assert (tmp_path / "fig" / "phase_diagram.png").stat().st_size > 1000
    assert np.isfinite(table["z"]).all()
