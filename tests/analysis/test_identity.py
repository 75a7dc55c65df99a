"""The accounting identity dn - dn_nom = local + isostatic + 3k + glue + special holds
exactly for every region, and each term behaves as its definition says."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigidpts.analysis import RegionAnalysis, sweep_terms
from rigidpts.errors import RegionError
from rigidpts.network import ContactNetwork

from ..conftest import dense_random_packing
from ._geometry import triangular_crystal

_NETS: dict[tuple, ContactNetwork] = {}


def _net(n: int, L: float, seed: int) -> ContactNetwork:
    key = (n, L, seed)
    if key not in _NETS:
        _NETS[key] = ContactNetwork.from_packing(dense_random_packing(n, L, seed))
    return _NETS[key]


def _assert_identity(a: RegionAnalysis) -> None:
    a.check()
    t = a.terms
    assert a.nullity - a.nominal_nullity == sum(t.values())
    assert t["clusters"] == 3 * a.k
    assert t["special"] >= 0
    # the clusters partition the grains and contacts of the region
    n_g = a.local.n_consumed + sum(c.n_grains for c in a.isostatic_clusters) \
        + sum(c.n_grains for c in a.underdetermined_clusters)
    n_c = a.local.n_determined + sum(c.n_contacts for c in a.isostatic_clusters) \
        + sum(c.n_contacts for c in a.underdetermined_clusters)
    assert (n_g, n_c) == (a.region.n_grains, a.region.n_contacts)
    if not a.is_whole:
        for c, w, g, r in zip(a.underdetermined_clusters, a.cluster_wraps, a.generic_ranks,
                              a.actual_ranks, strict=True):
            assert r <= g <= 2 * c.n_grains - (2 if w else 3)
            assert r < c.n_contacts  # every green cluster carries a self-stress


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 5), n=st.sampled_from([40, 60, 80]),
       frac=st.one_of(st.floats(0.1, 0.98), st.just(1.0)), cx=st.floats(0, 1),
       cy=st.floats(0, 1))
def test_identity_on_random_regions(seed, n, frac, cx, cy):
    L = float(np.sqrt(n / 1.1))
    net = _net(n, L, seed)
    R = frac * L  # frac = 1: the whole system; 0.9 .. 0.98: mostly wrapped regions
    try:
        a = RegionAnalysis(net, R, (cx * L, cy * L))
        a.region  # noqa: B018
    except RegionError:
        return
    _assert_identity(a)


def test_identity_on_every_size_of_jammed_packings(jammed):
    for net in jammed:
        L = float(net.packing.box[0])
        sizes = [*np.arange(1.0, np.ceil(L)), L]
        for frac in ([0.5, 0.5], [0.13, 0.81]):
            sw = sweep_terms(net, sizes, net.packing.box * frac)  # checks every size
            whole = sw.records[-1]
            # a rigid periodic packing: force rows rank 2N'-2, the stress rows add three
            assert whole["nullity"] == whole["nominal_nullity"] + 2
            if whole["k"] == 1:
                assert whole["glue"] == -1 and whole["special"] == 0


def test_sweep_columns_match_single_regions(jammed):
    net = jammed[0]
    c = net.packing.box * [0.4, 0.6]
    sw = sweep_terms(net, [3.0, 5.0, 7.0], c)
    for rec in sw.records:
        a = RegionAnalysis(net, rec["size"], c)
        assert a.terms == {k: rec[k] for k in a.terms}
        assert (a.nullity, a.k) == (rec["nullity"], rec["k"])
    assert np.array_equal(sw.correction, sw.column("nullity") - sw.column("nominal_nullity"))
    assert sw.timings["local determination"] > 0


def test_crystal_windows_have_no_special_dependency_unless_wrapped():
    """Wheel stresses are generic: dn_special = 0 in windows that do not wrap. A wrapped
    window holds closed straight lattice lines, stresses only of the special geometry."""
    net = ContactNetwork.from_packing(triangular_crystal())
    box = net.packing.box
    for frac in ([0.5, 0.5], [0.3, 0.7]):
        c = box * frac + [0.013, 0.021]
        for R in (2.0, 3.5, 5.0):
            a = RegionAnalysis(net, R, c)
            _assert_identity(a)
            assert not a.region.wraps and a.dn_special == 0
    a = RegionAnalysis(net, 6.0, box / 2 + [0.013, 0.021])
    _assert_identity(a)
    assert a.region.wraps and a.dn_special > 0
    whole = RegionAnalysis(net, box.max(), (0.0, 0.0))
    _assert_identity(whole)
    assert whole.nullity == net.packing.n - 1


def test_generic_rank_agrees_with_the_rank_module_when_present():
    generic = pytest.importorskip("rigidpts.rank.generic")
    net = ContactNetwork.from_packing(triangular_crystal())
    a = RegionAnalysis(net, 6.0, net.packing.box / 2 + [0.013, 0.021])
    for c, w, g in zip(a.underdetermined_clusters, a.cluster_wraps, a.generic_ranks, strict=True):
        if w:
            ref = generic.generic_rank_randomized(
                net.i, net.j, net.shift, net.packing.n, net.packing.box, c.contacts,
                c.grains, stress_rows=False, seed=0)
            assert int(ref) == g


def test_terms_are_computed_lazily(monkeypatch):
    import rigidpts.analysis.accounting as acc

    def boom(*args, **kwargs):
        raise AssertionError("a rank was computed")

    a = RegionAnalysis(_net(60, 7.0, 1), 5.0, (3.5, 3.5))
    assert a.dn_local == 2 * a.local.n_consumed - a.local.n_determined
    assert set(a.timings) == {"local determination"}
    monkeypatch.setattr(acc, "generic_rank", boom)
    monkeypatch.setattr(acc, "exact_rank", boom)
    a.contact_class, a.isostatic_clusters, a.blocks  # noqa: B018  (no cluster rank needed)
    assert "generic ranks" not in a.timings and "nullity" not in a.timings
    assert a.k > 0
    with pytest.raises(AssertionError, match="a rank was computed"):
        a.dn_glue  # noqa: B018


def test_empty_region_is_an_error(jammed):
    with pytest.raises(RegionError):
        RegionAnalysis(jammed[0], 0.01, (0.0, 0.0)).dn_local  # noqa: B018


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(which=st.integers(0, 2), frac=st.floats(0.05, 0.98), cx=st.floats(0, 1),
       cy=st.floats(0, 1))
def test_identity_on_random_regions_of_jammed_packings(jammed, which, frac, cx, cy):
    net = jammed[which]
    L = float(net.packing.box.min())
    try:
        a = RegionAnalysis(net, frac * L, net.packing.box * [cx, cy])
        a.region  # noqa: B018
    except RegionError:
        return
    _assert_identity(a)
    assert not np.any(a.local.determined & ~a.determined)
