"""Frictional disks: the contact table, the columns of ``A`` with tangential forces and sliding
contacts, the counts, and the cases worked by hand in ``docs/friction.md`` (the triangle, the
2x2 and 3x3 square pieces with the gear mode, and sliding variants)."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.analysis.accounting import RegionAnalysis
from rigidpts.errors import InvalidPackingError, PackingFormatError
from rigidpts.grains import FrictionalDisks
from rigidpts.network import ContactNetwork
from rigidpts.nullity import nullity
from rigidpts.packing import ContactForces, Packing, load_packing, save_packing
from rigidpts.system import build_system
from tests.conftest import banked_packing
from tests.grains.frictional_cases import jammed_frictional, square_piece, triangle, with_forces


def _region(p: Packing):
    """Every grain of a hand-built piece interior: a square of side 12 at its centre."""
    net = ContactNetwork(p)
    return net, build_system(net, 12.0, p.positions.mean(axis=0), check=False)


def _ranks(s) -> dict[str, int]:
    return {m: nullity(s, m).nullity for m in ("numeric", "exact", "auto", "generic")}


# -- the contact table ----------------------------------------------------------------------
def test_table_stores_pairs_once_in_order_and_ft_does_not_change_with_the_ends():
    """Swapping i and j flips n and t together, so (fn, ft) is the same contact."""
    a = ContactForces([3, 1], [1, 0], fn=[2.0, 1.0], ft=[0.5, -0.25], mu=1.0)
    assert a.i.tolist() == [0, 1] and a.j.tolist() == [1, 3]
    assert a.fn.tolist() == [1.0, 2.0] and a.ft.tolist() == [-0.25, 0.5]
    assert a.mu.tolist() == [1.0, 1.0] and a.n_sliding == 0


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"fn": [-1.0, 1.0]}, "tensile"),
    ({"ft": [0.6, 0.0]}, "outside the Coulomb cone"),
    ({"i": [0, 1], "j": [1, 0]}, "listed twice"),
    ({"i": [0, 1], "j": [0, 2]}, "to itself"),
    ({"mu": [-0.1, 0.5]}, "friction coefficients"),
    ({"fn": [0.0, 1.0], "ft": [0.0, 0.0], "sliding": [True, False]}, "fn = 0"),
    ({"fn": [1.0, np.nan]}, "NaN"),
    ({"fn": [1.0]}, "2 entries"),
])
def test_bad_tables_are_clear_errors(kwargs, match):
    args = {"i": [0, 1], "j": [1, 2], "fn": [1.0, 1.0], "ft": [0.1, 0.0], "mu": 0.5, **kwargs}
    with pytest.raises(InvalidPackingError, match=match):
        ContactForces(**args)


def test_a_contact_at_the_cone_slides_within_the_tolerance():
    mu = 0.3
    fn = np.array([1.0, 1.0, 1.0, 1.0])
    ft = np.array([mu, -mu * (1 - 1e-12), mu * (1 - 1e-6), 0.0])
    table = ContactForces([0, 1, 2, 3], [1, 2, 3, 4], fn, ft, mu)
    assert table.sliding.tolist() == [True, True, False, False]
    assert table.sign.tolist() == [1.0, -1.0, 1.0, 1.0]
    flagged = ContactForces([0, 1, 2, 3], [1, 2, 3, 4], fn, ft, mu,
                            sliding=[False, False, False, True])
    assert flagged.sliding.tolist() == [True, True, False, True]


def test_the_model_needs_the_table_and_only_it_takes_one():
    p = triangle()
    with pytest.raises(InvalidPackingError, match="need listed contact forces"):
        Packing(p.positions, p.radii, p.box, grain_model=FrictionalDisks())
    with pytest.raises(InvalidPackingError, match="take no listed contact forces"):
        Packing(p.positions, p.radii, p.box, contact_forces=p.contact_forces)
    with pytest.raises(InvalidPackingError, match="names grain 5"):
        with_forces(Packing(p.positions, p.radii, p.box), [0], [5], [1.0], [0.0], 0.5)


# -- the columns ----------------------------------------------------------------------------
def test_columns_of_a_sticking_contact_by_hand():
    """Contact 0 of the triangle: grains 0 at (4, 4) and 1 at (5, 4), n = (1, 0),
    t = (0, 1), lever arms 1/2: fn gives (-1, 0, 0) and (1, 0, 0), ft gives
    (0, -1, -1/2) and (0, 1, -1/2)."""
    net, s = _region(triangle())
    A = s.A.toarray()
    assert s.A.shape == (9, 6)
    assert np.allclose(A[0:6, 0], [-1, 0, 0, 1, 0, 0], atol=1e-15)
    assert np.allclose(A[0:6, 1], [0, -1, -0.5, 0, 1, -0.5], atol=1e-15)
    assert not A[6:, :2].any()


def test_a_sliding_column_ties_ft_to_fn():
    """A sliding contact's one column is fn's plus sign(ft) mu times ft's."""
    mu = 0.4
    stick = with_forces(triangle(), [0, 0, 1], [1, 2, 2], [1.0] * 3, [0.0, 0.2, 0.0], mu)
    slide = with_forces(triangle(), [0, 0, 1], [1, 2, 2], [1.0] * 3, [0.0, -0.4, 0.0], mu)
    _, s_stick = _region(stick)
    net, s_slide = _region(slide)
    assert net.unknown_counts.tolist() == [2, 1, 2]
    a, b = s_stick.A.toarray(), s_slide.A.toarray()
    assert b.shape == (9, 5)
    assert np.allclose(b[:, 2], a[:, 2] - mu * a[:, 3], atol=1e-15)
    assert np.array_equal(np.delete(a, [2, 3], axis=1), np.delete(b, 2, axis=1))


def test_rigid_motions_annihilate_A_and_the_stress_is_symmetric():
    """Translations and the rotation (-y, x, 1) are left null vectors of A(R) of the jammed
    case; its forces balance, and the sum of F x d over contacts (the antisymmetric stress,
    the total torque) vanishes."""
    p = jammed_frictional(banked_packing(64, 1e-2, 1), seed=2)
    net = ContactNetwork(p)
    s = build_system(net, 0.5 * float(p.box.min()), p.box / 2)
    assert s.balance_error < 1e-9
    from rigidpts.region import minimum_image_offsets

    x = minimum_image_offsets(net, p.box / 2)[s.grains]
    A = s.A.toarray()
    rotation = np.column_stack([-x[:, 1], x[:, 0], np.ones(len(x))]).ravel()
    for v in (np.tile([1.0, 0, 0], len(x)), np.tile([0, 1.0, 0], len(x)), rotation):
        assert np.abs(v @ A).max() < 1e-12 * np.abs(A).max() * np.abs(x).max()
    t = p.contact_forces
    rows = net.grains.table_rows(net)
    F = t.fn[rows, None] * net.normal + t.ft[rows, None] * np.column_stack(
        [-net.normal[:, 1], net.normal[:, 0]])
    torque = np.sum(F[:, 0] * net.vector[:, 1] - F[:, 1] * net.vector[:, 0])
    assert abs(torque) < 1e-10 * np.sum(np.abs(F) * net.distance[:, None])
    assert net.stress[0, 1] == net.stress[1, 0]


def test_nominal_count_is_two_per_sticking_and_one_per_sliding_contact():
    p = jammed_frictional(banked_packing(64, 1e-2, 1), seed=2, n_sliding=6)
    net = ContactNetwork(p)
    assert int(np.count_nonzero(net.unknown_counts == 1)) == 6
    for R in (4.0, 7.0, float(p.box.max())):
        s = build_system(net, R, p.box / 2)
        slide = net.grains.sliding(net)[s.contacts]
        stress = 3 if s.is_whole else 0
        assert s.nominal_nullity == (2 * np.count_nonzero(~slide) + np.count_nonzero(slide)
                                     - 3 * s.n_grains - stress)
        assert s.A.shape[1] == s.n_unknowns


def test_rattlers_have_fewer_than_two_contacts():
    """A pendant grain (one contact) is a rattler, a grain held by two is not."""
    p = Packing([[4.0, 4.0], [5.0, 4.0], [4.5, 4.0 + np.sqrt(0.75)], [6.0, 4.0],
                 [4.5, 2.0]], [0.5] * 5, [16.0, 16.0])
    q = with_forces(p, [0, 0, 1, 1], [1, 2, 2, 3], [1.0] * 4, [0.0] * 4, 0.5)
    assert ContactNetwork(q).rattler.tolist() == [False, False, False, True, True]


# -- cases worked by hand -------------------------------------------------------------------
def test_triangle_is_isostatic():
    """9 rows, 6 unknowns, rank 6 = 9 - 3 rigid motions: dn = 0 exactly and generically;
    with one contact sliding, 5 unknowns and still dn = 0."""
    _, s = _region(triangle())
    assert s.A.shape == (9, 6) and s.nominal_nullity == -3
    assert set(_ranks(s).values()) == {0}
    _, s = _region(triangle(sliding=[True, False, False]))
    assert s.A.shape == (9, 5) and set(_ranks(s).values()) == {0}


def _gear(k: int) -> np.ndarray:
    """Centres fixed, every disk spinning with alternating sign: no slip at any contact."""
    v = np.zeros((k * k, 3))
    for b in range(k):
        for a in range(k):
            v[b * k + a, 2] = (-1.0) ** (a + b)
    return v.ravel()


def test_two_by_two_gear_is_the_generic_mode():
    """4 bodies, 8 bars: 12 - 8 = 4 motions, 3 rigid and one more, which is the gear
    (the 4-cycle is a four-bar linkage): dn = 0, nothing special."""
    _, s = _region(square_piece(2))
    assert s.A.shape == (12, 8)
    assert set(_ranks(s).values()) == {0}
    assert np.abs(_gear(2) @ s.A.toarray()).max() < 1e-15


def test_three_by_three_gear_is_a_special_self_stress():
    """27 rows, 24 unknowns = 3 * 9 - 3: generically isostatic (dn = 0), but the gear is a
    fourth motion, so rank 23 and dn = 1, all of it special."""
    net, s = _region(square_piece(3))
    assert s.A.shape == (27, 24) and s.nominal_nullity == -3
    r = _ranks(s)
    assert r["generic"] == 0 and r["numeric"] == r["exact"] == r["auto"] == 1
    assert s.A.shape[1] - np.linalg.matrix_rank(s.A.toarray()) == 1
    assert np.abs(_gear(3) @ s.A.toarray()).max() < 1e-15
    a = RegionAnalysis(net, 12.0, net.packing.positions.mean(axis=0))
    a.check()
    assert a.terms["special"] == 1 and a.identity_residual == 0


def test_three_by_three_with_a_sliding_contact_loses_the_self_stress():
    """One sliding contact: 23 unknowns; the gear stays a motion (it neither opens nor slips
    a contact), now the one floppy mode beside the rigid ones: dn = 0."""
    _, s = _region(square_piece(3, sliding=[True] + [False] * 11))
    assert s.A.shape == (27, 23)
    assert set(_ranks(s).values()) == {0}
    assert np.abs(_gear(3) @ s.A.toarray()).max() < 1e-15


def test_four_by_four_has_three_generic_and_one_special_self_stress():
    """16 bodies, 48 bars against 3 * 16 - 3 = 45: 3 redundant bars generically, and the
    gear adds one."""
    _, s = _region(square_piece(4))
    r = _ranks(s)
    assert r["generic"] == 3 and r["exact"] == r["numeric"] == 4


# -- files ----------------------------------------------------------------------------------
def test_partial_contact_arrays_in_a_file_are_a_format_error(tmp_path):
    path = tmp_path / "f.npz"
    save_packing(path, triangle())
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k != "contact_ft"}
    np.savez(path, **arrays)
    with pytest.raises(PackingFormatError, match="contact_ft"):
        load_packing(path)


def test_a_file_with_a_force_outside_the_cone_names_the_file(tmp_path):
    path = tmp_path / "f.npz"
    save_packing(path, triangle())
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["contact_ft"] = np.array([0.0, 0.9, 0.0])
    np.savez(path, **arrays)
    with pytest.raises(InvalidPackingError, match="f.npz: .*outside the Coulomb cone"):
        load_packing(path)


# -- where the force acts -------------------------------------------------------------------
def test_a_listed_contact_point_sets_the_lever_arms():
    """arm = 0.25 on contact (0, 1) of the triangle: torques -0.25 ft on grain 0 and
    -0.75 ft on grain 1 (r = 1); given from grain 1 it is stored as 1 - arm."""
    base = triangle()
    t = base.contact_forces
    moved = with_forces(base, [1, 0, 1], [0, 2, 2], t.fn, t.ft, 0.5)
    table = ContactForces([1, 0, 1], [0, 2, 2], t.fn, t.ft, 0.5, arm=[0.75, 0.5, 0.5])
    assert table.arm.tolist() == [0.25, 0.5, 0.5]
    p = Packing(moved.positions, moved.radii, moved.box, grain_model=FrictionalDisks(),
                contact_forces=table)
    _, s = _region(p)
    assert np.allclose(s.A.toarray()[0:6, 1], [0, -1, -0.25, 0, 1, -0.75], atol=1e-15)
    with pytest.raises(InvalidPackingError, match="strictly between 0 and 1"):
        ContactForces([0], [1], [1.0], [0.0], 0.5, arm=[1.0])


def test_the_gear_needs_each_grains_contact_points_at_one_distance():
    """With contact points moved off the ratio of the radii (unequal arms around a grain)
    the 3x3 gear is no motion: exact, numeric and generic rank agree, dn = 0; the exact
    columns follow the listed arms (the three methods agree on them)."""
    p = square_piece(3)
    t = p.contact_forces
    arm = np.random.default_rng(5).uniform(0.3, 0.7, t.n)
    q = Packing(p.positions, p.radii, p.box, grain_model=FrictionalDisks(),
                contact_forces=ContactForces(t.i, t.j, t.fn, t.ft, t.mu, arm=arm))
    _, s = _region(q)
    assert set(_ranks(s).values()) == {0}
    assert np.abs(_gear(3) @ s.A.toarray()).max() > 1e-3


@pytest.mark.filterwarnings("ignore::rigidpts.packing.ForceBalanceWarning")
def test_listed_arms_survive_the_files(tmp_path):
    p = square_piece(2)
    t = p.contact_forces
    q = Packing(p.positions, p.radii, p.box, grain_model=FrictionalDisks(),
                contact_forces=ContactForces(t.i, t.j, t.fn, t.ft, t.mu,
                                             arm=[0.25, 0.5, 0.625, 0.375]))
    for suffix in (".npz", ".gsd"):
        save_packing(tmp_path / f"q{suffix}", q)
        back = load_packing(tmp_path / f"q{suffix}")
        assert np.array_equal(back.contact_forces.arm, q.contact_forces.arm)


def test_net_force_and_torque_include_the_tangential_forces():
    """Triangle with unit normal forces and ft = 0.2 on contact (0, 1): grain 0 feels
    -(n + 0.2 t) from it, torque -0.5 * 0.2 (arm 1/2); the jammed case balances both."""
    t = triangle().contact_forces
    p = with_forces(triangle(), t.i, t.j, t.fn, [0.2, 0.0, 0.0], 0.5)
    net = ContactNetwork(p)
    h = np.sqrt(3.0) / 2.0
    expected = -np.array([1.0, 0.0]) - 0.2 * np.array([0.0, 1.0]) - np.array([0.5, h])
    assert np.allclose(net.net_force[0], expected, atol=1e-15)
    assert net.net_torque[0] == pytest.approx(-0.1) and net.net_torque[1] == pytest.approx(-0.1)
    jammed = ContactNetwork(jammed_frictional(banked_packing(64, 1e-2, 1), seed=2))
    scale = float(np.mean(jammed.force))
    assert np.abs(jammed.net_force).max() < 1e-12 * scale
    assert np.abs(jammed.net_torque).max() < 1e-12 * scale
    tj = jammed.packing.contact_forces
    no_ft = ContactNetwork(with_forces(jammed.packing, tj.i, tj.j, tj.fn, 0 * tj.ft, tj.mu))
    assert np.abs(no_ft.net_torque).max() == 0  # disks: normal forces have no torque
    assert np.abs(no_ft.net_force).max() > 1e-3 * scale  # the tangential forces balance
