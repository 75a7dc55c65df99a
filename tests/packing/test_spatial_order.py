"""Large packings are minimised with their grains numbered along cell rows (cache order) and
returned in the caller's order: the same minimum, every grain where it belongs."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.generate import fire
from rigidpts.generate.fire import minimize, permuted, spatial_order
from rigidpts.generate.starts import random_packing
from rigidpts.network import ContactNetwork


def test_spatial_order_is_a_permutation_along_cell_rows():
    p = random_packing(300, 0.86, seed=4)
    order = spatial_order(p)
    assert np.array_equal(np.sort(order), np.arange(p.n))
    side = 2.0 * p.reach.max()
    cells = (p.box // side).astype(int)
    row = np.minimum((p.positions[order, 1] / p.box[1] * cells[1]).astype(int), cells[1] - 1)
    assert np.all(np.diff(row) >= 0)  # rows (y cells) never go back
    q = permuted(p, order)
    assert np.array_equal(spatial_order(q), np.arange(p.n))  # sorted stays sorted
    assert np.array_equal(permuted(q, np.argsort(order)).positions, p.positions)


@pytest.mark.parametrize("dim", [2, 3])
def test_sorted_minimisation_returns_the_callers_grains_at_the_same_minimum(monkeypatch, dim):
    p = random_packing(200 if dim == 2 else 128, 0.86 if dim == 2 else 0.68, seed=3, dim=dim)
    plain = minimize(p, tol=1e-11)
    monkeypatch.setattr(fire, "SPATIAL_SORT_MIN_N", 10)
    assert not np.array_equal(spatial_order(p), np.arange(p.n))
    res = minimize(p, tol=1e-11)
    assert res.converged and res.residual <= 1e-11
    assert np.array_equal(res.packing.radii, p.radii)  # the caller's numbering
    assert ContactNetwork(res.packing).residual == res.residual
    # the same minimum up to a rigid translation (the zero mode) and round-off; rattlers
    # sit anywhere in their cages
    keep = ~ContactNetwork(plain.packing).rattler
    d = res.packing.positions[keep] - plain.packing.positions[keep]
    d -= np.round(d / p.box) * p.box
    assert np.abs(d - np.median(d, axis=0)).max() < 1e-6
    assert res.energy == pytest.approx(plain.energy, rel=1e-9)
