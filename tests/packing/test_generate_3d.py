"""The generator in three dimensions: the same kernels, minimiser and bisection on spheres.

Known 3D values for the O'Hern et al. (2003) mixture (diameter ratio 1.4, half large):
phi_J ~ 0.64-0.65, P linear in dphi, z - z_iso ~ sqrt(dphi) with z_iso = 6 from the
isostatic count 3(N' - 1) + 1, rattlers with fewer than 4 contacts removed recursively.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigidpts.errors import InvalidPackingError, ParameterError
from rigidpts.generate import (
    energy_and_forces,
    find_jamming,
    generate_packing,
    generate_trajectory,
    minimize,
    random_packing,
)
from rigidpts.generate.fire import _floor_force, _hessian
from rigidpts.network import ContactNetwork, find_contacts
from rigidpts.packing import reference
from rigidpts.packing.model import Packing

DPHIS = [1e-4, 1e-3, 1e-2]


def _assert_matches_reference(p: Packing) -> None:
    energy, forces = energy_and_forces(p)
    ref_f = reference.grain_forces(p.positions, p.radii, p.box, p.k)
    assert energy == pytest.approx(reference.energy(p.positions, p.radii, p.box, p.k),
                                   rel=1e-13, abs=1e-300)
    scale = max(np.abs(ref_f).max(), 1e-300)
    np.testing.assert_allclose(forces, ref_f, rtol=0, atol=1e-13 * scale)


def _residual_limit(p: Packing) -> float:
    """tol = 1e-12, or 3x the float64 floor estimate where that is larger."""
    net = ContactNetwork.from_packing(p)
    return max(1e-12, 3.0 * _floor_force(p) / net.force.mean())


def _rattlers_by_hand(p: Packing) -> np.ndarray:
    """Fewer than d + 1 = 4 contacts among the remaining grains, removed until none is left."""
    i, j, _, _ = reference.bruteforce_contacts(p.positions, p.radii, p.box)
    gone = np.zeros(p.n, bool)
    while True:
        keep = ~gone[i] & ~gone[j]
        degree = np.bincount(i[keep], minlength=p.n) + np.bincount(j[keep], minlength=p.n)
        new = ~gone & (degree < 4)
        if not new.any():
            return gone
        gone |= new


@pytest.fixture(scope="module", params=["compress", "decompress"])
def trajectory(request):
    return generate_trajectory(256, DPHIS, seed=1, dim=3, protocol=request.param)


# -- kernels ------------------------------------------------------------------------------
@settings(max_examples=30, deadline=None)
@given(n=st.integers(2, 150), phi=st.floats(0.2, 0.9),
       aspect=st.sampled_from([1.0, 0.6, 1.8]), large=st.sampled_from([0.0, 0.5, 1.0]),
       seed=st.integers(0, 2**32 - 1))
def test_3d_forces_and_energy_match_reference(n, phi, aspect, large, seed):
    """The 27-cell path and the all-pairs fallback both reproduce the O(N^2) reference."""
    try:
        p = random_packing(n, phi, seed, large, aspect=aspect, dim=3)
    except InvalidPackingError:  # box too small for this n / phi: nothing to test
        return
    _assert_matches_reference(p)


def test_3d_cell_list_and_periodic_images():
    """A box of 5x5x6 cells; pairs that touch only through face, edge and corner images."""
    p = random_packing(2000, 0.6, seed=3, aspect=0.8, dim=3)
    assert int(p.box.min() / (2 * p.radii.max() + 0.3)) >= 3
    _assert_matches_reference(p)
    box = [6.0, 6.5, 7.0]
    q = Packing([[0.1, 0.1, 0.1], [5.9, 0.2, 0.1], [0.1, 6.3, 6.8], [5.8, 6.2, 6.9],
                 [3.0, 3.0, 3.0]], [0.5, 0.5, 0.5, 0.7, 0.5], box)
    _, _, shift, _ = find_contacts(q)
    assert {(-1, 0, 0), (0, -1, -1), (-1, -1, -1)} <= {tuple(s) for s in shift.tolist()}
    _assert_matches_reference(q)
    assert np.abs(energy_and_forces(q)[1].sum(axis=0)).max() <= 1e-15


def test_3d_forces_are_minus_gradient_of_energy():
    p = random_packing(60, 0.7, seed=5, dim=3)
    _, forces = energy_and_forces(p)
    h = 1e-6
    rng = np.random.default_rng(0)
    for g, a in zip(rng.integers(0, p.n, 12), rng.integers(0, 3, 12), strict=True):
        up, down = np.array(p.positions), np.array(p.positions)
        up[g, a] += h
        down[g, a] -= h
        grad = (energy_and_forces(p.with_positions(up))[0]
                - energy_and_forces(p.with_positions(down))[0]) / (2 * h)
        assert forces[g, a] == pytest.approx(-grad, rel=1e-5, abs=1e-9)


# -- random starts --------------------------------------------------------------------------
def test_3d_random_packing_defaults_and_box():
    p = random_packing(100, 0.6, seed=2, dim=3)
    assert p.dim == 3 and p.positions.shape == (100, 3) and p.box.shape == (3,)
    assert int(np.sum(p.radii == 0.7)) == 50 and p.metadata["large_fraction"] == 0.5
    assert p.phi == pytest.approx(0.6, rel=1e-14)
    assert p.box[0] == p.box[1] == p.box[2]
    q = random_packing(100, 0.6, seed=2, large_fraction=1 / 3, aspect=1.5, dim=3)
    assert int(np.sum(q.radii == 0.7)) == 33 and q.box[0] / q.box[1] == pytest.approx(1.5)
    assert q.box[1] == q.box[2] and q.phi == pytest.approx(0.6, rel=1e-14)
    again = random_packing(100, 0.6, seed=2, dim=3)
    assert again.positions.tobytes() == p.positions.tobytes()
    assert random_packing(16, 0.84, seed=1).dim == 2  # the default stays 2D


@pytest.mark.parametrize("dim", [1, 4, 2.0, True, "3"])
def test_dim_must_be_2_or_3(dim):
    for call in (lambda: random_packing(20, 0.6, seed=0, dim=dim),
                 lambda: find_jamming(20, 0, dim=dim),
                 lambda: generate_trajectory(20, [0.01], 0, dim=dim)):
        with pytest.raises(ParameterError, match="dim must be 2 or 3"):
            call()


# -- the minimiser --------------------------------------------------------------------------
def test_3d_minimize_reaches_mechanical_equilibrium():
    """Residual 1e-12 on the network; rattlers relaxed too; FIRE alone finds the same state."""
    start = random_packing(128, 0.75, seed=4, dim=3)
    res = minimize(start)
    assert res.converged and res.status == "converged" and res.newton_steps >= 1
    net = ContactNetwork.from_packing(res.packing)
    assert net.residual == res.residual <= 1e-12
    _, forces = energy_and_forces(res.packing)
    assert np.abs(forces).max() <= 1e-11 * net.force.mean()  # every grain, rattlers too
    fire_only = minimize(start, newton=False)
    assert fire_only.residual <= 1e-12
    assert fire_only.energy == pytest.approx(res.energy, rel=1e-9)


def test_3d_hessian_is_jacobian_of_minus_forces():
    p = minimize(random_packing(40, 0.75, seed=6, dim=3)).packing
    net = ContactNetwork.from_packing(p)
    h, idx = _hessian(net)
    h = h.toarray()
    assert h.shape == (3 * len(idx),) * 2
    np.testing.assert_allclose(h, h.T, atol=1e-14)
    step = 1e-7
    for col in (0, 4, 3 * len(idx) - 1):
        g, a = idx[col // 3], col % 3
        up, down = np.array(p.positions), np.array(p.positions)
        up[g, a] += step
        down[g, a] -= step
        f_up = ContactNetwork.from_packing(p.with_positions(up)).net_force[idx].ravel()
        f_down = ContactNetwork.from_packing(p.with_positions(down)).net_force[idx].ravel()
        np.testing.assert_allclose(-(f_up - f_down) / (2 * step), h[:, col], atol=1e-6)


# -- phi_J ----------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_3d_phi_j_of_the_mixture(seed):
    """phi_J ~ 0.64 for the 3D mixture at N = 256, bisected to 1e-7; isostatic at phi_J."""
    jam = find_jamming(256, seed, dim=3)
    assert jam.phi_hi - jam.phi_lo <= 1e-7
    assert 0.63 <= jam.phi_J <= 0.66
    net = ContactNetwork.from_packing(jam.packing)
    assert net.n_contacts >= net.n_contacts_isostatic == 3 * (net.n_nonrattlers - 1) + 1
    assert net.z - net.z_iso < 0.05  # within a few contacts of isostatic
    assert jam.packing.metadata["large_fraction"] == 0.5


# -- trajectories, both protocols -----------------------------------------------------------
def test_3d_trajectory_states(trajectory):
    assert [p.metadata["dphi"] for p in trajectory.packings] == DPHIS
    for p, r in zip(trajectory.packings, trajectory.results, strict=True):
        assert p.dim == 3 and p.metadata["protocol"] == trajectory.protocol
        assert p.metadata["jammed"] and p.metadata["pressure"] > 0
        assert abs(p.phi - trajectory.phi_J - p.metadata["dphi"]) <= 1e-12
        assert r.residual <= _residual_limit(p)
    if trajectory.protocol == "decompress":
        top = trajectory.jamming.chain[0]  # the jump to phi_J(first quench) + max dphi
        assert top.phi == pytest.approx(trajectory.first_quench.phi_J + max(DPHIS), abs=1e-12)
        assert trajectory.jamming.phi_hi - trajectory.jamming.phi_lo <= 1e-7


def test_3d_force_balance_on_every_non_rattler(trajectory):
    for p in trajectory.packings:
        net = ContactNetwork.from_packing(p)
        balance = np.linalg.norm(net.net_force[~net.rattler], axis=1)
        assert balance.max() <= _residual_limit(p) * net.force.mean()
        assert net.degree[~net.rattler].min() >= 4


def test_3d_rattlers_and_isostatic_count(trajectory):
    """rigidpts.network's rattlers are the recursive fewer-than-4 rule; z_iso -> 6."""
    for p in trajectory.packings:
        net = ContactNetwork.from_packing(p)
        assert np.array_equal(net.rattler, _rattlers_by_hand(p))
        n_iso = 3 * (net.n_nonrattlers - 1) + 1
        assert net.n_contacts_isostatic == n_iso
        assert net.z_iso == pytest.approx(2 * n_iso / net.n_nonrattlers)
        assert 5.95 < net.z_iso < 6.0
        assert net.n_contacts > n_iso
        assert 0 < net.rattler.mean() < 0.1


def test_3d_pressure_linear_and_excess_contacts_sqrt(trajectory):
    nets = [ContactNetwork.from_packing(p) for p in trajectory.packings]
    pressure = np.array([n.pressure for n in nets])
    dz = np.array([n.z - n.z_iso for n in nets])
    p_slope = np.polyfit(np.log(DPHIS), np.log(pressure), 1)[0]
    z_slope = np.polyfit(np.log(DPHIS), np.log(dz), 1)[0]
    assert 0.95 < p_slope < 1.1  # P linear in dphi
    assert 0.14 < pressure[0] / DPHIS[0] < 0.25
    assert 0.35 < z_slope < 0.75  # z - z_iso ~ dphi^(1/2) (one N = 256 quench)
    assert all(3 < d / math.sqrt(x) < 12 for d, x in zip(dz, DPHIS, strict=True))


def test_3d_generate_packing_and_cli(tmp_path, capsys):
    from rigidpts.cli.main import main
    from rigidpts.packing.io import load_packings

    p = generate_packing(64, 0.01, seed=3, jamming_tol=1e-5, dim=3)
    assert p.dim == 3 and p.metadata["residual"] <= 1e-12
    out = tmp_path / "s.gsd"
    assert main(["generate", "--dim", "3", "--n", "64", "--dphi", "0.02", "0.01", "--seed",
                 "3", "-o", str(out), "--quiet"]) == 0
    assert "dim=3" in capsys.readouterr().out
    packings = load_packings(out)
    assert [q.dim for q in packings] == [3, 3]
    assert [q.metadata["dphi"] for q in packings] == [0.02, 0.01]
    assert all(int(np.sum(q.radii > 0.6)) == 32 for q in packings)


def test_2d_defaults_are_unchanged():
    """dim defaults to 2 with one third large grains, the generator's historical defaults."""
    t = generate_trajectory(16, [0.05], seed=2, jamming_tol=1e-4)
    p = t.packings[0]
    assert p.dim == 2 and p.metadata["large_fraction"] == 1 / 3
    assert int(np.sum(p.radii > 0.6)) == 5


# -- slow: larger 3D systems ----------------------------------------------------------------
@pytest.mark.slow
def test_3d_scaling_laws_small_ensemble():
    """Averaged over 4 quenches at N = 512: P/dphi ~ 0.18-0.2 and z - z_iso ~ dphi^(1/2)."""
    dphis = [1e-4, 1e-3, 1e-2, 1e-1]
    dz, pres, phi_j = [], [], []
    for seed in range(4):
        t = generate_trajectory(512, dphis, seed=seed, dim=3)
        nets = [ContactNetwork.from_packing(p) for p in t.packings]
        dz.append([n.z - n.z_iso for n in nets])
        pres.append([n.pressure for n in nets])
        phi_j.append(t.phi_J)
    dz, pres = np.mean(dz, axis=0), np.mean(pres, axis=0)
    assert 0.63 < np.mean(phi_j) < 0.66
    assert 0.4 < np.polyfit(np.log(dphis), np.log(dz), 1)[0] < 0.65
    assert 0.95 < np.polyfit(np.log(dphis[:3]), np.log(pres[:3]), 1)[0] < 1.1
    assert 0.15 < pres[0] / dphis[0] < 0.22


@pytest.mark.slow
@pytest.mark.parametrize("protocol", ["compress", "decompress"])
def test_3d_large_system_trajectory(protocol):
    t = generate_trajectory(1024, [1e-4, 1e-2, 1e-1], seed=0, dim=3, protocol=protocol)
    assert 0.63 <= t.phi_J <= 0.66
    for p in t.packings:
        net = ContactNetwork.from_packing(p)
        assert net.pressure > 0 and net.n_contacts >= net.n_contacts_isostatic
        assert net.residual <= _residual_limit(p)
