"""FIRE kernels against the plain reference, and the minimiser's contract."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigidpts.errors import ConvergenceError
from rigidpts.generate.fire import _floor_force, energy_and_forces, minimize
from rigidpts.generate.jamming import random_packing
from rigidpts.network import ContactNetwork, find_contacts
from rigidpts.packing import reference
from rigidpts.packing.model import Packing


def _assert_matches_reference(p: Packing) -> None:
    energy, forces = energy_and_forces(p)
    ref_e = reference.energy(p.positions, p.radii, p.box, p.k)
    ref_f = reference.grain_forces(p.positions, p.radii, p.box, p.k)
    assert energy == pytest.approx(ref_e, rel=1e-13, abs=1e-300)
    scale = max(np.abs(ref_f).max(), 1e-300)
    np.testing.assert_allclose(forces, ref_f, rtol=0, atol=1e-13 * scale)


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(2, 120),
    phi=st.floats(0.3, 1.1),
    aspect=st.sampled_from([1.0, 0.5, 1.7, 3.0]),
    large=st.sampled_from([0.0, 1 / 3, 0.5, 1.0]),
    seed=st.integers(0, 2**32 - 1),
)
def test_forces_and_energy_match_reference(n, phi, aspect, large, seed):
    """Random overlapping configurations, square and rectangular, small and large boxes:
    the cell-list path and the all-pairs path both reproduce the O(N^2) reference."""
    try:
        p = random_packing(n, phi, seed, large, aspect=aspect)
    except Exception:  # box too small for this n / phi / aspect: nothing to test
        return
    _assert_matches_reference(p)


def test_forces_across_periodic_images():
    """Pairs that touch only through the x, y and corner images, in a rectangular box."""
    box = [7.0, 5.0]
    pos = [[0.1, 0.2], [6.3, 0.2], [0.1, 4.5], [6.5, 4.7], [3.5, 2.5]]
    p = Packing(pos, [0.5, 0.5, 0.5, 0.7, 0.5], box)
    i, j, shift, _ = find_contacts(p)
    assert {tuple(s) for s in shift.tolist()} >= {(-1, 0), (0, -1), (-1, -1)}
    _assert_matches_reference(p)
    _, forces = energy_and_forces(p)
    assert np.abs(forces[0]).max() > 0.1  # grain 0 is pushed only through images
    np.testing.assert_allclose(forces.sum(axis=0), 0.0, atol=1e-15)


def test_large_system_uses_cells_and_matches_reference():
    p = random_packing(1500, 0.85, seed=11, aspect=1.3)
    _assert_matches_reference(p)


def test_forces_are_minus_gradient_of_energy():
    p = random_packing(40, 0.95, seed=5, aspect=1.5)
    _, forces = energy_and_forces(p)
    h = 1e-6
    rng = np.random.default_rng(0)
    for g, a in zip(rng.integers(0, p.n, 12), rng.integers(0, 2, 12), strict=True):
        up, down = np.array(p.positions), np.array(p.positions)
        up[g, a] += h
        down[g, a] -= h
        e_up = energy_and_forces(p.with_positions(up))[0]
        e_down = energy_and_forces(p.with_positions(down))[0]
        grad = (e_up - e_down) / (2 * h)
        assert forces[g, a] == pytest.approx(-grad, rel=1e-5, abs=1e-9)


def _energy_at_scale(p: Packing, lam: float) -> float:
    q = Packing(p.positions * lam, p.radii, p.box * lam, p.k)
    return energy_and_forces(q)[0]


def test_pressure_is_minus_dU_dV_random_configuration():
    """Affine dilation of an overlapping (not minimised) configuration: the virial pressure
    over all contacts equals -dU/dV with V = Lx Ly."""
    p = random_packing(60, 0.95, seed=2, aspect=1.25)
    i, j, _, vec = find_contacts(p)
    r = np.hypot(vec[:, 0], vec[:, 1])
    s = p.radii[i] + p.radii[j]
    f = (p.k / s) * (1 - r / s)
    virial = np.sum(f * r) / (2 * p.volume)  # tr(sigma)/2 with sigma = sum f r r / (r V)
    h = 1e-6
    dU = _energy_at_scale(p, 1 + h) - _energy_at_scale(p, 1 - h)
    dV = p.volume * ((1 + h) ** 2 - (1 - h) ** 2)
    assert virial > 0
    assert -dU / dV == pytest.approx(virial, rel=1e-6)


def test_pressure_is_minus_dU_dV_minimised_packing():
    """On a force-balanced packing the network pressure (rattlers excluded) is -dU/dV."""
    res = minimize(random_packing(64, 0.9, seed=4))
    p = res.packing
    net = ContactNetwork.from_packing(p)
    h = 1e-6
    dU = _energy_at_scale(p, 1 + h) - _energy_at_scale(p, 1 - h)
    dV = p.volume * ((1 + h) ** 2 - (1 - h) ** 2)
    assert net.pressure > 0
    assert -dU / dV == pytest.approx(net.pressure, rel=1e-6)


def test_minimize_reaches_tolerance_and_reports_network_residual():
    p = random_packing(100, 0.92, seed=7)
    res = minimize(p, tol=1e-12)
    net = ContactNetwork.from_packing(res.packing)
    assert res.converged and res.status == "converged"
    assert res.residual == net.residual <= 1e-12
    assert res.packing.metadata["residual"] == res.residual
    assert res.energy == pytest.approx(reference.energy(
        res.packing.positions, res.packing.radii, res.packing.box), rel=1e-12)
    assert res.energy < energy_and_forces(p)[0]
    assert res.steps > 0 and res.seconds > 0
    assert np.all((res.packing.positions >= 0) & (res.packing.positions < p.box))
    np.testing.assert_array_equal(res.packing.radii, p.radii)
    np.testing.assert_array_equal(res.packing.box, p.box)
    with pytest.raises(AttributeError):
        res.steps = 3  # frozen


def test_rattlers_carry_no_force_after_minimize():
    """Whole-packing force balance, rattlers included (they are relaxed out of contact)."""
    res = minimize(random_packing(200, 0.86, seed=3), tol=1e-10)
    net = ContactNetwork.from_packing(res.packing)
    assert net.rattler.any()
    forces = reference.grain_forces(res.packing.positions, res.packing.radii, res.packing.box)
    per_grain = np.hypot(forces[:, 0], forces[:, 1])
    assert per_grain[net.rattler].max() <= 1e-10 * net.force.mean()
    assert per_grain.max() / net.force.mean() <= 1e-10


def test_minimize_is_deterministic():
    p = random_packing(80, 0.9, seed=9)
    a, b = minimize(p), minimize(p)
    np.testing.assert_array_equal(a.packing.positions, b.packing.positions)
    assert a.steps == b.steps


def test_fire_alone_and_newton_reach_the_same_minimum():
    p = random_packing(64, 0.9, seed=1)
    fire_only = minimize(p, newton=False, tol=1e-11)
    polished = minimize(p, tol=1e-11)
    assert fire_only.newton_steps == 0
    assert fire_only.residual <= 1e-11 and polished.residual <= 1e-11
    assert polished.energy == pytest.approx(fire_only.energy, rel=1e-9)


def test_unjammed_packing_relaxes_to_zero_energy():
    res = minimize(random_packing(50, 0.5, seed=2))
    assert res.status == "zero_energy" and res.converged and res.zero_energy
    assert res.energy == 0.0
    assert ContactNetwork.from_packing(res.packing).n_contacts == 0


def test_floor_status_near_jamming_is_honest():
    """Asking for far below the round-off floor returns the floor, flagged, not a loop."""
    res = minimize(random_packing(64, 0.9, seed=1), tol=1e-20)
    net = ContactNetwork.from_packing(res.packing)
    floor = _floor_force(res.packing) / net.force.mean()
    assert not res.converged and res.status == "floor"
    assert res.residual == net.residual <= 3 * floor


def test_strict_raises_and_budget_is_respected():
    p = random_packing(100, 0.9, seed=7)
    res = minimize(p, max_steps=10, newton=False)
    assert not res.converged and res.status == "max_steps" and res.steps <= 10
    with pytest.raises(ConvergenceError, match="residual"):
        minimize(p, max_steps=10, newton=False, strict=True)


@pytest.mark.parametrize("kwargs", [{"tol": 0.0}, {"dt_max": -0.1}, {"max_steps": 0}])
def test_bad_parameters_raise(kwargs):
    with pytest.raises(ValueError):
        minimize(random_packing(10, 0.8, seed=0), **kwargs)


def test_hessian_is_jacobian_of_minus_forces():
    """The Newton polish's Hessian equals -dF/dx by finite differences (non-rattlers)."""
    from rigidpts.generate.fire import _hessian

    p = minimize(random_packing(40, 0.9, seed=6)).packing
    net = ContactNetwork.from_packing(p)
    h, idx = _hessian(net)
    h = h.toarray()
    np.testing.assert_allclose(h, h.T, atol=1e-14)
    step = 1e-7
    for col in (0, 3, 2 * len(idx) - 1):
        g, a = idx[col // 2], col % 2
        up, down = np.array(p.positions), np.array(p.positions)
        up[g, a] += step
        down[g, a] -= step
        f_up = ContactNetwork.from_packing(p.with_positions(up)).net_force[idx].ravel()
        f_down = ContactNetwork.from_packing(p.with_positions(down)).net_force[idx].ravel()
        np.testing.assert_allclose(-(f_up - f_down) / (2 * step), h[:, col], atol=1e-6)
