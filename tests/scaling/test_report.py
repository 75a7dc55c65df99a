"""The report's notes, its JSON conversion and its place in the library (below the CLI)."""

from __future__ import annotations

import ast
import inspect

import numpy as np
import pytest

import rigidpts.scaling.figures as figures
import rigidpts.scaling.report as report
from rigidpts.scaling.report import OURS, PAPER, Analysis


def _imports(module) -> set[str]:
    tree = ast.parse(inspect.getsource(module))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return names


def test_the_scaling_package_does_not_import_the_cli():
    for module in (report, figures):
        assert not {m for m in _imports(module) if m.startswith("rigidpts.cli")}, module


def test_note_describes_our_fit_and_paper_note_the_papers():
    for name in ("nu", "mu", "G0", "dz_exponent"):
        q = report._quantity(name, 0.4, 0.3, 0.5, 5, N=900)
        assert q["note"] == OURS[name] and q["note"] != PAPER[name][2]
        assert q["paper_note"] == PAPER[name][2]
        assert list(q)[:8] == ["name", "value", "ci_low", "ci_high", "paper", "n_points",
                               "paper_pm", "note"]
    assert "R0" in OURS["nu"] and "saturated" in OURS["nu"]
    assert set(OURS) == set(PAPER)


def test_report_json_file_is_valid_json(tmp_path):
    import json

    an = Analysis("s", str(tmp_path), 0, 0, 0)
    an.quantities = [report._quantity("nu", float("nan")), report._quantity("mu", np.inf)]
    paths = report.write_report(an, tmp_path / "out", figures=False)
    data = json.loads(paths[0].read_text())  # no NaN / Infinity tokens
    assert [q["value"] for q in data["quantities"]] == [None, None]
    assert "How rigidpts fits" in paths[1].read_text()


def test_correlation_table_averages_over_packings():
    C = np.array([[[1.0, 0.8, 0.6]], [[1.0, 0.6, np.nan]]])  # 2 packings, 1 dphi, 3 sizes
    c = {"dphis": np.array([0.01]), "sizes": np.array([2.0, 4.0, 10.3]), "whole": True,
         "P": np.array([[1e-3], [3e-3]]), "C": C, "eta_bar2": 1 - C}
    t = report.correlation_table(c, 30)
    assert t["size"].tolist() == [2.0, 4.0, 10.3] and t["whole"].tolist() == [False, False, True]
    assert t["C"].tolist() == [1.0, 0.7, 0.6] and t["packings"].tolist() == [2, 2, 1]
    assert t["C_se"].iloc[1] == np.std([0.8, 0.6], ddof=1) / np.sqrt(2)
    assert np.isnan(t["C_se"].iloc[2]) and t["pressure"].iloc[0] == 2e-3


@pytest.mark.parametrize("dim", [2, 3])
def test_nominal_count_fit_recovers_bulk_and_surface_coefficients(dim):
    """dn_nom = a R^d P^1/2 - b R^(d-1) exactly: the fit returns a and b in either d."""
    import pandas as pd

    from rigidpts.scaling.report import _dn_quadratic

    rows = []
    for seed in (1, 2, 3):
        for P in (1e-3, 4e-3, 2e-2):
            for R in (2.0, 3.0, 5.0, 8.0):
                rows.append({"n": 900, "seed": seed, "dphi": P / 0.3, "size": R,
                             "pressure": P, "whole": False, "wraps": False, "dim": dim,
                             "nominal_nullity": 40 * R**dim * P**0.5 - 7 * R ** (dim - 1)})
    an = Analysis("s", "o", 0, 0, 0, dim=dim)
    an.headline_n = 900
    _dn_quadratic(an, pd.DataFrame(rows), n_boot=100, seed=0)
    assert an.fits["dn_nominal"] == pytest.approx((40.0, 7.0), rel=1e-9)
