"""One result interface: every result has a short one-line repr, ``column(name)`` and
``to_frame()`` that are its records, and a sweep over several centres is a sweep (one type)
whose per-centre rows are the one-centre sweeps; ``sweep_nullity`` and ``correlate`` take
the same centre arguments and pick the same random centres from the same seed."""

from __future__ import annotations

import json
import warnings
from dataclasses import asdict

import numpy as np
import pytest

from rigidpts.analysis import sweep_terms
from rigidpts.errors import ParameterError
from rigidpts.network import ContactNetwork
from rigidpts.nullity import RECORD_KEYS, NullitySweep, NullitySweeps, sweep_nullity
from rigidpts.sampling import Sampler, correlate
from rigidpts.system import build_system

from .conftest import dense_random_packing

SIZES = [2.0, 3.0, 4.0, 5.0]


@pytest.fixture(scope="module")
def net() -> ContactNetwork:
    return ContactNetwork.from_packing(dense_random_packing(80, 7.5, seed=11))


@pytest.fixture(scope="module")
def jammed() -> ContactNetwork:
    from rigidpts.generate.jamming import generate_trajectory

    traj = generate_trajectory(40, [0.1], 1, 1 / 3, jamming_tol=1e-5)
    return ContactNetwork.from_packing(traj.packings[0])


@pytest.fixture(scope="module")
def sampled(jammed):
    """A sampler after a short run on the whole system, and its result."""
    box = jammed.packing.box
    sampler = Sampler.from_system(build_system(jammed, box.max(), box / 2), method="chr",
                                  seed=3, keep_forces=True)
    return sampler, sampler.run(steps=300)


@pytest.fixture(scope="module")
def correlation(jammed):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return correlate(jammed, [3.0, 4.5], centers_random=2, seed=7, steps=50,
                         method="chr")


def _short(obj, name: str) -> None:
    text = repr(obj)
    assert text.startswith(f"{name}(") and text.endswith(")"), text
    assert "\n" not in text and len(text) <= 150, (len(text), text)


def test_every_result_has_a_short_one_line_repr(net, jammed, sampled, correlation):
    sampler, result = sampled
    one = sweep_nullity(net, SIZES, (3.0, 3.0))
    many = sweep_nullity(net, "events", centers_random=12, seed=2)  # 12 centres, ~800 rows
    _short(one, "NullitySweep")
    _short(many, "NullitySweep")
    _short(sweep_terms(net, SIZES, (3.0, 3.0)), "TermsSweep")
    _short(result, "SampleResult")
    _short(correlation, "CorrelationSweep")
    _short(sampler, "Sampler")
    _short(sampler.records, "ChainRecords")
    _short(sampler.poly.rank, "RankResult")
    unprepared = Sampler.from_system(build_system(jammed, 4.0, jammed.packing.box / 2))
    _short(unprepared, "Sampler")
    assert unprepared._poly is None  # the repr prepares nothing
    # the reprs say what the objects are
    assert f"R0={one.R0:.6g}" in repr(one) and f"centers={len(many)}" in repr(many)
    assert f"dn={result.nullity}" in repr(result) and f"steps={sampler.steps}" in repr(sampler)


def test_nullity_sweep_frame_and_columns_are_its_records(net):
    many = sweep_nullity(net, SIZES, centers=[(3.0, 3.0), (1.0, 6.5)])
    frame = many.to_frame()
    assert frame.shape == (len(many.records), len(RECORD_KEYS) + 1 + 2 + 1)
    assert list(frame.columns) == [*RECORD_KEYS, "whole", "center_x", "center_y", "method"]
    for name in (*RECORD_KEYS, "whole"):
        want = [getattr(r, name) for r in many.records]
        assert many.column(name).tolist() == want
        assert frame[name].tolist() == want
    centres = [many.centers[k] for k in many.center_index]
    assert many.column("center").tolist() == [list(c) for c in centres]
    assert frame["center_y"].tolist() == [c[1] for c in centres]
    assert many.nullities.tolist() == many.column("nullity").tolist()
    with pytest.raises(ParameterError, match="no column"):
        many.column("R0")


def test_several_centres_are_one_sweep_whose_rows_are_the_one_centre_sweeps(net):
    many = sweep_nullity(net, SIZES, centers_random=3, seed=5)
    assert type(many) is type(sweep_nullity(net, SIZES)) is NullitySweep
    assert NullitySweeps is NullitySweep  # the old name still imports
    assert len(many) == 3 and len(many.records) == 3 * len(SIZES)
    assert many.sizes.tolist() == SIZES  # the grid, shared by the centres
    frame = many.to_frame().drop(columns="seconds")
    for k, centre in enumerate(many.centers):
        one = sweep_nullity(net, SIZES, centre)
        rows = frame[many.column("center_index") == k].reset_index(drop=True)
        assert rows.equals(one.to_frame().drop(columns="seconds"))
        assert (many[k].R0, many[k].R0_nominal, many[k].saturated) == \
            (one.R0, one.R0_nominal, one.saturated)
        assert many.R0_per_center[k] == one.R0
    assert many.R0 == pytest.approx(np.mean(many.R0_per_center))
    assert many.R0_se == pytest.approx(np.std(many.R0_per_center, ddof=1) / np.sqrt(3))
    # one centre is the same sweep, with no spread
    single = sweep_nullity(net, SIZES, (3.0, 3.0))
    assert len(single) == 1 and list(single) == [single] and np.isnan(single.R0_se)
    assert single.R0_per_center.tolist() == [single.R0]
    # an events sweep has different sizes per centre: sizes is all of them, sorted
    events = sweep_nullity(net, "events", centers_random=2, seed=5)
    assert events.sizes.tolist() == sorted(set(events.column("size").tolist()))
    assert NullitySweep.combine(list(events)).to_dict() == events.to_dict()


def test_to_dict_is_the_cli_sweep_and_json(net):
    from rigidpts.cli.nullity import _sweep_json

    one = sweep_nullity(net, SIZES, (3.0, 3.0))
    d = one.to_dict()
    assert {k: d[k] for k in _sweep_json(one)} == _sweep_json(one)
    assert all(list(r) == list(RECORD_KEYS) for r in d["records"])
    many = sweep_nullity(net, SIZES, centers_random=2, seed=1)
    d = json.loads(json.dumps(many.to_dict()))
    assert d["per_center"] == [json.loads(json.dumps(s.to_dict())) for s in many]
    assert d["R0"] == many.R0 and d["n_saturated"] == many.n_saturated


def test_terms_sweep_frame_columns_and_dict_are_its_records(net):
    from rigidpts.analysis.sweep import TERM_COLUMNS

    sw = sweep_terms(net, SIZES, (3.0, 3.0))
    frame = sw.to_frame()
    assert frame.shape == (len(sw.records), len(TERM_COLUMNS) + 2)
    for key in TERM_COLUMNS:
        assert frame[key].tolist() == sw.column(key).tolist() == [r[key] for r in sw.records]
    d = json.loads(json.dumps(sw.to_dict()))
    assert d["records"] == [{k: r[k] for k in TERM_COLUMNS} for r in sw.records]
    with pytest.raises(ParameterError):
        sw.column("R0")


def test_sample_result_frame_is_one_row_per_estimate(sampled):
    _, res = sampled
    frame = res.to_frame()
    assert frame["observable"].tolist() == list(res.estimates) == \
        ["C", "eta", "eta2", "mean_force"]
    for name in ("mean", "se", "ess", "tau", "rhat", "sd", "reliable"):
        want = [getattr(e, name) for e in res.estimates.values()]
        assert frame[name].tolist() == res.column(name).tolist() == want
    assert res.column("mean")[0] == res.C.mean == res.to_dict()["C"]["mean"]
    with pytest.raises(ParameterError):
        res.column("C")


def test_correlation_sweep_frame_and_columns_are_its_records(correlation):
    frame = correlation.to_frame()
    assert len(frame) == len(correlation.records) > 0
    for name, value in asdict(correlation.records[0]).items():
        if name == "center":
            continue
        want = [getattr(r, name) for r in correlation.records]
        got = correlation.column(name).tolist()
        assert got == want or np.allclose(got, want, equal_nan=True), name
        assert frame[name].tolist() == got or np.allclose(frame[name], got, equal_nan=True)
        assert isinstance(value, type(want[0]))
    assert frame["center_x"].tolist() == [r.center[0] for r in correlation.records]
    assert correlation.column("center").shape == (len(correlation.records), 2)


def test_random_centres_are_the_same_in_sweep_nullity_and_correlate(jammed, correlation):
    sweep = sweep_nullity(jammed, [3.0, 4.5], centers_random=2, seed=7)
    sampled = {tuple(r.center) for r in correlation.records}
    assert sampled == set(sweep.centers)
    # the older count form of centers= is the same draw
    assert sweep_nullity(jammed, [3.0], centers=2, seed=7).centers == sweep.centers


def test_centre_arguments_have_the_same_names_and_errors(jammed, monkeypatch):
    box = jammed.packing.box
    centre = tuple(box / 3)
    by_name = sweep_nullity(jammed, [3.0, 4.5], center=centre)
    by_list = sweep_nullity(jammed, [3.0, 4.5], centers=[centre])
    assert by_name.to_frame().drop(columns="seconds").equals(
        by_list.to_frame().drop(columns="seconds"))

    def boom(*args, **kw):
        raise AssertionError("sampled before the centre arguments were checked")

    monkeypatch.setattr(Sampler, "run", boom)
    for kw in ({"center": centre, "centers_random": 2}, {"centers": [centre], "center": centre},
               {"centers": [centre], "centers_random": 2}, {"centers_random": 0},
               {"centers_random": 1.5}, {"centers": [(1.0, 2.0, 3.0)]}):
        with pytest.raises(ParameterError):
            sweep_nullity(jammed, [3.0], **kw)
        with pytest.raises(ParameterError):
            correlate(jammed, [3.0], steps=10, **kw)
