"""docs/reproduction/refit.py: the committed compact table is enough for every R0 row of
the systematics table (its refit of the baseline equals the committed report), and the
committed rows are what the current library computes from it."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[2] / "docs" / "reproduction"


@pytest.fixture(scope="module")
def refit():
    spec = importlib.util.spec_from_file_location("refit", ROOT / "refit.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_committed_rows_are_the_refit_of_the_committed_table(refit):
    rep, tables = refit.load_report(ROOT)
    assert set(tables) == {"compress", "decompress"}
    rows, check = refit.refit_rows(rep, tables, n_boot=20)  # values only: few resamples
    was, now = check["baseline"]
    assert now == pytest.approx(was, rel=1e-12)  # the CSV's baseline is the store's
    committed = {r["choice"]: r for r in rep["systematics"]}
    assert [r["choice"] for r in rows] == list(committed)
    for r in rows:
        for q in ("nu", "nu_nominal"):
            if "reason" not in r:
                assert r[q]["value"] == pytest.approx(committed[r["choice"]][q]["value"],
                                                      rel=1e-12), (r["choice"], q)
    paper = {r["choice"]: r for r in rows if r["choice"].startswith("the paper's")}
    n_pts = sorted(r["nu"]["n_points"] for r in paper.values())
    assert n_pts == [17, 18]  # 18 dphi; the paper's first number leaves out 0.001
