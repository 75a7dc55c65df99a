"""The decompression protocol (phi_J re-found from the top state) and protocol_report."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from rigidpts.errors import ConvergenceError, InvalidPackingError, ParameterError
from rigidpts.generate import find_jamming, generate_trajectory, minimize, random_packing
from rigidpts.generate.jamming import _is_jammed, branch_source, refind_jamming
from rigidpts.generate.protocols import format_report, protocol_report
from rigidpts.network import ContactNetwork
from rigidpts.packing.model import Packing

DPHIS = [1e-3, 1e-6, 0.05, 1e-5]  # any order; visited in decreasing order
SEEDS = (0, 1, 2, 3)
REALISED_TOL = 1e-12  # |phi - phi_J' - dphi|, documented in docs/generation.md


def _decides_jammed(state: Packing, phi: float) -> bool:
    """find_jamming's rule: minimise the affinely rescaled state, force balance + energy."""
    res = minimize(state.scaled_to_phi(phi), tol=1e-6, energy_floor=1e-20)
    return _is_jammed(res, 1e-6)


@pytest.fixture(scope="module")
def decompressed():
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # an unjammed state would warn
        return {seed: generate_trajectory(32, DPHIS, seed=seed, protocol="decompress")
                for seed in SEEDS}


# -- the decompress protocol --------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_every_decompressed_state_is_jammed(decompressed, seed):
    t = decompressed[seed]
    for p in t.packings:
        net = ContactNetwork.from_packing(p)
        assert p.metadata["jammed"] is True
        assert net.pressure > 0 and p.metadata["pressure"] == net.pressure
        assert net.n_contacts >= net.n_contacts_isostatic
    # ... and at the right distance from jamming: P/dphi ~ 0.3 down to dphi = 1e-6
    smallest = t.packings[DPHIS.index(1e-6)]
    assert 0.15 < smallest.metadata["pressure"] / 1e-6 < 0.6


@pytest.mark.parametrize("seed", SEEDS)
def test_decompress_metadata_and_realised_dphi(decompressed, seed):
    t = decompressed[seed]
    assert t.protocol == "decompress" and t.dphis == DPHIS
    assert t.phi_J == t.jamming.phi_J != t.first_quench.phi_J
    for p, d in zip(t.packings, DPHIS, strict=True):
        m = p.metadata
        assert m["protocol"] == "decompress" and m["dphi"] == d and m["seed"] == seed
        assert m["phi_J"] == t.phi_J
        assert m["phi_J_first_quench"] == t.first_quench.phi_J
        assert m["dphi_realised"] == p.phi - t.phi_J
        assert abs(m["dphi_realised"] - d) <= REALISED_TOL


@pytest.mark.parametrize("seed", SEEDS)
def test_rebisection_starts_from_the_top_state_and_closes(decompressed, seed):
    t = decompressed[seed]
    jam = t.jamming
    assert jam.phi_hi - jam.phi_lo <= 1e-7 and jam.phi_lo < jam.phi_J < jam.phi_hi
    top = jam.chain[0]
    assert top.phi == pytest.approx(t.first_quench.phi_J + max(DPHIS), abs=1e-14)
    phis = [c.phi for c in jam.chain]
    assert phis == sorted(phis, reverse=True) and phis[-1] == pytest.approx(jam.phi_hi)
    assert jam.packing.phi == pytest.approx(jam.phi_hi, rel=1e-12)


@pytest.mark.parametrize("seed", SEEDS)
def test_rebisected_phi_j_is_bracketed(decompressed, seed):
    """Unjammed 1e-6 below phi_J', jammed 1e-6 above: from the end of the decompression
    of the top state, and from the trajectory's own state closest to jamming."""
    t = decompressed[seed]
    pj = t.phi_J
    assert not _decides_jammed(t.jamming.packing, pj - 1e-6)
    assert _decides_jammed(t.jamming.packing, pj + 1e-6)
    closest = t.packings[DPHIS.index(1e-6)]
    assert not _decides_jammed(closest, pj - 1e-6)
    assert _decides_jammed(closest, pj + 1e-6 / 2)


def test_trajectory_states_branch_off_their_own_decompression(decompressed):
    """Decompressing the state closest to jamming again finds the same phi_J'."""
    t = decompressed[1]
    again = refind_jamming(t.packings[DPHIS.index(1e-6)])
    assert abs(again.phi_J - t.phi_J) <= 2e-7


def test_decompress_progress_callback():
    calls = []
    t = generate_trajectory(16, [0.01, 0.05, 0.01], seed=1, jamming_tol=1e-5,
                            protocol="decompress",
                            progress=lambda i, total, info: calls.append((i, total, info)))
    assert [(i, n) for i, n, _ in calls] == [(1, 3), (2, 3), (3, 3)]
    assert calls[0][2]["stage"] == "jamming" and calls[0][2]["phi_J"] == t.phi_J
    assert calls[0][2]["phi_J_first_quench"] == t.first_quench.phi_J
    assert [c[2]["dphi"] for c in calls[1:]] == [0.05, 0.01]  # decreasing
    assert t.packings[0] is t.packings[2]


def test_decompress_is_reproducible():
    a = generate_trajectory(16, [1e-4, 0.02], seed=6, jamming_tol=1e-6, protocol="decompress")
    b = generate_trajectory(16, [1e-4, 0.02], seed=6, jamming_tol=1e-6, protocol="decompress")
    assert a.phi_J == b.phi_J
    for p, q in zip(a.packings, b.packings, strict=True):
        assert p.positions.tobytes() == q.positions.tobytes() and p.metadata == q.metadata


@pytest.mark.slow
@pytest.mark.parametrize("n", [16, 64])
def test_decompress_many_seeds_all_jammed(n):
    """10 seeds down to dphi = 1e-6: nothing unjams, and P/dphi stays ~0.3 (the spread of P
    at fixed dphi is as small as for compression)."""
    dphis = [1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.1]
    trajs = [generate_trajectory(n, dphis, seed=s, protocol="decompress") for s in range(10)]
    rows = protocol_report(trajs)
    assert [r["n_unjammed"] for r in rows] == [0] * 6
    assert all(0.2 < r["p_over_dphi"] < 0.5 for r in rows)
    assert all(r["pressure_cv"] < 0.35 for r in rows)
    for t in trajs:
        closest = t.packings[0]
        assert not _decides_jammed(closest, t.phi_J - 1e-6)


# -- refind_jamming and branch_source -----------------------------------------------------
def test_refind_jamming_of_a_find_jamming_state():
    jam = find_jamming(16, seed=2, tol=1e-6)
    top = minimize(jam.packing.scaled_to_phi(jam.phi_J + 0.02)).packing
    again = refind_jamming(top, tol=1e-6)
    assert again.phi_hi - again.phi_lo <= 1e-6
    assert again.chain[0].phi == top.phi and len(again.chain) >= 2
    assert again.bisections >= len(again.chain) - 1
    assert ContactNetwork.from_packing(again.packing).pressure > 0


def test_refind_jamming_refuses_an_unjammed_state():
    loose = random_packing(16, 0.5, seed=0)
    with pytest.raises(ConvergenceError, match="not jammed"):
        refind_jamming(loose)


@pytest.mark.parametrize("kwargs", [{"tol": 0.0}, {"tol": 0.2}, {"tol": math.nan},
                                    {"step_fraction": 0.0}, {"step_fraction": 1.5},
                                    {"max_trials": 0}, {"max_trials": 2.5}])
def test_refind_jamming_bad_arguments(kwargs):
    p = random_packing(16, 0.9, seed=0)
    with pytest.raises(ParameterError):
        refind_jamming(p, **kwargs)


def test_branch_source_picks_the_lowest_state_above():
    chain = [random_packing(8, f, seed=0) for f in (0.9, 0.86, 0.84)]
    assert branch_source(chain, 0.95) is chain[0]
    assert branch_source(chain, 0.86) is chain[1]
    assert branch_source(chain, 0.85) is chain[1]
    assert branch_source(chain, 0.1) is chain[2]


# -- protocol_report ----------------------------------------------------------------------
def _state(dphi: float, pressure: float, jammed: bool = True, **meta) -> Packing:
    return Packing([[0.5, 0.5], [1.4, 0.5]], [0.5, 0.5], [3.0, 3.0], 1.0,
                   {"dphi": dphi, "pressure": pressure, "jammed": jammed, **meta})


def test_protocol_report_statistics():
    a = [_state(1e-3, 3e-4, phi_J=0.84, phi_J_first_quench=0.839, protocol="decompress"),
         _state(1e-2, 3e-3)]
    b = [_state(1e-3, 5e-4, phi_J=0.85, phi_J_first_quench=0.85, protocol="decompress"),
         _state(1e-2, 0.0, jammed=False)]
    rows = protocol_report([a, b])
    assert [r["dphi"] for r in rows] == [1e-3, 1e-2]
    r = rows[0]
    assert r["n_states"] == 2 and r["n_unjammed"] == 0
    assert r["pressure_mean"] == pytest.approx(4e-4)
    assert r["pressure_std"] == pytest.approx(np.std([3e-4, 5e-4], ddof=1))
    assert r["pressure_cv"] == pytest.approx(np.std([3e-4, 5e-4], ddof=1) / 4e-4)
    assert r["p_over_dphi"] == pytest.approx(0.4)
    assert r["phi_J_shift_mean"] == pytest.approx(0.0005)
    assert r["protocols"] == ["decompress"]
    r = rows[1]
    assert r["n_unjammed"] == 1 and r["pressure_mean"] == pytest.approx(1.5e-3)
    assert math.isnan(r["phi_J_shift_mean"])
    assert "| 0.001 | 2 | 0 |" in format_report(rows)


def test_protocol_report_is_pure_and_reads_trajectories(decompressed):
    trajs = list(decompressed.values())
    before = [dict(p.metadata) for t in trajs for p in t.packings]
    rows = protocol_report(trajs)
    assert [p.metadata for t in trajs for p in t.packings] == before
    assert rows == protocol_report(trajs)
    assert [r["dphi"] for r in rows] == sorted(DPHIS)
    assert all(r["n_states"] == len(SEEDS) and r["n_unjammed"] == 0 for r in rows)
    assert all(r["protocols"] == ["decompress"] for r in rows)


def test_protocol_report_counts_a_duplicated_state_once():
    p = _state(1e-3, 3e-4)
    assert protocol_report([[p, p], [_state(1e-3, 5e-4)]])[0]["n_states"] == 2
    assert math.isnan(protocol_report(p)[0]["pressure_std"])  # one state: no spread


def test_protocol_report_computes_missing_pressure():
    jam = find_jamming(16, seed=2, tol=1e-5)
    p = jam.packing.with_positions(jam.packing.positions)
    meta = {k: v for k, v in p.metadata.items() if k not in ("pressure", "jammed")}
    q = Packing(p.positions, p.radii, p.box, p.k, meta)
    row = protocol_report([q])[0]
    assert row["pressure_mean"] == pytest.approx(ContactNetwork.from_packing(q).pressure)


@pytest.mark.parametrize("bad", [[], [[]], [Packing([[0.5, 0.5], [1.4, 0.5]], [0.5, 0.5],
                                                    [3.0, 3.0])], [1.0], 3.0, "abc"])
def test_protocol_report_bad_input(bad):
    with pytest.raises(ParameterError) as info:
        protocol_report(bad)
    assert isinstance(info.value, InvalidPackingError)
