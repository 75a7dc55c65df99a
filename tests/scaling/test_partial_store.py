"""A bootstrap over packings needs packings: below MIN_PACKINGS a fit has a value and no
interval (never a zero-width one), and the report of an incomplete store says so."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rigidpts.scaling.choices import states_fit
from rigidpts.scaling.collapse import fss_exponent
from rigidpts.scaling.fits import (
    MIN_PACKINGS,
    exponent_fit,
    stretched_exponential,
    stretched_fit,
)


def power_law(packings, seed=1):
    rng = np.random.default_rng(seed)
    P = np.exp(rng.uniform(-8, -2, (packings, 1))) * np.logspace(0, 2, 8)
    return P, 2.0 * P**-0.45 * np.exp(rng.normal(0, 0.1, P.shape))


@pytest.mark.parametrize("k", [1, 2, MIN_PACKINGS - 1])
def test_few_packings_give_no_interval(k):
    P, R0 = power_law(k)
    for fit in (exponent_fit(P, R0, n_boot=100), states_fit(P, R0, np.ones(P.shape, bool),
                                                            n_boot=100)):
        assert math.isfinite(fit.value) and fit.n_packings == k
        assert all(math.isnan(c) for c in fit.ci)
        assert f"{k} packing" in fit.ci_reason and str(MIN_PACKINGS) in fit.ci_reason


def test_enough_packings_give_an_interval_around_the_exponent():
    P, R0 = power_law(MIN_PACKINGS + 15)
    fit = exponent_fit(P, R0, n_boot=200)
    assert fit.ci[0] < 0.45 < fit.ci[1] and fit.ci[1] > fit.ci[0] and not fit.ci_reason


def test_rows_without_data_at_the_points_are_not_packings():
    """A partial store: 40 seeds, one of them measured. The bootstrap would resample
    39 empty rows and return the single packing's slope as a zero-width interval."""
    P, R0 = power_law(40)
    P[1:], R0[1:] = np.nan, np.nan
    fit = exponent_fit(P, R0, n_boot=100)
    assert fit.n_packings == 1 and math.isnan(fit.ci[0]) and fit.ci_reason
    assert fit.value == pytest.approx(exponent_fit(P[:1], R0[:1], n_boot=10).value)


def test_stretched_and_collapse_fits_need_packings_too():
    rng = np.random.default_rng(2)
    y = np.tile(np.linspace(0.5, 6, 25), (2, 1))
    G = stretched_exponential(y, 30.0, 2.0, 0.9) * np.exp(rng.normal(0, 0.05, y.shape))
    f = stretched_fit(y, G, n_boot=30)
    assert math.isfinite(f.alpha) and math.isnan(f.ci["alpha"][0]) and f.ci_reason
    data = []
    for L in (5.0, 10.0):
        P = np.logspace(-4, -1, 6) * np.exp(rng.normal(0, 0.05, (2, 6)))
        data.append((L, P, L * (1 + (L ** (1 / 0.46) * P) ** 0.92) ** -0.5))
    res = fss_exponent(data, n_boot=20)
    assert math.isfinite(res.nu) and math.isnan(res.ci[0]) and "2 packings" in res.ci_reason


STUDY = """\
name = "tiny"
[packings]
n = [24]
seeds = 6
dphi = [0.01, 0.03, 0.1]
jamming_tol = 1e-4
[boundaries]
sizes = "events"
centers = 1
[measure.nullity]
"""


def test_report_of_an_incomplete_store_says_so_at_the_top(tmp_path):
    from rigidpts.scaling.report import analyze, report_json, report_markdown
    from rigidpts.study import run_study

    (tmp_path / "tiny.toml").write_text(STUDY)
    run_study(tmp_path / "tiny.toml", tmp_path / "store", workers=1, progress=False,
              max_tasks=3)
    an = analyze(tmp_path / "store", n_boot=30, systematics=False)
    lines = report_markdown(an).splitlines()
    assert lines[2].startswith(f"**Incomplete store: {an.tasks_done} of {an.tasks_total} "
                               "tasks done**") and an.tasks_done < an.tasks_total
    assert "packing 1 of 6" in lines[2]
    data = json.loads(json.dumps(report_json(an)))
    assert data["complete"] is False and data["incomplete"] == lines[2]
    assert data["task_tables"]["packing"] == {"done": 1, "total": 6, "failed": 0}
    fitted = [q for q in data["quantities"] if q["value"] is not None and
              q["name"] in ("nu_with_saturated", "mu", "dz_exponent")]
    assert fitted  # one packing fits, but gives no interval
    for q in fitted:
        assert q["ci_low"] is None and q["ci_high"] is None and "1 packing" in q["ci_reason"]


STUDY_C = """\
name = "tiny-c"
[packings]
n = [30]
seeds = 3
dphi = [0.03, 0.1]
jamming_tol = 1e-4
[boundaries]
sizes = "all"
centers = 1
[measure.nullity]
[measure.correlation]
n = [30]
centers = 1
target_se = 0.02
seconds = 0.05
"""


def test_report_gives_the_window_fits_and_the_connected_correlation(tmp_path):
    from rigidpts.scaling.report import analyze, report_json, report_markdown
    from rigidpts.study import run_study

    (tmp_path / "c.toml").write_text(STUDY_C)
    run_study(tmp_path / "c.toml", tmp_path / "store", workers=1, progress=False)
    an = analyze(tmp_path / "store", n_boot=20, systematics=False)
    data = json.loads(json.dumps(report_json(an)))
    assert [w["N"] for w in data["g_windows"]] == [30] * 8
    assert data["g_windows"][-1]["y_max"] == math.inf  # "all" (null in the written JSON)
    con = data["connected"]
    assert con["n"] == 30 and con["packings"] == 3
    assert {s["variant"] for s in con["collapse"]} == {
        "h vs R/R0", "C - q0 vs R/R0", "C vs R/R0", "h vs R P^1/2", "h vs R"}
    rows = con["whole_vs_largest"]
    assert [r["dphi"] for r in rows] == [0.03, 0.1]
    for r in rows:  # the jump is q0 minus C of the largest sub-region, paired per packing
        assert r["jump"] == pytest.approx(r["q0"] - r["C_R1"], abs=1e-12)
        assert r["R_1"] < r["L"]
    md = report_markdown(an)
    assert "## alpha of G(y) against the fitting window (N = 30)" in md
    assert "## The connected correlation (C - q0)/(1 - q0)" in md
