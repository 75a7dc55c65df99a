"""True nullity: four methods agree; bounds, monotonicity and symmetries hold."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.errors import ParameterError, RegionError
from rigidpts.network import ContactNetwork
from rigidpts.nullity import METHODS, nullity, sweep_nullity
from rigidpts.packing import Packing
from rigidpts.region import Region, region_counts
from rigidpts.system import build_system

from .conftest import banked_packing, dense_random_packing


@pytest.fixture(scope="module")
def jammed():
    """Small generated packings: (N, dphi, large fraction) spanning the tested range."""
    from rigidpts.generate.jamming import generate_trajectory

    out = []
    for n, dphis, frac, seed in ((40, [0.1, 0.001], 1 / 3, 1), (64, [0.01], 0.5, 2)):
        traj = generate_trajectory(n, dphis, seed, frac, jamming_tol=1e-5)
        out += [ContactNetwork.from_packing(p) for p in traj.packings]
    return out


def _all_methods(system):
    return {m: nullity(system, m).nullity for m in METHODS}


def test_methods_agree_on_every_size_of_jammed_packings(jammed):
    for net in jammed:
        L = net.packing.box[0]
        center = net.packing.box * [0.3, 0.6]
        for R in [*np.arange(1.0, np.floor(L) + 1), L]:
            if R >= L:
                R = L
            try:
                system = build_system(net, R, center)
            except RegionError:
                continue
            got = _all_methods(system)
            assert len(set(got.values())) == 1, (R, got)


def test_sweep_auto_equals_per_size_exact_and_is_monotone(jammed):
    for net in jammed:
        L = net.packing.box[0]
        sizes = [*np.arange(1.0, np.ceil(L)), L]
        center = net.packing.box * [0.71, 0.13]
        auto = sweep_nullity(net, sizes, center, "auto")
        exact = sweep_nullity(net, sizes, center, "exact")
        assert np.array_equal(auto.nullities, exact.nullities)
        assert np.array_equal(auto.nominal_nullities, exact.nominal_nullities)
        regions = auto.nullities[:-1]  # below the whole system
        assert np.all(np.diff(regions) >= 0)
        assert auto.R0 == exact.R0 and auto.R0_nominal == exact.R0_nominal


def test_whole_system_nullity_matches_the_periodic_count(jammed):
    """Force rows of a rigid periodic packing in a fixed box have rank 2N'-2 (two
    translations), leaving self-stresses of dimension s = n - 2N' + 2. The three stress rows
    restricted to them have rank min(3, s) (a jammed packing has s >= 1: f0 itself). So
    dn = max(0, n - (2N' + 1)): nominal + 2 above isostaticity, 0 at n = 2N' - 1."""
    saw_hyperstatic = False
    for net in jammed:
        system = build_system(net, net.packing.box.max(), (0.0, 0.0))
        excess = net.n_contacts - (2 * net.n_nonrattlers + 1)
        assert net.n_contacts >= net.n_contacts_isostatic
        assert _all_methods(system) == {m: max(0, excess) for m in METHODS}
        saw_hyperstatic |= excess > 0
    assert saw_hyperstatic


def test_counting_bounds_on_random_regions():
    rng = np.random.default_rng(0)
    for seed in range(4):
        net = ContactNetwork.from_packing(dense_random_packing(90, 8.0, seed=seed))
        for _ in range(6):
            R = rng.uniform(1.5, 7.9)
            try:
                system = build_system(net, R, rng.uniform(0, 8, 2), check=False)
            except RegionError:
                continue
            dn = nullity(system, "exact").nullity
            slack = 2 if system.wraps else 3
            assert dn >= max(0, system.n_contacts - 2 * system.n_grains + slack)


def test_invariance_under_translation_rotation_relabelling():
    p = dense_random_packing(90, 8.0, seed=7)
    c = np.array([2.5, 5.0])
    sizes = [2.0, 3.5, 5.0, 6.5, 7.5]
    base = sweep_nullity(ContactNetwork.from_packing(p), sizes, c).nullities
    shift = np.array([1.25, -3.5])  # dyadic: the moved configuration stays exact
    moved = Packing(p.positions + shift, p.radii, p.box)
    assert np.array_equal(sweep_nullity(ContactNetwork.from_packing(moved), sizes,
                                        c + shift).nullities, base)
    L = p.box[0]
    rot = Packing(np.column_stack([L - p.positions[:, 1], p.positions[:, 0]]), p.radii, p.box)
    assert np.array_equal(sweep_nullity(ContactNetwork.from_packing(rot), sizes,
                                        [L - c[1], c[0]]).nullities, base)
    perm = np.random.default_rng(1).permutation(p.n)
    relab = Packing(p.positions[perm], p.radii[perm], p.box)
    assert np.array_equal(sweep_nullity(ContactNetwork.from_packing(relab), sizes, c).nullities,
                          base)


def test_region_counts_match_regions():
    net = ContactNetwork.from_packing(dense_random_packing(90, 8.0, seed=3))
    c = (7.7, 0.2)
    sizes = np.array([0.5, 1.0, 2.2, 4.0, 6.0, 7.9, 8.0])
    counts = region_counts(net, c, sizes)
    for k, R in enumerate(sizes):
        reg = Region(net, build_system.__globals__["Boundary"](float(R), c))
        assert counts.n_contacts[k] == reg.n_contacts
        assert counts.n_grains[k] == reg.n_grains
        assert counts.n_interior[k] == reg.n_interior
        assert counts.nominal_nullity[k] == reg.nominal_nullity
        assert counts.wraps[k] == reg.wraps


def test_saturated_sweep_reports_system_size():
    """One interior grain with k contacts to k distinct boundary grains: each column has rows
    of its own, so rank = k and dn = 0 exactly; a sweep of such sizes saturates at L."""
    from rigidpts.region import entry_sizes

    net = ContactNetwork.from_packing(dense_random_packing(90, 8.0, seed=3))
    c = (4.0, 4.0)
    g = np.sort(entry_sizes(net, c))
    sizes = [g[0] + 0.25 * (g[1] - g[0]), g[0] + 0.75 * (g[1] - g[0])]  # one grain inside
    sw = sweep_nullity(net, sizes, c)
    assert [r.n_interior for r in sw.records] == [1, 1]
    assert sw.nullities.tolist() == [0, 0]
    assert sw.saturated and sw.R0 == 8.0 and sw.saturated_nominal and sw.R0_nominal == 8.0
    with pytest.raises(RegionError, match="no size"):
        sweep_nullity(net, [g[0] * 0.5], c)
    with pytest.raises(RegionError):
        sweep_nullity(net, [-1.0, 2.0], c)
    with pytest.raises(ValueError, match="unknown method"):
        sweep_nullity(net, [2.0], c, "magic")


def _triangular_crystal(nx: int = 8, ny: int = 8, a: float = 0.96875) -> Packing:
    """Equal disks (d = 1) on a compressed triangular lattice (:mod:`rigidpts.data`)."""
    from .analysis._geometry import triangular_crystal

    return triangular_crystal(nx, ny, a)


def _wheels(net: ContactNetwork, interior: set[int]) -> int:
    """Complete wheels: a grain whose 6 spokes and 6 rim bonds are all variable."""
    nbrs: dict[int, set[int]] = {g: set() for g in range(net.packing.n)}
    for u, v in zip(net.i.tolist(), net.j.tolist(), strict=True):
        nbrs[u].add(v)
        nbrs[v].add(u)

    def variable(u: int, v: int) -> bool:
        return u in interior or v in interior

    count = 0
    for g, nb in nbrs.items():
        rim = [(u, v) for u in nb for v in nb if u < v and v in nbrs[u]]
        if len(nb) == 6 and len(rim) == 6 and all(variable(g, x) for x in nb) \
                and all(variable(u, v) for u, v in rim):
            count += 1
    return count


def test_triangular_crystal_nullity_counts_wheel_moves():
    """In a triangulated window every self-stress is a combination of wheel moves (one per
    complete hexagon), and they are independent: dn = number of complete wheels. The whole
    periodic crystal has force-row rank 2N - 2 (rigid on the torus, two translations) and the
    three families of lattice-line stresses give the three stress rows: dn = N - 1."""
    p = _triangular_crystal()
    net = ContactNetwork.from_packing(p)
    assert net.n_contacts == 3 * p.n and not net.rattler.any()
    box = p.box
    for frac in ([0.5, 0.5], [0.3, 0.7], [0.55, 0.45]):
        center = box * frac + [0.013, 0.021]
        for R in (2.0, 3.0, 3.5, 4.0, 4.5, 5.0):
            system = build_system(net, R, center)
            assert not system.wraps
            dn = {m: nullity(system, m).nullity for m in METHODS}
            wheels = _wheels(net, set(system.region.interior.tolist()))
            assert dn == {m: wheels for m in METHODS}, (R, frac, dn, wheels)
    whole = build_system(net, box.max(), (0.0, 0.0))
    assert nullity(whole, "exact").nullity == p.n - 1 == nullity(whole, "auto").nullity


def test_wrapped_crystal_has_special_position_stresses():
    """A window that wraps around the torus contains whole straight lattice lines. A line of
    collinear bonds that closes on itself balances every grain on it, so it is a self-stress
    that a generic perturbation of the positions destroys: exact nullity exceeds generic."""
    p = _triangular_crystal()
    net = ContactNetwork.from_packing(p)
    system = build_system(net, 6.0, p.box / 2 + [0.013, 0.021])
    assert system.wraps
    exact = nullity(system, "exact").nullity
    assert nullity(system, "auto").nullity == exact
    assert exact > nullity(system, "generic").nullity


def _squeezed_grain(delta: float) -> Packing:
    """A small grain B whose three contacts are collinear up to ``delta``: one neighbour on
    the left, two on the right, offset by +-delta. At delta = 0, B can slide perpendicular to
    the line to first order (a flex), so rank A drops; near 0 the flex is a tiny singular
    value that float arithmetic cannot resolve. B, U, W, V touch pairwise (a K4): generic K4
    bars have rank 5, collinear ones rank 3 (they act in one dimension), so the exact
    nullity at delta = 0 is larger by exactly 2."""
    base = dense_random_packing(70, 7.5, seed=0)
    b = np.array([3.75, 3.75])
    keep = np.hypot(*(base.positions - b).T) > 1.05
    pos = [*base.positions[keep], b, b + [-0.55, 0.0], b + [0.55, delta], b + [1.0, -delta]]
    radii = [*base.radii[keep], 0.1, 0.7, 0.7, 0.95]
    return Packing(np.array(pos), np.array(radii), base.box)


@pytest.mark.parametrize("delta", [1e-2, 1e-6, 1e-12, 1e-13, 1e-14, 1e-15, 3e-16, 0.0])
def test_near_collinear_contacts_raise_the_flag(delta):
    p = _squeezed_grain(delta)
    net = ContactNetwork.from_packing(p)
    b = p.n - 4
    assert net.degree[b] == 3
    system = build_system(net, 3.0, p.positions[b], check=False)
    numeric, exact = nullity(system, "numeric"), nullity(system, "exact")
    assert nullity(system, "auto").nullity == exact.nullity
    if numeric.nullity != exact.nullity:
        assert numeric.ambiguous, (delta, numeric, exact)
    if delta in (1e-2, 1e-6, 0.0):  # clear cases: no flag, and the answers agree
        assert not numeric.ambiguous and numeric.nullity == exact.nullity
    if delta in (1e-13, 1e-14, 1e-15):  # resolved by exact arithmetic only
        assert numeric.ambiguous
    collinear = nullity(build_system(ContactNetwork.from_packing(_squeezed_grain(0.0)), 3.0,
                                     p.positions[b], check=False), "exact").nullity
    assert exact.nullity == (collinear if delta == 0.0 else collinear - 2)


@pytest.mark.parametrize("dphi", [1e-6, 0.3])
def test_stiff_extremes_agree_across_methods(dphi):
    """At dphi = 1e-6 (N^2 dphi ~ 1e-3) a 32-grain packing is exactly isostatic: n = 2N' - 1,
    so the whole system has dn = 0. At 0.3 it is far above (z ~ 5.8). All methods agree
    on every size and the numeric rank is never ambiguous."""
    p = banked_packing(32, dphi, seed=5)
    net = ContactNetwork.from_packing(p)
    L = p.box[0]
    sizes = [*np.arange(1.0, np.ceil(L)), L]
    sweeps = {m: sweep_nullity(net, sizes, p.box * 0.4, m) for m in METHODS}
    ref = sweeps["auto"].nullities
    for m, sw in sweeps.items():
        assert np.array_equal(sw.nullities, ref), m
    assert not any(r.ambiguous for r in sweeps["numeric"].records)
    if dphi == 1e-6:
        assert net.n_contacts == net.n_contacts_isostatic and ref[-1] == 0
    else:
        assert net.z > 5.0 and ref[-1] == net.n_contacts - 2 * net.n_nonrattlers - 1


# -- the script-facing sweep API: sizes "all" / "events", several centres ---------------------


def test_events_sweep_gives_the_exact_threshold(jammed):
    """On random centres, the events R0 is the exact threshold: the region just above it
    has dn > 0 and the region at it (the entering grain still outside) has dn = 0, both by
    the exact method on freshly built systems."""
    from rigidpts.nullity import NullitySweep

    rng = np.random.default_rng(7)
    for net in jammed:
        box = net.packing.box
        for center in rng.uniform(0, 1, (3, 2)) * box:
            ev = sweep_nullity(net, "events", center)
            assert isinstance(ev, NullitySweep) and ev.records[-1].whole
            if ev.saturated:
                continue
            R0 = ev.R0
            above = build_system(net, float(np.nextafter(R0, np.inf)), center)
            assert nullity(above, "exact").nullity > 0
            try:
                below = build_system(net, R0, center)
            except RegionError:
                continue  # the entering grain is the first one: nothing below
            assert nullity(below, "exact").nullity == 0


def test_events_sweep_is_monotone_and_reproduces_integer_sizes(jammed):
    for net in jammed:
        center = net.packing.box * [0.45, 0.55]
        ev = sweep_nullity(net, "events", center)
        sizes, dn = ev.sizes[:-1], ev.nullities[:-1]
        assert np.all(np.diff(sizes) > 0) and np.all(np.diff(dn) >= 0)
        grid = sweep_nullity(net, "all", center)
        for rec in grid.records[:-1]:
            before = np.flatnonzero(sizes < rec.size)  # the region at R: entries below R
            want = dn[before[-1]] if len(before) else 0
            assert rec.nullity == want
        assert grid.records[-1].nullity == ev.records[-1].nullity
        assert ev.R0 <= grid.R0 and ev.R0_nominal <= grid.R0_nominal


def test_sizes_all_is_every_integer_then_the_whole_system(random_network):
    box = random_network.packing.box
    sw = sweep_nullity(random_network)  # defaults: sizes "all", the box centre
    assert sw.sizes.tolist() == [*range(1, int(np.ceil(box.min()))), box.max()]
    assert sw.center == tuple(box / 2)
    assert [r.whole for r in sw.records] == [False] * (len(sw.records) - 1) + [True]


def test_a_size_past_the_box_is_the_whole_system_and_says_so(random_network):
    box = random_network.packing.box
    sw = sweep_nullity(random_network, [3.0, 100.0])
    whole = sweep_nullity(random_network, [box.max()])
    assert sw.records[1].whole and not sw.records[0].whole
    assert sw.records[1].nullity == whole.records[0].nullity
    assert "whole" not in sw.records[1].to_dict()  # the JSON record keeps its contract keys
    small = sweep_nullity(random_network, [1.0, 100.0])
    assert small.nullities[0] == 0 < small.nullities[1]
    assert small.R0 == box.max() and not small.saturated  # never past the system


def test_several_centres(random_network):
    box = random_network.packing.box
    many = sweep_nullity(random_network, [2.0, 4.0, 6.0], centers=4, seed=3)
    assert len(many) == 4
    again = [sweep_nullity(random_network, [2.0, 4.0, 6.0], s.center) for s in many]
    assert many.R0 == pytest.approx(np.mean([s.R0 for s in again]))
    se = np.std([s.R0 for s in again], ddof=1) / 2
    assert many.R0_se == pytest.approx(se)
    given = sweep_nullity(random_network, [2.0], centers=[box / 2, box / 3])
    assert [s.center for s in given] == [tuple(box / 2), tuple(box / 3)]
    frame = many.to_frame()
    assert len(frame) == 12 and {"center_x", "center_y", "nullity", "whole"} <= set(frame)
    from rigidpts.errors import ParameterError

    with pytest.raises(ParameterError):
        sweep_nullity(random_network, [2.0], box / 2, centers=2)
    with pytest.raises(ParameterError):
        sweep_nullity(random_network, [2.0], centers=0)
    with pytest.raises(ParameterError):
        sweep_nullity(random_network, "some", box / 2)


def test_unknown_method_is_a_parameter_error(random_network):
    from rigidpts.errors import ParameterError

    with pytest.raises(ParameterError, match="choose one of auto, numeric, exact, generic"):
        sweep_nullity(random_network, [2.0], method="svd")


def test_numeric_tolerance_is_an_explicit_relative_option(jammed):
    """A looser relative tolerance can only raise the numeric nullity; the default agrees
    with the exact rank; tol is refused for the exact methods and outside (0, 1)."""
    net = jammed[0]  # N = 40 at dphi = 0.1
    L = float(net.packing.box.min())
    sizes = [0.5 * L, 0.7 * L, 0.9 * L]
    center = net.packing.box / 2
    exact = [r.nullity for r in sweep_nullity(net, sizes, center, "auto").records]
    default = [r.nullity for r in sweep_nullity(net, sizes, center, "numeric").records]
    loose = [r.nullity for r in sweep_nullity(net, sizes, center, "numeric", tol=1e-2).records]
    assert default == exact
    assert all(lo >= d for lo, d in zip(loose, default, strict=True))
    system = build_system(net, sizes[-1], center)
    sigma = np.linalg.svd(system.A.toarray(), compute_uv=False)
    assert nullity(system, "numeric", tol=1e-2).nullity == \
        system.n_contacts - int(np.count_nonzero(sigma > 1e-2 * sigma[0]))
    for method, tol in (("auto", 1e-3), ("exact", 1e-3), ("numeric", 0.0), ("numeric", 2.0)):
        with pytest.raises(ParameterError):
            sweep_nullity(net, sizes, center, method, tol=tol)
