"""Studies over biased measures: ``[measure.correlation] bias = [...]``."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rigidpts.errors import StudyError
from rigidpts.study import run_study
from rigidpts.study.spec import canonical_study, parse_spec
from rigidpts.study.tasks import expand

BASE = {"packings": {"n": [16], "seeds": 2, "dphi": [0.1], "jamming_tol": 1e-4},
        "boundaries": {"sizes": [3.0, 100.0]}}


def spec(corr):
    return parse_spec({**BASE, "measure": {"correlation": {"steps": 200, **corr}}})


def test_flat_tasks_keep_their_ids_and_each_measure_adds_its_own():
    plain = {t.id for t in expand(spec({}))[1]}
    both = expand(spec({"bias": ["flat", "tilt:1.0", "shear:-0.5"]}))[1]
    assert plain <= {t.id for t in both}
    assert len(both) == 3 * len(plain)
    got = sorted({t.inputs["params"].get("bias", "flat") for t in both})
    assert got == ["flat", "shear:-0.5", "tilt:1"]
    assert canonical_study(spec({})) == canonical_study(spec({"bias": "flat"}))
    assert canonical_study(spec({})) != canonical_study(spec({"bias": ["flat", "tilt:1"]}))


@pytest.mark.parametrize("bad", ["wobble:1", ["gauss:-1"], [], 3, ["tilt"]])
def test_bad_measures_are_refused(bad):
    with pytest.raises(StudyError, match="measure.correlation.bias"):
        spec({"bias": bad})


def test_bias_belongs_to_correlation():
    with pytest.raises(StudyError, match="correlation"):
        parse_spec({**BASE, "measure": {"nullity": {"bias": ["tilt:1"]}}})


def test_a_biased_study_runs_and_reports_each_measure(tmp_path):
    path = tmp_path / "b.toml"  # steps: runs long enough to pass the reliability checks,
    # since the report averages reliable regions only
    path.write_text('name = "b"\n[packings]\nn = [16]\nseeds = 2\ndphi = [0.1]\n'
                    'jamming_tol = 1e-4\n[boundaries]\nsizes = [3.0, 4.0, 100.0]\n'
                    '[measure.correlation]\nsteps = 4000\nbias = ["flat", "gauss:50"]\n')
    run_study(path, tmp_path / "s", workers=1, progress=False)
    from rigidpts.scaling.data import load_tables
    from rigidpts.scaling.report import analyze, write_report

    _, tables = load_tables(tmp_path / "s")
    corr = tables["correlation"]
    assert sorted(corr["bias"].unique()) == ["flat", "gauss:50"]
    an = analyze(tmp_path / "s", n_boot=20, systematics=False)
    assert list(an.biased) == [(16, "gauss:50")]
    paths = write_report(an, tmp_path / "r", figures=False)
    flat = pd.read_csv(tmp_path / "r" / "correlation_N16.csv")
    gauss = pd.read_csv(tmp_path / "r" / "correlation_N16_gauss50.csv")
    assert tmp_path / "r" / "correlation_N16_gauss50.csv" in paths
    assert set(gauss["bias"]) == {"gauss:50"} and "bias" not in flat
    # a strong pull toward f0 raises C wherever dn > 0 (whole system included)
    both = flat.merge(gauss, on=["dphi", "size"], suffixes=("_flat", "_gauss"))
    moved = both["C_flat"] < 1
    assert moved.any()
    assert np.all(both.loc[moved, "C_gauss"] > both.loc[moved, "C_flat"])
    # the connected function is C - q0 per packing; at the whole system it is 0
    whole = gauss[gauss["whole"]]
    assert np.allclose(whole["connected"], 0.0)
