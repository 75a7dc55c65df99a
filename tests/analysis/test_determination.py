"""The determined set: exact, checked against the numeric null space; local determination
is sound; parallel unknowns are decided exactly."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.analysis import RegionAnalysis, determined_set, local_determination
from rigidpts.errors import RegionError
from rigidpts.network import ContactNetwork
from rigidpts.rank.echelon import echelon_mod_p, fundamental_circuits
from rigidpts.rank.exact import integer_matrix
from rigidpts.rank.integer import exact_separations
from rigidpts.rank.numeric import null_space
from rigidpts.region import Boundary, Region
from rigidpts.system import build_system

from ..conftest import dense_random_packing
from ._geometry import triangular_crystal


def _regions(net, rng, count):
    L = net.packing.box
    for _ in range(count):
        R = float(rng.uniform(1.5, 0.98 * L.min()))
        c = rng.uniform(0, 1, 2) * L
        try:
            yield build_system(net, R, c, check=False)
        except RegionError:
            continue


def _check_against_numeric(net, system):
    a = RegionAnalysis(net, system.region.boundary.size, system.region.boundary.center)
    G, res = null_space(system.A)
    if res.ambiguous:
        return False
    assert a.determination.nullity == res.nullity == a.nullity
    row = np.linalg.norm(G, axis=1)
    det = a.determined
    # determined: every null vector vanishes; undetermined: some null vector moves it
    assert np.all(row[det] < 1e-9), row[det].max()
    assert np.all(row[~det] > 1e-9), row[~det].min()
    # local determination is sound: it never marks a contact a null vector moves
    assert not np.any(a.local.determined & ~det)
    return True


def test_determined_matches_numeric_null_space_on_random_configs():
    rng = np.random.default_rng(7)
    checked = 0
    for seed in range(4):
        net = ContactNetwork.from_packing(dense_random_packing(70, 8.0, seed))
        for system in _regions(net, rng, 5):
            checked += _check_against_numeric(net, system)
    assert checked >= 12


def test_determined_matches_numeric_null_space_on_jammed(jammed):
    rng = np.random.default_rng(8)
    checked = 0
    for net in jammed:
        for system in _regions(net, rng, 4):
            checked += _check_against_numeric(net, system)
    # 3 packings x 4 windows: all 12 are checked today (none ambiguous, none empty); a
    # loop that skipped them all (ambiguous numerics, no packings) would pass vacuously
    assert checked >= 10


def test_local_values_reproduce_spring_forces(jammed):
    for net in jammed:
        L = net.packing.box[0]
        for R in (0.4 * L, 0.7 * L):
            region = Region(net, Boundary(R, tuple(net.packing.box / 3)))
            loc = local_determination(region)
            assert loc.n_determined > 0
            f0 = net.force[region.contacts]
            err = np.abs(loc.values[loc.determined] - f0[loc.determined])
            assert err.max() < 1e-6 * f0.mean()
            assert loc.max_residual < 1e-6
            assert np.all(loc.round[loc.determined] >= 1)
            assert np.all(np.isnan(loc.values[~loc.determined]))


def test_parallel_unknowns_are_not_consumed():
    """In a window wrapping around a crystal, boundary grains sit between two collinear
    interior neighbours: two exactly parallel unknowns, whose forces are in fact free."""
    net = ContactNetwork.from_packing(triangular_crystal())
    region = Region(net, Boundary(6.0, tuple(net.packing.box / 2 + [0.013, 0.021])))
    loc = local_determination(region)
    assert loc.n_parallel > 0
    det = determined_set(region, loc).determined
    assert not np.any(loc.determined & ~det)
    D = exact_separations(net)[0]
    found = 0
    for k, g in enumerate(region.grains.tolist()):
        if loc.consumed[k]:
            continue
        mine = [c for c in range(region.n_contacts)
                if g in (net.i[region.contacts[c]], net.j[region.contacts[c]])
                and not loc.determined[c]]
        if len(mine) == 2:
            (ax, ay), (bx, by) = (D[region.contacts[c]] for c in mine)
            assert ax * by - ay * bx == 0
            assert not det[mine].any()  # consuming this grain would have been unsound
            found += 1
    assert found == loc.n_parallel


def test_integer_matrix_is_the_force_matrix_with_scaled_columns():
    """The one integer builder against the float A(R) of rigidpts.system: column c of the
    integer matrix is 2^K |d_c| times column c of A (force rows), and the stress rows carry
    a further 2^K (A's stress rows hold r^a r^b / r)."""
    net = ContactNetwork.from_packing(dense_random_packing(40, 6.0, 3))
    for size in (3.5, 6.0):
        system = build_system(net, size, (3.0, 3.0))
        rows, cols, vals, shape = integer_matrix(net, system.contacts, system.grains,
                                                 system.is_whole)
        assert shape == system.A.shape
        K = exact_separations(net)[1]
        dense = np.zeros(shape)
        dense[rows, cols] = [float(v) for v in vals]
        scale = 2.0**K * net.distance[system.contacts]
        expect = system.A.toarray() * scale
        n_force = 2 * system.n_grains
        expect[n_force:] *= 2.0**K
        assert np.allclose(dense, expect, rtol=1e-12, atol=0)
        assert np.count_nonzero(dense) == len(vals) == np.count_nonzero(expect)


def test_echelon_circuits_are_null_vectors():
    """Each fundamental circuit is the support of a null vector mod p (checked exactly)."""
    net = ContactNetwork.from_packing(dense_random_packing(60, 7.0, 5))
    region = Region(net, Boundary(5.0, (3.5, 3.5)))
    rows, cols, vals, shape = integer_matrix(net, region.contacts, region.grains)
    p = 1125899906842597
    e = echelon_mod_p(rows, cols, vals, shape, p)
    free, member, coloop = fundamental_circuits(e)
    assert len(np.unique(free)) == shape[1] - e.rank
    A = np.zeros(shape, dtype=object)
    A[rows, cols] = vals
    Rq = e.R
    for f in np.unique(free):
        fpos = int(np.flatnonzero(e.cols == f)[0])
        x = np.zeros(shape[1], dtype=object)
        x[f] = 1
        for q, r in enumerate(e.pivot_rows):
            x[e.cols[e.pivot_cols[q]]] = (-int(Rq[r, fpos])) % p
        assert all(int(v) % p == 0 for v in A.dot(x))
        assert set(np.flatnonzero(x).tolist()) == {f, *member[free == f].tolist()}


@pytest.mark.parametrize("R", [2.0, 4.0])
def test_whole_and_region_rank_agree_with_the_frontal_pass(jammed, R):
    for net in jammed:
        for size in (R, float(net.packing.box.max())):
            a = RegionAnalysis(net, size, net.packing.box * 0.37)
            assert a.determination.rank == a.region.n_contacts - a.nullity
