"""Every sampler on polytopes with known uniform moments: means within 4 SE, SE calibrated."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.sampling import Sampler, prepare_polytope
from tests.sampling._polytopes import box, face, polygon, simplex

METHODS = ["chr", "hit-and-run", "random-walk"]
STEPS = {"chr": 20000, "hit-and-run": 20000, "random-walk": 400000}


def run(A, b, method, seed, steps=None, **kw):
    s = Sampler.from_arrays(A, b, method=method, seed=seed, keep_forces=True, **kw)
    return s, s.run(steps=steps or STEPS[method])


def moments(sampler):
    f = sampler.networks()
    kept = f[:, int(0.1 * f.shape[1]):]
    return kept.reshape(-1, f.shape[2])


@pytest.mark.parametrize("method", METHODS)
def test_simplex_means_and_variances(method):
    A, b, mean, var = simplex(5)
    s, r = run(A, b, method, seed=1)
    z = (r.forces_mean - mean) / r.forces_se
    assert np.all(np.abs(z) < 4), z
    if method != "random-walk":  # the walk's snapshots are too correlated for a 10 % check
        assert np.allclose(moments(s).var(axis=0), var, rtol=0.1)


@pytest.mark.parametrize("method", METHODS)
def test_box_means(method):
    A, b, mean, var = box([1.0, 2.0, 0.5])
    s, r = run(A, b, method, seed=2)
    assert np.all(np.abs(r.forces_mean - mean) < 4 * r.forces_se)
    if method != "random-walk":
        assert np.allclose(moments(s).var(axis=0)[:3], var[:3], rtol=0.1)


@pytest.mark.parametrize("method", METHODS)
def test_polygon_centroid(method):
    A, b, centroid = polygon()
    s, r = run(A, b, method, seed=3)
    z = (r.forces_mean[:2] - centroid) / r.forces_se[:2]
    assert np.all(np.abs(z) < 4), z


@pytest.mark.parametrize("method", METHODS)
def test_face_is_found_and_sampled(method):
    A, b = face()
    p = prepare_polytope(A, b)
    assert p.zero.tolist() == [2, 3] and p.dn == 1 and p.face_method == "lp"
    s, r = run(A, b, method, seed=4)
    f = s.networks()
    assert np.all(f[..., 2:] == 0.0)
    assert abs(r.forces_mean[0] - 0.5) < 4 * r.forces_se[0]
    assert r.polytope["n_zero"] == 2


@pytest.mark.parametrize("method", ["chr", "hit-and-run"])
def test_se_is_calibrated_over_seeds(method):
    A, b, mean, _ = simplex(4)
    z = []
    for seed in range(30):
        _, r = run(A, b, method, seed=100 + seed, steps=3000, chains=2)
        z.extend((r.forces_mean - mean) / r.forces_se)
    z = np.array(z)
    assert abs(z.mean()) < 0.3
    assert 0.75 < z.std() < 1.3


@pytest.mark.slow
def test_random_walk_se_is_calibrated_over_seeds():
    A, b, mean, _ = simplex(4)
    z = []
    for seed in range(30):
        _, r = run(A, b, "random-walk", seed=200 + seed, steps=60000, chains=2)
        z.extend((r.forces_mean - mean) / r.forces_se)
    z = np.array(z)
    assert abs(z.mean()) < 0.3
    assert 0.7 < z.std() < 1.4


def test_observables_se_calibrated_on_box():
    # C relative to the centre of a cube: its exact mean is a 1-D integral we do not know,
    # but chains with different seeds must agree within their joint SE
    A, b, _, _ = box([1.0, 1.0, 1.0])
    means, ses = [], []
    for seed in range(12):
        _, r = run(A, b, "chr", seed=300 + seed, steps=4000, chains=2)
        means.append(r.C.mean)
        ses.append(r.C.se)
    means, ses = np.array(means), np.array(ses)
    z = (means - means.mean()) / ses
    assert 0.5 < z.std() < 1.6


def test_dn_zero_is_exact():
    s = Sampler.from_arrays(np.eye(2), [1.0, 2.0], [1.0, 2.0])
    r = s.run(steps=10)
    assert r.exact and r.C.mean == 1.0 and r.eta.mean == 0.0 and r.samples == 0
    assert r.to_dict()["nullity"] == 0


def test_empty_and_unbounded_polytopes_raise():
    with pytest.raises(ValueError, match="empty"):
        prepare_polytope([[1.0, 1.0]], [-1.0])
    with pytest.raises(ValueError, match="unbounded"):
        prepare_polytope([[1.0, -1.0]], [0.0])


@pytest.mark.threads
def test_reproducible_and_parallel_identical():
    A, b, _, _ = simplex(6)
    r1 = run(A, b, "chr", seed=7, steps=2000)[1]
    r2 = run(A, b, "chr", seed=7, steps=2000)[1]
    r3 = run(A, b, "chr", seed=7, steps=2000, parallel=True)[1]
    assert r1.C.mean == r2.C.mean == r3.C.mean
    assert r1.samples == r3.samples == 4 * 2000  # 400 records of one sweep (5 steps)


def test_time_budget_and_trace():
    A, b, _, _ = simplex(8)
    s = Sampler.from_arrays(A, b, seed=8)
    r = s.run(seconds=0.4)
    assert 0.3 < r.seconds < 1.5
    secs = [t[0] for t in r.trace]
    assert secs == sorted(secs) and len(secs) >= 3
    assert r.ess_per_second == pytest.approx(r.C.ess / r.seconds)


def test_target_se_stops_early():
    A, b, _, _ = simplex(5)
    r = Sampler.from_arrays(A, b, seed=9).run(target_se=2e-3, seconds=20)
    assert r.converged and r.C.se <= 2e-3 and r.C.reliable and r.seconds < 20


def test_bad_arguments():
    A, b, _, _ = simplex(3)
    with pytest.raises(ValueError):
        Sampler.from_arrays(A, b, method="metropolis")
    with pytest.raises(ValueError):
        Sampler.from_arrays(A, b).run()
    with pytest.raises(ValueError):
        Sampler.from_arrays(A, b, chains=0)
