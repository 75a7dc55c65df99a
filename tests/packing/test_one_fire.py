"""The one FIRE over generalised coordinates: pair kernels against the plain references,
generalised forces against the energy, and the minimiser's standard on every grain kind.

The pair kernels of :mod:`rigidpts.grains` are checked against the independent O(N^2)
NumPy formulas of :mod:`rigidpts.packing.reference` (through the uniform kernel signature
the FIRE loop calls), and their generalised forces against central differences of their
own energy for one pair; the minimiser is checked against :class:`ContactNetwork`, which
computes the residual with its own NumPy geometry.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rigidpts.generate import fire
from rigidpts.generate._fire_kernels import (
    _neighbor_list,
    block_layout,
    box_tuple,
    generalised_forces,
)
from rigidpts.generate.ellipse import axes, coordinates
from rigidpts.generate.starts import random_packing
from rigidpts.grains import _central_kernels
from rigidpts.network import ContactNetwork
from rigidpts.packing import reference
from rigidpts.packing.model import Packing

ROOT = Path(__file__).resolve().parents[2]


def _kernel(p: Packing, chunks: int = 0) -> tuple[float, np.ndarray]:
    """Energy and generalised forces of the FIRE pair kernel of ``p``, as the loop calls it."""
    hooks = fire._grain_hooks(p)
    q = hooks.coords(p)
    pi, pj, po = _neighbor_list(q, hooks.reach, box_tuple(p.box), fire._safe_skin(p, 0.3))
    out = np.full_like(q, np.nan)  # every entry must be written
    if chunks:  # the threaded loop's sum, over ``chunks`` blocks of grains
        gstart, pstart, incoming, istart = block_layout(pi, pj, p.n, chunks)
        energy, fsum, nc = _central_kernels.blocked_forces(
            q, hooks.params, box_tuple(p.box), p.k, pi, pj, po, gstart, pstart, incoming,
            istart, out)
        return energy, out
    energy, fsum, nc = hooks.kernel(q, hooks.params, box_tuple(p.box), p.k, pi, pj, po, out,
                                    -np.ones(len(pi)), np.empty((0, *q.shape)))
    return energy, out


@pytest.mark.parametrize(("dim", "n", "seed"), [(2, 40, 0), (2, 300, 1), (3, 60, 2),
                                                 (3, 200, 3)])
@pytest.mark.parametrize("chunks", [0, 3])
def test_central_kernel_matches_reference(dim, n, seed, chunks):
    """Overlapping random starts (images, and the cell list at the larger n)."""
    p = random_packing(n, 0.9 if dim == 2 else 0.7, seed, dim=dim)
    e, g = _kernel(p, chunks)
    re = reference.energy(p.positions, p.radii, p.box, p.k)
    rf = reference.grain_forces(p.positions, p.radii, p.box, p.k)
    assert re > 0 and e == pytest.approx(re, rel=1e-12)
    np.testing.assert_allclose(g, rf, rtol=0, atol=1e-12 * np.abs(rf).max())


@pytest.mark.parametrize(("n", "aspect_ratio", "seed"), [(30, 1.5, 0), (200, 2.0, 1),
                                                          (60, 1.0, 2)])
def test_ellipse_kernel_matches_reference(n, aspect_ratio, seed):
    p = random_packing(n, 0.9, seed, ellipse_aspect=aspect_ratio)
    e, g = _kernel(p)
    re, rf, rt = reference.ellipse_energy_forces_torques(p.positions, p.angles, p.semi_axes,
                                                         p.box, p.k)
    scale = max(np.abs(rf).max(), np.abs(rt).max())
    assert re > 0 and e == pytest.approx(re, rel=1e-12)
    np.testing.assert_allclose(g[:, :2], rf, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(g[:, 2], rt, rtol=0, atol=1e-12 * scale)
    assert np.abs(g[:, :2].sum(axis=0)).max() < 1e-12 * scale  # Newton's third law


def _pair_fd(p: Packing, h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Generalised forces of the kernel and ``-dU/dq`` by central differences of the
    kernel's energy, for every coordinate of every grain of ``p``."""
    hooks = fire._grain_hooks(p)
    box = box_tuple(p.box)

    def energy(q):
        return generalised_forces(q, hooks.params, hooks.reach, box, p.k, 0.3,
                                  hooks.kernel)[0]

    q0 = hooks.coords(p)
    g = generalised_forces(q0, hooks.params, hooks.reach, box, p.k, 0.3, hooks.kernel)[1]
    fd = np.zeros_like(q0)
    for idx in np.ndindex(q0.shape):
        up, down = q0.copy(), q0.copy()
        up[idx] += h
        down[idx] -= h
        fd[idx] = -(energy(up) - energy(down)) / (up[idx] - down[idx])
    return g, fd


def test_ellipse_pair_generalised_forces_are_minus_energy_gradient():
    """One crossed, overlapping pair of unequal ellipses: forces and torques of both."""
    p = Packing([[2.0, 2.5], [3.1, 2.8]], [0.4, 0.5], [6.0, 6.0],
                aspect_ratios=[1.8, 1.3], angles=[0.7, 2.0])
    g, fd = _pair_fd(p)
    assert np.abs(g[:, 2]).min() > 1e-3  # a real torque on both grains
    np.testing.assert_allclose(g, fd, rtol=0, atol=1e-8 * np.abs(g).max())
    np.testing.assert_allclose(g[0, :2], -g[1, :2], rtol=1e-13)


@pytest.mark.parametrize("dim", [2, 3])
def test_central_pair_generalised_forces_are_minus_energy_gradient(dim):
    """One overlapping pair across the periodic boundary, unequal radii."""
    a, b = [0.2, 1.1, 2.0][:dim], [3.45, 1.5, 1.8][:dim]
    p = Packing([a, b], [0.5, 0.7], [4.0] * dim)
    g, fd = _pair_fd(p)
    sep = np.array(b) - np.array(a)
    sep[0] -= 4.0  # the minimum image
    r = np.linalg.norm(sep)
    f = (1.0 / 1.2) * (1.0 - r / 1.2)  # the harmonic force magnitude, by hand
    assert np.linalg.norm(g[0]) == pytest.approx(f, rel=1e-12)
    np.testing.assert_allclose(g, fd, rtol=0, atol=1e-8 * f)


@pytest.mark.parametrize(("n", "aspect_ratio", "seed"), [(40, 1.4, 11), (64, 2.0, 12)])
def test_one_fire_brings_ellipses_to_the_disk_standard(n, aspect_ratio, seed):
    """The residual standard of disks (1e-12, or the float64 floor) holds for ellipses,
    measured independently by ContactNetwork, forces and torques on every grain."""
    p = random_packing(n, 0.93, seed, ellipse_aspect=aspect_ratio)
    r = fire.minimize(p)
    net = ContactNetwork(r.packing)
    assert r.status in ("converged", "floor") and r.residual <= 1e-12
    assert net.residual == r.residual == r.packing.metadata["residual"]
    mean_f = net.force.mean()
    keep = ~net.rattler
    balance = np.hypot(np.linalg.norm(net.net_force, axis=1), net.net_torque / r.packing.reach)
    assert balance[keep].max() <= r.residual * mean_f * (1 + 1e-12)
    _, g = fire.energy_and_forces(r.packing)  # all pairs, rattlers included (relaxed)
    assert g.shape == (n, 3) and np.abs(g).max() < 1e-10 * mean_f
    assert r.newton_steps >= 1 and np.array_equal(r.packing.aspect_ratios, p.aspect_ratios)


def test_round_ellipses_minimise_like_disks():
    """Aspect ratio 1: the ellipse kernel (with angles) and the disk kernel are the same
    physics; from the same start the one FIRE reaches the same energy and contacts."""
    d = random_packing(48, 0.92, seed=5)
    e = random_packing(48, 0.92, seed=5, ellipse_aspect=1.0)
    rd, re = fire.minimize(d), fire.minimize(e)
    assert rd.status == re.status == "converged"
    assert re.energy == pytest.approx(rd.energy, rel=1e-9)
    nd, ne = ContactNetwork(rd.packing), ContactNetwork(re.packing)
    np.testing.assert_array_equal(nd.i, ne.i)
    np.testing.assert_array_equal(nd.j, ne.j)
    # Torques of round grains are round-off, so the angles barely move and the positions
    # follow the disk path.
    np.testing.assert_allclose(re.packing.angles, e.angles, rtol=0, atol=1e-12)
    np.testing.assert_allclose(re.packing.positions, rd.packing.positions, rtol=0, atol=1e-9)


def test_ellipse_coordinates_masses_and_scales():
    p = random_packing(20, 0.8, seed=1, ellipse_aspect=1.6)
    hooks = fire._grain_hooks(p)
    q = coordinates(p)
    major, minor = axes(p)
    assert q.shape == (20, 3) and q.flags.c_contiguous
    np.testing.assert_array_equal(hooks.with_coords(p, q).angles, p.angles)
    # positions: unit mass, implied; the angle: the moment of inertia of a uniform ellipse
    np.testing.assert_array_equal(hooks.mass[:, 0], (major**2 + minor**2) / 4.0)
    np.testing.assert_array_equal(hooks.scale[:, 0], p.reach)
    assert hooks.mass.shape == hooks.scale.shape == (20, 1)
    disks = fire._grain_hooks(random_packing(20, 0.8, seed=1))
    assert disks.mass.shape == disks.scale.shape == (20, 0)


def test_disk_run_compiles_only_the_serial_kernel(tmp_path):
    """A 2D minimisation in a fresh process never compiles (or loads) the threaded kernel."""
    code = (
        "from rigidpts.generate import minimize, random_packing\n"
        "from rigidpts.generate import _fire_kernels as fk\n"
        "from rigidpts.grains import _central_kernels as ck\n"
        "minimize(random_packing(32, 0.9, 1))\n"
        "print(len(fk._fire_central.signatures), len(fk._fire_central_blocked.signatures),"
        " len(ck.blocked_forces.signatures), len(fk._fire_ellipse.signatures))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, cwd=tmp_path, check=True, timeout=600)
    assert out.stdout.split() == ["1", "0", "0", "0"]
