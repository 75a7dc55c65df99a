"""Samplers on a real jammed packing: equations, positivity, agreement, C = 1 below R0."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.network import ContactNetwork
from rigidpts.nullity import sweep_nullity
from rigidpts.sampling import Sampler, correlate
from rigidpts.system import build_system
from tests.conftest import banked_packing

METHODS = ["chr", "hit-and-run", "random-walk"]


@pytest.fixture(scope="module")
def network():

    return ContactNetwork.from_packing(banked_packing(100, 0.05, seed=3))


@pytest.fixture(scope="module")
def region(network):
    """The smallest square at the box centre with 4 <= dn <= 12."""
    box = network.packing.box
    sweep = sweep_nullity(network, np.arange(4.0, box.min(), 0.5), box / 2)
    R = next(r.size for r in sweep.records if 4 <= r.nullity <= 12)
    return build_system(network, R, box / 2)


@pytest.fixture(scope="module")
def results(region):
    steps = {"chr": 40000, "hit-and-run": 20000, "random-walk": 150000}
    out = {}
    for m in METHODS:
        s = Sampler.from_system(region, m, seed=11, keep_forces=True)
        out[m] = (s, s.run(steps=steps[m]))
    return out


@pytest.mark.parametrize("method", METHODS)
def test_every_network_balances_and_is_compressive(region, results, method):
    s, r = results[method]
    f = s.networks()
    scale = region.f0.mean()
    assert np.all(f >= 0)
    res = np.abs(f @ region.A.T.toarray() - region.b).max() / scale
    assert res < 1e-10
    assert r.nullity == region.n_contacts - np.linalg.matrix_rank(region.A.toarray())


def test_samplers_agree_within_joint_se(results):
    est = {m: r.C for m, (_, r) in results.items()}
    for a in METHODS:
        for b in METHODS:
            if a < b:
                joint = np.hypot(est[a].se, est[b].se)
                assert abs(est[a].mean - est[b].mean) < 4 * joint, (a, b, est[a], est[b])
    assert est["chr"].reliable


def test_c_and_eta_consistent(results, region):
    _, r = results["chr"]
    assert 0.5 < r.C.mean < 1.0
    assert r.eta.mean > 0
    # identity |f - f0|^2 = |f|^2 + |f0|^2 - 2 |f||f0| C with |f| ~ |f0|: C ~ 1 - eta^2/2|f0|^2
    approx = 1 - r.estimates["eta2"].mean / (2 * region.f0 @ region.f0)
    assert abs(approx - r.C.mean) < 0.1 * (1 - r.C.mean) + 1e-6


def test_c_is_one_below_r0_and_between_half_and_one(network):
    box = network.packing.box
    sizes = [3.0, 5.0, 7.0, 9.0, float(box.max())]
    sweep = correlate(network, sizes, seed=2, steps=3000, chains=2)
    counts = sweep_nullity(network, sizes, box / 2)
    for rec in sweep.records:
        dn = counts.records[sizes.index(rec.size)].nullity
        assert rec.nullity == dn == rec.nullity_sampled
        if dn == 0:
            assert rec.exact and rec.C == 1.0 and rec.eta == 0.0
        else:
            assert 0.5 < rec.C < 1.0
            assert rec.C_model == pytest.approx(1 - dn / (2 * rec.n_contacts))
    assert any(r.nullity == 0 for r in sweep.records)
    assert any(r.nullity > 0 for r in sweep.records)
    row = sweep.summary[-1]  # the whole system: connected function ~ 0
    assert abs(row["connected"]) < 5 * row["connected_se_sampling"] + 1e-3
    assert sweep.q0[0]["nullity"] == counts.records[-1].nullity


def test_correlate_averages_over_centres(network):
    sweep = correlate([network, network], [6.0, 8.0], centers_random=2, seed=5, steps=2000,
                      chains=2, q0=False)
    assert [row["regions"] for row in sweep.summary] == [4, 4]
    row = sweep.summary[1]
    recs = [r for r in sweep.records if r.size == 8.0]
    assert row["C"] == pytest.approx(np.mean([r.C for r in recs]))
    assert row["C_se_sampling"] == pytest.approx(np.sqrt(sum(r.C_se**2 for r in recs)) / 4)


def test_whole_system_has_stress_rows(network):
    system = build_system(network, float(network.packing.box.max()), (0.0, 0.0))
    r = Sampler.from_system(system, seed=1).run(steps=5000)
    assert r.nullity == system.n_contacts - np.linalg.matrix_rank(system.A.toarray())
    assert 0.5 < r.C.mean < 1.0


def test_the_whole_system_is_sampled_once_per_packing(network, monkeypatch):
    """q0 and a whole-system size are the same region: one run serves both (so the connected
    correlation of the whole system is exactly 0), at every centre."""
    from rigidpts.sampling import correlation
    from rigidpts.sampling.sampler import Sampler

    runs = []
    real = Sampler.run
    monkeypatch.setattr(Sampler, "run", lambda self, **kw: runs.append(self) or real(self, **kw))
    L = float(network.packing.box.max())
    sweep = correlation.correlate(network, [5.0, L], centers_random=2, seed=1, steps=300,
                                  chains=2)
    whole = [r for r in sweep.records if r.size == L]
    assert len(whole) == 2 and all(r.C == sweep.q0[0]["C"] for r in whole)
    assert sweep.summary[-1]["connected"] == 0.0
    sizes_sampled = 2 + 1  # R = 5 at two centres, and the whole system once
    assert len(runs) == sizes_sampled
