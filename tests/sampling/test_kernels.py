"""The numba kernels against the plain NumPy reference implementations, step by step."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.sampling._kernels import uniform_streams
from rigidpts.sampling.chr import CoordinateHitAndRun, chr_reference
from rigidpts.sampling.hit_and_run import HitAndRun, hit_and_run_reference
from rigidpts.sampling.polytope import (
    Rounding,
    analytic_center,
    prepare_polytope,
    rounding_from_hessian,
)
from rigidpts.sampling.random_walk import RandomWalk, random_walk_reference
from tests.sampling._polytopes import box, polygon, simplex

CASES = {"simplex": simplex(6)[:2], "box": box([1.0, 3.0])[:2], "polygon": polygon()[:2]}


def _setup(name, dikin):
    A, b = CASES[name]
    poly = prepare_polytope(A, b)
    if dikin:
        c, H, _ = analytic_center(poly.x, poly.G)
        rounding = rounding_from_hessian(H, poly.G)
        y0 = np.linalg.solve(rounding.T, c)
    else:
        rounding, y0 = Rounding.identity(poly.G), np.zeros(poly.dn)
    return poly, rounding, y0


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("dikin", [False, True])
def test_chr_kernel_matches_reference(name, dikin):
    poly, rounding, y0 = _setup(name, dikin)
    steps = 300
    eng = CoordinateHitAndRun(poly, rounding, y0, [np.random.default_rng(5)], refresh=10**9)
    blocks = eng.advance(steps, 1)
    u = np.random.default_rng(5).random((steps, 2))
    y, obs = chr_reference(poly, rounding.W, y0, u)
    assert np.allclose(blocks.mean[0], obs, rtol=1e-9, atol=1e-12)
    assert np.allclose(eng.Y[0], y, rtol=1e-9, atol=1e-12)
    assert np.allclose(blocks.sq[0], obs**2, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", sorted(CASES))
def test_hit_and_run_kernel_matches_reference(name):
    poly, rounding, y0 = _setup(name, True)
    steps = 200
    eng = HitAndRun(poly, rounding, y0, [np.random.default_rng(6)], refresh=10**9)
    blocks = eng.advance(steps, 1)
    g = np.random.default_rng(6)
    h = uniform_streams([g])[0]  # the uniforms' own stream, seeded from the chain's
    u = np.column_stack([g.standard_normal((steps, poly.dn)), h.random(steps)])
    y, obs = hit_and_run_reference(poly, rounding.W, y0, u)
    assert np.allclose(blocks.mean[0], obs, rtol=1e-9, atol=1e-12)
    assert np.allclose(eng.Y[0], y, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", sorted(CASES))
def test_random_walk_kernel_matches_reference(name):
    A, b = CASES[name]
    poly = prepare_polytope(A, b)
    steps = 500
    eng = RandomWalk(poly, Rounding.identity(poly.G), np.zeros(poly.dn),
                     [np.random.default_rng(7)], step=0.3, refresh=10**9)
    blocks = eng.advance(steps, 1)
    u = np.random.default_rng(7).random((steps, poly.dn))
    c, obs, accepted = random_walk_reference(poly, np.zeros(poly.dn), u, step=0.3)
    assert int(eng.accepted[0]) == accepted
    assert 0 < accepted < steps
    assert np.allclose(blocks.mean[0], obs, rtol=1e-9, atol=1e-12)
    assert np.allclose(eng.Y[0], c, rtol=1e-9, atol=1e-12)


def test_block_records_are_means_of_states():
    poly, rounding, y0 = _setup("simplex", True)
    a = CoordinateHitAndRun(poly, rounding, y0, [np.random.default_rng(8)], refresh=10**9)
    b = CoordinateHitAndRun(poly, rounding, y0, [np.random.default_rng(8)], refresh=10**9)
    per_state = a.advance(400, 1).mean[0]
    per_block = b.advance(400, 8).mean[0]
    assert np.allclose(per_block, per_state.reshape(50, 8, -1).mean(axis=1), rtol=1e-12)


def test_refresh_keeps_equations_and_positivity():
    A, b = CASES["polygon"]
    poly = prepare_polytope(A, b)
    c, H, _ = analytic_center(poly.x, poly.G)
    rounding = rounding_from_hessian(H, poly.G)
    eng = CoordinateHitAndRun(poly, rounding, np.linalg.solve(rounding.T, c),
                              [np.random.default_rng(9)], refresh=7)
    blocks = eng.advance(7000, 7, keep_f=True)
    f = eng.embed(blocks.f[0])
    assert np.all(f >= 0)
    assert max(poly.residual(x) for x in f) < 1e-12


def test_running_sums_one_implementation():
    """The full sums and the exact move update (shared by every walk) agree with NumPy."""
    from rigidpts.sampling._kernels import _move_sums, _sums

    rng = np.random.default_rng(10)
    f, f0, v = rng.random(37), rng.random(37), rng.normal(size=37)
    acc = np.zeros(4)
    _sums(f, f0, acc)
    assert np.allclose(acc, [f0 @ f, f @ f, np.sum((f - f0) ** 2), f.sum()], rtol=1e-14)
    t = 0.37
    _move_sums(acc, t, f @ v, f0 @ v, v @ v, v.sum())
    g = f + t * v
    assert np.allclose(acc, [f0 @ g, g @ g, np.sum((g - f0) ** 2), g.sum()], rtol=1e-12)
