"""``PAPER_CHOICES`` follows the paper's text: ln <R0>_g against ln <P>_g, geometry averages
at fixed dphi, grid R0, decompression, and dphi = 0.001 left out by name (not by a
saturation threshold); the paper's second number (with dphi = 0.001) is a row of its own."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.errors import ParameterError
from rigidpts.scaling.choices import (
    PAPER_CHOICES,
    PAPER_WITH_LOWEST,
    Choices,
    binned,
    r0_exponent,
)
from rigidpts.scaling.fits import geometry_average
from rigidpts.scaling.systematics import PAPER_ROWS, variants
from tests.scaling.test_choices import DPHIS, ensemble


def test_the_paper_leaves_out_dphi_0001_by_name_not_by_threshold():
    ch = PAPER_CHOICES
    assert (ch.x, ch.average, ch.r0, ch.protocol) == ("pressure", "dphi", "grid", "decompress")
    # 70 % of the lowest dphi at L (below a 0.9 threshold): the paper still leaves it out
    df = ensemble(saturate=(0, 0.7))
    fit, frac = r0_exponent(df, 900, ch, n_boot=50)
    assert frac[0] == pytest.approx(0.7)
    assert not fit.points[0] and fit.points[1:].all() and fit.n_points == len(DPHIS) - 1
    # a dphi other than 0.001 almost all at L is not left out: there is no threshold
    df = ensemble(saturate=(1, 0.95))
    fit, frac = r0_exponent(df, 900, ch, n_boot=50)
    assert frac[1] > 0.9 and fit.points[1] and not fit.points[0]


def test_the_papers_second_number_includes_dphi_0001_whatever_its_saturation():
    df = ensemble(saturate=(0, 0.95))
    with_low, _ = r0_exponent(df, 900, PAPER_WITH_LOWEST, n_boot=50)
    without, _ = r0_exponent(df, 900, PAPER_CHOICES, n_boot=50)
    assert with_low.points.all() and with_low.n_points == without.n_points + 1
    assert PAPER_WITH_LOWEST == PAPER_CHOICES.changed(exclude_dphi=())
    labels = [r[0] for r in PAPER_ROWS]
    assert len(set(labels)) == 2 and "0.001" in labels[1]


def test_exclude_dphi_applies_to_every_average():
    df = ensemble()
    ch = Choices(exclude_dphi=[0.002, 0.1])
    assert ch.exclude_dphi == (0.002, 0.1)
    fit, _ = r0_exponent(df, 900, ch, n_boot=20)
    assert fit.n_points == len(DPHIS) - 2 and not fit.points[[1, -1]].any()
    st, _ = r0_exponent(df, 900, ch.changed(average="states"), n_boot=20)
    assert st.n_points == 30 * (len(DPHIS) - 2)
    # in P bins, the named dphis' states enter no bin: the bins of the other states
    b, _ = r0_exponent(df, 900, ch.changed(average="pressure_bins"), n_boot=20)
    rest = df[~df["dphi"].isin([0.002, 0.1])]
    X = rest.pivot_table(index="seed", columns="dphi", values="pressure").to_numpy()
    Y = rest.pivot_table(index="seed", columns="dphi", values="R0").to_numpy()
    Xb, Yb = binned(X, Y, bins=12)
    x = geometry_average(Xb)
    assert np.sort(b.x[b.points]) == pytest.approx(np.sort(x[np.isfinite(x)]))


@pytest.mark.parametrize("bad", [("a",), (-0.001,), "0.001", (float("nan"),), 3])
def test_bad_exclude_dphi_is_a_parameter_error(bad):
    with pytest.raises(ParameterError, match="exclude_dphi"):
        Choices(exclude_dphi=bad)


def test_variant_rows_have_distinct_labels_and_choices():
    rows = variants(Choices(), ("compress", "decompress"))
    labels = [r[0] for r in rows]
    assert len(labels) == len(set(labels))
    chosen = [r[1] for r in rows if r[1] is not None]
    assert len(chosen) == len(set(chosen))  # no two rows compute the same fit
    assert PAPER_CHOICES in chosen and PAPER_WITH_LOWEST in chosen
