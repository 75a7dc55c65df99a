"""Biased measures on frictional regions: exact limits at mu = 0, a cross-check against
reweighted flat samples, the shear virial of the full contact forces, and the refusals."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.errors import ParameterError
from rigidpts.network import ContactNetwork
from rigidpts.sampling import Sampler
from rigidpts.sampling.bias import frictional_bias_terms
from rigidpts.sampling.lift import coulomb_lift
from rigidpts.system import build_system
from tests.conftest import banked_packing
from tests.grains.frictional_cases import jammed_frictional, with_forces


@pytest.fixture(scope="module")
def frictional():
    return ContactNetwork(jammed_frictional(banked_packing(64, 1e-2, 1), seed=5, n_sliding=12))


def _close(a, b, ratio=1.0):
    return abs(b.mean - ratio * a.mean) <= 5 * np.hypot(b.se, ratio * a.se)


@pytest.mark.parametrize("frictionless, frictional_bias", [
    ("tilt:2", "tilt:2"), ("shear:4e3", "shear:4e3"), ("gauss:2", "gauss:1")])
def test_every_contact_sliding_at_mu_zero_is_the_frictionless_biased_ensemble(
        frictionless, frictional_bias):
    """At mu = 0 the frictional polytope of a square is the frictionless one; tilt and shear
    weigh the same forces, and the frictional gauss:B (metric fn^2 + (ft/mu)^2 = 2 fn^2 when
    every contact slides) is the frictionless gauss:2B. C and the mean force agree."""
    p = banked_packing(64, 0.1, 1)  # the square of side 6 has dn = 4
    plain = ContactNetwork(p)
    fric = ContactNetwork(with_forces(p, plain.i, plain.j, plain.force,
                                      np.zeros(plain.n_contacts), 0.0))
    out = []
    for net, bias in ((plain, frictionless), (fric, frictional_bias)):
        system = build_system(net, 6.0, net.packing.box / 2)
        out.append(Sampler.from_system(system, "chr", seed=4, bias=bias).run(steps=30000))
    a, b = out
    assert a.nullity == b.nullity == 4
    for key in ("C", "mean_force"):
        assert _close(a.estimates[key], b.estimates[key]), key
    flat = Sampler.from_system(build_system(plain, 6.0, plain.packing.box / 2), "chr",
                               seed=4).run(steps=30000)
    if not frictionless.startswith("tilt"):  # the virial trace holds tilt nearly flat
        # the measure acts: C moves away from the flat ensemble's by many standard errors
        moved = abs(a.estimates["C"].mean - flat.estimates["C"].mean)
        assert moved > 5 * np.hypot(a.estimates["C"].se, flat.estimates["C"].se)


def _distance2(net, system, f):
    """sum_c (fn - fn0)^2 + ((ft - ft0)/mu)^2 over the region's contacts, from the unknowns
    (a sliding contact's ft = sigma mu fn: twice (fn - fn0)^2)."""
    counts = net.unknown_counts[system.contacts]
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    fn, fn0 = f[..., start], system.f0[start]
    d2 = (fn - fn0) ** 2
    stick = counts == 2
    mu = net.grains.friction(net)[system.contacts]
    ft, ft0 = f[..., start[stick] + 1], system.f0[start[stick] + 1]
    d2[..., stick] += ((ft - ft0) / mu[stick]) ** 2
    d2[..., ~stick] *= 2.0
    return d2.sum(axis=-1)


def test_gauss_on_a_frictional_region_against_reweighted_flat_samples(frictional):
    """E[sum fn] under gauss:B, sampled directly, against flat samples reweighted by
    exp(-B d^2 / fbar^2) with d^2 computed from the unknowns (not the slacks); the bias moves
    the mean distance to f0 by many standard errors."""
    system = build_system(frictional, 5.0, frictional.packing.box / 2)
    beta = 0.5
    fbar = float(np.mean(frictional.force[system.contacts]))
    biased = Sampler.from_system(system, "chr", seed=11, bias=f"gauss:{beta}", keep_forces=True,
                                 max_records=1 << 15)
    biased.run(steps=60000)
    flat = Sampler.from_system(system, "chr", seed=12, keep_forces=True, max_records=1 << 15)
    flat.run(steps=60000)
    fb = biased.networks()
    ff = flat.networks()
    fb, ff = fb[:, fb.shape[1] // 10:], ff[:, ff.shape[1] // 10:]
    d2b, d2f = _distance2(frictional, system, fb), _distance2(frictional, system, ff)
    w = np.exp(-beta * (d2f - d2f.min()) / fbar**2)
    # batch means over the chains' records: 4 chains x 10 batches each
    batches = np.array_split(np.arange(ff.shape[1]), 10)
    rew = [np.sum(w[k][b] * d2f[k][b]) / np.sum(w[k][b]) for k in range(len(ff)) for b in batches]
    dir_ = [d2b[k][b].mean() for k in range(len(fb))
            for b in np.array_split(np.arange(fb.shape[1]), 10)]
    m_rew, se_rew = np.mean(rew), np.std(rew, ddof=1) / np.sqrt(len(rew))
    m_dir, se_dir = np.mean(dir_), np.std(dir_, ddof=1) / np.sqrt(len(dir_))
    assert abs(m_rew - m_dir) < 5 * np.hypot(se_rew, se_dir), (m_rew, m_dir)
    flat_mean = d2f.mean()
    assert flat_mean - m_dir > 5 * np.hypot(se_dir, d2f.std() / np.sqrt(d2f.size / 50))
    # every biased network is still a point of the polytope
    f = fb.reshape(-1, system.n_unknowns)
    assert np.max(np.abs(f @ system.A.T - system.b)) < 1e-10 * fbar


def test_the_shear_weights_are_the_virial_of_the_full_contact_forces(frictional):
    """On the whole system, -linear_x (fbar V / B) . f0 is V sigma_xy of the packing's own
    forces, tangential ones included; the slack terms give the same log-density."""
    system = build_system(frictional, 100.0, frictional.packing.box / 2)
    lift = coulomb_lift(frictional, system.contacts, system.A, system.b, system.f0)
    beta = 3.0
    terms = frictional_bias_terms(f"shear:{beta}", system, lift)
    V = float(np.prod(frictional.packing.box))
    s0 = lift.reference
    # log p(s0) = -linear . s0 = beta Sxy(f0) / (fbar V), up to the map's constant offset
    sxy = float(-terms.linear @ s0) * terms.fbar * V / beta
    assert sxy == pytest.approx(V * frictional.stress[0, 1], rel=1e-9, abs=1e-14)
    assert np.any(frictional.unknown_forces[1::2] != 0)  # tangential forces take part


def test_refusals(frictional):
    system = build_system(frictional, 5.0, frictional.packing.box / 2)
    with pytest.raises(ParameterError, match="energy"):
        Sampler.from_system(system, "chr", bias="energy:1")
    from rigidpts.sampling.bias import reference_terms

    with pytest.raises(ParameterError, match="by name"):
        Sampler.from_system(system, "chr", bias=reference_terms("tilt:1", system.f0))
    G = np.array([[-0.5, 1.0], [-0.5, -1.0]])
    with pytest.raises(ParameterError, match="bare facets"):
        Sampler.from_facets([[1.0, 0.0]], [1.0], G, [0.0, 0.0], bias="tilt:1")
