"""``method="auto"``: the walk follows the dimension, and the result says which one ran."""

from __future__ import annotations

import numpy as np

from rigidpts.sampling import Sampler
from rigidpts.sampling.budget import AUTO_BILLIARD_FROM, METHODS, WALKS, resolve_method
from tests.sampling._polytopes import box, simplex


def test_resolution_by_dimension():
    assert METHODS == ("auto",) + WALKS
    assert resolve_method("auto", AUTO_BILLIARD_FROM - 1) == "chr"
    assert resolve_method("auto", AUTO_BILLIARD_FROM) == "billiard"
    for walk in WALKS:  # an explicit walk is never overridden
        assert resolve_method(walk, 0) == resolve_method(walk, 10**4) == walk


def test_auto_runs_chr_on_a_triangle_and_billiard_on_a_box():
    A, b, mean, _ = simplex(3)                       # dn = 2
    r = Sampler.from_arrays(A, b, seed=0, keep_forces=True).run(steps=20000)
    assert (r.method, r.requested_method, r.to_dict()["method_requested"]) == \
        ("chr", "auto", "auto")
    assert np.all(np.abs(r.forces_mean - mean) < 5 * r.forces_se)
    A, b, mean, _ = box(np.linspace(1.0, 2.0, AUTO_BILLIARD_FROM + 2))  # dn = 8
    r = Sampler.from_arrays(A, b, seed=0, keep_forces=True).run(steps=5000)
    assert r.method == "billiard" and r.nullity == AUTO_BILLIARD_FROM + 2
    assert np.all(np.abs(r.forces_mean - mean) < 5 * r.forces_se)


def test_exact_point_reports_a_walk_too():
    r = Sampler.from_arrays(np.eye(2), [1.0, 2.0], seed=0).run(steps=10)  # dn = 0
    assert r.exact and r.method == "chr" and r.requested_method == "auto"
