"""Umbrella sampling of one contact's force: on the simplex {f >= 0 : sum f = 1} the
marginal of f_1 is (n - 1)(1 - f)^(n - 2) and the window free energies are
-ln 1F1(1; n; n lambda), both exact; MBAR and the tail fit on closed-form cases."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import hyp1f1

from rigidpts.errors import ParameterError
from rigidpts.sampling.umbrella import (
    mbar_weights,
    sample_windows,
    stretched_tail,
    umbrella_marginal,
    window_terms,
)

N = 6
LAMBDAS = np.array([0.0, 1.0, 2.0, 3.0, 4.0])


@pytest.fixture(scope="module")
def simplex_windows():
    A, b, f0 = np.ones((1, N)), np.array([1.0]), np.full(N, 1.0 / N)
    return sample_windows(A, b, f0, 0, LAMBDAS, steps=8000, chains=8, seed=3)


def exact_bins(edges):
    """The marginal of x = f / fbar = N f, averaged over each bin."""
    lo, hi = edges[:-1] / N, edges[1:] / N
    return ((1 - lo) ** (N - 1) - (1 - hi) ** (N - 1)) / (edges[1:] - edges[:-1])


def test_the_joined_windows_are_the_exact_marginal_far_into_its_tail(simplex_windows):
    edges = np.linspace(0, 6, 31)
    m = umbrella_marginal(simplex_windows, LAMBDAS, 1.0 / N, edges, n_boot=40)
    exact = exact_bins(edges)
    z = (m.density - exact) / m.se
    assert np.all(np.abs(z) < 4), z.round(1)
    # 5e-5 of the peak: the plain window has no sample there, the joined one is within 30 %
    deep = m.centers > 5.4
    assert np.all(np.isnan(m.plain[deep]))
    assert np.allclose(m.density[deep][:1], exact[deep][:1], rtol=0.3)
    # the windows' free energies: Z_k / Z_0 = E_0 exp(lambda x) = 1F1(1; N; N lambda)
    exact_free = -np.log(hyp1f1(1.0, N, N * LAMBDAS))
    assert np.allclose(m.free, exact_free - exact_free[0], atol=0.1)


def test_every_window_keeps_the_polytope(simplex_windows):
    for w in simplex_windows:
        assert np.all(w >= -1e-12) and np.all(w <= 1 + 1e-12)
    means = [float(w.mean()) for w in simplex_windows]
    assert all(a < b for a, b in zip(means, means[1:], strict=False))  # each pushes further


def test_mbar_with_one_window_is_the_plain_histogram():
    x = np.random.default_rng(1).exponential(1.0, 1000)
    w, f = mbar_weights(x, np.array([1000]), np.array([0.0]), 1.0)
    assert np.allclose(w, 1e-3) and f.tolist() == [0.0]


def test_tail_fit_recovers_the_exponent_and_refuses_too_few_bins():
    x = np.linspace(0.2, 5, 25)
    p = 1.3 * np.exp(-1.7 * x**0.9)
    f = stretched_tail(x, p, 0.03 * p, n_boot=60)
    assert f.a == pytest.approx(0.9, rel=1e-6) and f.c == pytest.approx(1.7, rel=1e-6)
    assert f.a_ci[0] < 0.9 < f.a_ci[1]
    few = stretched_tail(x[:5], p[:5], 0.03 * p[:5], x_min=1.0)
    assert few.reason and np.isnan(few.a)


def test_bad_windows_are_refused():
    with pytest.raises(ParameterError, match="lambda = 0"):
        umbrella_marginal([np.ones((2, 3))], [1.0], 1.0, np.linspace(0, 1, 3))
    with pytest.raises(ParameterError, match="contact"):
        window_terms([1.0, 2.0], 5, 1.0)
    with pytest.raises(ParameterError, match="single network"):   # A f = b fixes f
        sample_windows(np.eye(2), [1.0, 2.0], [1.0, 2.0], 0, [0.0, 1.0], steps=10)


def test_the_docs_worked_example_runs_and_agrees_with_the_exact_density(capsys):
    """docs/sampling.md's simplex example: every printed row's umbrella density is within
    4 errors of the exact bin mean, and the exact column is the one printed in the docs."""
    import re
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "sampling.md").read_text()
    part = doc.split("Worked example, the simplex")[1]
    code = part.split("```python\n")[1].split("```")[0]
    exec(compile(code, "sampling.md", "exec"), {})
    rows = re.findall(r"x = ([0-9.]+)  umbrella ([0-9.e+-]+) \+- ([0-9.e+-]+)  exact "
                      r"([0-9.e+-]+)", capsys.readouterr().out)
    assert len(rows) == 12
    for x, p, se, exact in rows:
        assert abs(float(p) - float(exact)) < 4 * float(se), (x, p, se, exact)
    shown = re.findall(r"x = ([0-9.]+) .*exact ([0-9.e+-]+)", doc.split(
        "Output (the first and the last four rows):")[1].split("The plain window")[0])
    got = {x: e for x, _, _, e in rows}
    assert shown and all(got[x] == e for x, e in shown)
