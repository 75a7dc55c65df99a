"""Figures of the report: the dphi colour legend."""

from __future__ import annotations

import numpy as np

import rigidpts.scaling.figures as figures
from rigidpts.scaling.report import Analysis


def test_correlation_figure_has_a_dphi_colour_legend(tmp_path, monkeypatch):
    saved = []
    monkeypatch.setattr(figures, "_save", lambda fig, outdir, name: saved.append(fig) or [])
    rng = np.random.default_rng(0)
    dphis = np.array([0.001, 0.01, 0.1])
    sizes = np.array([2.0, 4.0, 6.0, 8.0])
    an = Analysis("s", str(tmp_path), 0, 0, 0)
    an.correlation = {64: {"dphis": dphis, "sizes": sizes, "keys": sizes,
                           "C": 1 - 0.01 * rng.random((2, 3, 4)), "whole": False,
                           "P": rng.random((2, 3)), "eta_bar2": rng.random((2, 3, 4))}}
    figures.fig_correlation(an, tmp_path)
    fig = saved[0]
    assert len(fig.axes) == 3  # two panels and the colour bar
    bar = fig.axes[-1]
    assert "delta" in bar.get_ylabel()
    lo, hi = sorted(bar.get_ylim())
    assert np.isclose(lo, dphis.min()) and np.isclose(hi, dphis.max())
    assert not hasattr(figures, "FIGURES")  # dead code removed
