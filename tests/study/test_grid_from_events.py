"""The grid rows of a nullity measurement read off the events pass equal the grid sweep's."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest

from rigidpts.data import overlapping_network
from rigidpts.nullity import sweep_nullity
from rigidpts.region import integer_sizes
from rigidpts.study.measurements import grid_from_events, measure_nullity
from tests.conftest import banked_network

NETWORKS = {
    "jammed 2D": lambda: banked_network(100, 0.01, 1),
    "overlapping 2D": lambda: overlapping_network(80, 7.0, seed=3),
    "jammed 3D": lambda: banked_network(96, 0.05, seed=2, dim=3),
}


@pytest.mark.parametrize("name", NETWORKS)
def test_grid_from_events_equals_the_grid_sweep(name):
    net = NETWORKS[name]()
    box = net.packing.box
    rng = np.random.default_rng(7)
    # integer sizes, half-integers, sizes exactly at an entry threshold, and the whole system
    for center in (box / 2, rng.uniform(0, 1, box.size) * box):
        ev = sweep_nullity(net, "events", center)
        at_events = [r.size for r in ev.records[:: max(len(ev.records) // 7, 1)]]
        sizes = np.unique(np.concatenate([integer_sizes(box), np.arange(0.5, box.min(), 1.0),
                                          at_events, [box.max()]]))
        grid = sweep_nullity(net, sizes, center)
        got = grid_from_events(net, sizes, center, ev)
        strip = [{k: v for k, v in asdict(r).items() if k != "seconds"} for r in grid.records]
        assert [{k: v for k, v in asdict(r).items() if k != "seconds"} for r in got] == strip
        assert any(r.nullity > 0 for r in got), name  # the comparison reaches dn > 0


def test_measurement_rows_are_unchanged_by_the_single_pass():
    net = banked_network(100, 0.01, 1)
    sizes = integer_sizes(net.packing.box).tolist()
    center = net.packing.box / 2
    rows = measure_nullity(net, sizes, center, {"method": "auto"}, 0)
    exact = measure_nullity(net, sizes, center, {"method": "exact"}, 0)  # the per-size path
    keys = ["size", "n_contacts", "n_grains", "nominal_nullity", "nullity", "wraps",
            "whole", "R0_exact", "R0_nominal_exact", "R0_exact_at_system"]
    assert [[r[k] for k in keys] for r in rows] == [[r[k] for k in keys] for r in exact]
