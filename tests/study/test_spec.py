"""Study files: parsing, defaults, validation errors, the example presets."""

from __future__ import annotations

from pathlib import Path

import pytest

from rigidpts.study.spec import load_spec, parse_spec
from rigidpts.study.tasks import expand

EXAMPLES = Path(__file__).parents[2] / "examples"


def base(**packings):
    return {"packings": {"n": [30], "seeds": 2, "dphi": [0.01], **packings}}


def test_quick_example_parses_and_is_small():
    spec = load_spec(EXAMPLES / "quick.toml")
    assert spec.name == "quick" and max(spec.n) <= 256
    assert [m.name for m in spec.measurements] == ["nullity", "terms", "correlation"]
    packs, meas = expand(spec)
    assert len(packs) == len(spec.n) * len(spec.seeds)
    assert spec.measurement("correlation").n == (64,)
    assert spec.measurement("correlation").params["target_se"] == 0.001


def test_paper_example_is_the_paper_ensemble():
    spec = load_spec(EXAMPLES / "paper.toml")
    assert spec.n == (30, 60, 120, 300, 900) and len(spec.seeds) == 40
    assert spec.dphi[0] == 0.001 and spec.dphi[-1] == 0.1 and len(spec.dphi) == 18
    assert spec.large_fraction == pytest.approx(1 / 3) and spec.size_ratio == 1.4


def test_defaults_and_seed_forms():
    spec = parse_spec(base())
    assert spec.sizes == "all" and spec.centers == 1 and spec.measurements == ()
    assert spec.name == "study" and spec.large_fraction == pytest.approx(1 / 3)
    assert parse_spec(base(seeds=[5, 9])).seeds == (5, 9)
    assert parse_spec(base(seeds=3, seed_start=10)).seeds == (10, 11, 12)
    assert parse_spec(base(dphi=[0.1, 0.01, 0.1])).dphi == (0.01, 0.1)


def test_measurement_overrides():
    data = base(n=[30, 60], dphi=[0.01, 0.1])
    data["boundaries"] = {"sizes": [4, 2], "centers": 3}
    data["measure"] = {"nullity": {"method": "exact", "n": [60], "centers": 1},
                       "correlation": {"sizes": [5], "steps": 100}}
    spec = parse_spec(data)
    null, corr = spec.measurements
    assert null.params == {"method": "exact", "tol": None} and null.n == (60,) and null.centers == 1
    assert null.sizes == (2.0, 4.0) and corr.sizes == (5.0,) and corr.centers == 3
    assert corr.params["steps"] == 100 and corr.params["seconds"] == 5.0


@pytest.mark.parametrize("data, key", [
    ({"packings": {"n": [30], "seeds": 2}}, "packings.dphi"),
    (base(dphi=[0.0]), "packings.dphi"),
    (base(n=[1]), "packings.n"),
    (base(n=[30, 30]), "packings.n"),
    (base(seeds=0), "packings.seeds"),
    (base(large_fraction="3/2"), "packings.large_fraction"),
    (base(colour="red"), "packings"),
    (base(format="xyz"), "packings.format"),
    ({**base(), "boundaries": {"sizes": "some"}}, "boundaries.sizes"),
    ({**base(), "measure": {"magic": {}}}, "magic"),
    ({**base(), "measure": {"nullity": {"method": "svd"}}}, "measure.nullity.method"),
    ({**base(), "measure": {"nullity": {"n": [60]}}}, "measure.nullity.n"),
    ({**base(), "measure": {"nullity": {"tol": 1e-3}}}, "measure.nullity.tol"),
    ({**base(), "measure": {"nullity": {"method": "numeric", "tol": 2}}},
     "measure.nullity.tol"),
    ({**base(), "measure": {"terms": {"check": 1}}}, "measure.terms.check"),
    ({**base(), "measure": {"correlation": {"seconds": -1}}}, "measure.correlation.seconds"),
    ({**base(), "extra": 1}, "top level"),
    (base(protocol="shear"), "packings.protocol"),
    (base(protocol=[]), "packings.protocol"),
    (base(protocol=["compress", "compress"]), "packings.protocol"),
    ({**base(), "boundaries": {"sizes": "events"}, "measure": {"terms": {}}},
     "measure.terms.sizes"),
    ({**base(), "measure": {"correlation": {"sizes": "events", "seconds": 1}}},
     "measure.correlation.sizes"),
    ({**base(), "boundaries": {"sizes": "events", "step": 0.5}}, "boundaries.step"),
])
def test_bad_values_name_their_key(data, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        parse_spec(data)


def test_load_spec_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_spec(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = ")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_spec(bad)
    ok = tmp_path / "mystudy.toml"
    ok.write_text('[packings]\nn = [30]\nseeds = 1\ndphi = [0.01]\n')
    assert load_spec(ok).name == "mystudy"


def test_boundaries_step_sets_the_grid_of_every_measurement():
    from rigidpts.study.tasks import expand, resolve_sizes

    spec = parse_spec({**base(), "boundaries": {"step": 0.5},
                       "measure": {"nullity": {}, "terms": {"sizes": [3, 4]}}})
    assert spec.sizes == {"step": 0.5}
    assert spec.measurement("nullity").sizes == {"step": 0.5}
    assert spec.measurement("terms").sizes == (3.0, 4.0)
    _, tasks = expand(spec)
    null = next(t for t in tasks if t.kind == "nullity")
    assert null.inputs["sizes"] == {"step": 0.5}
    assert resolve_sizes(null.inputs["sizes"], [3.2, 3.2]) == [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.2]
    # the default grid keeps the task ids of studies written before step existed
    plain = parse_spec({**base(), "measure": {"nullity": {}}})
    assert plain.sizes == "all" and plain.measurement("nullity").sizes == "all"
    with pytest.raises(ValueError, match=r"boundaries\.step"):
        parse_spec({**base(), "boundaries": {"step": 0.5, "sizes": [2, 3]}})
    with pytest.raises(ValueError, match=r"boundaries\.step"):
        parse_spec({**base(), "boundaries": {"step": -1}})


def test_both_protocols_share_the_compress_tasks():
    one = parse_spec({**base(), "measure": {"nullity": {}}})
    both = parse_spec({**base(protocol=["compress", "decompress"]),
                       "measure": {"nullity": {}}})
    assert one.protocols == ("compress",) and both.protocol == "compress"
    p1, m1 = expand(one)
    p2, m2 = expand(both)
    assert len(p2) == 2 * len(p1) and len(m2) == 2 * len(m1)
    assert {t.id for t in p1} < {t.id for t in p2} and {t.id for t in m1} < {t.id for t in m2}
    assert {t.inputs["protocol"] for t in p2} == {"compress", "decompress"}
    from rigidpts.study.spec import canonical_study

    # one protocol is still written as a string: older stores compare equal
    assert canonical_study(one)["packings"]["protocol"] == "compress"
    assert canonical_study(both)["packings"]["protocol"] == ["compress", "decompress"]


def test_events_sizes_for_nullity_with_other_measurements_on_their_own_sizes():
    from rigidpts.study.tasks import resolve_sizes

    spec = parse_spec({**base(), "boundaries": {"sizes": "events"},
                       "measure": {"nullity": {}, "terms": {"sizes": [3, 4]}}})
    assert spec.measurement("nullity").sizes == "events"
    _, tasks = expand(spec)
    null = next(t for t in tasks if t.kind == "nullity")
    assert resolve_sizes(null.inputs["sizes"], [5.0, 5.0]) == "events"


def test_friction_example_parses():
    spec = load_spec(EXAMPLES / "friction.toml")
    assert spec.frictional and spec.friction == (0.1, 1.0) and spec.dphi == ()
    assert [m.name for m in spec.measurements] == ["nullity", "correlation"]
    packs, meas = expand(spec)
    assert len(packs) == len(spec.n) * len(spec.seeds) * len(spec.friction)
    assert len(meas) == len(packs) * len(spec.pressure) * (2 + 1)
