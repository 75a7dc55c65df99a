"""Walls: fixed grains with no balance rows, never interior, one ground body generically."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.analysis import rigid_clusters
from rigidpts.errors import InvalidPackingError, RegionError
from rigidpts.grains import FrictionalDisks
from rigidpts.network import ContactNetwork
from rigidpts.nullity import nullity, sweep_nullity
from rigidpts.packing import ContactForces, Packing, load_packing, save_packing
from rigidpts.rank.body_bar import body_bar_rank_bruteforce, framework_bars
from rigidpts.rank.generic import generic_rank
from rigidpts.region import Boundary, Region, region_counts
from rigidpts.system import build_system
from tests.conftest import banked_packing
from tests.grains.frictional_cases import jammed_frictional


def _walled(p: Packing, fixed, sliding=None) -> Packing:
    t = p.contact_forces
    table = ContactForces(t.i, t.j, t.fn, t.ft, t.mu, t.sliding if sliding is None else sliding,
                          fixed=fixed)
    return Packing(p.positions, p.radii, p.box, p.k, p.metadata,
                   grain_model=FrictionalDisks(), contact_forces=table)


def _squeezed() -> ContactNetwork:
    """One free disk (0) between two wall disks (1 left, 2 right), both contacts sticking."""
    table = ContactForces([0, 0], [1, 2], [1.0, 1.0], [0.0, 0.0], 0.5, fixed=[1, 2])
    p = Packing([[4.0, 4.0], [3.0, 4.0], [5.0, 4.0]], [0.5] * 3, [12.0, 12.0],
                grain_model=FrictionalDisks(), contact_forces=table)
    return ContactNetwork(p)


def test_a_disk_squeezed_between_two_walls_by_hand():
    # 4 unknowns on the free disk's 3 rows; fn_left = fn_right is the one free combination
    net = _squeezed()
    assert net.rattler.tolist() == [False, False, False]  # the walls hold their disks
    assert net.z == 2.0  # the free disk's two contacts; walls are not grains of the mean
    region = Region(net, Boundary(6.0, (4.0, 4.0)))
    assert region.interior.tolist() == [0]
    assert (region.n_grains, region.n_walls, region.n_unknowns) == (3, 2, 4)
    s = build_system(net, 6.0, (4.0, 4.0))
    assert s.nominal_nullity == 4 - 3
    A = s.A.toarray()
    assert np.count_nonzero(np.abs(A).sum(axis=1)) == 3  # the walls' rows are empty
    for method in ("exact", "numeric", "generic", "auto"):
        assert nullity(s, method).nullity == 1, method
    # generically: the disk and the ground, four bars between them
    n_bodies, u, v, _ = framework_bars(net, region.contacts, region.grains)
    assert (n_bodies, len(u)) == (2, 4)


def test_walls_are_one_ground_body_random_bars_agree():
    # the ground argument: pinning one body of a framework keeps its generic rank
    p = jammed_frictional(banked_packing(64, 1e-2, 1), seed=3, n_sliding=6)
    x = p.positions[:, 0]
    walled = _walled(p, np.flatnonzero((x < 0.2 * p.box[0]) | (x > 0.85 * p.box[0])))
    net = ContactNetwork(walled)
    assert net.fixed.sum() > 5
    center = walled.box / 2
    for size in (3.0, 5.0, 7.0, 0.95 * float(walled.box.min())):
        region = Region(net, Boundary(size, center))
        if region.n_contacts == 0 or region.wraps:
            continue
        body = generic_rank(net, region.contacts, region.grains, wraps=False)
        fp = generic_rank(net, region.contacts, region.grains, wraps=True, seed=2)
        assert body == fp, size
        s = build_system(net, size, center)
        exact = nullity(s, "exact").nullity
        assert exact == nullity(s, "numeric").nullity == nullity(s, "auto").nullity
        assert exact >= nullity(s, "generic").nullity == s.n_unknowns - body


def test_ground_bars_against_brute_force():
    # a 2 x 3 piece with its bottom row fixed: the pebble game with a ground equals the
    # sparsity count of the same multigraph
    pos = [[4.0 + a, 4.0 + b] for b in range(3) for a in range(2)]
    pairs = [(0, 1), (2, 3), (4, 5), (0, 2), (1, 3), (2, 4), (3, 5)]
    i, j = np.array(pairs).T
    for sliding in ([False] * 7, [True] * 7, [False, True, False, True, True, False, True]):
        t = ContactForces(i, j, np.ones(7), np.zeros(7), 0.5, sliding=sliding, fixed=[0, 1])
        net = ContactNetwork(Packing(pos, [0.5] * 6, [20.0, 20.0],
                                     grain_model=FrictionalDisks(), contact_forces=t))
        grains = np.arange(6)
        n_bodies, u, v, _ = framework_bars(net, np.arange(7), grains)
        assert n_bodies == 5  # four free disks and the ground
        rc = rigid_clusters(net)
        assert rc.generic_rank == body_bar_rank_bruteforce(n_bodies, u, v)
        assert rc.n_fixed == 2 and rc.ground_cluster >= 0
        assert rc.grain_cluster[0] == rc.grain_cluster[1] == rc.ground_cluster


def test_sticking_piece_on_a_wall_is_rigid_with_it():
    pos = [[4.0 + a, 4.0 + b] for b in range(3) for a in range(3)]
    pairs = [(3 * b + a, 3 * b + a + 1) for b in range(3) for a in range(2)] + \
            [(3 * b + a, 3 * b + a + 3) for b in range(2) for a in range(3)]
    i, j = np.array(pairs).T
    t = ContactForces(i, j, np.ones(12), np.zeros(12), 0.5, fixed=[0, 1, 2])
    net = ContactNetwork(Packing(pos, [0.5] * 9, [20.0, 20.0],
                                 grain_model=FrictionalDisks(), contact_forces=t))
    rc = rigid_clusters(net)
    assert rc.sizes.tolist() == [9] and rc.ground_cluster == 0
    # 6 free disks (18 rows), 10 contacts off the wall row (20 bars), the 2 in the wall
    # row are loops on the ground: rank 18, two redundant bars, no floppy mode
    assert rc.n_bodies == 7 and rc.n_bars == 20
    assert rc.generic_rank == 18 and rc.redundant_bars == 2 and rc.floppy_modes == 0


def test_walled_sweeps_stop_below_the_box_and_the_whole_is_refused():
    net = _squeezed()
    sweep = sweep_nullity(net, "events", center=(4.2, 4.1))
    assert sweep.column("size").max() < net.packing.box.min()
    assert sweep.nullities.tolist()[-1] == 1
    with pytest.raises(RegionError, match="walls"):
        Region(net, Boundary(12.0, (4.0, 4.0)))
    with pytest.raises(RegionError, match="walls"):
        region_counts(net, (4.0, 4.0), [12.0])


def test_fixed_grains_round_trip_and_validate(tmp_path):
    p = _squeezed().packing
    for name in ("w.npz", "w.gsd"):
        save_packing(tmp_path / name, p)
        q = load_packing(tmp_path / name)
        assert q.contact_forces.fixed.tolist() == [1, 2]
    with pytest.raises(InvalidPackingError, match="fixes grain 7"):
        Packing(p.positions, p.radii, p.box, grain_model=FrictionalDisks(),
                contact_forces=ContactForces([0], [1], [1.0], [0.0], 0.5, fixed=[7]))
    with pytest.raises(InvalidPackingError, match=">= 0"):
        ContactForces([0], [1], [1.0], [0.0], 0.5, fixed=[-1])


def test_identity_closes_away_from_walls_and_refuses_them():
    from rigidpts.analysis import RegionAnalysis

    p = jammed_frictional(banked_packing(64, 1e-2, 1), seed=6, n_sliding=10)
    y = p.positions[:, 1]
    net = ContactNetwork(_walled(p, np.flatnonzero(y < 0.25 * p.box[1])))
    center = (0.5 * p.box[0], 0.62 * p.box[1])
    sizes = [2.5, 4.0, 5.5, 7.0]
    counts = region_counts(net, center, sizes)
    closed = refused = 0
    for k, size in enumerate(sizes):
        region = Region(net, Boundary(size, center))
        assert counts.n_grains[k] == region.n_grains
        assert counts.nominal_nullity[k] == region.nominal_nullity
        s = build_system(net, size, center)
        if region.n_walls:
            with pytest.raises(RegionError, match="wall"):
                RegionAnalysis(net, size, center).check()
            refused += 1
            continue
        a = RegionAnalysis(net, size, center)
        a.check()
        assert a.nullity == nullity(s, "exact").nullity and a.identity_residual == 0
        closed += 1
    assert closed >= 1 and refused >= 1
