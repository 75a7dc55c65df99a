"""Frictional studies: ``[packings] friction = [...]`` with target pressures, LAMMPS packing
tasks, the added columns (and stores written before them), and the frictional report.

The LAMMPS runs skip, with the reason, where the ``lammps`` extra is not installed."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from rigidpts.errors import MissingDependencyError, StudyError
from rigidpts.generate import lammps as lammps_module
from rigidpts.network import ContactNetwork
from rigidpts.scaling.friction import friction_fits, friction_json, friction_states
from rigidpts.study import read_frame, run_study, verify_store
from rigidpts.study.columns import ADDED_COLUMNS, earlier_names, schema
from rigidpts.study.manifest import Manifest, read_manifest
from rigidpts.study.spec import canonical_study, parse_spec, study_differences
from rigidpts.study.store import load_trajectory, read_table
from rigidpts.study.tasks import expand
from rigidpts.system import build_system
from tests._lammps import needs_lammps

FRICTIONAL = """\
name = "fr"
[packings]
n = [32]
seeds = 2
friction = [0.5]
pressure = [0.01, 0.001]
[boundaries]
sizes = "all"
[measure.nullity]
[measure.correlation]
sizes = [3, 100]
seconds = 0.3
pressure = [0.01]
bias = ["flat", "gauss:0.5"]
"""


def _spec(packings: dict, measure: dict | None = None):
    return parse_spec({"packings": packings, "measure": measure or {}})


FR = {"n": [32], "seeds": 2, "friction": [0.1, 1.0], "pressure": [0.01, 0.001]}


def test_spec_of_a_frictional_study():
    spec = _spec(FR, {"nullity": {"pressure": 0.001, "friction": [1.0]}})
    assert spec.frictional and spec.friction == (0.1, 1.0)
    assert spec.states == spec.pressure == (0.001, 0.01) and spec.dphi == ()
    assert spec.shape == "frictional-disk" and spec.protocols == ("lammps",)
    (m,) = spec.measurements
    assert m.states == (0.001,) and m.friction == (1.0,)
    canon = canonical_study(spec)
    assert canon["packings"]["friction"] == [0.1, 1.0] and "dphi" not in canon["packings"]
    # a frictionless study keeps its canonical form (no friction keys): same study as before
    plain = canonical_study(_spec({"n": [32], "seeds": 2, "dphi": [0.1]}))
    assert "friction" not in plain["packings"] and "pressure" not in plain["packings"]
    # a measure added to a frictional study makes it another study (--extend to grow it)
    biased = _spec(FR, {"nullity": {"pressure": 0.001, "friction": [1.0]},
                        "correlation": {"bias": ["flat", "tilt:1"]}})
    flat = _spec(FR, {"nullity": {"pressure": 0.001, "friction": [1.0]}, "correlation": {}})
    assert study_differences(flat, biased) == ["measure.correlation.bias: added"]


@pytest.mark.parametrize("packings, measure, key", [
    ({"n": [32], "seeds": 1, "dphi": [0.1], "pressure": [0.01]}, {}, "packings.pressure"),
    ({"n": [32], "seeds": 1, "friction": [0.5]}, {}, "packings.pressure"),
    ({**FR, "dphi": [0.1]}, {}, "packings.dphi"),
    ({**FR, "protocol": "decompress"}, {}, "packings.protocol"),
    ({**FR, "dim": 3}, {}, "packings.dim"),
    ({**FR, "grain_aspect": 1.5}, {}, "packings.grain_aspect"),
    ({**FR, "friction": [-0.1]}, {}, "packings.friction"),
    ({**FR, "friction": [0.5, 0.5]}, {}, "packings.friction"),
    ({**FR, "pressure": [0.0]}, {}, "packings.pressure"),
    (FR, {"nullity": {"dphi": [0.1]}}, "measure.nullity.dphi"),
    (FR, {"nullity": {"pressure": [0.5]}}, "measure.nullity.pressure"),
    (FR, {"nullity": {"friction": [2.0]}}, "measure.nullity.friction"),
    (FR, {"correlation": {"bias": "energy:1"}}, "measure.correlation.bias"),
    ({"n": [32], "seeds": 1, "dphi": [0.1]}, {"nullity": {"pressure": [0.01]}},
     "measure.nullity.pressure"),
])
def test_spec_errors_name_the_key(packings, measure, key):
    with pytest.raises(StudyError, match=key.replace(".", r"\.")):
        _spec(packings, measure)


def test_tasks_of_a_frictional_study():
    spec = _spec({**FR, "n": [32, 64]}, {"nullity": {"friction": [1.0]},
                                         "correlation": {"pressure": [0.01]}})
    packs, meas = expand(spec)
    # one trajectory per (seed, N, mu), its frames the pressures
    assert len(packs) == 2 * 2 * 2 and len({t.id for t in packs}) == len(packs)
    assert all(t.inputs["pressures"] == [0.001, 0.01] for t in packs)
    nullity = [t for t in meas if t.kind == "nullity"]
    corr = [t for t in meas if t.kind == "correlation"]
    assert len(nullity) == 2 * 2 * 1 * 2 and all(t.inputs["friction"] == 1.0 for t in nullity)
    assert len(corr) == 2 * 2 * 2 * 1 and all(t.inputs["pressure"] == 0.01 for t in corr)
    assert all(t.inputs["frame"] == 1 and "dphi" not in t.inputs for t in corr)
    by_id = {t.id: t for t in packs}
    assert all(by_id[t.depends].inputs["friction"] == t.inputs["friction"] for t in meas)
    # frictionless tasks carry none of the new keys (their ids are those of earlier stores)
    fp, fm = expand(_spec({"n": [32], "seeds": 1, "dphi": [0.1]}, {"nullity": {}}))
    assert not {"friction", "pressure", "pressures"} & (set(fp[0].inputs) | set(fm[0].inputs))


@pytest.fixture(scope="module")
def friction_store(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("friction-study")
    (root / "fr.toml").write_text(FRICTIONAL)
    run_study(root / "fr.toml", root / "store", workers=1, progress=False)
    return root / "store"


@needs_lammps
def test_frictional_study_runs_lammps_at_the_target_pressures(friction_store):
    pk = read_frame(friction_store, "packing")
    assert len(pk) == 2 * 2
    assert (pk["friction"] == 0.5).all() and (pk["method"] == "lammps").all()
    assert pk["dphi"].isna().all() and pk["phi_J"].isna().all()
    tol = lammps_module.LammpsSettings().pressure_tol
    assert np.all(np.abs(pk["pressure"] / pk["pressure_target"] - 1) < tol)
    assert (pk["residual"] < 1e-8).all()
    for task in pk["task_id"].unique():
        for p, row in zip(load_trajectory(friction_store, task),
                          pk[pk["task_id"] == task].sort_values("frame").itertuples(),
                          strict=True):
            net = ContactNetwork(p)
            assert net.shape == "frictional-disk" and p.metadata["mu"] == 0.5
            assert net.pressure == pytest.approx(row.pressure, rel=1e-12)


@needs_lammps
def test_frictional_nullity_rows_agree_with_an_svd_rank(friction_store):
    """The stored whole-system nullity is the unknowns less the SVD rank of the dense A (an
    independent method), and its nominal count is the frictional one."""
    null = read_frame(friction_store, "nullity")
    assert (null["friction"] == 0.5).all() and null["dphi"].isna().all()
    whole = null[null["whole"]].drop_duplicates("packing_id", keep="first")
    pk = read_frame(friction_store, "packing")
    for row in null[null["whole"]].itertuples():
        frame = pk[(pk["task_id"] == row.packing_id)
                   & (pk["pressure_target"] == row.pressure_target)]["frame"].item()
        net = ContactNetwork(load_trajectory(friction_store, row.packing_id)[frame])
        system = build_system(net, row.size, net.packing.box / 2)
        A = system.A.toarray()
        assert row.nullity == A.shape[1] - np.linalg.matrix_rank(A)
        assert row.nominal_nullity == system.nominal_nullity
    assert len(whole) == 2


@needs_lammps
def test_frictional_correlation_and_report(friction_store):
    from rigidpts.scaling.data import load_tables

    corr = load_tables(friction_store)[1]["correlation"]
    assert set(corr["pressure_target"]) == {0.01} and (corr["friction"] == 0.5).all()
    assert set(corr["bias"]) == {"flat", "gauss:0.5"}
    everything = corr[corr["size"] >= corr["box_max"]]
    whole = everything[everything["bias"] == "flat"]
    assert len(whole) == 2 and whole["C"].between(0, 1).all() and (whole["C_se"] > 0).all()
    # the pull toward f0 raises q0 over the flat ensemble's
    pulled = everything[everything["bias"] != "flat"].set_index("packing_id")["C"]
    assert (pulled > whole.set_index("packing_id")["C"]).all()
    # [f0] is the mean normal force of the region's contacts (ft would lower it)
    pk = read_frame(friction_store, "packing")
    for row in whole.itertuples():
        frame = pk[(pk["task_id"] == row.packing_id)
                   & (pk["pressure_target"] == 0.01)]["frame"].item()
        net = ContactNetwork(load_trajectory(friction_store, row.packing_id)[frame])
        contacts = build_system(net, row.size, net.packing.box / 2).contacts
        assert row.f0_mean == pytest.approx(np.mean(net.force[contacts]), rel=1e-12)
        assert row.eta_bar2 == pytest.approx(row.eta2 / row.f0_mean**2, rel=1e-12)
    states = friction_states(friction_store)
    assert len(states) == 4 and states["q0"].notna().sum() == 2
    # q0 is the flat measure's (the biased rows are another ensemble)
    q0 = states.dropna(subset=["q0"]).sort_values("seed")["q0"].to_numpy()
    assert np.allclose(q0, whole.sort_values("seed")["C"].to_numpy(), rtol=0, atol=1e-15)
    (fit,) = friction_fits(states, n_boot=50)
    assert fit["packings"] == 2 and fit["nu_ci"] is None and "packings" in fit["nu_ci_reason"]
    rep = friction_json(friction_store, n_boot=50)
    assert rep["kind"] == "frictional R0 against pressure" and len(rep["states"]) == 2
    json.dumps(rep)  # plain data


def test_nu_of_an_exact_power_law_and_the_saturation_rule():
    import pandas as pd

    rng = np.random.default_rng(3)
    rows = []
    for seed in range(1, 9):
        for P in (1e-1, 1e-2, 1e-3, 1e-4):
            p = P * rng.uniform(0.9, 1.1)
            rows.append({"friction": 1.0, "n": 256, "seed": seed, "pressure_target": P,
                         "pressure": p, "R0": 1.7 * p**-0.3, "R0_nominal": 2.0 * p**-0.5,
                         "at_system": float(P == 1e-4), "at_system_nominal": 0.0})
    fits = friction_fits(pd.DataFrame(rows), n_boot=200)
    (fit,) = fits
    # R0 is not a power law of the packing means of P (they scatter), so nu is close, not exact
    assert fit["nu"] == pytest.approx(0.3, abs=0.01)
    assert fit["nu_ci"][0] < 0.3 < fit["nu_ci"][1] and fit["nu_left_out"] == [1e-4]
    assert fit["nu_points"] == 3 and fit["nu_nominal_points"] == 4
    assert fit["nu_nominal"] == pytest.approx(0.5, abs=0.01)


def _make_old(store: Path) -> dict[str, int]:
    """Rewrite every task file as a store before the added columns had it (the columns
    dropped, the manifest listing the old bytes): what such a store holds."""
    listed, _ = read_manifest(store)
    manifest = Manifest(store, listed)
    counts: dict[str, int] = {}
    for f in sorted((store / "tables").glob("*/*.parquet")):
        table = pq.read_table(f)
        old = table.select(earlier_names(f.parent.name)).replace_schema_metadata(
            table.schema.metadata)
        pq.write_table(old, f)
        manifest.add(f.relative_to(store).as_posix(), f.parent.name, [f.stem],
                     old.num_rows, f.read_bytes())
        counts[f.parent.name] = counts.get(f.parent.name, 0) + 1
    manifest.save()
    shutil.rmtree(store / "cache", ignore_errors=True)
    return counts


def test_a_store_written_before_the_added_columns(tiny_store, tmp_path):
    store = tmp_path / "store"
    shutil.copytree(tiny_store, store)
    counts = _make_old(store)
    assert pq.read_schema(next((store / "tables" / "nullity").glob("*.parquet"))).names == \
        earlier_names("nullity")
    # it reads with the columns filled (its packings are frictionless, made at a dphi) ...
    for kind in counts:
        t = read_table(store, kind, cache=False)
        assert t.schema.equals(schema(kind))
        assert set(t["friction"].to_pylist()) == {ADDED_COLUMNS["friction"]}
        assert all(math.isnan(v) for v in t["pressure_target"].to_pylist())
    # ... verifies as sound, and the next run writes the columns in, recomputing nothing
    assert not verify_store(store).damaged
    summary = run_study(store / "study.toml", store, workers=1, progress=False)
    assert summary.tasks_run == 0 and summary.tasks_done_before == summary.tasks_total
    for f in (store / "tables").glob("*/*.parquet"):
        assert pq.read_schema(f).remove_metadata().equals(schema(f.parent.name))
    assert not verify_store(store).damaged
    # the rows are the ones it had, with the columns
    for kind in counts:
        new, ref = read_frame(store, kind), read_frame(tiny_store, kind)
        assert new.equals(ref)


@needs_lammps
def test_study_report_command_on_a_frictional_store(friction_store, capsys, tmp_path):
    from rigidpts.cli.main import main

    assert main(["study", "report", str(friction_store), "--json", "--boot", "20",
                 "--figures", str(tmp_path / "fig")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out) == ["study", "kind", "max_saturated", "fits", "states", "correlation"]
    assert {p.name for p in (tmp_path / "fig").iterdir()} == {
        "report.md", "friction.json", "states.csv", "R0_pressure.png"}
    assert main(["study", "report", str(friction_store), "--json", "--boot", "20",
                 "--max-saturated", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["max_saturated"] == 1.0
    assert main(["study", "report", str(friction_store), "--r0", "grid"]) == 2
    assert "--max-saturated only" in capsys.readouterr().err


def test_a_frictional_study_without_lammps_is_refused_before_it_runs(tmp_path, monkeypatch):
    def missing():
        raise MissingDependencyError("the lammps extra is not installed")

    monkeypatch.setattr(lammps_module, "load_lammps", missing)
    (tmp_path / "fr.toml").write_text(FRICTIONAL)
    with pytest.raises(StudyError, match="frictional packings need LAMMPS"):
        run_study(tmp_path / "fr.toml", tmp_path / "store", workers=1, progress=False)
    assert not (tmp_path / "store" / "tables").exists()
