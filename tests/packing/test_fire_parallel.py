"""The threaded FIRE loop against the serial one, and the minimiser's choice of them:
spheres from ``fire._PARALLEL_MIN_N`` grains, disks from ``fire.DISK_PARALLEL_MIN_N``.

The threaded loop (:func:`rigidpts.generate._fire_kernels._fire_blocked`) cuts the grains
into B contiguous blocks, one per thread. Its force sum
(:func:`rigidpts.grains._central_kernels.blocked_forces`) fills each block's rows from the
pairs whose first grain it holds and, once more, from the pairs of earlier blocks that
reach into it; its neighbour list is built block by block
(:func:`~rigidpts.generate._fire_kernels._neighbor_list_blocked`); every sum over grains is
taken per block and the blocks added in order. So the result depends on B, never on the
thread schedule, one block is the serial loop bit for bit, and more blocks differ from it by
round-off only.

The minimisations below force the threaded loop (``chunks = 2``) on small systems but run
it on one numba thread: the blocks, hence the bits, are the same on any number of threads
(checked on two threads over a short run), and on a machine whose cores are busy every
parallel region can cost a scheduler time slice, far too slow for a test.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

import rigidpts.generate.fire as fire
from rigidpts.generate._fire_kernels import (
    _fire,
    _neighbor_list,
    _neighbor_list_blocked,
    block_layout,
    box_tuple,
)
from rigidpts.generate.starts import random_packing
from rigidpts.grains._central_kernels import _forces, blocked_forces
from rigidpts.network import ContactNetwork
from rigidpts.packing.model import Packing
from rigidpts.packing.reference import grain_forces


@pytest.fixture
def one_thread():
    """Run the threaded loop on one numba thread (same blocks, same bits)."""
    old = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(old)


def _system(n: int, seed: int, phi: float = 0.72, dim: int = 3):
    p = random_packing(n, phi, seed, dim=dim)
    if dim == 2:  # numbered along the cell rows, as minimize does from 8192 disks
        p = fire.permuted(p, fire.spatial_order(p))
    pos = np.ascontiguousarray(p.positions)
    box = box_tuple(p.box)
    pi, pj, po = _neighbor_list(pos, p.radii, box, fire._safe_skin(p, 0.3))
    return p, pos, box, pi, pj, po


def _serial(p, pos, box, pi, pj, po):
    out = np.zeros_like(pos)
    e, f, nc = _forces(pos, p.radii, box, p.k, pi, pj, po, out)
    return e, f, nc, out


def _blocked(p, pos, box, pi, pj, po, t):
    out = np.full_like(pos, np.nan)  # every entry must be written
    gstart, pstart, incoming, istart = block_layout(pi, pj, p.n, t)
    e, f, nc = blocked_forces(pos, p.radii, box, p.k, pi, pj, po, gstart, pstart, incoming,
                              istart, out)
    return e, f, nc, out


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("t", [2, 3, 4, 7])
@pytest.mark.parametrize("dim", [2, 3])
def test_blocked_forces_match_serial(seed, t, dim):
    p, pos, box, pi, pj, po = _system(256, seed, 0.72 if dim == 3 else 0.9, dim)
    e0, f0, n0, out0 = _serial(p, pos, box, pi, pj, po)
    e1, f1, n1, out1 = _blocked(p, pos, box, pi, pj, po, t)
    assert n0 > 300 and n1 == n0  # an overlapping start: many contacts
    assert e1 == pytest.approx(e0, rel=1e-14, abs=0)
    assert f1 == pytest.approx(f0, rel=1e-14, abs=0)
    scale = np.abs(out0).max()
    assert np.abs(out1 - out0).max() <= 1e-15 * scale
    assert np.abs(out1.sum(axis=0)).max() <= 1e-13 * scale  # still Newton's third law


@pytest.mark.parametrize("t", [1, 2, 5])
def test_block_layout(t):
    """Every pair among the own pairs of the block holding its first grain, and among the
    incoming pairs (in pair order) of the block holding its second grain exactly when
    that is a later block."""
    p, pos, box, pi, pj, po = _system(300, 3, 0.9, dim=2)
    gstart, pstart, incoming, istart = block_layout(pi, pj, p.n, t)
    assert gstart[0] == 0 and gstart[-1] == p.n and pstart[0] == 0 and pstart[-1] == len(pi)
    block_of = np.searchsorted(gstart, np.arange(p.n), side="right") - 1
    crossing = np.flatnonzero(block_of[pj] > block_of[pi])
    for c in range(t):
        assert np.all(block_of[pi[pstart[c]:pstart[c + 1]]] == c)
        mine = incoming[istart[c]:istart[c + 1]]
        np.testing.assert_array_equal(mine, crossing[block_of[pj[crossing]] == c])
    assert istart[-1] == len(incoming) == len(crossing)
    if t == 1:
        assert len(incoming) == 0
    else:
        assert len(incoming) > 0
    if t == 2:
        assert len(incoming) < 0.2 * len(pi)  # two strips of the box: few pairs cross
    with pytest.raises(ValueError, match="not sorted"):
        block_layout(pi[::-1].copy(), pj[::-1].copy(), p.n, t)


@pytest.mark.parametrize(("dim", "n", "phi"), [(2, 300, 0.9), (3, 200, 0.72), (2, 12, 0.8)])
@pytest.mark.parametrize("t", [1, 2, 3, 7])
def test_blocked_neighbour_list_is_the_serial_list(dim, n, phi, t):
    """The same pairs, in the same order, with the same image offsets (the 12-disk box has
    too few cells: every pair is tried)."""
    p = random_packing(n, phi, 4, dim=dim)
    pos = np.ascontiguousarray(p.positions)
    box, skin = box_tuple(p.box), fire._safe_skin(p, 0.3)
    ref = _neighbor_list(pos, p.radii, box, skin)
    got = _neighbor_list_blocked(pos, p.radii, box, skin, t)
    assert len(ref[0]) > n  # overlapping starts: a real list
    for a, b in zip(ref, got, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.threads
@pytest.mark.parametrize("seed", [0, 3])
def test_one_block_is_the_serial_kernel_bit_for_bit(seed):
    p, pos, box, pi, pj, po = _system(256, seed)
    e0, f0, n0, out0 = _serial(p, pos, box, pi, pj, po)
    e1, f1, n1, out1 = _blocked(p, pos, box, pi, pj, po, 1)
    assert (e1, f1, n1) == (e0, f0, n0)
    np.testing.assert_array_equal(out1, out0)


def test_more_blocks_than_grains_and_empty_list():
    p, pos, box, pi, pj, po = _system(64, 4)
    few = slice(0, 3)
    ref = _serial(p, pos, box, pi[few], pj[few], po[few])
    got = _blocked(p, pos, box, pi[few], pj[few], po[few], 8)  # blocks without pairs
    assert got[2] == ref[2] and got[0] == pytest.approx(ref[0], rel=1e-15, abs=0)
    np.testing.assert_allclose(got[3], ref[3], rtol=0, atol=1e-15 * np.abs(ref[3]).max())
    assert np.abs(_blocked(p, pos, box, pi, pj, po, 100)[3] - _serial(p, pos, box, pi, pj,
                                                                      po)[3]).max() < 1e-14
    e, f, nc, out = _blocked(p, pos, box, pi[:0], pj[:0], po[:0], 2)
    assert (e, f, nc) == (0.0, 0.0, 0) and not out.any()


@pytest.mark.threads
@pytest.mark.parametrize("t", [2, 3])
def test_blocked_forces_are_deterministic(t):
    p, pos, box, pi, pj, po = _system(256, 5)
    first = _blocked(p, pos, box, pi, pj, po, t)
    for _ in range(5):
        again = _blocked(p, pos, box, pi, pj, po, t)
        assert again[:3] == first[:3]
        np.testing.assert_array_equal(again[3], first[3])


def _run_fire(p: Packing, chunks: int, tol: float = 1e-8, max_steps: int = 1_000_000):
    pos = np.array(p.positions, order="C")
    best = np.empty_like(pos)
    code, steps, res = _fire(pos, p.radii, box_tuple(p.box), p.k, np.ones(p.n, np.bool_), tol,
                             max_steps, 0.4, 0.25, 20, fire._safe_skin(p, 0.3), 20_000, 1e-30,
                             fire._floor_force(p), best, chunks)
    return code, steps, res, best


@pytest.mark.threads
def test_fire_threads_do_not_change_the_bits():
    """The same chunks on 1 and on all numba threads: identical FIRE trajectories."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has one thread")
    p = random_packing(128, 0.72, 6, dim=3)
    runs = []
    old = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            runs.append(_run_fire(p, 2, max_steps=40))  # short: cheap even on busy cores
    finally:
        numba.set_num_threads(old)
    (c0, s0, r0, b0), (c1, s1, r1, b1) = runs
    assert (c0, s0, r0) == (c1, s1, r1) and s0 == 40
    np.testing.assert_array_equal(b0, b1)


@pytest.mark.threads
@pytest.mark.parametrize(("dim", "n", "phi", "mobile"), [(3, 96, 0.72, None),
                                                        (2, 400, 0.9, None),
                                                        (2, 400, 0.9, 3)])
def test_fire_one_block_is_the_serial_loop(one_thread, dim, n, phi, mobile):
    """The threaded loop on one block: the serial loop operation for operation, through
    the Verlet rebuilds, the uphill stops and (every third grain pinned) the pinned
    grains of the rattler relaxation."""
    p = random_packing(n, phi, 7, dim=dim)
    moving = np.ones(p.n, np.bool_)
    if mobile:
        moving[::mobile] = False
    runs = []
    for chunks in (0, 1):
        pos = np.array(p.positions, order="C")
        best = np.empty_like(pos)
        runs.append((*_fire(pos, p.radii, box_tuple(p.box), p.k, moving, 1e-9, 1_000_000,
                            0.4, 0.25, 20, fire._safe_skin(p, 0.3), 20_000, 1e-30,
                            fire._floor_force(p), best, chunks), best, pos))
    (c0, s0, r0, b0, q0), (c1, s1, r1, b1, q1) = runs
    assert (c0, s0, r0) == (c1, s1, r1) and c0 == fire._CONVERGED and s0 > 300
    np.testing.assert_array_equal(b0, b1)
    np.testing.assert_array_equal(q0, q1)
    if mobile:
        np.testing.assert_array_equal(b0[::mobile], np.asarray(p.positions)[::mobile] % p.box)


@pytest.mark.parametrize("blocks", [2, 3, 5])
def test_fire_blocks_reach_the_serial_minimum(one_thread, blocks):
    """More blocks: another summation order, the same minimum (FIRE to 1e-9: the energy to
    a relative 1e-9, the positions up to a rigid shift)."""
    p = random_packing(300, 0.9, 2)
    out = []
    for chunks in (0, blocks):
        pos = np.array(p.positions, order="C")
        best = np.empty_like(pos)
        code, _, res = _fire(pos, p.radii, box_tuple(p.box), p.k, np.ones(p.n, np.bool_),
                             1e-10, 1_000_000, 0.4, 0.25, 20, fire._safe_skin(p, 0.3), 20_000,
                             1e-30, fire._floor_force(p), best, chunks)
        assert code == fire._CONVERGED and res <= 1e-10
        out.append(Packing(best, p.radii, p.box))
    a, b = (ContactNetwork.from_packing(q) for q in out)
    np.testing.assert_array_equal(a.i, b.i)
    np.testing.assert_array_equal(a.j, b.j)
    np.testing.assert_allclose(b.force, a.force, rtol=1e-6, atol=1e-9 * a.force.max())


def _force_chunks(monkeypatch, chunks: int) -> None:
    monkeypatch.setattr(fire, "_fire_chunks", lambda q: chunks if q.dim == 3 else 0)


def _minimize(monkeypatch, p: Packing, chunks: int, **kw):
    _force_chunks(monkeypatch, chunks)
    return fire.minimize(p, **kw)


@pytest.mark.parametrize("n, seed", [(64, 0), (128, 2), (200, 3)])
def test_3d_minimize_threaded_matches_serial(monkeypatch, one_thread, n, seed):
    p = random_packing(n, 0.72, seed, dim=3)
    ser = _minimize(monkeypatch, p, 0)
    par = _minimize(monkeypatch, p, 2)
    assert ser.status == par.status == "converged"
    assert par.residual <= 1e-12 and ser.residual <= 1e-12
    assert par.energy == pytest.approx(ser.energy, rel=1e-10, abs=0)
    a, b = ContactNetwork.from_packing(ser.packing), ContactNetwork.from_packing(par.packing)
    np.testing.assert_array_equal(a.i, b.i)
    np.testing.assert_array_equal(a.j, b.j)
    np.testing.assert_array_equal(a.rattler, b.rattler)
    np.testing.assert_allclose(par.packing.positions, ser.packing.positions, rtol=0, atol=1e-8)


@pytest.mark.threads
def test_3d_minimize_threaded_is_reproducible(monkeypatch, one_thread):
    p = random_packing(128, 0.72, 8, dim=3)
    r1 = _minimize(monkeypatch, p, 2)
    r2 = _minimize(monkeypatch, p, 2)
    assert (r1.steps, r1.residual, r1.energy) == (r2.steps, r2.residual, r2.energy)
    np.testing.assert_array_equal(r1.packing.positions, r2.packing.positions)


@pytest.mark.threads
def test_2d_minimize_is_the_serial_kernel_bit_for_bit(monkeypatch):
    """Disks never thread, whatever the threshold; minimize is the serial FIRE loop."""
    monkeypatch.setattr(fire, "_PARALLEL_MIN_N", 0)
    a = random_packing(64, 0.95, seed=9)
    assert fire._fire_chunks(a) == 0
    r = fire.minimize(a, tol=1e-8, newton=False)
    code, _, _, best = _run_fire(a, 0)  # the kernel's serial path, chunks given explicitly
    assert r.status == "converged" and code == fire._CONVERGED
    net = ContactNetwork.from_packing(r.packing)
    assert net.n_all_contacts == net.n_contacts  # no rattlers: FIRE alone made the state
    np.testing.assert_array_equal(r.packing.positions, Packing(best, a.radii, a.box).positions)
    # The full minimisation (Newton, rattlers) with threading allowed and disabled.
    b = random_packing(128, 0.9, seed=3)
    full = fire.minimize(b)
    monkeypatch.setattr(fire, "_PARALLEL_MIN_N", 10**9)
    off = fire.minimize(b)
    assert (full.steps, full.residual, full.energy) == (off.steps, off.residual, off.energy)
    np.testing.assert_array_equal(full.packing.positions, off.packing.positions)


def test_chunk_choice(monkeypatch):
    disks = random_packing(600, 0.9, 1)
    small = random_packing(64, 0.72, 1, dim=3)
    big = random_packing(fire._PARALLEL_MIN_N, 0.72, 1, dim=3)
    threads = numba.get_num_threads()
    assert fire._fire_chunks(disks) == 0
    assert fire._fire_chunks(small) == 0
    assert fire._fire_chunks(big) == (threads if threads > 1 else 0)
    monkeypatch.setattr(fire, "_PARALLEL_MIN_N", 0)
    assert fire._fire_chunks(small) == (threads if threads > 1 else 0)
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        assert fire._fire_chunks(big) == 0  # one thread: the serial kernel
    finally:
        numba.set_num_threads(old)


# ---------------------------------------------------------------------------------------
# Disks: threaded from fire.DISK_PARALLEL_MIN_N grains, serial (bit for bit) below it.
# ---------------------------------------------------------------------------------------
def _force_disk_chunks(monkeypatch, chunks: int) -> None:
    monkeypatch.setattr(fire, "_fire_chunks", lambda q: chunks if q.dim == 2 else 0)


def test_disk_chunk_choice(monkeypatch):
    threads = numba.get_num_threads()
    on = threads if threads > 1 else 0
    below = random_packing(fire.DISK_PARALLEL_MIN_N - 1, 0.9, 1)
    at = random_packing(fire.DISK_PARALLEL_MIN_N, 0.9, 1)
    assert fire._fire_chunks(below) == 0 and fire._fire_chunks(at) == on
    # the disk threshold is its own: the sphere threshold does not move it, nor back
    monkeypatch.setattr(fire, "_PARALLEL_MIN_N", 0)
    assert fire._fire_chunks(below) == 0
    monkeypatch.setattr(fire, "DISK_PARALLEL_MIN_N", 0)
    monkeypatch.setattr(fire, "_PARALLEL_MIN_N", 10**9)
    small = random_packing(64, 0.9, 1)
    assert fire._fire_chunks(small) == on
    assert fire._fire_chunks(random_packing(64, 0.72, 1, dim=3)) == 0
    assert fire._central_hooks(small).buf.shape[0] == on  # the blocks of the threaded loop
    # ellipses never take the central-force kernels, threaded or not
    ell = random_packing(64, 0.9, 1, grain_aspect=1.5)
    assert fire._grain_hooks(ell).buf.shape[0] == 0


@pytest.mark.parametrize("n, seed, phi", [(64, 0, 0.9), (128, 2, 0.86), (256, 3, 0.9)])
def test_2d_minimize_threaded_matches_serial(monkeypatch, one_thread, n, seed, phi):
    """The threaded disk forces (2 chunks) reach the serial minimum: the same contact
    network, energy and contact forces to round-off, force balance to tol."""
    p = random_packing(n, phi, seed)
    ser = _minimize(monkeypatch, p, 0)
    _force_disk_chunks(monkeypatch, 2)
    assert fire._central_hooks(p).buf.shape[0] == 2  # the threaded kernel really runs
    par = fire.minimize(p)
    assert ser.status in ("converged", "floor") and par.status == ser.status
    assert par.residual <= max(1e-12, 2 * ser.residual)
    assert par.energy == pytest.approx(ser.energy, rel=1e-10, abs=0)
    a, b = ContactNetwork.from_packing(ser.packing), ContactNetwork.from_packing(par.packing)
    assert b.residual <= 1e-11
    np.testing.assert_array_equal(a.i, b.i)
    np.testing.assert_array_equal(a.j, b.j)
    np.testing.assert_array_equal(a.rattler, b.rattler)
    np.testing.assert_allclose(b.force, a.force, rtol=1e-7, atol=1e-12 * a.force.max())
    # the grain forces of the two minima, by the plain O(N^2) formula, both vanish
    for r in (ser, par):
        q = r.packing
        f = grain_forces(q.positions, q.radii, q.box, q.k)
        assert np.abs(f).max() <= 1e-10 * a.force.mean()
    # the same minimum up to a rigid translation (a zero mode: round-off moves it freely)
    shift = par.packing.positions - ser.packing.positions
    shift -= np.round(shift / p.box) * p.box
    backbone = shift[~a.rattler]
    np.testing.assert_allclose(backbone - backbone.mean(axis=0), 0.0, rtol=0, atol=1e-9)


@pytest.mark.threads
def test_2d_threshold_runs_the_threaded_kernel_on_all_threads(monkeypatch):
    """``DISK_PARALLEL_MIN_N = 0`` on two threads is the two-chunk kernel, the same bits as
    on one thread (short FIRE only: cheap on busy cores)."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has one thread")
    p = random_packing(128, 0.9, 4)
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(2)
        monkeypatch.setattr(fire, "DISK_PARALLEL_MIN_N", 0)
        assert fire._fire_chunks(p) == 2
        two = fire.minimize(p, max_steps=60, newton=False)
        numba.set_num_threads(1)
        _force_disk_chunks(monkeypatch, 2)
        one = fire.minimize(p, max_steps=60, newton=False)
    finally:
        numba.set_num_threads(old)
    _force_disk_chunks(monkeypatch, 0)
    ser = fire.minimize(p, max_steps=60, newton=False)
    assert two.steps == one.steps == ser.steps
    assert (two.residual, two.energy) == (one.residual, one.energy)
    np.testing.assert_array_equal(two.packing.positions, one.packing.positions)
    # and the threaded sum is not the serial one (another summation order)
    assert not np.array_equal(two.packing.positions, ser.packing.positions)


@pytest.mark.threads
def test_2d_below_the_disk_threshold_is_the_serial_kernel_bit_for_bit(monkeypatch):
    """One grain below DISK_PARALLEL_MIN_N: minimize is the serial loop, bit for bit, on
    however many threads numba has."""
    p = random_packing(128, 0.9, seed=3)
    monkeypatch.setattr(fire, "DISK_PARALLEL_MIN_N", p.n + 1)
    assert fire._fire_chunks(p) == 0
    near = fire.minimize(p)
    monkeypatch.setattr(fire, "DISK_PARALLEL_MIN_N", 10**9)
    off = fire.minimize(p)
    assert (near.steps, near.residual, near.energy) == (off.steps, off.residual, off.energy)
    np.testing.assert_array_equal(near.packing.positions, off.packing.positions)
    _, _, _, best = _run_fire(p, 0, tol=1e-300, max_steps=200)  # the serial kernel itself
    monkeypatch.setattr(fire, "DISK_PARALLEL_MIN_N", p.n + 1)
    capped = fire.minimize(p, max_steps=200, newton=False, tol=1e-300)
    np.testing.assert_array_equal(capped.packing.positions,
                                  Packing(best, p.radii, p.box).positions)
