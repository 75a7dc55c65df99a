"""Store tables to ensemble arrays: R0 per sweep, gamma slopes, mu on synthetic tables."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rigidpts.scaling import data as D
from rigidpts.scaling.fits import exponent_fit
from tests.conftest import banked_network


def sweep_rows(n, seed, dphi, P, nullity, nominal, center=0, L=10.5):
    sizes = [float(s) for s in range(1, len(nullity))] + [L]
    return pd.DataFrame({"n": n, "seed": seed, "dphi": dphi, "center_index": center,
                         "pressure": P, "box_max": L, "size": sizes,
                         "whole": [False] * (len(sizes) - 1) + [True], "wraps": False,
                         "nullity": nullity, "nominal_nullity": nominal})


def test_sweep_lengths_and_saturation():
    df = pd.concat([
        sweep_rows(30, 1, 0.01, 1e-3, [0, 0, 2, 5, 8], [-9, -4, -1, 3, 6]),
        sweep_rows(30, 1, 0.001, 1e-4, [0, 0, 0, 0], [-9, -4, -1, -2]),
        sweep_rows(30, 1, 0.001, 1e-4, [0, 0, 1, 3], [-9, -4, -1, 3], center=1)])
    df.loc[(df["center_index"] == 1) & (df["size"] >= 3), "wraps"] = True
    df.loc[(df["dphi"] == 0.01) & (df["size"] >= 4), "wraps"] = True
    lengths = D.sweep_lengths(df).set_index(["dphi", "center_index"])
    assert lengths.loc[(0.01, 0), "R0"] == 3.0 and lengths.loc[(0.01, 0), "R0_nominal"] == 4.0
    assert lengths.loc[(0.001, 0), "saturated"] and lengths.loc[(0.001, 0), "R0"] == 10.5
    assert lengths.loc[(0.001, 1), "at_system"] and not lengths.loc[(0.001, 1), "saturated"]
    assert not lengths.loc[(0.01, 0), "at_system"] and lengths.loc[(0.01, 0), "at_system_nominal"]
    per = D.per_packing(D.sweep_lengths(df)).set_index("dphi")
    assert per.loc[0.001, "R0"] == pytest.approx((10.5 + 3) / 2)
    assert per.loc[0.001, "centers"] == 2 and per.loc[0.001, "at_system"] == 1.0


def test_gamma_slopes_recover_mu():
    rows = []
    rng = np.random.default_rng(0)
    for seed in range(1, 9):
        for dphi in (0.002, 0.005, 0.01, 0.02, 0.05, 0.1):
            P = 0.4 * dphi * np.exp(rng.normal(0, 0.05))
            slope = 0.2 * P**-0.25
            R = np.arange(1, 13, dtype=float)
            nominal = np.round(0.8 * R**2 * np.sqrt(P) - 2 * R).astype(int)
            gamma = slope * R + 3 + rng.normal(0, 0.2, R.size)
            nullity = nominal + gamma      # gamma need not be an integer here
            rows.append(sweep_rows(300, seed, dphi, P, np.append(nullity, 99),
                                   np.append(nominal, 0), L=17.3))
    df = pd.concat(rows)
    g = D.gamma_slopes(df, 300)
    assert g["sizes"].tolist() == [float(r) for r in range(2, 13)]
    assert g["slope"].shape == (8, 6) and np.isfinite(g["slope"]).all()
    fit = exponent_fit(g["P"], g["slope"], n_boot=300)
    assert fit.ci[0] < 0.25 < fit.ci[1]


def test_gamma_slopes_skip_wrapped_sizes():
    df = sweep_rows(30, 1, 0.01, 1e-3, [0, 0, 2, 5, 9], [-9, -4, -1, 3, 7])
    df.loc[df["size"] == 4.0, "wraps"] = True
    assert D.gamma_slopes(df, 30)["sizes"].tolist() == [2.0, 3.0]


def test_pivot_shapes():
    df = pd.DataFrame({"n": [30, 30, 30, 60], "seed": [1, 2, 2, 1],
                       "dphi": [0.1, 0.1, 0.01, 0.1], "R0": [1.0, 2.0, 3.0, 4.0]})
    seeds, d, v = D.pivot(df, 30, "R0", [0.01, 0.1, 0.5])
    assert seeds.tolist() == [1, 2] and d.tolist() == [0.01, 0.1, 0.5]
    assert np.isnan(v[0, 0]) and v[1, 0] == 3.0 and np.isnan(v[:, 2]).all()


def test_exact_thresholds_replace_the_grid_value():
    df = sweep_rows(30, 1, 0.01, 1e-3, [0, 0, 2, 5, 8], [-9, -4, -1, 3, 6])
    df["R0_exact"], df["R0_exact_at_system"] = 2.37, False
    df["R0_nominal_exact"], df["R0_nominal_exact_at_system"] = 10.5, True
    r = D.sweep_lengths(df).iloc[0]
    assert r.R0 == 2.37 and r.R0_grid == 3.0 and not r.at_system and not r.saturated
    assert r.R0_nominal == 10.5 and r.R0_nominal_grid == 4.0 and r.at_system_nominal
    assert r.saturated_nominal
    df["R0_exact"] = np.nan  # a numeric-method sweep: no exact value, the grid's is kept
    assert D.sweep_lengths(df).iloc[0].R0 == 3.0


def test_measure_nullity_thresholds_are_the_events_thresholds():
    from rigidpts.nullity import sweep_nullity
    from rigidpts.study.measurements import measure_nullity

    net = banked_network(100, 0.05, seed=2)
    rng = np.random.default_rng(0)
    for center in rng.uniform(0, 1, (3, 2)) * net.packing.box:
        rows = measure_nullity(net, "all", center, {"method": "auto"}, 0)
        ev = sweep_nullity(net, "events", center)
        assert {r["R0_exact"] for r in rows} == {ev.R0}
        assert {r["R0_nominal_exact"] for r in rows} == {ev.R0_nominal}
        grid_r0 = min(r["size"] for r in rows if r["nullity"] > 0)
        assert ev.R0 <= grid_r0 <= ev.R0 + 1.0  # the grid rounds R0 up, by at most 1
    numeric = measure_nullity(net, [4.0, 6.0], center, {"method": "numeric"}, 0)
    assert all(np.isnan(r["R0_exact"]) for r in numeric)


@pytest.mark.parametrize("step", [1.0, 0.5])
def test_event_rows_on_a_grid_equal_the_grid_sweep(step):
    from rigidpts.region import grid_sizes
    from rigidpts.study.measurements import measure_nullity

    net = banked_network(100, 0.02, seed=3)
    box = net.packing.box
    cols = ["size", "n_contacts", "n_grains", "n_interior", "nominal_nullity", "nullity",
            "wraps", "whole"]
    for k, center in enumerate(np.random.default_rng(1).uniform(0, 1, (3, 2)) * box):
        common = {"n": 100, "seed": 1, "dphi": 0.02, "center_index": k,
                  "box_max": float(box.max())}
        ev = pd.DataFrame([common | r for r in measure_nullity(net, "events", center,
                                                               {"method": "auto"}, 0)])
        ev["events"] = True
        grid = pd.DataFrame([common | r for r in measure_nullity(
            net, grid_sizes(box, step).tolist(), center, {"method": "auto"}, 0)])
        converted = D.events_on_grid(ev, step).sort_values("size").reset_index(drop=True)
        pd.testing.assert_frame_equal(converted[cols], grid[cols], check_dtype=False)
        # the exact thresholds and R0 read from either table agree
        a, b = D.sweep_lengths(converted).iloc[0], D.sweep_lengths(grid).iloc[0]
        assert a.R0 == b.R0 and a.R0_grid == b.R0_grid and a.R0_nominal == b.R0_nominal


def test_gamma_slopes_in_3d_are_slopes_in_the_face_area():
    """In 3D gamma is a surface term, ~ R^2: the slope is in R^2, and the same rows read as
    2D would give a slope in R that grows with the sizes used."""
    rows = []
    for dphi, P in ((0.01, 2e-3), (0.1, 3e-2)):
        c = 0.5 * P**-0.1
        R = np.arange(1, 10, dtype=float)
        rows.append(sweep_rows(2048, 1, dphi, P, np.append(c * R**2 + 7, 99),
                               np.append(np.zeros(R.size), 0), L=14.4))
    df = pd.concat(rows).assign(dim=3)
    g = D.gamma_slopes(df, 2048)
    assert np.allclose(g["slope"][0], [0.5 * 3e-2**-0.1, 0.5 * 2e-3**-0.1][::-1])
    flat = D.gamma_slopes(df.assign(dim=2), 2048)["slope"][0]
    assert np.allclose(flat / g["slope"][0], 2 * 5.5)  # d(R^2)/dR at the mean size


def test_nominal_counting_model_has_d_rows_per_grain():
    df = pd.DataFrame({"n": 512, "seed": 1, "dphi": 0.01, "size": [4.0, 6.0],
                       "whole": False, "n_contacts": [100, 400], "n_grains": [30, 90],
                       "nullity": [0, 40], "box_max": 9.1})
    two = D.counting_model(df.assign(dim=2), 512)
    three = D.counting_model(df.assign(dim=3), 512)
    assert np.allclose(two["C_model_nominal"], [0.5 * (1 + 60 / 100), 0.5 * (1 + 180 / 400)])
    assert np.allclose(three["C_model_nominal"], [0.5 * (1 + 90 / 100), 0.5 * (1 + 270 / 400)])
    assert np.allclose(three["C_model"], [1.0, 1 - 40 / 800])  # from the true rank: any d
    with pytest.raises(ValueError, match="mixes dimensions"):
        D.table_dim(pd.concat([df.assign(dim=2), df.assign(dim=3)]))
