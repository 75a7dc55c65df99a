"""The report's C(R) averages: regions that failed the reliability checks enter no
average and are counted, rows averaged over few packings are marked, and the connected
C - q0 has the standard error of a difference fully correlated within each packing."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rigidpts.scaling import data as D
from rigidpts.scaling.report import correlation_table


def store_rows(C_region, q0, reliable=None, L=12.0, R=3.0):
    """Correlation rows of one dphi: per packing one region of side R and the whole
    system (size L)."""
    rows = []
    for s, (c, q) in enumerate(zip(C_region, q0, strict=True)):
        ok = True if reliable is None else bool(reliable[s])
        rows.append({"n": 64, "seed": s, "dphi": 0.01, "size": R, "box_max": L,
                     "pressure": 1e-3, "C": c, "eta_bar2": 1 - c, "reliable": ok})
        rows.append({"n": 64, "seed": s, "dphi": 0.01, "size": L, "box_max": L,
                     "pressure": 1e-3, "C": q, "eta_bar2": 1 - q, "reliable": True})
    return pd.DataFrame(rows)


def test_unreliable_regions_enter_no_average_and_are_counted():
    C = np.array([0.90, 0.92, 0.10, 0.91, 0.89, 0.93])  # packing 2: a failed run
    ok = np.array([True, True, False, True, True, True])
    c = D.correlation_points(store_rows(C, np.full(6, 0.8), ok), 64)
    t = correlation_table(c, 64)
    region = t[~t["whole"]].iloc[0]
    assert region["C"] == pytest.approx(C[ok].mean())
    assert region["packings"] == 5 and region["unreliable"] == 1
    assert region["connected"] == pytest.approx((C[ok] - 0.8).mean())
    assert c["n_unreliable"] == 1 and c["n_sampled"] == 12
    # without a reliable column every sampled region counts
    legacy = D.correlation_points(store_rows(C, np.full(6, 0.8)).drop(columns="reliable"), 64)
    assert np.nanmean(legacy["C"][:, 0, 0]) == pytest.approx(C.mean())


def test_rows_averaged_over_few_packings_are_marked():
    C = np.full((10, 1, 3), 0.9)
    C[3:, 0, 1] = np.nan      # 3 of 10 packings: fewer than half
    C[6:, 0, 2] = np.nan      # 6 of 10
    c = {"dphis": np.array([0.01]), "sizes": np.array([2.0, 20.0, 9.0]), "whole": False,
         "P": np.full((10, 1), 1e-3), "C": C, "eta_bar2": 1 - C}
    t = correlation_table(c, 64)
    assert t["packings"].tolist() == [10, 3, 6]
    assert t["few_packings"].tolist() == [False, True, False]
    big = np.full((40, 1, 2), 0.9)
    big[4:, 0, 1] = np.nan     # 4 packings: below the absolute minimum too
    assert D.few_packings(big).tolist() == [[False, True]]


def test_connected_se_treats_q0_as_fully_correlated_within_a_packing():
    """C_p = a + x_p + e_p, q0_p = b + x_p: Var(C - q0) = Var(e) whatever Var(x). The SE
    of C and of q0 added in quadrature would be ~ sqrt(2) sd(x) / sqrt(n) instead."""
    rng = np.random.default_rng(7)
    n, sx, se = 400, 0.05, 0.004
    x = rng.normal(0, sx, n)
    C = 0.9 + x + rng.normal(0, se, n)
    q0 = 0.8 + x
    t = correlation_table(D.correlation_points(store_rows(C, q0), 64), 64)
    region, whole = t[~t["whole"]].iloc[0], t[t["whole"]].iloc[0]
    assert region["connected_se"] == pytest.approx(np.std(C - q0, ddof=1) / np.sqrt(n))
    assert region["connected_se"] == pytest.approx(se / np.sqrt(n), rel=0.15)
    quadrature = np.hypot(region["C_se"], whole["C_se"])
    assert quadrature > 10 * region["connected_se"]
    # anti-correlated fluctuations add instead: sd(C - q0) = 2 sd(x)
    t = correlation_table(D.correlation_points(store_rows(0.9 + x, 0.8 - x), 64), 64)
    assert t[~t["whole"]].iloc[0]["connected_se"] == pytest.approx(2 * sx / np.sqrt(n),
                                                                   rel=0.15)


def test_g_fit_leaves_out_rows_of_few_packings():
    """A size present in 2 of 12 packings (the largest boxes) does not enter G(y)."""
    from rigidpts.scaling.report import Analysis, _correlation

    rng = np.random.default_rng(3)
    rows = []
    for s in range(12):
        for d in (0.01, 0.03, 0.1):
            P = 0.4 * d
            for R in (2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0) + ((10.0,) if s < 2 else ()):
                y = R * np.sqrt(P)
                eta = 30.0 * np.exp(-((0.5 / y) ** 0.9)) / np.sqrt(P)
                rows.append({"n": 64, "seed": s, "dphi": d, "size": R, "box_max": 12.0,
                             "pressure": P, "C": 0.9, "reliable": True,
                             "eta_bar2": eta * np.exp(rng.normal(0, 0.02))})
    an = Analysis("s", "o", 0, 0, 0)
    _correlation(an, pd.DataFrame(rows), None, n_boot=20, seed=0)
    assert an.fits["G"].n_points == 3 * 8  # not 3 * 9: R = 10 is in 2 of 12 packings
    q = {x["name"]: x for x in an.quantities}
    assert q["alpha"]["few_packing_points"] == 3 and q["alpha"]["unreliable_regions"] == 0
