"""The systematics table on a real (tiny) store with both protocols and event sweeps."""

from __future__ import annotations

import json
import math

import pytest

from rigidpts.errors import ParameterError
from rigidpts.scaling import data as D
from rigidpts.scaling.choices import Choices, r0_exponent
from rigidpts.scaling.report import analyze, report_json, report_markdown
from rigidpts.scaling.systematics import systematics

STUDY = """\
name = "both"
[packings]
n = [24, 40]
seeds = 4
dphi = [0.01, 0.03, 0.1]
jamming_tol = 1e-4
protocol = ["compress", "decompress"]
[boundaries]
sizes = "events"
centers = 2
[measure.nullity]
"""


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    from rigidpts.study import run_study

    root = tmp_path_factory.mktemp("both")
    (root / "both.toml").write_text(STUDY)
    run_study(root / "both.toml", root / "store", workers=1, progress=False)
    return root / "store"


def test_tables_carry_their_protocol_and_filter_on_it(store):
    _, every = D.load_tables(store)
    _, dec = D.load_tables(store, "decompress")
    assert set(every["packing"]["protocol"]) == {"compress", "decompress"}
    assert set(dec["nullity"]["protocol"]) == {"decompress"}
    assert len(dec["nullity"]) < len(every["nullity"]) and every["nullity"]["events"].all()
    # each state's dphi is measured from its own trajectory's phi_J
    pk = dec["packing"].set_index(["packing_id", "frame"])
    row = dec["nullity"].iloc[0]
    ref = pk.loc[(row["packing_id"], row["frame"])]
    assert row["dphi_realised"] == pytest.approx(ref["phi"] - ref["phi_J"], abs=1e-15)
    with pytest.raises(ParameterError, match="not in this study"):
        D.load_tables(store, "shear")


def test_rows_of_the_table_are_the_analyses_under_their_choices(store):
    rows = {r["choice"]: r for r in systematics(store, n_boot=50)}
    paper, lowest = ("the paper's choices (dphi = 0.001 left out)",
                     "the paper's choices with dphi = 0.001")
    assert list(rows)[0] == "baseline" and paper in rows and lowest in rows
    for label in ("baseline", "protocol decompress", paper, lowest,
                  "R0 the first integer size with dn > 0"):
        r = rows[label]
        ch = {"baseline": Choices(), "protocol decompress": Choices(protocol="decompress"),
              paper: Choices(r0="grid", max_saturated=1.0, protocol="decompress",
                             exclude_dphi=(0.001,)),
              lowest: Choices(r0="grid", max_saturated=1.0, protocol="decompress"),
              "R0 the first integer size with dn > 0": Choices(r0="grid")}[label]
        an = analyze(store, choices=ch, n_boot=50, systematics=False)
        nu = next(q for q in an.quantities if q["name"] == "nu")
        assert r["protocol"] == (ch.protocol or "compress") and r["N"] == 40
        if nu["value"] is None:
            assert r["nu"]["value"] is None
        else:
            assert r["nu"]["value"] == pytest.approx(nu["value"])
    assert rows["protocol decompress"]["changed"] == "protocol = decompress"


def test_grid_r0_rounds_the_exact_one_up(store):
    an = analyze(store, n_boot=20, systematics=False)
    L = an.lengths
    assert (L["R0_grid"] >= L["R0"]).all() and (L["R0_grid"] <= L["R0"] + 1.0).all()
    fit, frac = r0_exponent(an.packing_avg, 40, Choices(r0="grid"), n_boot=20)
    assert len(frac) == 3 and math.isfinite(fit.value) or fit.n_points < 2


def test_report_carries_choices_and_the_table(store):
    an = analyze(store, choices=Choices(max_saturated=0.9), n_boot=30)
    data = json.loads(json.dumps(report_json(an)))
    assert data["choices"]["max_saturated"] == 0.9 and data["choices"]["protocol"] == "compress"
    assert [r["choice"] for r in data["systematics"]][0] == "baseline"
    assert {w["window"] for w in data["mu_windows"]} >= {"all sizes", "R in [2, L/4]"}
    text = report_markdown(an)
    assert "## Systematics" in text and "purely nominal" in text
