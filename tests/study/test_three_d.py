"""Studies of sphere packings: ``dim = 3`` in ``[packings]``."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.errors import StudyError
from rigidpts.study import run_study
from rigidpts.study.spec import canonical_study, parse_spec
from rigidpts.study.tasks import center_fractions, expand

BASE = {"n": [64], "seeds": 2, "dphi": [0.01, 0.1], "jamming_tol": 1e-4}


def test_two_d_studies_keep_their_ids_and_3d_gets_its_own():
    two = parse_spec({"packings": BASE, "measure": {"nullity": {}}})
    same = parse_spec({"packings": {**BASE, "dim": 2}, "measure": {"nullity": {}}})
    three = parse_spec({"packings": {**BASE, "dim": 3}, "measure": {"nullity": {}}})
    ids = [{t.id for t in sum(expand(s), [])} for s in (two, same, three)]
    assert ids[0] == ids[1] and not ids[0] & ids[2]
    assert canonical_study(two) == canonical_study(same) != canonical_study(three)
    assert two.large_fraction == pytest.approx(1 / 3) and three.large_fraction == 0.5
    assert all(t.inputs["dim"] == 3 for t in expand(three)[0])


@pytest.mark.parametrize("bad", [1, 4, "3", True])
def test_bad_dimensions_are_refused(bad):
    with pytest.raises(StudyError, match="packings.dim"):
        parse_spec({"packings": {**BASE, "dim": bad}})


def test_centres_have_one_coordinate_per_dimension():
    two, three = center_fractions(0, 64, 1, 3), center_fractions(0, 64, 1, 3, dim=3)
    assert two[0] == [0.5, 0.5] and three[0] == [0.5, 0.5, 0.5]
    assert all(len(c) == 3 and all(0 <= u < 1 for u in c) for c in three)
    assert two == center_fractions(0, 64, 1, 3, dim=2)  # 2D centres as before


def test_a_3d_study_runs_and_its_rows_are_3d(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text('name = "t"\n[packings]\nn = [64]\nseeds = 2\ndim = 3\n'
                    'dphi = [0.01, 0.1]\njamming_tol = 1e-4\n[boundaries]\ncenters = 2\n'
                    '[measure.nullity]\n')
    run_study(path, tmp_path / "s", workers=1, progress=False)
    from rigidpts.scaling.data import load_tables

    _, tables = load_tables(tmp_path / "s")
    pk, null = tables["packing"], tables["nullity"]
    # the isostatic count of a periodic 3D packing: z_iso = 2 (3 (N' - 1) + 1) / N'
    n_prime = pk["n"] - pk["rattlers"]
    assert np.allclose(pk["z_iso"], 2 * (3 * (n_prime - 1) + 1) / n_prime)
    assert (pk["dz"] > 0).all() and (pk["residual"] < 1e-10).all()
    # nominal dn = n - 3 m, and the whole system has the 6 stress rows (xx .. yz) too
    stress = np.where(null["whole"], 6, 0)
    assert (null["nominal_nullity"] == null["n_contacts"] - 3 * null["n_grains"]
            - stress).all()
    whole = null[null["whole"]]
    # its true nullity exceeds the nominal count by the 3 translations (rigid motions)
    assert (whole["nullity"] - whole["nominal_nullity"] == 3).all()
