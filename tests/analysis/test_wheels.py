"""Wheel moves and stressed blocks: hand-built crystalline wheels and crystal windows."""

from __future__ import annotations

import numpy as np

from rigidpts.analysis import RegionAnalysis
from rigidpts.errors import RegionError
from rigidpts.network import ContactNetwork

from ..conftest import dense_random_packing
from ._geometry import triangular_crystal, wheel_glued_by_determined_contacts


def test_wheel_glued_through_determined_contacts_is_its_own_block():
    net, info = wheel_glued_by_determined_contacts()
    assert not net.rattler.any() and net.n_contacts == 42 + 12 + 3
    a = RegionAnalysis(net, info["size"], info["center"])
    a.check()
    # the three bridging contacts are determined, and only by the global solve (yellow)
    det = {(int(net.i[c]), int(net.j[c])) for c in a.region.contacts[a.determined]}
    assert det == set(info["bridges"])
    assert a.local.n_determined == 0
    # two stressed blocks: the patch (7 wheel stresses) and the wheel (one)
    wheel_grains = set(info["wheel"])
    sizes = sorted(b.n_contacts for b in a.blocks)
    assert sizes == [12, 42]
    (wheel,) = a.wheel_blocks
    assert wheel.n_contacts == 12 and set(wheel.grains.tolist()) == wheel_grains
    # separated from the patch by determined contacts only, not by determined grains:
    # its own green cluster, in the same group (the paper's cluster count misses it)
    assert a.k == 2 and wheel.cluster != a.blocks[0].cluster
    assert wheel.group == a.blocks[0].group
    assert a.nullity == 8 and a.nominal_nullity == 5
    assert a.terms == {"local": 0, "isostatic": -3, "clusters": 6, "glue": 0, "special": 0}
    assert [c.count for c in a.isostatic_clusters] == [-1, -1, -1]  # three isolated yellow bonds


def test_crystal_window_is_one_stressed_block_with_one_stress_per_wheel():
    net = ContactNetwork.from_packing(triangular_crystal())
    a = RegionAnalysis(net, 4.0, net.packing.box / 2 + [0.013, 0.021])
    a.check()
    assert a.nullity == 9 and a.k == 1 and len(a.blocks) == 1 and not a.wheel_blocks
    assert a.dn_glue == 0 and a.dn_special == 0


def test_hinged_blocks_give_the_glue_term():
    """In dense random configurations small stressed blocks (e.g. four mutually touching
    disks) hang on bigger ones at single grains. Rigid blocks hinged together have between
    0 (hinges closing cycles) and b - 1 (a tree of b blocks) internal motions, which is
    each cluster's share of dn_glue; a single block has none."""
    rng = np.random.default_rng(2)
    multi = 0
    for seed in range(3):
        net = ContactNetwork.from_packing(dense_random_packing(60, 8.0, seed))
        for _ in range(6):
            R, c = float(rng.uniform(4.0, 7.5)), rng.uniform(0, 8, 2)
            a = RegionAnalysis(net, R, c)
            try:
                a.check()
            except RegionError:  # an empty square
                continue
            for k, (cl, w, g) in enumerate(zip(a.underdetermined_clusters, a.cluster_wraps,
                                               a.generic_ranks, strict=True)):
                blocks = [b for b in a.blocks if b.cluster == k]
                assert sum(b.n_contacts for b in blocks) == cl.n_contacts
                assert sum(b.main for b in blocks) <= 1
                if w:
                    continue
                glue = 2 * cl.n_grains - 3 - g
                assert 0 <= glue <= len(blocks) - 1
                if len(blocks) > 1:
                    multi += 1
                    assert all(b.wheel for b in blocks[1:])
    assert multi > 0
