"""Budgets are contracts: kernel calls sliced by their measured cost, the set-up estimated
before it runs, the BLAS policy of the set-up, and the JSON's set-up and sampling seconds.

No test here times anything strictly: the slices and the stops are checked by their
structure (lengths, growth, the points where a run stops, identical numbers), and wall
time only against generous multiples of the budget (the 10 % contract is measured by
``benchmarks/bench_budget.py``).
"""

from __future__ import annotations

import json
import time
import warnings

import numpy as np
import pytest
import threadpoolctl

import rigidpts.sampling.budget as budget_module
from rigidpts.cli.main import main
from rigidpts.errors import ParameterError
from rigidpts.packing import save_packing
from rigidpts.sampling import Sampler, prepare_polytope
from rigidpts.sampling._kernels import FaceBias
from rigidpts.sampling.billiard import BilliardWalk
from rigidpts.sampling.blas import BLAS_THREADS_ENV, blas_limits, resolve_blas_threads
from rigidpts.sampling.budget import BudgetWarning
from rigidpts.sampling.chr import CoordinateHitAndRun
from rigidpts.sampling.engines import register_engine, unregister_engine
from rigidpts.sampling.hit_and_run import HitAndRun
from rigidpts.sampling.hmc import ReflectiveHMC
from rigidpts.sampling.polytope import analytic_center, rounding_from_hessian
from rigidpts.sampling.random_walk import RandomWalk
from rigidpts.sampling.slicing import (
    GROWTH,
    MAX_SLICE_SECONDS,
    MIN_SLICE_SECONDS,
    SLICE_FRACTION,
    Slicer,
    setup_grace,
)
from tests.conftest import banked_packing
from tests.sampling._polytopes import polygon

# -- the random stream does not depend on the slices --------------------------------------


class _ScriptedSlicer(Slicer):
    """Slices of the lengths of a script (cycled), whatever the measured cost."""

    def __init__(self, lengths):
        super().__init__()
        self.lengths, self.i = list(lengths), 0

    def next_length(self, limit, time_left):
        m = self.lengths[self.i % len(self.lengths)]
        self.i += 1
        return max(1, min(m, limit))


def _engine(cls, bias=None):
    A, b, _ = polygon()
    poly = prepare_polytope(A, b)
    c, H, _ = analytic_center(poly.x, poly.G)
    rounding = rounding_from_hessian(H, poly.G)
    y0 = np.linalg.solve(rounding.T, c)
    rngs = [np.random.default_rng(s) for s in (11, 12)]
    return cls(poly, rounding, y0, rngs, bias=bias)


def _face_bias(n, quadratic):
    return FaceBias(np.linspace(0.5, 2.0, n), quadratic, np.full(n, 0.5))


CASES = [(CoordinateHitAndRun, None), (HitAndRun, None), (RandomWalk, None),
         (BilliardWalk, None), (ReflectiveHMC, "tilt"), (CoordinateHitAndRun, "tilt"),
         (CoordinateHitAndRun, "gauss"), (HitAndRun, "gauss"), (RandomWalk, "gauss")]


@pytest.mark.parametrize(("cls", "measure"), CASES,
                         ids=[f"{c.name}-{m or 'flat'}" for c, m in CASES])
def test_slicing_never_changes_the_chains(cls, measure):
    """1200 steps in one slice, in slices of 1, 2, 3, ... and in random slices end at the
    same point with the same records, bit for bit: every stream is read in order (the
    truncated normal of gauss too: its SplitMix64 state lives with the chain)."""
    n = _engine(CoordinateHitAndRun).poly.n_free
    bias = None if measure is None else _face_bias(n, 0.7 if measure == "gauss" else 0.0)
    scripts = [[10**9], [1, 2, 3, 5, 8, 13], list(np.random.default_rng(0).integers(1, 90, 40))]
    runs = []
    for script in scripts:
        eng = _engine(cls, bias)
        eng.slicer = _ScriptedSlicer(script)
        blocks = [eng.advance(400, 20), eng.advance(800, 40)]
        runs.append((eng.Y.copy(), eng.F.copy(), [b.mean for b in blocks],
                     [b.sq for b in blocks], eng.accepted.copy()))
    ref = runs[0]
    for other in runs[1:]:
        assert np.array_equal(ref[0], other[0]) and np.array_equal(ref[1], other[1])
        for a, b in zip(ref[2] + ref[3], other[2] + other[3], strict=True):
            assert np.array_equal(a, b)
        assert np.array_equal(ref[4], other[4])


def test_slicer_rule():
    """Geometric growth from one step, capped by the time left and by the buffer."""
    s = Slicer()
    assert s.next_length(100, None) == 1
    lengths = []
    for _ in range(12):
        m = s.next_length(10**6, None)
        lengths.append(m)
        s.record(m, m * 1e-6)  # 1 us per step
    assert all(b <= GROWTH * a for a, b in zip(lengths, lengths[1:], strict=False))
    assert lengths[-1] == GROWTH ** 11  # still doubling: 2048 steps are 2 ms
    # the time left caps a slice at SLICE_FRACTION of it, and never below MIN_SLICE_SECONDS
    s.record(10**6, 1.0)  # now 1 us per step, the last slice as costly
    assert s.next_length(10**9, 10.0) == pytest.approx(SLICE_FRACTION * 10.0 / s.cost, rel=1e-5)
    assert s.next_length(10**9, 1e3) == pytest.approx(MAX_SLICE_SECONDS / s.cost, rel=1e-5)
    assert s.next_length(10**9, 0.05) == int(MIN_SLICE_SECONDS / s.cost)
    assert s.next_length(10**9, 1e-3) == int(1e-3 / s.cost)
    assert s.next_length(7, 100.0) == 7


# -- a deliberately slow walk keeps a time budget -----------------------------------------

STEP_SECONDS = 0.01  # the slow walk's cost per step and chain (a sleep: load-independent)


class SlowWalk(CoordinateHitAndRun):
    """``chr`` whose every step costs STEP_SECONDS per chain more: the configuration whose
    first fixed chunk (32 records) alone overran a sub-second budget several times."""

    name = "slow-chr"
    method = "slow-chr"
    auto_from = None
    calls: list[int] = []

    def _kernel(self, n_steps, *args):
        SlowWalk.calls.append(n_steps)
        time.sleep(STEP_SECONDS * n_steps * self.K)
        return super()._kernel(n_steps, *args)


@pytest.fixture
def slow_walk():
    register_engine(SlowWalk)
    SlowWalk.calls = []
    yield SlowWalk
    unregister_engine("slow-chr")


def test_slow_walk_keeps_its_time_budget_and_replays(slow_walk):
    A, b, _ = polygon()
    seconds = 0.6
    s = Sampler.from_arrays(A, b, method="slow-chr", chains=2, seed=5)
    s.load_kernels()
    SlowWalk.calls = []  # the warm-up run of load_kernels is not this run
    t0 = time.perf_counter()
    res = s.run(seconds=seconds)
    wall = time.perf_counter() - t0
    cost = 2 * STEP_SECONDS  # per step, both chains
    calls = SlowWalk.calls
    # structure: one step first, then each slice at most twice the last, and none planned
    # longer than MIN_SLICE_SECONDS or SLICE_FRACTION of the whole budget
    assert calls[0] == 1
    assert all(b <= GROWTH * a for a, b in zip(calls, calls[1:], strict=False))
    assert max(calls) * cost <= max(SLICE_FRACTION * seconds, MIN_SLICE_SECONDS) + 2 * cost
    # the bound the rule gives: the budget, plus one slice misjudged by a factor 2, plus
    # one pair of records (2 blocks of dn = 2 steps) to reach a point where a run may stop
    bound = seconds + 2 * max(SLICE_FRACTION * seconds, MIN_SLICE_SECONDS) + 4 * cost
    assert res.seconds <= bound + 0.1  # 0.1 s: evaluation and Python, on a loaded machine
    assert wall < 3 * seconds
    assert not res.partial and res.steps > 0
    # a timed run stops at whole pairs of records: steps= replays it bit for bit
    SlowWalk.calls = []
    again = Sampler.from_arrays(A, b, method="slow-chr", chains=2, seed=5).run(steps=res.steps)
    assert again.steps == res.steps
    assert again.C.mean == res.C.mean and again.C.se == res.C.se


def test_a_deadline_stops_only_at_the_allowed_points():
    eng = _engine(CoordinateHitAndRun)
    eng.advance(200, 10)  # a measured cost
    blocks = eng.advance(10**6, 10, deadline=time.perf_counter() - 1.0, stops=(10, 20))
    assert eng.timed_out and blocks.mean.shape[1] == 1  # straight to the first allowed point
    blocks = eng.advance(10**6, 10, deadline=time.perf_counter() + 0.05, stops=(0, 20))
    assert eng.timed_out and blocks.mean.shape[1] % 2 == 0 and blocks.mean.shape[1] < 10**5


# -- the set-up is part of the budget ------------------------------------------------------

def test_setup_estimated_above_the_budget_is_refused_before_any_work():
    """A bare 1 x 20000 problem: the dense set-up is estimated at ~10^3 s; nothing runs."""
    s = Sampler.from_arrays(np.ones((1, 20000)), [1.0], seed=0)
    est = s.setup_estimate().total
    assert est > 300
    t0 = time.perf_counter()
    with pytest.raises(ParameterError) as info:
        s.run(seconds=30)
    assert time.perf_counter() - t0 < 5  # refused, not attempted
    msg = str(info.value)
    assert f"~{est:.3g} s" in msg and "seconds=30" in msg and "Raise seconds" in msg
    assert s._poly is None and s.setup_seconds == 0.0


def test_forced_setup_warns_with_the_estimate(monkeypatch):
    monkeypatch.setattr(budget_module, "OVERHEAD", 50.0)  # every set-up ~50 s
    A, b, _ = polygon()
    s = Sampler.from_arrays(A, b, seed=0, force=True)
    with pytest.warns(BudgetWarning, match=r"estimated at ~50 s"):
        res = s.run(seconds=0.2)
    assert res.setup_estimate == pytest.approx(50.0, rel=0.01)


def test_the_rounding_is_checked_again_at_the_exact_dimension(monkeypatch):
    """Once the null space is known, the rest of the set-up (rounding, Gram matrix) is
    estimated at the exact dn before it runs: 20 copies of one row leave dn = 29, not the
    bound n - m = 10 that the first estimate used."""
    monkeypatch.setattr(budget_module, "START_PER_NDN2", {2: 1e-4, 3: 1e-4})  # 0.3 s at dn 10,
    # 2.5 s at 29
    s = Sampler.from_arrays(np.ones((20, 30)), np.ones(20), seed=0)
    assert s.setup_estimate().total < 0.5
    with pytest.raises(ParameterError, match=r"rounding and start .*dn = 29.* estimated at ~"):
        s.run(seconds=1.0)
    assert s.poly.dn == 29 and s.engine is None


def test_a_late_setup_gives_up_past_its_grace(monkeypatch):
    """A set-up slower than its estimate (here: a sleep before the preparation) gives up at
    its next check once the budget plus its grace has passed; with force=True it runs."""
    import rigidpts.sampling.sampler as sampler_module

    real = sampler_module.prepare_polytope

    def slow(*args, **kw):
        time.sleep(0.3 + setup_grace(0.3) + 0.1)
        return real(*args, **kw)

    monkeypatch.setattr(sampler_module, "prepare_polytope", slow)
    A, b, _ = polygon()
    with pytest.raises(ParameterError, match=r"ran out of the time budget of seconds=0.3 in"
                                             r" the null space .* Raise seconds"):
        Sampler.from_arrays(A, b, seed=0).run(seconds=0.3)
    res = Sampler.from_arrays(A, b, seed=0, force=True).run(seconds=0.3)
    assert res.setup_seconds > 0.3 and res.steps > 0  # forced: the first pair at once


def test_the_first_record_pair_must_fit_in_what_the_setup_left(monkeypatch):
    """A billiard above GRAM_MAX (here GRAM_MAX = 0) cannot cut its first pair of records:
    when a slow rounding leaves less than its estimate, the run is refused before it."""
    import rigidpts.sampling.sampler as sampler_module

    monkeypatch.setattr(budget_module, "GRAM_MAX", 0)
    A, b, _ = polygon()
    s = Sampler.from_arrays(A, b, method="billiard", chains=2, seed=0)
    per = 1.0 / (s.setup_estimate().n_contacts * 4 * 2 * 2)  # first pair: 1 s at dn = 2
    monkeypatch.setattr(budget_module, "FLY_PER_NDN2", per)
    assert s.setup_estimate().first == pytest.approx(1.0)
    real = sampler_module.analytic_center

    def slow(*args, **kw):  # a rounding slower than its estimate
        time.sleep(0.8)
        return real(*args, **kw)

    monkeypatch.setattr(sampler_module, "analytic_center", slow)
    with pytest.raises(ParameterError, match=r"first pair of records .* estimated at ~1 s"):
        s.run(seconds=1.6)  # 1.0 s estimated before the rounding fits; 0.8 s + 1.0 s does not
    assert s.engine is not None and s.steps == 0


# -- the BLAS policy ------------------------------------------------------------------------

def _blas_threads():
    return {i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"}


def test_blas_policy(monkeypatch):
    monkeypatch.delenv(BLAS_THREADS_ENV, raising=False)
    assert resolve_blas_threads() == 1
    with blas_limits() as n:
        assert n == 1 and _blas_threads() == {1}
    monkeypatch.setenv(BLAS_THREADS_ENV, "2")
    assert resolve_blas_threads() == 2 and resolve_blas_threads(1) == 1
    monkeypatch.setenv(BLAS_THREADS_ENV, "many")
    with pytest.raises(ParameterError, match=BLAS_THREADS_ENV):
        resolve_blas_threads()
    with pytest.raises(ParameterError, match="blas_threads"):
        Sampler.from_arrays(np.ones((1, 3)), [1.0], blas_threads=-1)
    monkeypatch.setenv(BLAS_THREADS_ENV, "0")
    before = _blas_threads()
    with blas_limits() as n:
        assert n == 0 and _blas_threads() == before  # 0: left as configured


def test_the_setup_runs_on_one_blas_thread(monkeypatch):
    import rigidpts.sampling.sampler as sampler_module

    monkeypatch.delenv(BLAS_THREADS_ENV, raising=False)
    seen = []
    real = sampler_module.prepare_polytope

    def spy(*args, **kw):
        seen.append(_blas_threads())
        return real(*args, **kw)

    monkeypatch.setattr(sampler_module, "prepare_polytope", spy)
    A, b, _ = polygon()
    Sampler.from_arrays(A, b, seed=0).run(steps=100)
    Sampler.from_arrays(A, b, seed=0, blas_threads=2).run(steps=100)
    assert seen == [{1}, {2}]


# -- the JSON reports set-up and sampling apart ---------------------------------------------

@pytest.fixture(scope="module")
def packing_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("budget") / "p.npz"
    save_packing(path, banked_packing(100, 0.05, seed=3))
    return path


def test_sample_json_reports_setup_and_sampling_apart(packing_file, capsys):
    assert main(["sample", str(packing_file), "--size", "8", "--seconds", "0.5",
                 "--chains", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("seconds", "setup_seconds", "sampling_seconds", "setup_estimate_seconds",
                "region_seconds", "wall_seconds", "trace", "samples"):
        assert key in out
    assert out["setup_seconds"] + out["sampling_seconds"] == pytest.approx(out["seconds"])
    assert out["region_seconds"] <= out["setup_seconds"] <= out["seconds"]
    assert out["setup_estimate_seconds"] > 0
    assert out["wall_seconds"] < 3 * 0.5 + out["kernel_load_seconds"]


def test_correlate_json_reports_setup_and_sampling_apart(packing_file, capsys):
    assert main(["correlate", str(packing_file), "--sizes", "6", "8", "--seconds", "0.2",
                 "--chains", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = out["records"] + out["q0"]
    assert rows
    for r in rows:
        assert {"seconds", "setup_seconds", "sampling_seconds"} <= set(r)
        assert r["setup_seconds"] + r["sampling_seconds"] <= r["seconds"] + 1e-6


def test_cli_refusal_names_the_options(packing_file, capsys, monkeypatch):
    monkeypatch.setattr(budget_module, "OVERHEAD", 100.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code = main(["sample", str(packing_file), "--size", "8", "--seconds", "30"])
    assert code == 2
    err = capsys.readouterr().err
    assert "estimated at ~100 s" in err and "--seconds 30" in err
    assert "Raise --seconds" in err and "--steps" in err and "--force" in err


def test_the_pilot_rounding_is_sliced_against_the_setup_deadline(slow_walk):
    """The pilot rounding is a walk inside the set-up (400 steps of 2 chains at 10 ms: 8 s
    here): it is sliced against the set-up's deadline and gives up there, not after it."""
    A, b, _ = polygon()
    s = Sampler.from_arrays(A, b, method="slow-chr", chains=2, seed=0, rounding="pilot")
    s.load_kernels()
    t0 = time.perf_counter()
    with pytest.raises(ParameterError, match=r"ran out of the time budget of seconds=1 in"
                                             r" the pilot rounding"):
        s.run(seconds=1.0)
    assert time.perf_counter() - t0 < 1.0 + setup_grace(1.0) + 0.5
    # without a deadline (force=True) the pilot runs to its end
    res = Sampler.from_arrays(A, b, method="slow-chr", chains=2, seed=0, rounding="pilot",
                              force=True, pilot=(5,)).run(steps=10)
    assert res.pilot_samples > 0 and res.steps >= 10
