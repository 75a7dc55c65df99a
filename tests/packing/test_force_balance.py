"""Reading a packing out of force balance warns ForceBalanceWarning (npz and GSD; disks,
spheres, ellipses) exactly when its residual exceeds FORCE_BALANCE_TOL, and
``rigidpts minimize`` / ``rigidpts.minimize`` relax it into balance at fixed box and radii."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import rigidpts
from rigidpts.cli.main import main
from rigidpts.cli.minimize import FRAME_KEYS, JSON_KEYS
from rigidpts.data import jammed_packing
from rigidpts.generate import random_packing
from rigidpts.network import ContactNetwork
from rigidpts.packing import (
    FORCE_BALANCE_TOL,
    ForceBalanceWarning,
    load_packing,
    load_packings,
    save_packing,
    save_packings,
)


def residual(p) -> float:
    return ContactNetwork.from_packing(p).residual


def perturbed(p, amplitude: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    return p.with_positions(p.positions + rng.normal(0.0, amplitude, p.positions.shape))


def load_strictly(path, frame=None):
    """Load with every warning an error: proves the file reads without any."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return load_packing(path, frame)


@pytest.fixture(scope="module")
def jammed():
    return jammed_packing(100, 0.01, seed=1)


@pytest.mark.parametrize("ext", ["npz", "gsd"])
def test_warns_iff_residual_above_the_threshold(tmp_path, jammed, ext):
    """The residual grows linearly with a random displacement (2.5e-6 at 1e-9 for this
    packing); the warning follows the residual across the threshold, in both formats."""
    assert residual(jammed) <= 1e-12
    seen = []
    for amplitude in (0.0, 1e-11, 1e-10, 1e-9, 1e-8, 1e-4):
        p = perturbed(jammed, amplitude) if amplitude else jammed
        r = residual(p)
        path = tmp_path / f"p{amplitude:g}.{ext}"
        save_packing(path, p)
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            q = load_packing(path)
            load_packings(path)
        assert residual(q) == r  # the reader's residual is the network's, bit for bit
        hits = [w for w in record if w.category is ForceBalanceWarning]
        assert len(hits) == (2 if r > FORCE_BALANCE_TOL else 0), (amplitude, r)
        if hits:
            text = str(hits[0].message)
            assert f"residual {r:.3g}" in text and "rigidpts minimize FILE -o OUT" in text
            assert hits[0].filename == __file__  # points at the caller
        seen.append(r > FORCE_BALANCE_TOL)
    assert seen == [False, False, False, True, True, True]


def test_trajectory_warning_names_the_bad_frames(tmp_path, jammed):
    frames = [jammed, perturbed(jammed, 1e-6), jammed, perturbed(jammed, 1e-5, seed=1)]
    worst = max(residual(p) for p in frames)
    for ext in ("npz", "gsd"):
        save_packings(tmp_path / f"t.{ext}", frames)
        with pytest.warns(ForceBalanceWarning, match=r"frame\(s\) \[1, 3\] out of force"
                          rf" balance: largest residual {worst:.3g}"):
            load_packings(tmp_path / f"t.{ext}")
        load_strictly(tmp_path / f"t.{ext}", frame=2)  # one good frame: no warning


@pytest.mark.parametrize("kind", ["sphere", "ellipse"])
def test_spheres_and_ellipses_warn_and_minimize_balances_them(tmp_path, kind):
    """An overlapping random start (far from balance) warns on reading; rigidpts.minimize
    relaxes it and the relaxed packing reads without a warning."""
    if kind == "sphere":
        p = random_packing(48, 0.75, seed=2, dim=3)
    else:
        p = random_packing(24, 1.0, seed=2, ellipse_aspect=1.5)
    assert residual(p) > 1.0
    for ext in ("npz", "gsd"):
        save_packing(tmp_path / f"p.{ext}", p)
        with pytest.warns(ForceBalanceWarning):
            load_packing(tmp_path / f"p.{ext}")
    result = rigidpts.minimize(p)
    assert result.status in ("converged", "floor")
    assert max(residual(result.packing), result.residual) <= FORCE_BALANCE_TOL
    assert np.array_equal(result.packing.box, p.box)
    assert np.array_equal(result.packing.radii, p.radii)
    save_packing(tmp_path / f"r.{kind}.gsd", result.packing)
    load_strictly(tmp_path / f"r.{kind}.gsd")


def test_minimize_command_relaxes_a_perturbed_jammed_packing(tmp_path, jammed, capsys):
    bad = perturbed(jammed, 1e-4)
    r_before = residual(bad)
    assert r_before > 0.01
    save_packings(tmp_path / "bad.npz", [bad, jammed])
    out = tmp_path / "good.gsd"
    assert main(["minimize", str(tmp_path / "bad.npz"), "-o", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""  # minimize reads the bad file without the warning
    report = json.loads(captured.out)
    assert tuple(report) == JSON_KEYS
    assert [tuple(f) for f in report["frames"]] == [FRAME_KEYS] * 2
    first, second = report["frames"]
    assert first["residual_before"] == r_before
    assert first["residual_after"] <= 1e-12 and first["converged"] and first["steps"] > 0
    # already in balance: copied unchanged
    assert second["status"] == "unchanged" and second["steps"] == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        relaxed, same = load_packings(out)
    assert residual(relaxed) == first["residual_after"] <= 1e-12
    assert np.array_equal(same.positions, jammed.positions)
    # the relaxed state is the jammed one it was displaced from (to the minimiser's accuracy)
    d = relaxed.positions - jammed.positions
    d -= np.round(d / jammed.box) * jammed.box
    assert np.abs(d - d.mean(axis=0)).max() < 1e-3
    assert relaxed.metadata["converged"] is True


def test_minimize_frame_and_text_output(tmp_path, jammed, capsys):
    save_packings(tmp_path / "t.npz", [jammed, perturbed(jammed, 1e-5)])
    out = tmp_path / "one.npz"
    assert main(["minimize", str(tmp_path / "t.npz"), "--frame", "-1", "-o", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"# {tmp_path / 't.npz'} -> {out}: 1 packing(s)")
    assert lines[1].split() == ["frame", "n", "residual_before", "residual_after", "steps",
                                "converged", "status", "seconds"]
    assert lines[2].split()[:2] == ["-1", "100"] and lines[2].split()[5] == "yes"
    assert len(load_packings(out)) == 1


def test_commands_print_the_warning_as_one_line(tmp_path, jammed, capsys):
    save_packing(tmp_path / "bad.npz", perturbed(jammed, 1e-4))
    assert main(["info", str(tmp_path / "bad.npz")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("rigidpts: warning: ForceBalanceWarning: ")
    assert "`rigidpts minimize FILE -o OUT`" in err[0]


@pytest.mark.parametrize("argv, words", [
    ("minimize {p} -o {tmp}/x.txt", ["-o", ".npz"]),
    ("minimize {p} -o {tmp}/x.npz --tol 0", ["--tol"]),
    ("minimize {p} -o {tmp}/x.npz --max-steps 0", ["--max-steps"]),
])
def test_minimize_refuses_bad_arguments(tmp_path, jammed, capsys, argv, words):
    save_packing(tmp_path / "p.npz", jammed)
    code = main(argv.format(p=tmp_path / "p.npz", tmp=tmp_path).split())
    err = capsys.readouterr().err
    assert code == 2 and "ParameterError" in err and all(w in err for w in words)
    assert not (tmp_path / "x.npz").exists()


def test_flat_api_exports_minimize():
    assert rigidpts.minimize is rigidpts.generate.minimize
    assert "minimize" in rigidpts.__all__
