"""Replaying a run: the steps a timed run took, passed back as ``steps``, give the same
numbers bit for bit; a chain's path does not depend on how its steps were cut into calls."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rigidpts.cli.main import main
from rigidpts.network import ContactNetwork
from rigidpts.nullity import sweep_nullity
from rigidpts.packing import save_packing
from rigidpts.sampling import Sampler, prepare_polytope
from rigidpts.sampling.billiard import BilliardWalk
from rigidpts.sampling.hit_and_run import HitAndRun
from rigidpts.sampling.polytope import analytic_center, rounding_from_hessian
from rigidpts.system import build_system
from tests.conftest import banked_packing
from tests.sampling._polytopes import polygon


@pytest.fixture(scope="module")
def packing():

    return banked_packing(100, 0.05, seed=3)


@pytest.fixture(scope="module")
def region(packing):
    """A centred square of the 100-grain packing with 6 <= dn <= 20 (billiard's range)."""
    net = ContactNetwork.from_packing(packing)
    box = net.packing.box
    sweep = sweep_nullity(net, np.arange(4.0, box.min(), 0.5), box / 2)
    size = next(r.size for r in sweep.records if 6 <= r.nullity <= 20)
    return build_system(net, size, box / 2)


@pytest.mark.parametrize("engine", [BilliardWalk, HitAndRun])
def test_path_does_not_depend_on_the_chunks(engine):
    """600 steps in one call and in calls of 100 + 300 + 200 end at the same point with the
    same records (the direction walks drew their normals and uniforms per call, so a cut
    moved every later uniform)."""
    A, b, _ = polygon()
    poly = prepare_polytope(A, b)
    c, H, _ = analytic_center(poly.x, poly.G)
    rounding = rounding_from_hessian(H, poly.G)
    y0 = np.linalg.solve(rounding.T, c)

    def walk(cuts):
        eng = engine(poly, rounding, y0, [np.random.default_rng(s) for s in (3, 4)])
        means = [eng.advance(n, 1).mean for n in cuts]
        return eng.Y.copy(), np.concatenate(means, axis=1)

    y1, m1 = walk([600])
    y2, m2 = walk([100, 300, 200])
    assert np.array_equal(y1, y2)
    assert np.array_equal(m1, m2)


@pytest.mark.parametrize("method", ["billiard", "hit-and-run"])
def test_timed_run_replays_with_its_steps(region, method):
    timed = Sampler.from_system(region, method, seed=7).run(seconds=0.4)
    assert timed.steps * timed.chains == timed.samples
    replay = Sampler.from_system(region, method, seed=7).run(steps=timed.steps)
    assert replay.steps == timed.steps
    for name in ("C", "eta", "eta2", "mean_force"):
        a, b = timed.estimates[name], replay.estimates[name]
        assert (a.mean, a.se, a.rhat) == (b.mean, b.se, b.rhat), name
    # and a second replay is the same again (no timing enters a steps-only run)
    again = Sampler.from_system(region, method, seed=7).run(steps=timed.steps)
    assert again.C.mean == replay.C.mean and again.C.se == replay.C.se


def test_cli_json_steps_replay_a_timed_run(packing, region, tmp_path, capsys):
    path = tmp_path / "p.npz"
    save_packing(path, packing)
    size = str(float(region.region.boundary.size))
    argv = ["sample", str(path), "--size", size, "--method", "billiard", "--seed", "5",
            "--json"]
    assert main(argv + ["--seconds", "0.5"]) == 0
    timed = json.loads(capsys.readouterr().out)
    assert timed["partial"] is False
    assert main(argv + ["--steps", str(timed["steps"])]) == 0
    replay = json.loads(capsys.readouterr().out)
    assert replay["samples"] == timed["samples"]
    assert replay["C"] == timed["C"] and replay["eta"] == timed["eta"]
