"""The accounting identity for ellipses (three rows per grain, three rigid motions per
cluster) on random regions, the crystal counted by hand, and circles reproducing the disk
analysis."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigidpts.analysis import RegionAnalysis
from rigidpts.data import as_ellipses, ellipse_crystal, overlapping_ellipse_packing
from rigidpts.errors import RegionError
from rigidpts.network import ContactNetwork

from ..conftest import dense_random_packing
from ._geometry import triangular_crystal

_NETS: dict[tuple, ContactNetwork] = {}


def _net(n: int, side: float, seed: int, aspect: float) -> ContactNetwork:
    key = (n, side, seed, aspect)
    if key not in _NETS:
        _NETS[key] = ContactNetwork(overlapping_ellipse_packing(n, side, seed, aspect))
    return _NETS[key]


def _assert_identity(a: RegionAnalysis) -> None:
    a.check()
    t = a.terms
    assert a.nullity - a.nominal_nullity == sum(t.values())
    assert t["clusters"] == 3 * a.k and t["special"] >= 0
    n_g = a.local.n_consumed + sum(c.n_grains for c in a.isostatic_clusters) \
        + sum(c.n_grains for c in a.underdetermined_clusters)
    n_c = a.local.n_determined + sum(c.n_contacts for c in a.isostatic_clusters) \
        + sum(c.n_contacts for c in a.underdetermined_clusters)
    assert (n_g, n_c) == (a.region.n_grains, a.region.n_contacts)
    assert a.local.dn_local == 3 * a.local.n_consumed - a.local.n_determined
    if not a.is_whole:
        for c, w, g, r in zip(a.underdetermined_clusters, a.cluster_wraps, a.generic_ranks,
                              a.actual_ranks, strict=True):
            assert r <= g <= 3 * c.n_grains - (2 if w else 3)
            assert r < c.n_contacts


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 4), n=st.sampled_from([40, 60, 80]),
       aspect=st.sampled_from([1.0, 1.2, 1.5, 2.0]),
       frac=st.one_of(st.floats(0.1, 0.98), st.just(1.0)), cx=st.floats(0, 1),
       cy=st.floats(0, 1))
def test_identity_on_random_ellipse_regions(seed, n, aspect, frac, cx, cy):
    side = float(np.sqrt(n / 1.1 * aspect ** 0.5))
    net = _net(n, side, seed, aspect)
    try:
        a = RegionAnalysis(net, frac * side, (cx * side, cy * side))
        a.region  # noqa: B018
    except RegionError:
        return
    _assert_identity(a)


def test_crystal_terms():
    """The whole rectangular crystal: nothing is locally determined (every grain has four
    unknowns), one underdetermined cluster, and the n_x + n_y - 2 ring stresses that a
    generic body-bar framework would not have are special."""
    nx, ny = 4, 6
    a = RegionAnalysis(ContactNetwork(ellipse_crystal(nx, ny, 2.0)), 1e3, (1.0, 1.0))
    _assert_identity(a)
    assert a.nullity == nx + ny - 2
    assert a.local.n_consumed == 0 and a.k == 1
    assert a.dn_special == nx + ny - 2


def test_circles_keep_the_disk_nullity_and_special_term():
    """Aspect ratio 1 as ellipses: the same nullity and special-position term as the disk
    analysis, on random overlapping disks and on a crystal with wheel stresses."""
    for disks in (dense_random_packing(70, 7.2, seed=2), triangular_crystal(8, 8)):
        d, e = ContactNetwork(disks), ContactNetwork(as_ellipses(disks))
        L = float(disks.box.min())
        for frac in (0.35, 0.6, 0.9):
            ad = RegionAnalysis(d, frac * L, (L / 2, L / 2))
            ae = RegionAnalysis(e, frac * L, (L / 2, L / 2))
            _assert_identity(ae)
            assert ae.nullity == ad.nullity
            assert ae.nominal_nullity == ad.nominal_nullity - ad.region.n_grains
