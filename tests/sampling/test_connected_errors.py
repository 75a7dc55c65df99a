"""The errors of the sweep averages, against synthetic records of known covariance: a
packing's q0 (and its whole-system run) is counted once, regions of one packing are
clustered."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.sampling.correlation import RegionSample, _summarize

SIZE = 6.0


def _rec(packing: int, C: float, C_se: float, eb: float = 0.1, eb_se: float = 0.01,
         whole: bool = False, size: float = SIZE, model: float = 0.95) -> RegionSample:
    return RegionSample(
        packing=packing, center=(0.0, 0.0), size=size, n_contacts=10, n_grains=5,
        nullity=2, nullity_sampled=2, C=C, C_se=C_se, eta=0.1, eta_se=0.01, eta2=0.01,
        eta2_se=0.001, eta_bar2=eb, eta_bar2_se=eb_se, C_model=model, C_model_nominal=model,
        ess=1e3, rhat=1.0, reliable=True, samples=100, seconds=0.1, exact=False,
        method="chr", whole=whole)


def _q0(C: list[float], se: list[float]) -> list[dict]:
    return [{"packing": g, "C": c, "C_se": s, "reliable": True}
            for g, (c, s) in enumerate(zip(C, se, strict=True))]


def _row(records, q0):
    return _summarize(np.array([SIZE]), records, q0)[0]


def test_sampling_error_counts_each_q0_once():
    """Three regions of packing 0 and two of packing 1: var = (sum se_Ci^2 + 3^2 se_q0^2 +
    2^2 se_q1^2) / 5^2, not (sum (se_Ci^2 + se_q^2)) / 5^2 (q0's error averaged down)."""
    ses = np.array([1e-4, 2e-4, 3e-4, 1.5e-4, 2.5e-4])
    packs = [0, 0, 0, 1, 1]
    recs = [_rec(g, 0.99 - 0.001 * i, s) for i, (g, s) in enumerate(zip(packs, ses,
                                                                          strict=True))]
    q0 = _q0([0.93, 0.94], [2.9e-4, 4e-4])
    row = _row(recs, q0)
    exact = np.sqrt(np.sum(ses**2) + 3**2 * 2.9e-4**2 + 2**2 * 4e-4**2) / 5
    assert row["connected_se_sampling"] == pytest.approx(exact, rel=1e-12)
    assert row["C_se_sampling"] == pytest.approx(np.sqrt(np.sum(ses**2)) / 5, rel=1e-12)
    assert row["connected"] == pytest.approx(np.mean([r.C for r in recs])
                                             - (3 * 0.93 + 2 * 0.94) / 5)


def test_issue_case_two_centres_at_c_equal_one():
    """The issue's case: two exact regions (C = 1, se 0) of one packing, q0 se 2.91e-4: the
    connected value's sampling error is q0's own, not q0's / sqrt(2)."""
    recs = [_rec(0, 1.0, 0.0), _rec(0, 1.0, 0.0)]
    row = _row(recs, _q0([0.93], [2.91e-4]))
    assert row["connected_se_sampling"] == pytest.approx(2.91e-4, rel=1e-12)
    assert row["connected_se_total"] == pytest.approx(2.91e-4, rel=1e-12)


def test_whole_system_is_one_run_per_packing():
    """Every centre's whole-system size is the packing's q0 run: C's sampling error is that
    run's, connected = 0 exactly with error 0."""
    recs = [_rec(0, 0.93, 3e-4, whole=True) for _ in range(4)]
    row = _row(recs, _q0([0.93], [3e-4]))
    assert row["C_se_sampling"] == pytest.approx(3e-4, rel=1e-12)
    assert row["C_se_total"] == pytest.approx(3e-4, rel=1e-12)  # no spread, one shared run
    assert row["connected"] == 0.0 and row["connected_se_sampling"] == 0.0
    assert row["connected_se_total"] == 0.0


def _draw_sweep(rng, mu, se, q_true, q_se, packs):
    C = mu + se * rng.standard_normal(len(mu))
    q = q_true + q_se * rng.standard_normal(len(q_true))
    return [_rec(g, c, s) for g, c, s in zip(packs, C, se, strict=True)], _q0(list(q),
                                                                            list(q_se))


def test_reported_sampling_error_matches_the_monte_carlo_spread():
    """Fixed geometry, MCMC noise only: the spread of the connected average over 4000
    repeated sweeps matches its reported sampling error (q0's noise dominates here)."""
    rng = np.random.default_rng(1)
    packs = np.array([0, 0, 0, 0, 1, 1])
    mu = np.linspace(0.96, 0.99, 6)
    se = np.full(6, 1e-4)
    q_true, q_se = np.array([0.93, 0.935]), np.array([4e-4, 3e-4])
    vals, reported = [], []
    for _ in range(4000):
        recs, q0 = _draw_sweep(rng, mu, se, q_true, q_se, packs)
        row = _row(recs, q0)
        vals.append(row["connected"])
        reported.append(row["connected_se_sampling"])
    assert np.std(vals, ddof=1) == pytest.approx(reported[0], rel=0.05)
    assert np.ptp(reported) < 1e-15  # the propagated error does not depend on the draw


@pytest.mark.parametrize(("n_packings", "packing_sd"), [(1, 0.0), (4, 2e-3)])
def test_reported_total_error_matches_the_monte_carlo_spread(n_packings, packing_sd):
    """Random geometry: a packing effect shared by its regions (with one packing it cannot
    be seen, so none), a centre effect (sd 1e-3), MCMC noise (1e-4) and a q0 per packing
    (noise 1.5e-3, the packing effect in it too). Over 4000 sweeps, the mean reported
    se_total^2 matches the variance of the average, for C and the connected function."""
    rng = np.random.default_rng(2)
    centres = 3 if n_packings > 1 else 6
    packs = np.repeat(np.arange(n_packings), centres)
    se = np.full(len(packs), 1e-4)
    out = {"C": [], "connected": [], "C_se_total": [], "connected_se_total": []}
    for _ in range(4000):
        b = packing_sd * rng.standard_normal(n_packings)
        mu = 0.97 + b[packs] + 1e-3 * rng.standard_normal(len(packs))
        q_se = np.full(n_packings, 1.5e-3)
        recs, q0 = _draw_sweep(rng, mu, se, 0.93 + b, q_se, packs)
        row = _row(recs, q0)
        for k in out:
            out[k].append(row[k])
    for k in ("C", "connected"):
        var = np.var(out[k], ddof=1)
        assert np.mean(np.square(out[f"{k}_se_total"])) == pytest.approx(var, rel=0.12), k
