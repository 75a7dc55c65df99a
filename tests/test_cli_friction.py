"""The CLI on frictional files: ``info``, ``nullity``, ``clusters`` and ``draw`` read them, and
``--json`` adds ``"friction"`` and ``"n_sliding"`` after the fixed keys."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rigidpts.cli.main import main
from rigidpts.network import ContactNetwork
from rigidpts.packing import load_packing, save_packing
from tests.conftest import banked_packing
from tests.grains.frictional_cases import jammed_frictional

INFO_FIXED = ["n", "dim", "phi_J", "dphi", "phi", "pressure", "z", "z_all", "z_iso", "dz",
              "n_contacts", "rattlers", "rattler_fraction", "residual", "seconds", "converged",
              "box", "shape"]


@pytest.fixture(scope="module")
def friction_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("friction") / "f.gsd"
    save_packing(path, jammed_frictional(banked_packing(64, 1e-2, 1), seed=4, n_sliding=5))
    return path


def _json(capsys) -> dict:
    return json.loads(capsys.readouterr().out)


def test_info_adds_friction_after_the_fixed_keys(friction_file, capsys):
    assert main(["info", str(friction_file), "--json"]) == 0
    (row,) = _json(capsys)["packings"]
    assert list(row) == INFO_FIXED + ["friction", "n_sliding"]
    assert row["shape"] == "frictional-disk" and row["n_sliding"] == 5
    assert row["friction"]["max"] == 0.5 and row["friction"]["min"] < 0.5
    assert row["z_iso"] == pytest.approx(2 * np.ceil((3 * 62 - 1) / 2) / 62)


def test_nullity_json_ends_with_friction(friction_file, capsys):
    assert main(["nullity", str(friction_file), "--json"]) == 0
    out = _json(capsys)
    assert list(out)[-2:] == ["friction", "n_sliding"]
    assert list(out)[:8] == ["file", "method", "center", "R0", "R0_nominal", "saturated",
                             "seconds", "records"]
    # the nominal count is over unknowns: 2 per sticking, 1 per sliding contact
    whole = out["records"][-1]
    net = ContactNetwork(load_packing(friction_file))
    assert whole["nominal_nullity"] == 2 * net.n_contacts - 5 - 3 * net.n_nonrattlers - 3


def test_clusters_json_names_every_unknown(friction_file, capsys):
    assert main(["clusters", str(friction_file), "--size", "5", "--json"]) == 0
    out = _json(capsys)
    kinds = [c["unknown"] for c in out["contacts"]]
    assert set(kinds) <= {"normal", "tangential", "sliding"}
    assert len(kinds) == out["n_unknowns"] == kinds.count("normal") + kinds.count("tangential") \
        + kinds.count("sliding")
    assert out["n_contacts"] == kinds.count("normal") + kinds.count("sliding")
    assert out["identity_residual"] == 0 and list(out)[-2:] == ["friction", "n_sliding"]


def test_draw_reads_a_frictional_file(friction_file, tmp_path):
    out = tmp_path / "f.png"
    assert main(["draw", str(friction_file), "--size", "5", "-o", str(out)]) == 0
    assert out.stat().st_size > 10_000


def test_draw_the_rigid_clusters(friction_file, tmp_path):
    from rigidpts.errors import InvalidPackingError
    from rigidpts.plotting.packing import RIGID_SHADES, _colours

    net = ContactNetwork(load_packing(friction_file))
    fill, _, line, legend = _colours(net, None, ("grains", "rigid"))
    assert fill.tolist().count(RIGID_SHADES[0]) == net.n_nonrattlers  # one rigid cluster
    assert "rigid cluster" in legend
    out = tmp_path / "r.png"
    assert main(["draw", str(friction_file), "--layers", "grains", "forces", "rigid",
                 "-o", str(out)]) == 0
    assert out.stat().st_size > 10_000
    disks = ContactNetwork(banked_packing(64, 1e-2, 1))
    with pytest.raises(InvalidPackingError, match="frictional disks"):
        _colours(disks, None, ("grains", "rigid"))


def test_sample_and_correlate_take_frictional_files(friction_file, capsys):
    """The frictional ensemble from the command line: the sampled dimension is the region's
    exact nullity, and correlate's rows count the region's unknowns."""
    from rigidpts.nullity import nullity
    from rigidpts.system import build_system

    net = ContactNetwork(load_packing(friction_file))
    center = net.packing.box / 2
    assert main(["sample", str(friction_file), "--center", str(center[0]), str(center[1]),
                 "--size", "6", "--steps", "400", "--json"]) == 0
    out = _json(capsys)
    exact = nullity(build_system(net, 6.0, center), "exact").nullity
    assert exact > 0 and out["nullity"] == exact and 0 < out["C"]["mean"] < 1
    assert main(["correlate", str(friction_file), "--sizes", "4", "6", "--steps", "200",
                 "--json"]) == 0
    rows = _json(capsys)["summary"]
    assert [r["size"] for r in rows[:2]] == [4.0, 6.0]
    # the counting model over the unknowns (two per sticking contact), not the contacts
    region = build_system(net, 6.0, center)
    assert region.n_unknowns > region.n_contacts
    assert rows[1]["C_model"] == pytest.approx(1 - exact / (2 * region.n_unknowns))
