"""Wrapped regions: an unbounded ensemble is refused with its own error, never sampled."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from rigidpts.errors import RegionError, UnboundedEnsembleError
from rigidpts.nullity import sweep_nullity
from rigidpts.sampling import Sampler, correlate
from rigidpts.sampling.polytope import is_bounded
from rigidpts.system import build_system
from tests.conftest import banked_network


@pytest.fixture(scope="module")
def case():
    """A packing, its box centre, and the largest size below min(L) (a wrapped region)."""
    net = banked_network(200, 0.01, seed=1)
    box = net.packing.box
    sizes = np.arange(2.0, float(box.min()), 0.5)
    recs = sweep_nullity(net, sizes, box / 2).records
    wrapped = [r.size for r in recs if r.wraps and r.size < box.min()]
    planar = [r.size for r in recs if not r.wraps and r.nullity > 0]
    assert planar and wrapped
    return net, box / 2, wrapped, planar


def test_is_bounded_on_exact_cases():
    # a segment {f1 + f2 = 1} is bounded; {f1 - f2 = 0} is a ray; a loop of two springs
    # pushing a "grain" from both sides of a torus has the positive self-stress (1, 1)
    assert is_bounded(sp.csr_matrix([[1.0, 1.0]]))
    assert not is_bounded(sp.csr_matrix([[1.0, -1.0]]))
    assert not is_bounded(sp.csr_matrix([[1.0, -1.0], [0.0, 0.0]]))


def test_planar_regions_are_bounded_and_unbounded_wrapped_ones_are_refused(case):
    net, center, wrapped, planar = case
    for R in planar[-2:]:
        assert is_bounded(build_system(net, R, center).A)
    unbounded = [R for R in wrapped if not is_bounded(build_system(net, R, center).A)]
    assert unbounded, "expected a wrapped region with a positive self-stress round the torus"
    s = build_system(net, unbounded[0], center)
    with pytest.raises(UnboundedEnsembleError, match="wraps around the periodic box"):
        Sampler.from_system(s, "billiard", seed=0).run(steps=100)
    assert issubclass(UnboundedEnsembleError, RegionError)


def test_correlate_marks_unbounded_regions_and_keeps_them_out_of_averages(case):
    net, center, wrapped, planar = case
    unbounded = [R for R in wrapped if not is_bounded(build_system(net, R, center).A)]
    sizes = [planar[-1], unbounded[0]]
    sweep = correlate(net, sizes, q0=False, steps=2000, seed=1)
    by_size = {r.size: r for r in sweep.records}
    assert by_size[planar[-1]].bounded and np.isfinite(by_size[planar[-1]].C)
    bad = by_size[unbounded[0]]
    assert not bad.bounded and np.isnan(bad.C) and not bad.reliable and bad.samples == 0
    rows = {row["size"]: row for row in sweep.summary}
    assert rows[unbounded[0]]["unbounded"] == 1 and rows[unbounded[0]]["regions"] == 0
    assert rows[planar[-1]]["unbounded"] == 0 and rows[planar[-1]]["regions"] == 1
