"""CLI contracts: commands, flags, JSON keys, exit codes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rigidpts.cli.main import main
from rigidpts.packing import load_packings, save_packing

from .conftest import dense_random_packing

NULLITY_KEYS = ["file", "method", "center", "R0", "R0_nominal", "saturated", "seconds",
                "records"]
RECORD_KEYS = ["size", "n_contacts", "n_grains", "n_interior", "nominal_nullity", "nullity",
               "gap", "ambiguous", "wraps", "seconds"]


@pytest.fixture(scope="module")
def traj_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "traj.npz"
    assert main(["generate", "--n", "24", "--dphi", "0.05", "0.01", "--seed", "3",
                 "--large-fraction", "1/2", "-o", str(path), "--quiet"]) == 0
    return path


def _json(capsys) -> dict:
    return json.loads(capsys.readouterr().out)


def test_generate_writes_every_state(traj_file, capsys):
    packings = load_packings(traj_file)
    assert [p.metadata["dphi"] for p in packings] == [0.05, 0.01]
    assert all(p.metadata["residual"] <= 1e-12 for p in packings)
    assert np.count_nonzero(packings[0].radii > 0.6) == 12
    assert main(["info", str(traj_file), "--json"]) == 0
    rows = _json(capsys)["packings"]
    assert [r["dphi"] for r in rows] == [0.05, 0.01]
    assert rows[0]["pressure"] > rows[1]["pressure"] > 0


def test_nullity_json_contract(traj_file, capsys):
    for method in ("auto", "numeric", "exact", "generic"):
        assert main(["nullity", str(traj_file), "--frame", "0", "--center", "2", "2",
                     "--sizes", "1", "2", "3", "4", "--method", method, "--json"]) == 0
        out = _json(capsys)
        assert list(out)[: len(NULLITY_KEYS)] == NULLITY_KEYS  # contract first, extras after
        assert out["method"] == method and out["center"] == [2.0, 2.0]
        assert [list(r) for r in out["records"]] == [RECORD_KEYS] * 4
        assert [r["size"] for r in out["records"]] == [1.0, 2.0, 3.0, 4.0]
        if method == "auto":
            auto = [r["nullity"] for r in out["records"]]
        assert [r["nullity"] for r in out["records"]] == auto
        hits = [r["size"] for r in out["records"] if r["nullity"] > 0]
        if hits:
            assert out["R0"] == min(hits) and out["saturated"] is False
        else:
            L = load_packings(traj_file)[0].box.max()
            assert out["R0"] == L and out["saturated"] is True
        assert all(isinstance(r["gap"], float | type(None)) for r in out["records"])
        assert isinstance(out["seconds"], float) and 0 < out["seconds"] < 60


def test_nullity_default_sizes_end_with_whole_system(traj_file, capsys):
    assert main(["nullity", str(traj_file), "--frame", "-1", "--json"]) == 0
    out = _json(capsys)
    L = load_packings(traj_file)[-1].box.max()
    assert out["records"][-1]["size"] == L
    assert out["records"][-1]["n_interior"] == max(r["n_interior"] for r in out["records"])


def test_centers_random_needs_a_positive_count(traj_file, capsys):
    assert main(["nullity", str(traj_file), "--frame", "0", "--centers-random", "0"]) == 2
    assert "K >= 1" in capsys.readouterr().err


def test_nullity_random_centers(traj_file, capsys):
    assert main(["nullity", str(traj_file), "--frame", "0", "--centers-random", "3", "--seed",
                 "5", "--sizes", "2", "3", "--json"]) == 0
    out = _json(capsys)
    assert len(out["center"]) == 3 and len(out["per_center"]) == 3
    assert out["R0"] == pytest.approx(np.mean([s["R0"] for s in out["per_center"]]))
    assert out["n_saturated"] == sum(s["saturated"] for s in out["per_center"])


def test_nullity_table_output(traj_file, capsys):
    assert main(["nullity", str(traj_file), "--frame", "0", "--sizes", "2", "3"]) == 0
    text = capsys.readouterr().out
    assert "R0 =" in text and "nominal_nullity" in text


@pytest.mark.parametrize("args, needle", [
    (["--sizes", "0"], "positive"),
    (["--sizes", "-2"], "positive"),
    (["--center", "nan", "1", "--sizes", "2"], "finite"),
    (["--sizes", "0.001", "--center", "0.123", "0.456"], "no size"),
])
def test_nullity_errors_exit_2(traj_file, capsys, args, needle):
    assert main(["nullity", str(traj_file), "--frame", "0", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_bad_files_exit_2(tmp_path, traj_file, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip file")
    assert main(["nullity", str(bad)]) == 2
    assert main(["info", str(tmp_path / "missing.npz")]) == 2
    assert main(["nullity", str(traj_file)]) == 2  # two frames, no --frame
    capsys.readouterr()
    nan_file = tmp_path / "nan.npz"
    p = dense_random_packing(20, 6.0, seed=0)
    save_packing(nan_file, p)
    data = dict(np.load(nan_file))
    data["positions"][0, 0] = np.nan
    np.savez(nan_file, **data)
    assert main(["info", str(nan_file)]) == 2
    assert "NaN" in capsys.readouterr().err
