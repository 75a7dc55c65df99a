"""Budgets are validated before any work, and a time budget is kept or refused up front."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from rigidpts.errors import ParameterError, RegionError
from rigidpts.network import ContactNetwork
from rigidpts.sampling import (
    BudgetWarning,
    Sampler,
    check_budget,
    correlate,
    estimate_setup,
)
from rigidpts.sampling import budget as budget_mod
from rigidpts.sampling import null_space as null_space_mod
from rigidpts.sampling.correlation import RegionSample, _summarize
from rigidpts.system import build_system
from tests.conftest import banked_packing
from tests.sampling._polytopes import simplex

BAD = [({"seconds": -1}, "seconds"), ({"seconds": 0}, "seconds"),
       ({"seconds": math.nan}, "seconds"), ({"seconds": math.inf}, "seconds"),
       ({"steps": 0}, "steps"), ({"steps": -5}, "steps"), ({"steps": 2.5}, "steps"),
       ({"steps": math.nan}, "steps"), ({"target_se": -1}, "target_se"),
       ({"target_se": math.nan}, "target_se"), ({"seconds": np.float64(-0.5)}, "seconds")]


@pytest.fixture(scope="module")
def network():

    return ContactNetwork.from_packing(banked_packing(100, 0.05, seed=3))


@pytest.fixture
def no_preparation(monkeypatch):
    """Any polytope preparation fails the test: a refusal must come before it."""
    def boom(*args, **kw):
        raise AssertionError("the polytope was prepared before the budget was checked")

    monkeypatch.setattr("rigidpts.sampling.sampler.prepare_polytope", boom)


@pytest.mark.parametrize(("kw", "name"), BAD)
def test_check_budget_refuses_with_a_plain_message(kw, name):
    with pytest.raises(ParameterError, match=f"^{name} must be") as err:
        check_budget(**kw)
    assert "np." not in str(err.value) and "convert" not in str(err.value)
    if any(isinstance(v, float) and math.isnan(v) for v in kw.values()):
        assert str(err.value).endswith("got nan")


def test_check_budget_accepts_and_combines():
    b = check_budget(seconds=2, target_se=1e-3, steps=1e5)
    assert (b.seconds, b.target_se, b.steps) == (2.0, 1e-3, 100000)
    assert b.time_limit == 2.0  # seconds and target_se together: whichever comes first
    assert check_budget(target_se=1e-3).time_limit == budget_mod.TARGET_ONLY_CAP
    assert check_budget(steps=10).time_limit is None
    with pytest.raises(ParameterError, match="give a budget"):
        check_budget(required=True)


@pytest.mark.parametrize(("kw", "name"), BAD[:10])
def test_sampler_run_refuses_bad_budgets_before_any_work(kw, name, no_preparation):
    A, b, _, _ = simplex(4)
    s = Sampler.from_arrays(A, b, seed=1)
    with pytest.raises(ParameterError, match=name):
        s.run(**kw)
    assert s.steps == 0 and s.seconds == 0.0


@pytest.mark.parametrize(("kw", "name"), BAD[:10])
def test_correlate_refuses_bad_budgets_before_any_work(network, kw, name, monkeypatch):
    def boom(*args, **kw):
        raise AssertionError("work started before the budget was checked")

    monkeypatch.setattr("rigidpts.sampling.correlation.sweep_nullity", boom)
    with pytest.raises(ParameterError, match=name):
        correlate(network, [4.0], **kw)


def test_sampler_options_refused_at_construction(no_preparation):
    A, b, _, _ = simplex(3)
    for kw in ({"step": 0.0}, {"step": math.nan}, {"chains": 0}, {"chains": 1.5},
               {"window": "nope"}, {"burn_fraction": 1.0}):
        with pytest.raises(ParameterError):
            Sampler.from_arrays(A, b, **kw)


def test_correlate_validates_sizes_and_centres_before_sampling(network, monkeypatch):
    def boom(*args, **kw):
        raise AssertionError("a region was sampled before every argument was checked")

    monkeypatch.setattr(Sampler, "run", boom)
    with pytest.raises(RegionError):
        correlate(network, [-1.0, 4.0], steps=100)          # q0 would have run first
    with pytest.raises(RegionError):
        correlate(network, [4.0], [[np.nan, 1.0]], steps=100)
    with pytest.raises(ParameterError):
        correlate(network, [4.0], centers_random=0, steps=100)
    with pytest.raises(ParameterError):
        correlate(network, [4.0], method="metropolis", steps=100)


def test_setup_above_budget_is_refused_before_the_setup(network, no_preparation):
    system = build_system(network, 9.0, network.packing.box / 2)
    s = Sampler.from_system(system, seed=1)
    est = s.setup_estimate()
    assert est.n_contacts == system.n_contacts and est.total > 1e-6
    with pytest.raises(ParameterError, match="estimated at .* more than the time budget"):
        s.run(seconds=1e-6)


def test_forced_run_warns_and_counts_the_setup(network):
    system = build_system(network, 9.0, network.packing.box / 2)
    s = Sampler.from_system(system, seed=1, force=True)
    with pytest.warns(BudgetWarning, match="force=True"):
        r = s.run(seconds=1e-6)
    assert r.seconds > 1e-6 and r.seconds >= r.setup_seconds > 0
    assert r.setup_seconds >= sum(r.polytope["seconds"].values())  # preparation included
    s2 = Sampler.from_system(system, seed=1)
    with pytest.warns(BudgetWarning):
        s2.run(seconds=1e-6, force=True)


def test_svd_fallback_is_checked_before_the_svd(monkeypatch):
    # rows 1 1 1 1 and 1 1 1 1+1e-4: a small non-zero singular value, so the Gram spectrum
    # is not clean and the null space needs the SVD
    A = np.array([[1.0, 1, 1, 1], [1, 1, 1, 1 + 1e-4]])
    f0 = np.full(4, 0.25)
    b = A @ f0
    calls = []
    real = null_space_mod.null_space
    monkeypatch.setattr(null_space_mod, "null_space", lambda a: calls.append(a) or real(a))
    monkeypatch.setattr(budget_mod, "SVD_PER_MN2", 1.0)  # 32 s for this 2 x 4 SVD
    with pytest.raises(ParameterError, match="SVD null space of the 2 x 4 matrix"):
        Sampler.from_arrays(A, b, f0, seed=0).run(seconds=5.0)
    assert calls == []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = Sampler.from_arrays(A, b, f0, seed=0).run(steps=100)  # no time limit: no check
    assert len(calls) == 1 and r.nullity == 2


def test_correlate_refuses_a_sweep_whose_setup_exceeds_the_budget(network, monkeypatch):
    ran = []
    monkeypatch.setattr(Sampler, "run", lambda self, **kw: ran.append(kw))
    with pytest.raises(ParameterError, match="the worst, the whole system of packing 0"):
        correlate(network, [4.0, 9.0], seconds=1e-6)
    assert ran == []


def test_estimate_is_monotone_and_cubic():
    small, big = estimate_setup(1000, 100), estimate_setup(2000, 100)
    assert big.eigh == pytest.approx(8 * small.eigh) and big.total > small.total
    assert estimate_setup(1000, 100, rounding=False).start == 0.0
    assert estimate_setup(1000, 100, prepared=True).total == pytest.approx(small.start)


def test_the_sparse_terms_follow_the_network_dimension():
    """The sparse null space and the centring cost more per contact in 3D (the factors fill
    more); a region's sampler estimates with its network's dimension, bare arrays with the
    larger (3D) constants."""
    two, three = (estimate_setup(5000, 500, sparse=True, dim=d) for d in (2, 3))
    assert three.eigh > two.eigh and three.start > two.start
    assert estimate_setup(5000, 500, sparse=True).total == pytest.approx(three.total)
    for dim in (2, 3):
        net = ContactNetwork.from_packing(banked_packing(64, 0.01, seed=1, jamming_tol=1e-4,
                                                         dim=dim))
        system = build_system(net, 1e3, net.packing.box / 2)
        s = Sampler.from_system(system, "chr", seed=0)
        m, n = system.A.shape
        e = estimate_setup(n, max(n - m, 0), m, sparse=True, dim=dim)
        assert s.setup_estimate().total == pytest.approx(e.total)
        other = estimate_setup(n, max(n - m, 0), m, sparse=True, dim=5 - dim)
        assert s.setup_estimate().total != pytest.approx(other.total)


def _rec(packing, size, reliable, C=0.9):
    return RegionSample(packing, (0.0, 0.0), size, 10, 4, 2, 2, C, 1e-3, 0.1, 1e-3, 0.01,
                        1e-4, 0.1, 1e-3, 0.9, 0.9, 100.0, 1.0, reliable, 100, 0.1, False)


def test_connected_reliable_needs_a_reliable_q0():
    recs = [_rec(0, 4.0, True), _rec(1, 4.0, True), _rec(0, 6.0, True), _rec(1, 6.0, False)]
    good = {"C": 0.8, "C_se": 1e-3, "reliable": True}
    q0 = [{"packing": 0} | good, {"packing": 1} | good]
    rows = _summarize(np.array([4.0, 6.0]), recs, q0)
    assert [(r["all_reliable"], r["connected_reliable"]) for r in rows] == \
        [(True, True), (False, False)]
    q0[1]["reliable"] = False
    rows = _summarize(np.array([4.0, 6.0]), recs, q0)
    assert [(r["all_reliable"], r["connected_reliable"]) for r in rows] == \
        [(True, False), (False, False)]


def test_unreliable_q0_makes_connected_values_unreliable(network):
    # sizes with dn = 0 are exact (reliable); a 50-step q0 is not
    sweep = correlate(network, [2.0, 3.0], steps=50, chains=2, seed=2)
    assert all(isinstance(q["reliable"], bool) for q in sweep.q0)
    assert sweep.q0[0]["reliable"] is False
    assert {"packing", "C", "C_se", "nullity", "samples", "seconds"} <= set(sweep.q0[0])
    for row in sweep.summary:
        assert row["all_reliable"] is True and row["connected_reliable"] is False
    off = correlate(network, [2.0], steps=50, chains=2, q0=False)
    assert [q["reliable"] for q in off.q0] == [False]
    assert [row["connected_reliable"] for row in off.summary] == [False]
