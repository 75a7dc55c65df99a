"""The verdicts of docs/reproducing.md say only what its numbers show: a row whose interval
under the paper's choices is disjoint from the paper's says "no", and nothing in it "yes"."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "reproducing.md"
NUMBER = r"([0-9.]+)"


def _nu_rows() -> list[list[str]]:
    text = DOC.read_text()
    table = text.split("## The paper's numbers, side by side", 1)[1]
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in table.splitlines() if line.startswith("| `nu`")]
    return [r for r in rows if re.fullmatch(r"`nu`( \(.*\)| with .*)", r[0])]


def test_nu_verdicts_follow_the_intervals():
    rows = _nu_rows()
    assert len(rows) >= 2  # nu without and with dphi = 0.001
    for quantity, paper, ours, *_, verdict in rows:
        value, err = map(float, re.match(NUMBER + r" \+- " + NUMBER, paper).groups())
        lo, hi = map(float, re.search(r"\[" + NUMBER + ", " + NUMBER + r"\]", ours).groups())
        disjoint = hi < value - err or lo > value + err
        assert verdict.startswith("**no**") == disjoint, (quantity, verdict)
        if disjoint:  # no second, more favourable reading in the same cell
            assert "yes" not in verdict.lower(), (quantity, verdict)


def test_paper_choices_column_is_the_reports_paper_rows():
    """The "paper's choices" column is the committed decompress report's rows of that name,
    with and without dphi = 0.001, value and interval to the printed digits."""
    import json

    report = json.loads((DOC.parent / "reproduction" / "decompress" / "report.json")
                        .read_text())
    paper = {s["choice"]: s["nu"] for s in report["systematics"]
             if s["choice"].startswith("the paper's choices")}
    rows = _nu_rows()
    for row, choice in zip(rows, ["the paper's choices (dphi = 0.001 left out)",
                                  "the paper's choices with dphi = 0.001"], strict=False):
        got = paper[choice]
        printed = f"{got['value']:.3f} [{got['ci_low']:.3f}, {got['ci_high']:.3f}]"
        assert row[2].startswith(printed), (row[2], printed)


def test_window_and_collapse_tables_are_the_committed_results():
    """The alpha-window and collapse rows of "The scaling function and the connected
    correlation" are connected.json's values at N = 900 and 300, to the printed digits."""
    import json

    res = {r["n"]: r for r in json.loads((DOC.parent / "reproduction" / "connected" /
                                          "connected.json").read_text())}
    text = DOC.read_text().split("## The scaling function and the connected correlation")[1]
    text = text.split("## What is explained")[0]
    windows = {("all" if w["y_max"] == "inf" else w["y_max"]): w for w in res[900]["windows"]}
    for top in (1.5, 2, 3, 4, "all"):
        w = windows[top]
        label = "all (y <= 6)" if top == "all" else f"y <= {top:g}"
        row = next(line for line in text.splitlines() if line.startswith(f"| {label} |"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert float(cells[2].split()[0]) == pytest.approx(w["alpha"], abs=0.006), label
        assert float(cells[4]) == pytest.approx(w["chi2_dof"], abs=0.006), label
    scores = {n: {s["variant"]: s["chi2"] for s in res[n]["connected"]["collapse"]}
              for n in (300, 900)}
    assert f"| h vs `R <P>_g^1/2` | {scores[900]['h vs R P^1/2']:.2f}" in text
    assert f"| h vs `R / <R0>_g` | {scores[900]['h vs R/R0']:.2f}" in text
    assert f"| {scores[300]['h vs R/R0']:.2f} [" in text
    tail = res[900]["connected"]["tail"]
    assert f"`xi = {tail['stretched']['xi']:.2f} R0`" in text


def test_force_distribution_table_is_the_committed_result():
    """docs/sampling.md's P(f) rows are force_distribution.json's fits, to the printed
    digits."""
    import json

    data = json.loads((DOC.parent / "reproduction" / "force_distribution" /
                       "force_distribution.json").read_text())
    text = (DOC.parent / "sampling.md").read_text()
    for s in data["summaries"]:
        t, own = s["tail"], s["own_tail"]
        row = (f"| {s['dim']} | {s['N']} | {s['pairs']} | {s['smallest_P']:.1e} "
               f"(x = {s['x_max_resolved']:.1f}) | {s['smallest_plain']:.1e} | "
               f"{t['a']:.2f} [{t['a_ci'][0]:.2f}, {t['a_ci'][1]:.2f}] | {t['chi2_dof']:.2f} | "
               f"{own['a']:.2f} [{own['a_ci'][0]:.2f}, {own['a_ci'][1]:.2f}] |")
        assert row in text, row
