"""The analysis scripts of examples/: their functions on exact cases."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).parents[1] / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_nu_vs_n_collects_per_size_values_and_fits_the_drift(tmp_path):
    nv = load("nu_vs_n")
    N = [120, 300, 900, 3600]
    quantities = [{"name": f"nu[N={n}]", "value": 0.40 + 0.01 * math.log(n),
                   "ci_low": 0.39 + 0.01 * math.log(n), "ci_high": 0.41 + 0.01 * math.log(n),
                   "n_points": 10} for n in N]
    quantities += [{"name": "nu", "value": 0.4, "ci_low": 0.3, "ci_high": 0.5, "n_points": 3},
                   {"name": "nu[N=60]", "value": None, "ci_low": None, "ci_high": None,
                    "n_points": 0}]
    path = tmp_path / "report.json"
    path.write_text(json.dumps({"quantities": quantities,
                                "choices": {"protocol": "decompress"}}))
    rows = nv.collect([path])
    assert [r["N"] for r in rows] == N and {r["protocol"] for r in rows} == {"decompress"}
    d = nv.drift(rows)
    assert d["slope"] == pytest.approx(0.01) and d["slope_ci"][0] < 0.01 < d["slope_ci"][1]
    assert d["N_half"] == pytest.approx(math.exp(10.0))  # 0.40 + 0.01 ln N = 1/2


def test_rank_tolerance_bisection_is_the_grid_threshold():
    rt = load("rank_tolerance")
    from rigidpts.data import jammed_network
    from rigidpts.nullity import sweep_nullity

    for dphi in (0.003, 0.05):
        net = jammed_network(120, dphi, seed=4)
        sweep = sweep_nullity(net, "all", net.packing.box / 2, "exact")
        below = [r for r in sweep.records[:-1] if r.nullity > 0]
        expected = below[0].size if below else float(net.packing.box.max())
        for method in ("exact", "numeric"):
            r0, at, calls = rt.grid_r0(net, method, None)
            assert r0 == expected and calls <= math.ceil(math.log2(len(sweep.records))) + 1
            assert at == (not below or below[0].wraps)
    assert np.isfinite(expected)
