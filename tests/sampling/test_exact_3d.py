"""The samplers on 3D force polytopes of known shape: exact uniform moments within 4 SE.

- A product of three simplices: the whole simple cubic crystal (k = 3). Its 81 contacts
  lie on 27 closed straight lines, every solution has one force per line, and the stress
  rows fix each axis' sum of line forces, so the line forces of an axis are
  ``S * Dirichlet(1, ..., 1)`` on ``k^2 = 9`` lines (dn = 3 * 8 = 24): mean ``S / 9``,
  variance ``S^2 * 8 / (81 * 10)``.
- A segment: an fcc window (k = 2) with dn = 1; its polytope is ``{f1 + t v >= 0}`` with
  ``v`` the null vector (numpy SVD here), so ``t`` is uniform on ``[t_min, t_max]``: mean at
  the midpoint, variance ``(t_max - t_min)^2 / 12``.

Both come first with the packing's own ``b`` (the crystal's symmetric forces, where the
exact mean is ``f0``) and then with ``b = A f1`` for a random positive ``f1`` (same
polytope shape, a mean the sampler cannot get from ``f0``).
"""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.data import cubic_crystal, fcc_crystal
from rigidpts.network import ContactNetwork
from rigidpts.sampling import Sampler
from rigidpts.system import build_system

STEPS = {"chr": 100000, "billiard": 20000}


def _kept(sampler):
    f = sampler.networks()
    return f[:, int(0.1 * f.shape[1]):].reshape(-1, f.shape[2])


# -- a product of simplices -------------------------------------------------------------------


@pytest.fixture(scope="module")
def cubic():
    net = ContactNetwork.from_packing(cubic_crystal(3))
    box = net.packing.box
    system = build_system(net, box.max(), box / 2)
    # line of each contact: its axis and the grain's two other lattice coordinates
    axis = np.argmax(np.abs(net.vector), axis=1)
    site = np.rint((net.packing.positions[net.i] - 0.125) / 0.96875).astype(int)
    other = [np.delete(site[c], axis[c]) for c in range(net.n_contacts)]
    line = np.array([axis[c] * 9 + 3 * other[c][0] + other[c][1] for c in range(81)])
    return net, system, axis, line


def test_simple_cubic_polytope_is_a_product_of_simplices(cubic):
    net, system, axis, line = cubic
    assert system.n_contacts == 81 and len(set(line.tolist())) == 27
    assert np.bincount(line).tolist() == [3] * 27
    rank = np.linalg.matrix_rank(system.A.toarray())
    assert system.n_contacts - rank == 24                        # 3 (k^2 - 1)


@pytest.mark.parametrize("method", ["chr", "billiard"])
def test_simple_cubic_uniform_moments(cubic, method):
    net, system, axis, line = cubic
    s = Sampler.from_system(system, method, seed=3, keep_forces=True)
    r = s.run(steps=STEPS[method])
    assert r.nullity == 24
    f = _kept(s)
    # every sample has one force per line
    for ln in range(27):
        on = line == ln
        assert np.ptp(f[:, on], axis=1).max() < 1e-9 * system.f0.mean()
    S = 9 * system.f0[0]                                       # f0 is the same everywhere
    z = (r.forces_mean - S / 9) / r.forces_se
    assert np.all(np.abs(z) < 4), np.abs(z).max()
    var = S**2 * 8 / (81 * 10)
    # chr's snapshots are too correlated in 24 dimensions for a per-contact 15 % check;
    # the mean over the 27 lines is tight for both
    assert f.var(axis=0).mean() == pytest.approx(var, rel=0.1)
    if method == "billiard":
        assert np.allclose(f.var(axis=0), var, rtol=0.15)


@pytest.mark.parametrize("method", ["chr", "billiard"])
def test_simple_cubic_uneven_sums(cubic, method):
    """``b = A f1``, ``f1`` constant on each line with random values: the axis sums are
    ``S_a = sum of f1 over the 9 lines of axis a`` and every line force has mean ``S_a / 9``,
    not ``f1``."""
    net, system, axis, line = cubic
    rng = np.random.default_rng(4)
    f1 = rng.uniform(0.5, 2.0, 27)[line] * system.f0.mean()
    A = system.A.toarray()
    s = Sampler.from_arrays(A, A @ f1, method=method, seed=5, keep_forces=True)
    r = s.run(steps=STEPS[method])
    S = np.array([f1[axis == a].sum() / 3 for a in range(3)])   # 3 contacts per line
    mean = S[axis] / 9
    assert np.abs(mean - f1).max() > 0.1 * f1.mean()         # the test can tell them apart
    z = (r.forces_mean - mean) / r.forces_se
    assert np.all(np.abs(z) < 4), np.abs(z).max()


# -- a segment --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def segment():
    """The fcc k = 2 crystal, the cube of side 1.45 at (1.7516, 0.7419, 0.1127): it wraps,
    61 contacts, 30 constraint grains, dn = 1."""
    net = ContactNetwork.from_packing(fcc_crystal(2))
    system = build_system(net, 1.45, (1.7516, 0.7419, 0.1127))
    A = system.A.toarray()
    _, sv, vt = np.linalg.svd(A)
    assert sv[-1] < 1e-12 * sv[0] and sv[-2] > 1e-3 * sv[0]    # exactly one null vector
    return system, A, vt[-1]


def _interval(f1, v):
    pos, neg = v > 1e-12, v < -1e-12
    return max(-f1[pos] / v[pos]), min(f1[neg] / -v[neg])


@pytest.mark.parametrize("uneven", [False, True])
@pytest.mark.parametrize("method", ["chr", "billiard"])
def test_segment_uniform_moments(segment, method, uneven):
    system, A, v = segment
    f1 = system.f0.copy()
    if uneven:   # double the forces that grow along v: the segment extends only downwards
        f1 = f1 * np.where(v > 1e-12, 2.0, 1.0)
    lo, hi = _interval(f1, v)
    mid = f1 + v * (lo + hi) / 2
    if uneven:
        assert abs(lo + hi) > 0.1 * (hi - lo)                 # f1 is not the midpoint
    else:
        assert lo == pytest.approx(-hi)                       # the crystal is symmetric
    s = Sampler.from_arrays(A, A @ f1, method=method, seed=7, keep_forces=True)
    r = s.run(steps=STEPS[method])
    assert r.nullity == 1
    moving = np.abs(v) > 1e-12
    z = (r.forces_mean[moving] - mid[moving]) / r.forces_se[moving]
    assert np.all(np.abs(z) < 4), np.abs(z).max()
    assert np.allclose(r.forces_mean[~moving], f1[~moving], rtol=1e-9)
    t = (_kept(s) - f1) @ v
    assert t.min() >= lo - 1e-9 and t.max() <= hi + 1e-9
    assert t.var() == pytest.approx((hi - lo) ** 2 / 12, rel=0.1)
