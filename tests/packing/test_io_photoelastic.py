"""Measured contact lists and adjacency matrices (photoelastic data) as frictional packings."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.analysis import rigid_clusters
from rigidpts.errors import InvalidPackingError, PackingFormatError, ParameterError
from rigidpts.network import ContactNetwork
from rigidpts.nullity import nullity
from rigidpts.packing import load_packing, save_packing
from rigidpts.packing.io_photoelastic import read_adjacency_matrices, read_contact_list
from rigidpts.system import build_system

H = 10.0 * np.sqrt(3.0)
TRIANGLE = [(1, 100.0, 100.0, 0), (2, 120.0, 100.0, 0), (3, 110.0, 100.0 + H, 0)]


def _write(tmp_path, grains, rows, frame=1):
    pos = tmp_path / "particle_positions.txt"
    con = tmp_path / "Adjacency_list.txt"
    pos.write_text("".join(f"{frame},{g},{float(x)!r},{float(y)!r},10,{f}\n"
                           for g, x, y, f in grains))
    con.write_text("".join(f"{frame},{a},{b},{ft!r},{fn!r}\n" for a, b, ft, fn in rows))
    return pos, con


def _both(pairs):
    """Each (a, b, ft, fn) read from both grains, equal values (as the annulus data)."""
    return [r for a, b, ft, fn in pairs for r in ((a, b, ft, fn), (b, a, ft, fn))]


def test_triangle_reads_as_the_hand_case(tmp_path):
    pos, con = _write(tmp_path, TRIANGLE, _both([(1, 2, 0.1, 1.0), (1, 3, -0.2, 2.0),
                                                 (2, 3, 0.0, 1.5)]))
    p = read_contact_list(pos, con, mu=0.3)
    t = p.contact_forces
    assert (p.n, t.n, t.n_sliding) == (3, 3, 0)
    assert t.fn.tolist() == [1.0, 2.0, 1.5] and t.ft.tolist() == [0.1, -0.2, 0.0]
    # the open packing sits in a box twice its extent: separations are plain differences
    net = ContactNetwork(p)
    assert np.allclose(net.distance, 20.0) and not net.shift.any()
    s = build_system(net, 0.4 * float(p.box.min()), p.positions.mean(axis=0))
    assert s.n_unknowns == 6 and s.nominal_nullity == 6 - 9
    assert nullity(s, "exact").nullity == nullity(s, "generic").nullity == 0
    assert p.metadata["open_boundary"] and p.metadata["units"] == "pixel"


def test_inconsistent_readings_are_reported(tmp_path):
    rows = _both([(1, 2, 0.1, 1.0), (1, 3, 0.0, 2.0)]) + [(2, 3, 0.0, 1.5), (3, 2, 0.0, 1.7)]
    pos, con = _write(tmp_path, TRIANGLE, rows)
    with pytest.raises(PackingFormatError, match="differ by up to 0.2"):
        read_contact_list(pos, con, mu=0.3)
    p = read_contact_list(pos, con, mu=0.3, directions="mean")
    assert p.contact_forces.fn.tolist() == [1.0, 2.0, 1.6]
    assert p.metadata["direction_disagreement"] == pytest.approx(0.2 / np.mean([1, 2, 1.6]))
    pos, con = _write(tmp_path, TRIANGLE, _both([(1, 2, 0.1, 1.0), (1, 3, 0.0, 2.0)])
                      + [(2, 3, 0.0, 1.5)])
    with pytest.raises(PackingFormatError, match="one grain only"):
        read_contact_list(pos, con, mu=0.3)
    assert read_contact_list(pos, con, mu=0.3, directions="mean"
                             ).metadata["one_sided_contacts"] == 1
    pos, con = _write(tmp_path, TRIANGLE, _both([(1, 2, 0.1, 1.0), (1, 4, 0.0, 2.0)]))
    with pytest.raises(PackingFormatError, match="particle 4"):
        read_contact_list(pos, con, mu=0.3)


def test_tensile_and_over_cone_contacts_by_policy(tmp_path):
    pos, con = _write(tmp_path, TRIANGLE, _both([(1, 2, 0.5, 1.0), (1, 3, 0.0, -2.0),
                                                 (2, 3, 0.0, 1.5)]))
    with pytest.raises(InvalidPackingError, match="fn < 0"):
        read_contact_list(pos, con, mu=0.3)
    with pytest.raises(InvalidPackingError, match="Coulomb cone"):
        read_contact_list(pos, con, mu=0.3, tensile="drop")
    p = read_contact_list(pos, con, mu=0.3, tensile="drop", over_cone="slide")
    t = p.contact_forces
    assert t.n == 2 and p.metadata["dropped_tensile"] == 1
    assert p.metadata["over_cone"] == 1 and p.metadata["over_cone_max"] == pytest.approx(5 / 3)
    assert t.sliding.tolist() == [True, False] and t.ft[0] == pytest.approx(0.3)
    with pytest.raises(ParameterError, match="over_cone"):
        read_contact_list(pos, con, mu=0.3, over_cone="clip")


def test_annulus_walls_are_fixed_mirror_grains_with_the_missing_balance(tmp_path):
    # three grains on an inner ring of radius 50 and three on an outer ring of radius 90
    # around (500, 400), each pushed radially by a neighbour it alone touches
    c = np.array([500.0, 400.0])
    grains, rows, gid = [], [], 1
    for k, (radius, flag) in enumerate([(50.0, -1)] * 3 + [(90.0, 1)] * 3):
        ang = 2 * np.pi * k / 3 + (0.3 if flag > 0 else 0.0)
        u = np.array([np.cos(ang), np.sin(ang)])
        x = c + radius * u
        inward = -flag  # the neighbour sits on the bulk side
        y = x + inward * 20.0 * u
        grains += [(gid, *x, flag), (gid + 1, *y, 0)]
        rows += _both([(gid, gid + 1, 0.0, 1.0 + k)])
        gid += 2
    pos, con = _write(tmp_path, grains, rows)
    p = read_contact_list(pos, con, mu=0.5)
    m = p.metadata
    assert m["annulus_center_fitted"]
    assert np.allclose([m["annulus_center_x"], m["annulus_center_y"]], c, atol=1e-6)
    assert np.allclose([m["annulus_radius_inner"], m["annulus_radius_outer"]], [50.0, 90.0])
    assert m["annulus_fit_rms"] < 1e-6
    t = p.contact_forces
    assert t.fixed.tolist() == list(range(12, 18)) and m["wall_contacts"] == 6
    walls = np.isin(t.j, t.fixed)
    # the wall supplies what the neighbour pushes: fn = 1 + k along the wall normal, ft = 0
    assert np.allclose(np.sort(t.fn[walls]), np.arange(1, 7)) and np.allclose(t.ft[walls], 0)
    net = ContactNetwork(p)
    assert net.residual < 1e-12  # walled grains balance; the bulk grains are rattlers here
    gap = np.linalg.norm(p.positions[t.i[walls]] - p.positions[t.j[walls]], axis=1)
    assert np.allclose(gap, 20.0)  # mirror grains: one radius on each side of the wall
    given = read_contact_list(pos, con, mu=0.5, annulus_center=c)
    assert given.metadata["annulus_center_fitted"] is False
    for name in ("a.npz", "a.gsd"):  # walls, metadata and forces survive the files
        save_packing(tmp_path / name, p)
        q = load_packing(tmp_path / name)
        assert q.contact_forces.fixed.tolist() == t.fixed.tolist()
        assert q.metadata["annulus_fit_rms"] == m["annulus_fit_rms"]
        assert np.array_equal(q.contact_forces.fn, t.fn)


def test_square_walls_take_measured_forces_and_flags_must_match(tmp_path):
    grains = [(1, 100.0, 100.0, -1), (2, 120.0, 100.0, 0), (3, 110.0, 100.0 + H, 2)]
    rows = _both([(1, 2, 0.0, 1.0), (1, 3, 0.0, 1.0), (2, 3, 0.0, 1.0)]) + \
        [(1, -1, 0.1, 0.8), (3, -1, 0.0, 0.4)]
    pos, con = _write(tmp_path, grains, rows)
    p = read_contact_list(pos, con, mu=0.3, cell="square")
    t = p.contact_forces
    walls = np.isin(t.j, t.fixed)
    assert sorted(t.fn[walls].tolist()) == [0.4, 0.8]
    assert p.metadata["wall_forces_measured"] == 2
    d = p.positions[t.j[walls]] - p.positions[t.i[walls]]
    assert np.allclose(d / 20.0, [[-1.0, 0.0], [0.0, 1.0]])  # left and top wall normals
    rc = rigid_clusters(ContactNetwork(p))
    assert rc.n_fixed == 2 and rc.sizes.tolist() == [5]  # triangle rigid with the walls
    bad = [(1, 100.0, 100.0, 0), *grains[1:]]
    pos, con = _write(tmp_path, bad, rows)
    with pytest.raises(PackingFormatError, match="no wall flag"):
        read_contact_list(pos, con, mu=0.3, cell="square")
    pos, con = _write(tmp_path, [(1, 100.0, 100.0, 3), *grains[1:]], rows)
    with pytest.raises(PackingFormatError, match="wall flag 3"):
        read_contact_list(pos, con, mu=0.3, cell="square")


def test_frames_are_selected(tmp_path):
    pos, con = _write(tmp_path, TRIANGLE, _both([(1, 2, 0.0, 1.0)]), frame=7)
    assert read_contact_list(pos, con, mu=0.3, frame=7).contact_forces.n == 1
    with pytest.raises(PackingFormatError, match="frame 1"):
        read_contact_list(pos, con, mu=0.3)


def test_adjacency_matrices_match_the_contact_list(tmp_path):
    n = 3
    Fn, Ft = np.zeros((n, n)), np.zeros((n, n))
    for a, b, ft, fn in [(0, 1, 0.1, 1.0), (0, 2, -0.2, 2.0), (1, 2, 0.0, 1.5)]:
        Fn[a, b] = Fn[b, a] = fn
        Ft[a, b] = Ft[b, a] = ft
    Fn[1, 2] = 1.7  # the two readings differ: averaged by default
    files = {}
    for name, M in (("n", Fn), ("t", Ft)):
        files[name] = tmp_path / f"{name}.dlm"
        np.savetxt(files[name], M, delimiter=",")
    part = tmp_path / "p.dlm"
    part.write_text("".join(f"{g},{float(x)!r},{float(y)!r},10,0\n" for g, x, y, _ in TRIANGLE))
    p = read_adjacency_matrices(part, files["n"], files["t"], mu=0.3)
    assert p.contact_forces.fn.tolist() == [1.0, 2.0, 1.6]
    assert p.contact_forces.ft.tolist() == [0.1, -0.2, 0.0]
    with pytest.raises(PackingFormatError, match="differ"):
        read_adjacency_matrices(part, files["n"], files["t"], mu=0.3, directions="agree")
