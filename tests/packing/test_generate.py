"""Jammed-packing generation: random starts, phi_J bisection, trajectories, known values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rigidpts.errors import InvalidPackingError, ParameterError, RigidptsError
from rigidpts.generate import (
    find_jamming,
    generate_packing,
    generate_trajectory,
    random_packing,
)
from rigidpts.generate.fire import _floor_force
from rigidpts.network import ContactNetwork

META_KEYS = {"phi_J", "dphi", "seed", "k", "large_fraction", "residual", "fire_steps",
             "phi_J_first_quench", "dphi_realised", "protocol", "jammed", "pressure"}

def _residual_limit(p) -> float:
    """tol = 1e-12, or 3x the float64 floor estimate where that is larger."""
    net = ContactNetwork.from_packing(p)
    return max(1e-12, 3.0 * _floor_force(p) / net.force.mean())


@pytest.fixture(scope="module")
def trajectory():
    return generate_trajectory(64, [1e-3, 1e-1, 1e-2, 1e-4, 1e-6], seed=5)


# -- random_packing -----------------------------------------------------------------------
@pytest.mark.parametrize(("n", "frac", "n_large"), [(16, 1 / 3, 5), (100, 1 / 3, 33),
                                                   (64, 0.5, 32), (17, 0.5, 8), (30, 0.0, 0)])
def test_random_packing_composition(n, frac, n_large):
    p = random_packing(n, 0.8, seed=1, large_fraction=frac)
    assert p.n == n
    assert int(np.sum(p.radii == 0.7)) == n_large == round(n * frac)
    assert int(np.sum(p.radii == 0.5)) == n - n_large
    assert p.phi == pytest.approx(0.8, rel=1e-14)
    assert p.metadata["seed"] == 1 and p.metadata["large_fraction"] == frac


def test_random_packing_aspect_and_size_ratio():
    p = random_packing(50, 0.7, seed=3, size_ratio=1.2, aspect=2.0)
    assert p.box[0] / p.box[1] == pytest.approx(2.0)
    assert set(np.unique(p.radii)) == {0.5, 0.6}
    assert p.phi == pytest.approx(0.7)


def test_random_packing_reproducible_bit_for_bit():
    a, b = random_packing(40, 0.8, seed=12), random_packing(40, 0.8, seed=12)
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.box.tobytes() == b.box.tobytes()
    c = random_packing(40, 0.8, seed=13)
    assert not np.array_equal(a.positions, c.positions)


@pytest.mark.parametrize("kwargs", [
    {"n": 1}, {"n": 0}, {"n": 2.5}, {"n": True}, {"phi": 0.0}, {"phi": -0.3},
    {"phi": math.nan}, {"large_fraction": 1.5}, {"large_fraction": -0.1},
    {"size_ratio": 0.9}, {"aspect": 0.0}, {"n": 2, "phi": 0.9},  # box too small
])
def test_random_packing_bad_input(kwargs):
    args = {"n": 20, "phi": 0.8, "seed": 0, **kwargs}
    with pytest.raises(InvalidPackingError):
        random_packing(**args)


# -- find_jamming -------------------------------------------------------------------------
@pytest.mark.parametrize("frac", [1 / 3, 0.5])
@pytest.mark.parametrize("seed", [0, 1])
def test_find_jamming_n64(frac, seed):
    res = find_jamming(64, seed, frac)
    assert res.phi_hi - res.phi_lo <= 1e-7
    assert res.phi_lo < res.phi_J < res.phi_hi
    assert 0.83 <= res.phi_J <= 0.86
    assert res.bisections >= math.ceil(math.log2(0.1 / 1e-7))  # [0.8, 0.9] halved to 1e-7
    p = res.packing
    assert p.phi == pytest.approx(res.phi_hi, rel=1e-12)
    net = ContactNetwork.from_packing(p)
    assert net.pressure > 0
    assert net.n_contacts >= net.n_contacts_isostatic
    # Within 1e-7 of jamming the pressure is tiny: P ~ 0.3 dphi, so well below 1e-6.
    assert net.pressure < 1e-6
    assert net.residual == p.metadata["residual"] <= _residual_limit(p)
    # Just below phi_lo the same state unjams; just above it stays jammed (the bracket).
    assert res.steps > 0 and res.seconds > 0


def test_find_jamming_bad_input():
    with pytest.raises(InvalidPackingError):
        find_jamming(1, 0)
    with pytest.raises(InvalidPackingError):
        find_jamming(16, 0, tol=0.0)
    with pytest.raises(RigidptsError):
        find_jamming(16, 0, large_fraction=2.0)


# -- generate_trajectory ------------------------------------------------------------------
def test_trajectory_order_and_metadata(trajectory):
    assert [p.metadata["dphi"] for p in trajectory.packings] == [1e-3, 1e-1, 1e-2, 1e-4, 1e-6]
    assert trajectory.dphis == [1e-3, 1e-1, 1e-2, 1e-4, 1e-6]
    assert len(trajectory.results) == 5
    for p, r in zip(trajectory.packings, trajectory.results, strict=True):
        assert META_KEYS <= set(p.metadata)
        assert p.metadata["phi_J"] == trajectory.phi_J == trajectory.jamming.phi_J
        assert p.metadata["seed"] == 5 and p.metadata["k"] == 1.0
        assert p.metadata["large_fraction"] == 1 / 3
        assert p.metadata["fire_steps"] == r.steps
        assert p.phi == pytest.approx(trajectory.phi_J + p.metadata["dphi"], abs=1e-13)
        assert p.metadata["jammed"] is True


def test_compress_metadata_refers_to_the_first_quench(trajectory):
    assert trajectory.protocol == "compress" and trajectory.first_quench is trajectory.jamming
    for p in trajectory.packings:
        m = p.metadata
        assert m["protocol"] == "compress"
        assert m["phi_J_first_quench"] == m["phi_J"] == trajectory.phi_J
        assert m["dphi_realised"] == p.phi - m["phi_J"]
        assert abs(m["dphi_realised"] - m["dphi"]) <= 1e-12


def test_trajectory_states_are_jammed_and_balanced(trajectory):
    for p in trajectory.packings:
        net = ContactNetwork.from_packing(p)
        assert net.pressure > 0
        assert net.n_contacts >= net.n_contacts_isostatic
        assert net.residual == p.metadata["residual"] <= _residual_limit(p)
        if p.metadata["dphi"] >= 0.1:
            assert net.residual <= 1e-12


def test_trajectory_pressure_and_excess_contacts_fall_with_dphi(trajectory):
    order = np.argsort([p.metadata["dphi"] for p in trajectory.packings])
    nets = [ContactNetwork.from_packing(trajectory.packings[i]) for i in order]
    dphis = np.array([trajectory.packings[i].metadata["dphi"] for i in order])
    pressure = np.array([n.pressure for n in nets])
    dz = np.array([n.z - n.z_iso for n in nets])
    assert np.all(np.diff(pressure) > 0)
    assert np.all(np.diff(dz) >= 0) and dz[-1] > dz[0]
    # P is linear in dphi near jamming with a slope ~0.25-0.35 (harmonic disks, d = k = 1).
    assert np.all((pressure[:3] / dphis[:3] > 0.15) & (pressure[:3] / dphis[:3] < 0.5))


def test_progress_callback():
    calls = []
    generate_trajectory(16, [0.05, 0.01, 0.05], seed=1, jamming_tol=1e-4,
                        progress=lambda i, total, info: calls.append((i, total, info)))
    assert [(i, t) for i, t, _ in calls] == [(1, 3), (2, 3), (3, 3)]
    assert calls[0][2]["stage"] == "jamming"
    assert [c[2]["dphi"] for c in calls[1:]] == [0.01, 0.05]  # compressed in order
    assert {"phi", "phi_J", "residual", "pressure", "steps", "seconds"} <= set(calls[1][2])


def test_trajectory_reproducible_with_seed():
    a = generate_trajectory(32, [0.01, 0.001], seed=8, jamming_tol=1e-6)
    b = generate_trajectory(32, [0.01, 0.001], seed=8, jamming_tol=1e-6)
    assert a.phi_J == b.phi_J
    for p, q in zip(a.packings, b.packings, strict=True):
        assert p.positions.tobytes() == q.positions.tobytes()
        assert p.metadata == q.metadata
    c = generate_trajectory(32, [0.01], seed=9, jamming_tol=1e-6)
    assert c.phi_J != a.phi_J


def test_generate_packing_is_one_state_trajectory():
    p = generate_packing(32, 0.02, seed=3, jamming_tol=1e-6)
    q = generate_trajectory(32, [0.02], seed=3, jamming_tol=1e-6).packings[0]
    assert p.positions.tobytes() == q.positions.tobytes()
    assert p.metadata["dphi"] == 0.02


def test_decompress_protocol_runs_in_reverse():
    t = generate_trajectory(32, [0.001, 0.05], seed=2, jamming_tol=1e-6,
                            protocol="decompress")
    assert [p.metadata["protocol"] for p in t.packings] == ["decompress"] * 2
    assert [p.metadata["dphi"] for p in t.packings] == [0.001, 0.05]
    assert all(ContactNetwork.from_packing(p).pressure > 0 for p in t.packings)
    assert t.protocol == "decompress" and t.first_quench is not t.jamming


@pytest.mark.parametrize("dphis", [[0.0], [-0.01], [0.31], [math.nan], [], [math.inf]])
@pytest.mark.parametrize("protocol", ["compress", "decompress"])
def test_trajectory_bad_dphi(dphis, protocol):
    # a ParameterError, and still an InvalidPackingError as before
    with pytest.raises(ParameterError) as info:
        generate_trajectory(16, dphis, seed=0, protocol=protocol)
    assert isinstance(info.value, InvalidPackingError)


@pytest.mark.parametrize("kwargs", [{"protocol": "anneal"}, {"protocol": None},
                                    {"tol": -1.0}, {"tol": math.nan}, {"dphis": 0.01},
                                    {"dphis": [1e-8]}, {"jamming_tol": 0.0},
                                    {"jamming_tol": 0.5},
                                    {"dphis": [1e-6], "jamming_tol": 1e-5,
                                     "protocol": "decompress"}])
def test_trajectory_bad_arguments_are_parameter_errors(kwargs):
    args = {"n": 16, "dphis": [0.01], "seed": 0, **kwargs}
    with pytest.raises(ParameterError) as info:
        generate_trajectory(**args)
    assert isinstance(info.value, InvalidPackingError)


def test_protocol_error_names_the_value():
    with pytest.raises(ParameterError, match="'anneal'"):
        generate_trajectory(16, [0.01], seed=0, protocol="anneal")


@pytest.mark.parametrize("kwargs", [{"n": 1}, {"n": 3.0}, {"large_fraction": 2.0}])
def test_trajectory_bad_packing_arguments(kwargs):
    args = {"n": 16, "dphis": [0.01], "seed": 0, **kwargs}
    with pytest.raises(InvalidPackingError):
        generate_trajectory(**args)


def test_generate_packing_bad_dphi():
    with pytest.raises(ParameterError, match="dphi"):
        generate_packing(16, 0.5, seed=0)
    with pytest.raises(InvalidPackingError):  # still caught as before
        generate_packing(16, 0.0, seed=0)
    with pytest.raises(ValueError):
        generate_packing(16, 0.0, seed=0)


# -- slow: scaling laws on a small ensemble -----------------------------------------------
@pytest.mark.slow
def test_scaling_laws_small_ensemble():
    """z - z_iso ~ dphi^(1/2) (exponent 0.4-0.6, prefactor ~3.5), P/dphi ~ 0.25-0.35 and
    a few per cent rattlers close to jamming; N^2 dphi >= 65 throughout."""
    dphis = [1e-3, 3e-3, 1e-2, 3e-2, 1e-1]
    dz, pres, ratt = [], [], []
    for seed in range(4):
        t = generate_trajectory(256, dphis, seed=seed)
        nets = [ContactNetwork.from_packing(p) for p in t.packings]
        dz.append([n.z - n.z_iso for n in nets])
        pres.append([n.pressure for n in nets])
        ratt.append(nets[0].rattler.mean())
    dz, pres = np.mean(dz, axis=0), np.mean(pres, axis=0)
    slope = np.polyfit(np.log(dphis), np.log(dz), 1)[0]
    assert 0.4 < slope < 0.6
    assert 2.5 < dz[0] / math.sqrt(dphis[0]) < 4.5
    assert 0.2 < pres[0] / dphis[0] < 0.4
    assert 0.01 < np.mean(ratt) < 0.1


@pytest.mark.slow
def test_large_system_trajectory():
    t = generate_trajectory(1024, [1e-4, 1e-2, 1e-1], seed=0)
    assert 0.83 <= t.phi_J <= 0.86
    for p in t.packings:
        net = ContactNetwork.from_packing(p)
        assert net.pressure > 0 and net.n_contacts >= net.n_contacts_isostatic
        assert net.residual <= _residual_limit(p)
