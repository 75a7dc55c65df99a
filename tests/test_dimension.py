"""The dimension is a property of the data: the core runs unchanged on d = 3.

Spheres at random (generic) positions in a periodic cube: every count uses d = 3 (3 rows
per constraint grain, 6 stress rows, 6 trivial motions per cluster), the four rank methods
agree, the accounting identity closes, FIRE minimises and the files hold 3D packings, and
the stages that are 2D-only (the pictures) say so.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from rigidpts.analysis import RegionAnalysis
from rigidpts.errors import InvalidPackingError, RegionError
from rigidpts.network import ContactNetwork, stress_components
from rigidpts.nullity import METHODS, sweep_nullity
from rigidpts.packing import Packing, load_packing, save_packing
from rigidpts.rank.generic import generic_rank
from rigidpts.system import build_system

from .conftest import banked_network


def _spheres(n: int = 120, side: float = 4.5, seed: int = 0) -> Packing:
    rng = np.random.default_rng(seed)
    return Packing(rng.uniform(0, side, (n, 3)), np.full(n, 0.6), [side] * 3)


@pytest.fixture(scope="module")
def net3() -> ContactNetwork:
    return ContactNetwork(_spheres())


def test_packing_geometry_in_3d():
    p = _spheres(40, 4.0)
    assert p.dim == 3 and p.volume == pytest.approx(64.0)
    assert p.phi == pytest.approx(40 * 4 / 3 * np.pi * 0.6**3 / 64.0, rel=1e-14)
    assert p.scaled_to_phi(0.2).phi == pytest.approx(0.2, rel=1e-12)
    with pytest.raises(InvalidPackingError, match=r"box must have shape \(3,\)"):
        Packing(p.positions, p.radii, [4.0, 4.0])


@pytest.mark.parametrize("ext", ["npz", "gsd"])
def test_files_hold_3d_packings(tmp_path, ext):
    p = _spheres(40, 4.0)
    save_packing(tmp_path / f"p.{ext}", p)
    q = load_packing(tmp_path / f"p.{ext}")
    assert q.dim == 3 and np.array_equal(q.positions, p.positions)
    assert np.array_equal(q.box, p.box)


def test_network_counts_use_d(net3):
    assert net3.dim == 3 and net3.vector.shape == (net3.n_contacts, 3)
    # rattlers: fewer than d + 1 = 4 contacts among non-rattlers, none left
    assert net3.degree[~net3.rattler].min() >= 4
    assert np.allclose(net3.stress, net3.stress.T)
    assert net3.pressure == pytest.approx(np.trace(net3.stress) / 3)
    assert net3.n_contacts_isostatic == 3 * (net3.n_nonrattlers - 1) + 1
    assert len(stress_components(3)) == 6


def test_system_rows_and_stress_rows(net3):
    box = net3.packing.box
    part = build_system(net3, 3.0, box / 2)
    assert part.A.shape == (3 * part.n_grains, part.n_contacts)
    assert part.nominal_nullity == part.n_contacts - 3 * part.n_grains
    whole = build_system(net3, box.max(), box / 2)
    assert whole.A.shape == (3 * whole.n_grains + 6, whole.n_contacts)
    sig = net3.stress * net3.packing.volume
    expect = [sig[a, b] for a, b in stress_components(3)]
    assert np.allclose(whole.A[-6:] @ whole.f0, expect, rtol=1e-12)
    assert np.allclose(whole.b[-6:], expect, rtol=0, atol=0)


def test_four_methods_agree_in_3d(net3):
    rng = np.random.default_rng(1)
    box = net3.packing.box
    sizes = [1.5, 2.5, 3.5, 4.4, box.max()]
    for center in [box / 2, *rng.uniform(0, 1, (2, 3)) * box]:
        sweeps = {m: sweep_nullity(net3, sizes, center, m) for m in METHODS}
        ref = sweeps["auto"].nullities
        assert all(np.array_equal(s.nullities, ref) for s in sweeps.values())
        assert np.all(np.diff(ref[:-1]) >= 0) and ref[-1] > 0


def test_generic_equals_exact_at_random_positions(net3):
    """Random real positions are generic: the randomized generic rank equals the exact one."""
    box = net3.packing.box
    for size in (2.5, 3.5, box.max()):
        s = build_system(net3, size, box / 2)
        g = generic_rank(net3, s.contacts, s.grains, stress_rows=s.is_whole)
        assert s.n_contacts - g == sweep_nullity(net3, [size], box / 2, "exact").nullities[0]


@pytest.mark.parametrize("size", [2.0, 2.5, 3.0, 3.5, 4.0])
def test_accounting_identity_in_3d(net3, size):
    """dn - dn_nom = local + isostatic + 6 k + glue + special, every term its own algorithm."""
    box = net3.packing.box
    a = RegionAnalysis(net3, size, box / 2 + [0.11, -0.07, 0.05])
    a.check()
    assert a.identity_residual == 0
    assert a.terms["clusters"] == 6 * a.k
    assert a.dn_local == 3 * a.local.n_consumed - a.local.n_determined


def test_whole_system_identity_in_3d(net3):
    a = RegionAnalysis(net3, net3.packing.box.max(), net3.packing.box / 2)
    a.check()
    # a rigid periodic box: the stress rows and d translations leave dn = dn_nom + d
    assert a.nullity - a.nominal_nullity == 3


def test_two_dimensional_stages_refuse_3d(net3):
    from rigidpts.plotting import draw_packing

    with pytest.raises(InvalidPackingError, match="2D"):
        draw_packing(net3, size=2.0, layers=("grains",))


def test_fire_minimises_the_3d_packing(net3):
    """The generator's minimiser takes the same 3D packing: force balance on every grain."""
    from rigidpts.generate import minimize

    r = minimize(net3.packing)
    assert r.converged and r.packing.dim == 3
    relaxed = ContactNetwork.from_packing(r.packing)
    assert relaxed.residual <= 1e-12
    assert np.abs(relaxed.net_force[~relaxed.rattler]).max() <= 1e-12 * relaxed.force.mean()


# -- jammed sphere packings (the generator's own 3D states) -----------------------------------

@pytest.fixture(scope="module")
def jammed3():
    return banked_network(160, 0.02, seed=3, dim=3)


def test_methods_agree_on_a_jammed_3d_packing(jammed3):
    rng = np.random.default_rng(2)
    box = jammed3.packing.box
    sizes = [2.0, 3.0, 4.0, 5.0, 5.5, box.max()]
    for center in [box / 2, *rng.uniform(0, 1, (2, 3)) * box]:
        sweeps = {m: sweep_nullity(jammed3, sizes, center, m) for m in METHODS}
        ref = sweeps["exact"].nullities
        assert all(np.array_equal(s.nullities, ref) for s in sweeps.values()), center
    # the whole jammed system: the stress rows and the 3 translations
    whole = sweeps["exact"].records[-1]
    assert whole.whole and whole.nullity - whole.nominal_nullity == 3


def test_jammed_3d_network_is_in_equilibrium_and_hyperstatic(jammed3):
    n_prime = jammed3.packing.n - int(jammed3.rattler.sum())
    assert jammed3.z_iso == pytest.approx(2 * (3 * (n_prime - 1) + 1) / n_prime)
    assert jammed3.z > jammed3.z_iso  # above jamming: more contacts than the isostatic count
    assert jammed3.residual < 1e-10


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(size=st.floats(1.0, 5.8), fx=st.floats(0, 1), fy=st.floats(0, 1), fz=st.floats(0, 1))
def test_accounting_identity_on_random_jammed_3d_regions(jammed3, size, fx, fy, fz):
    """dn - dn_nom = local + isostatic + 6 k + glue + special on any cube of a jammed
    sphere packing, each term from its own algorithm."""
    a = RegionAnalysis(jammed3, size, np.array([fx, fy, fz]) * jammed3.packing.box)
    try:
        assume(a.region.n_interior > 0)
    except RegionError:  # no grain centre inside: nothing to account for
        assume(False)
    a.check()
    assert a.identity_residual == 0
    assert a.terms["clusters"] == 6 * a.k


def test_two_exact_samplers_agree_on_a_jammed_3d_system(jammed3):
    """The force network ensemble of a whole jammed sphere packing (6 stress rows): the
    billiard walk and chr give the same C, and every network solves A f = b."""
    from rigidpts.sampling import Sampler

    whole = build_system(jammed3, jammed3.packing.box.max(), jammed3.packing.box / 2)
    b = Sampler.from_system(whole, "billiard", seed=1, keep_forces=True)
    rb = b.run(steps=2000)
    # 300000 steps gave R-hat 1.057 (unreliable) with scipy 1.17 / numpy 2.4: twice as many
    rc = Sampler.from_system(whole, "chr", seed=1).run(steps=600000)
    assert rb.nullity == rc.nullity > 0 and rb.reliable and rc.reliable
    assert abs(rb.C.mean - rc.C.mean) < 4 * np.hypot(rb.C.se, rc.C.se)
    f = b.networks().reshape(-1, whole.n_contacts)
    assert np.abs(whole.A @ f.T - whole.b[:, None]).max() < 1e-10 and f.min() >= 0
