"""Exact cases in 3D: local determination with three unknowns per grain, the fcc wheel and
its special-position stress, fcc crystal windows by every nullity method.

Every expected number is derived independently of the code under test: by hand (the counts
are written out next to each assertion) or by a dense exact rank with sympy of a rigidity
matrix built here from the coordinates.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from sympy import ZZ
from sympy.polys.matrices import DomainMatrix

from rigidpts.analysis import RegionAnalysis, local_determination
from rigidpts.analysis.determination import independent_directions, solve_local
from rigidpts.data import (
    MOTIF_STRESSES,
    cubic_crystal,
    fcc_crystal,
    fcc_motif,
    fcc_sites,
    motif_bars,
    tetrahedral_cage,
)
from rigidpts.network import ContactNetwork
from rigidpts.nullity import METHODS, nullity, sweep_nullity
from rigidpts.region import Boundary, Region
from rigidpts.system import build_system

# -- an independent exact rank ----------------------------------------------------------------


def sympy_rank(points, bars) -> int:
    """Exact rank of the 3D rigidity matrix (one row per bar, 3 columns per joint) of these
    points (exact rationals: every float64 is one), over the integers with sympy's
    ``DomainMatrix`` (all coordinates scaled by their common denominator)."""
    q = [[Fraction(x) if isinstance(x, Fraction) else Fraction(float(x)) for x in p]
         for p in points]
    den = math.lcm(*(x.denominator for p in q for x in p))
    z = [[int(x * den) for x in p] for p in q]
    rows = []
    for i, j in bars:
        row = [0] * (3 * len(z))
        for a in range(3):
            row[3 * i + a] = z[i][a] - z[j][a]
            row[3 * j + a] = z[j][a] - z[i][a]
        rows.append(row)
    return int(DomainMatrix([[ZZ(v) for v in r] for r in rows],
                            (len(rows), 3 * len(z)), ZZ).rank())


def network_bars(net: ContactNetwork) -> list[tuple[int, int]]:
    return list(zip(net.i.tolist(), net.j.tolist(), strict=True))


# -- determination rules for three unknowns ----------------------------------------------------


def test_independent_directions_in_3d():
    assert independent_directions([[1, 0, 0], [0, 1, 0], [0, 0, 1]])
    assert independent_directions([[2, 2, 0], [2, 0, 2]])          # two, not parallel
    assert not independent_directions([[2, 2, 0], [-4, -4, 0]])    # two parallel
    # pairwise independent but coplanar: only the 3x3 rank sees it
    assert not independent_directions([[1, 0, 0], [0, 1, 0], [-1, -1, 0]])
    assert independent_directions([[1, 0, 0], [0, 1, 0], [-1, -1, 1]])
    # huge exact integers (2^60 scale): no float threshold involved
    big = 2**60
    assert not independent_directions([[big, 1, 0], [0, big, 1], [big, big + 1, 1]])
    assert independent_directions([[big, 1, 0], [0, big, 1], [big, big + 1, 2]])


def test_solve_local_three_unknowns():
    V = [(1.0, 0.0, 0.0), (0.0, 0.6, 0.8), (0.0, 0.0, 1.0)]
    f_true = np.array([2.0, -1.0, 0.5])
    rhs = tuple(np.asarray(V).T @ f_true)
    f, res = solve_local(V, rhs)
    assert np.allclose(f, f_true, atol=1e-14) and res == 0.0
    # two unknowns, three equations: the leftover is the distance to their plane
    f, res = solve_local(V[:2], (1.0, 0.6, 0.8 + 0.25))
    assert np.allclose(f, [1.0, 1.0 + 0.25 * 0.8]) and res == pytest.approx(0.25 * 0.6)


# -- the four-contact grain (tetrahedral cage, K5) ---------------------------------------------


def _names(net, info, region):
    inv = {v: k for k, v in info["index"].items()}
    return [tuple(sorted((inv[int(net.i[c])], inv[int(net.j[c])]))) for c in region.contacts]


def test_cage_is_k5_with_four_contacts_each():
    for position in ("centroid", "coplanar", "lifted"):
        net, _ = tetrahedral_cage(position)
        assert net.n_contacts == 10 and net.degree.tolist() == [4] * 5
        assert not net.rattler.any()


def test_single_interior_grain_is_fixed_locally():
    """Only C inside: its 4 contacts are the unknowns (n = 4); constraint grains C and its 4
    neighbours (m = 5, nominal 4 - 15 = -11). Each neighbour has one unknown (round 1), then
    C has none and is consumed too: |G_red| = 5, |D_red| = 4, dn_local = 15 - 4 = 11, dn = 0."""
    net, info = tetrahedral_cage()
    a = RegionAnalysis(net, *info["regions"]["centre"])
    assert a.region.interior.tolist() == [info["index"]["C"]]
    assert (a.region.n_contacts, a.region.n_grains, a.nominal_nullity) == (4, 5, -11)
    assert a.nullity == 0
    assert a.terms == {"local": 11, "isostatic": 0, "clusters": 0, "glue": 0, "special": 0}
    assert a.local.round.tolist() == [1, 1, 1, 1]
    a.check()


@pytest.mark.parametrize("position", ["centroid", "lifted"])
def test_three_independent_unknowns_are_determined_recursively(position):
    """T1, T2, T3 inside: 9 unknowns (all but C-T4), m = 5, nominal 9 - 15 = -6.
    Round 1: C and T4 are boundary grains with three unknowns each, along independent
    directions (C and T4 are off the plane z = 0 of the triangle), so both are consumed (6
    forces). Round 2: T1 has two unknowns left (T1-T2, T1-T3, not parallel). Round 3: T2-T3.
    All 5 grains consumed, all 9 forces fixed: dn_local = 15 - 9 = 6, dn = 0."""
    net, info = tetrahedral_cage(position)
    a = RegionAnalysis(net, *info["regions"]["face"])
    a.check()
    assert a.region.interior.tolist() == [0, 1, 2]
    assert (a.region.n_contacts, a.nominal_nullity, a.nullity) == (9, -6, 0)
    assert a.terms == {"local": 6, "isostatic": 0, "clusters": 0, "glue": 0, "special": 0}
    names = _names(net, info, a.region)
    rounds = dict(zip(names, a.local.round.tolist(), strict=True))
    for t in ("T1", "T2", "T3"):
        assert rounds[tuple(sorted(("C", t)))] == 1 and rounds[tuple(sorted(("T4", t)))] == 1
    assert rounds[("T1", "T2")] == rounds[("T1", "T3")] == 2 and rounds[("T2", "T3")] == 3
    assert a.local.n_parallel == 0


def test_three_unknowns_solved_from_the_grains_own_equations():
    """The round-1 values at C are the unique solution of C's 3x3 system: the three unit
    normals times the forces cancel the known spring force of C-T4 (solved here with
    numpy.linalg.solve, independently of solve_local)."""
    net, info = tetrahedral_cage()
    region = Region(net, Boundary(*info["regions"]["face"]))
    loc = local_determination(region)
    C, T4 = info["index"]["C"], info["index"]["T4"]
    cols = {(int(net.i[c]), int(net.j[c])): k for k, c in enumerate(region.contacts)}
    fixed = np.flatnonzero((net.i == T4) & (net.j == C))[0]   # C-T4, not variable
    unknown = [(t, C) for t in (0, 1, 2)]
    # push on C from each contact: along -normal if C is the j end (normal points i -> j)
    push = lambda c: net.normal[c] * (1.0 if net.i[c] == C else -1.0)  # noqa: E731
    V = np.array([push(np.flatnonzero((net.i == t) & (net.j == C))[0]) for t, _ in unknown]).T
    f = np.linalg.solve(V, -push(fixed) * net.force[fixed])
    got = [loc.values[cols[p]] for p in unknown]
    assert np.allclose(got, f, rtol=1e-12)


def test_coplanar_unknowns_are_not_determined_locally():
    """C in the plane z = 0 of T1 T2 T3 (outside the triangle). Round 1: T4 has three
    independent unknowns and is consumed (3 forces); C's three unknowns are pairwise
    independent but coplanar: not consumed. Then T1, T2, T3 each have 3 unknowns left, all
    in the plane: not consumed. |G_red| = 1, |D_red| = 3: dn_local = 0; n_parallel = 4.
    Left: the six forces among the 4 coplanar grains, a planar K4 (rank 5, one self-stress
    nonzero on all six bars, since no 3 of the 4 points are collinear): dn = 9 - (3 + 5) = 1,
    no determined contact besides D_red, one cluster of 4 grains (clusters 6), its generic
    3D rank is 6 = 3*4 - 6 (glue 0) and its actual rank 5 (special 1).
    Check: dn - nominal = 1 + 6 = 7 = 0 + 0 + 6 + 0 + 1."""
    net, info = tetrahedral_cage("coplanar")
    a = RegionAnalysis(net, *info["regions"]["face"])
    a.check()
    assert (a.region.n_contacts, a.nominal_nullity, a.nullity) == (9, -6, 1)
    assert a.terms == {"local": 0, "isostatic": 0, "clusters": 6, "glue": 0, "special": 1}
    assert a.local.n_consumed == 1 and a.local.n_determined == 3 and a.local.n_parallel == 4
    names = _names(net, info, a.region)
    local = {n for n, d in zip(names, a.local.determined.tolist(), strict=True) if d}
    assert local == {("T1", "T4"), ("T2", "T4"), ("T3", "T4")}
    (cl,) = a.underdetermined_clusters
    assert sorted(cl.grains.tolist()) == [0, 1, 2, 4]
    assert a.generic_ranks == [6] and a.actual_ranks == [5]
    # independent: the planar K4 by sympy, and the lifted (generic) grain by sympy
    pts = net.packing.positions
    k4 = [(0, 1), (0, 2), (1, 2), (0, 4), (1, 4), (2, 4)]
    assert sympy_rank(pts, k4) == 5
    lifted, _ = tetrahedral_cage("lifted")
    assert sympy_rank(lifted.packing.positions, k4) == 6


@pytest.mark.parametrize("position, expect", [
    # generic K5 in 3D: 10 bars, rank 9 = 3*5 - 6, one self-stress on every bar
    ("centroid", {"local": 0, "isostatic": 0, "clusters": 6, "glue": 0, "special": 0}),
    # C, T1, T2, T3 coplanar: the stress of K5 (lambda_i lambda_j on the affine dependency)
    # has lambda_T4 = 0, so T4's four bars are coloops (determined, yellow: 3 - 4 = -1);
    # the planar K4 is left with generic rank 6, actual rank 5
    ("coplanar", {"local": 0, "isostatic": -1, "clusters": 6, "glue": 0, "special": 1}),
])
def test_whole_cage(position, expect):
    """All five grains inside: n = 10, m = 5, nominal -5, dn = 10 - 9 = 1 in both cases."""
    net, info = tetrahedral_cage(position)
    a = RegionAnalysis(net, *info["regions"]["all"])
    a.check()
    assert (a.region.n_contacts, a.nominal_nullity, a.nullity) == (10, -5, 1)
    assert a.terms == expect
    assert 10 - sympy_rank(net.packing.positions, network_bars(net)) == 1


# -- fcc motifs: the 3D wheel and its special-position stress ---------------------------------


@pytest.mark.parametrize("name", sorted(MOTIF_STRESSES))
def test_motif_stress_counts_by_independent_rank(name):
    """bonds - rank at the exact fcc sites (integer units a/2) and at jittered ones."""
    sites = fcc_sites(name)
    bars = motif_bars(sites)
    exp = MOTIF_STRESSES[name]
    assert (len(sites), len(bars)) == (exp["grains"], exp["bonds"])
    assert sympy_rank(sites, bars) == exp["rank"]
    rng = np.random.default_rng(5)
    jittered = [[Fraction(int(64 * x + rng.integers(-8, 9)), 64) for x in s] for s in sites]
    assert sympy_rank(jittered, bars) == exp["generic_rank"]
    assert exp["stresses"] - exp["generic_stresses"] == exp["special"]


def test_wheel_has_one_special_position_stress():
    """The complete fcc wheel: 13 grains, 36 bonds (12 spokes, 24 rim), nominal 36 - 39 = -3.
    Exact fcc positions: rank 32, dn = 4, one more than generic (the jitterbug flex). Every
    bond is in some stress, one cluster of 13 grains: clusters 6, glue 39 - 6 - 33 = 0,
    special 33 - 32 = 1: 6 + 1 = 4 - (-3)."""
    net = ContactNetwork.from_packing(fcc_motif("wheel"))
    assert net.n_contacts == 36
    a = RegionAnalysis(net, 4.0, (4.0, 4.0, 4.0))
    a.check()
    assert (a.nullity, a.nominal_nullity) == (4, -3)
    assert a.terms == {"local": 0, "isostatic": 0, "clusters": 6, "glue": 0, "special": 1}
    assert a.generic_ranks == [33] and a.actual_ranks == [32]
    assert 36 - sympy_rank(net.packing.positions, network_bars(net)) == 4
    s = build_system(net, 4.0, (4.0, 4.0, 4.0), check=False)
    got = {m: nullity(s, m).nullity for m in METHODS}
    assert got == {"auto": 4, "exact": 4, "numeric": 4, "generic": 3}


@pytest.mark.parametrize("seed", [0, 1])
def test_jittered_wheel_has_no_special_stress(seed):
    net = ContactNetwork.from_packing(fcc_motif("wheel", jitter=0.005, seed=seed))
    assert net.n_contacts == 36
    a = RegionAnalysis(net, 4.0, (4.0, 4.0, 4.0))
    a.check()
    assert a.nullity == 3
    assert a.terms == {"local": 0, "isostatic": 0, "clusters": 6, "glue": 0, "special": 0}
    assert 36 - sympy_rank(net.packing.positions, network_bars(net)) == 3


@pytest.mark.parametrize("name", ["octahedron", "cuboctahedron"])
def test_rigid_motifs_are_isostatic_clusters(name):
    """Independent bars (no stress) and every force determined by the global solve: each
    grain has 4 or more unknowns, so nothing is local; the whole motif is one isostatic
    cluster with count 3 N - bonds (octahedron 18 - 12 = 6, cuboctahedron 36 - 24 = 12)."""
    net = ContactNetwork.from_packing(fcc_motif(name))
    a = RegionAnalysis(net, 4.0, (4.0, 4.0, 4.0))
    a.check()
    n_grains, bonds = MOTIF_STRESSES[name]["grains"], MOTIF_STRESSES[name]["bonds"]
    assert a.nullity == 0 and a.k == 0
    assert a.terms["isostatic"] == 3 * n_grains - bonds == -a.nominal_nullity


def test_tetrahedron_motif_is_all_rattlers():
    net = ContactNetwork.from_packing(fcc_motif("tetrahedron"))
    assert net.rattler.all() and net.n_contacts == 0      # degree 3 < d + 1 = 4


# -- fcc crystal windows ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def fcc3() -> ContactNetwork:
    return ContactNetwork.from_packing(fcc_crystal(3))


def test_fcc_crystal_counts(fcc3):
    """N = 4 * 27 = 108 grains, 12 contacts each (6 N = 648), exact force balance. Whole
    periodic system: rank 3 N + 3 (force rows 3 N - 3 plus the 6 stress rows), so
    dn = 6 N - 3 N - 3 = 321 by every method (the periodic framework is generic-rigid)."""
    assert fcc3.packing.n == 108 and fcc3.n_contacts == 648
    assert np.all(fcc3.degree == 12) and fcc3.residual < 1e-14   # round-off of 1/sqrt 2
    box = fcc3.packing.box
    s = build_system(fcc3, box.max(), box / 2)
    assert {m: nullity(s, m).nullity for m in METHODS} == dict.fromkeys(METHODS, 321)


def test_fcc_window_of_a_wheel_and_its_caps(fcc3):
    """A cube holding one grain and its 12 neighbours (R = 1.5 at a lattice site): the six
    octahedral caps at (+-a, 0, 0) touch four shell grains each and join them: the one
    underdetermined cluster is the 19-site ball, 60 bonds, generically rigid, 60 - 51 = 9
    stresses, the same at fcc positions (sympy): dn = 9, no special dependency."""
    p = fcc3.packing
    g = 4 * (9 + 3 + 1)                          # the grain of cell (1, 1, 1)
    a = RegionAnalysis(fcc3, 1.5, p.positions[g] + [0.01, 0.02, 0.03])
    a.check()
    assert a.region.n_interior == 13 and a.nullity == 9 and a.k == 1
    (cl,) = a.underdetermined_clusters
    assert cl.n_grains == 19 and cl.n_contacts == 60 and a.dn_special == 0
    ball = [s for s in _lattice_ball(4)]
    assert len(ball) == 19 and 60 - sympy_rank(ball, motif_bars(ball)) == 9


def _lattice_ball(r2: int):
    import itertools

    return [s for s in itertools.product(range(-2, 3), repeat=3)
            if sum(s) % 2 == 0 and sum(x * x for x in s) <= r2]


@pytest.mark.parametrize("k", [2, 3])
def test_fcc_windows_methods_agree_and_generic_misses_the_special_count(k):
    """Every events size at an off-lattice centre: auto, exact and numeric agree at every
    size; generic agrees where the window does not wrap; where it wraps (closed straight
    lattice lines) generic is lower by exactly the analysis' dn_special."""
    net = ContactNetwork.from_packing(fcc_crystal(k))
    box = net.packing.box
    center = box / 2 + [0.031, 0.017, 0.023]
    sweeps = {m: sweep_nullity(net, "events", center, m) for m in METHODS}
    ref = sweeps["exact"].nullities
    for m in ("auto", "numeric"):
        assert np.array_equal(sweeps[m].nullities, ref), m
    gen = sweeps["generic"].nullities
    wraps = np.array([r.wraps for r in sweeps["exact"].records])
    assert np.array_equal(gen[~wraps], ref[~wraps])
    assert np.all(gen <= ref) and np.any(gen[wraps] < ref[wraps])
    checked = 0
    for rec, g in zip(sweeps["exact"].records, gen.tolist(), strict=True):
        if rec.whole or not rec.wraps:
            continue
        size = float(np.nextafter(rec.size, np.inf)) if rec.size < box.min() else rec.size
        a = RegionAnalysis(net, size, center)
        a.check()
        assert a.nullity == rec.nullity
        assert a.dn_special == rec.nullity - g
        checked += 1
    assert checked >= 2


def test_fcc_local_determination_reproduces_the_crystal_forces(fcc3):
    """A balanced network: every force fixed locally (with up to three unknowns per grain)
    equals the spring force, and the leftover equations close."""
    box = fcc3.packing.box
    region = Region(fcc3, Boundary(2.5, tuple(box / 2 + [0.031, 0.017, 0.023])))
    loc = local_determination(region)
    assert loc.n_determined > 0 and loc.round.max() >= 2
    f0 = fcc3.force[region.contacts]
    assert np.allclose(loc.values[loc.determined], f0[loc.determined], rtol=1e-12)
    assert loc.max_residual < 1e-12


def test_simple_cubic_lines_are_special():
    """Simple cubic k = 3 (N = 27, 81 contacts): 27 closed straight lines, each grain's
    balance along a line only equates its two forces, so the force rows have rank
    27 * (3 - 1) = 54 and the stress rows add xx, yy, zz: dn = 81 - 57 = 24 = 3 k^2 - 3.
    Generic positions with the same shifts: 87 rows with 3 translation dependencies leave
    rank up to 84 >= 81 columns, so generically dn = 0 and all 24 are special."""
    net = ContactNetwork.from_packing(cubic_crystal(3))
    box = net.packing.box
    s = build_system(net, box.max(), box / 2)
    got = {m: nullity(s, m).nullity for m in METHODS}
    assert got == {"auto": 24, "exact": 24, "numeric": 24, "generic": 0}
    a = RegionAnalysis(net, box.max(), box / 2)
    a.check()
    assert a.dn_special == 24
