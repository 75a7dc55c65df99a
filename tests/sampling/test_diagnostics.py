"""Error analysis on series with known answers (AR(1): tau = (1 + phi) / (1 - phi))."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.sampling.diagnostics import (
    autocorrelation,
    batch_means_se,
    integrated_time,
    split_rhat,
    summarize,
)


def ar1(phi: float, shape: tuple[int, int], seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    noise = rng.normal(size=shape) * np.sqrt(1 - phi**2)
    x = np.empty(shape)
    x[:, 0] = rng.normal(size=shape[0])  # stationary start
    for t in range(1, shape[1]):
        x[:, t] = phi * x[:, t - 1] + noise[:, t]
    return x


@pytest.mark.parametrize("method", ["sokal", "geyer"])
@pytest.mark.parametrize("phi", [0.0, 0.5, 0.9])
def test_tau_of_ar1(phi, method):
    x = ar1(phi, (4, 40000), seed=1)
    exact = (1 + phi) / (1 - phi)
    assert integrated_time(x, method) == pytest.approx(exact, rel=0.12)


def test_autocorrelation_starts_at_one_and_matches_ar1():
    rho = autocorrelation(ar1(0.7, (4, 20000), seed=2))
    assert rho[0] == 1.0
    assert rho[1] == pytest.approx(0.7, abs=0.02)
    assert rho[3] == pytest.approx(0.7**3, abs=0.03)


def test_se_is_calibrated_over_replicas():
    phi, z = 0.8, []
    for seed in range(200):
        e = summarize(ar1(phi, (4, 500), seed=100 + seed))
        z.append(e.mean / e.se)  # exact mean 0
    z = np.array(z)
    assert abs(z.mean()) < 0.25
    assert 0.8 < z.std() < 1.25


def test_batch_means_agree_with_tau_se():
    x = ar1(0.9, (4, 40000), seed=3)
    e = summarize(x)
    assert batch_means_se(x) == pytest.approx(e.se, rel=0.3)
    assert e.se_batch == batch_means_se(x)


def test_split_rhat():
    x = ar1(0.5, (4, 4000), seed=4)
    assert split_rhat(x) == pytest.approx(1.0, abs=0.01)
    assert split_rhat(x + np.array([0, 0, 0, 1.0])[:, None]) > 1.05
    drift = x + np.linspace(0, 2, x.shape[1])[None, :]  # one chain trending: halves differ
    assert split_rhat(drift) > 1.1


def test_block_means_keep_ess_in_states():
    phi = 0.9
    x = ar1(phi, (4, 64000), seed=5)
    tau = (1 + phi) / (1 - phi)
    for b in (1, 16, 256):
        blocks = x.reshape(4, -1, b).mean(axis=2)
        e = summarize(blocks, block=b, state_var=float(x.var()))
        assert e.ess == pytest.approx(x.size / tau, rel=0.25), b
        assert e.tau == pytest.approx(tau, rel=0.25), b


def test_reliability_flag():
    assert not summarize(ar1(0.99, (4, 500), seed=6)).reliable
    assert summarize(ar1(0.5, (4, 5000), seed=7)).reliable


def test_bad_input():
    with pytest.raises(ValueError):
        integrated_time(np.zeros((2, 2, 2)))
    with pytest.raises(ValueError):
        integrated_time(np.ones((2, 10)), method="nope")
