"""``rigidpts clusters`` and ``rigidpts draw``: the fixed JSON contract, text, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rigidpts.analysis import RegionAnalysis
from rigidpts.cli.main import main
from rigidpts.packing import save_packing, save_packings


@pytest.fixture(scope="module")
def packing_file(jammed, tmp_path_factory):
    path = tmp_path_factory.mktemp("clusters") / "p.npz"
    save_packing(path, jammed[0].packing)
    return path


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_clusters_json_contract(packing_file, jammed, capsys):
    net = jammed[0]
    c = net.packing.box * [0.45, 0.55]
    R = 0.8 * float(net.packing.box[0])
    code, out, _ = _run(capsys, "clusters", packing_file, "--center", c[0], c[1], "--size", R,
                        "--json")
    assert code == 0
    d = json.loads(out)
    for key in ("size", "center", "n_contacts", "n_grains", "nullity", "nominal_nullity",
                "terms", "contacts", "grains"):
        assert key in d
    assert set(d["terms"]) == {"local", "isostatic", "clusters", "glue", "special"}
    assert d["nullity"] - d["nominal_nullity"] == sum(d["terms"].values())
    assert len(d["contacts"]) == d["n_contacts"] and len(d["grains"]) == d["n_grains"]
    a = RegionAnalysis(net, R, c)
    assert d["terms"] == a.terms and d["nullity"] == a.nullity
    classes = {"local", "isostatic", "undetermined"}
    for rec, k in zip(d["contacts"], a.region.contacts, strict=True):
        assert rec["i"] < rec["j"] and (rec["i"], rec["j"]) == (net.i[k], net.j[k])
        assert rec["class"] in classes
        assert (rec["cluster"] is None) == (rec["class"] == "local")
    for rec in d["grains"]:
        where, colour = rec["class"].split()
        assert where in ("interior", "boundary") and colour in classes
    assert d["terms"]["clusters"] == 3 * len(d["green_clusters"])
    n_und = sum(r["class"] == "undetermined" for r in d["contacts"])
    assert n_und == sum(g["contacts"] for g in d["green_clusters"])


def test_clusters_text_and_frame(jammed, tmp_path, capsys):
    path = tmp_path / "traj.npz"
    save_packings(path, [n.packing for n in jammed[:2]])
    code, out, _ = _run(capsys, "clusters", path, "--frame", 1, "--size", 5)
    assert code == 0 and "isostatic" in out and "dn - dn_nom" in out
    code, _, err = _run(capsys, "clusters", path, "--size", 5)  # two frames, none chosen
    assert code == 2 and err.startswith("rigidpts:")
    code, _, err = _run(capsys, "clusters", path, "--frame", 0, "--size", 0.001,
                        "--center", 0.0, 0.0)
    assert code == 2 and "RegionError" in err


def test_clusters_whole_system(packing_file, jammed, capsys):
    L = float(jammed[0].packing.box.max())
    code, out, _ = _run(capsys, "clusters", packing_file, "--size", L, "--json")
    d = json.loads(out)
    assert code == 0 and d["whole"]
    assert d["nullity"] - d["nominal_nullity"] == sum(d["terms"].values())


@pytest.mark.parametrize("suffix", ["png", "svg"])
def test_draw_writes_a_figure(packing_file, tmp_path, capsys, suffix):
    out = tmp_path / f"fig.{suffix}"
    code, _, _ = _run(capsys, "draw", packing_file, "--size", 4, "--layers", "grains",
                      "forces", "boundary", "classes", "-o", out)
    assert code == 0 and out.stat().st_size > 1000


def test_draw_errors(packing_file, tmp_path, capsys):
    code, _, err = _run(capsys, "draw", packing_file, "--layers", "classes", "-o",
                        tmp_path / "x.png")
    assert code == 2 and "size" in err
    code, _, err = _run(capsys, "draw", packing_file, "--size", 3, "-o", tmp_path / "x.gif")
    assert code == 2
    assert not np.any([p.suffix == ".gif" for p in tmp_path.iterdir()])
