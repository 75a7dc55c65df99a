"""Polytopes with general facets sampled in slack coordinates: exact moments, the frictionless
case unchanged, frictional regions inside their cones, and the frictionless limit."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.errors import ParameterError
from rigidpts.network import ContactNetwork
from rigidpts.sampling import Sampler
from rigidpts.sampling.diagnostics import summarize
from rigidpts.sampling.facets import coulomb_facets
from rigidpts.sampling.lift import coulomb_lift, lift_facets
from rigidpts.system import build_system
from tests.conftest import banked_packing
from tests.grains.frictional_cases import jammed_frictional, triangle, with_forces

WALKS = ("chr", "billiard", "hit-and-run")


def moment(sampler: Sampler, values) -> tuple[float, float]:
    """Mean and standard error of a function of the kept networks (K, S) after burn-in."""
    x = values(sampler.networks())
    x = x[:, x.shape[1] // 10:]
    est = summarize(x, 1, None, "sokal")
    return float(est.mean), float(est.se)


def assert_near(sampler, values, exact, sigmas=5.0):
    mean, se = moment(sampler, values)
    assert abs(mean - exact) < sigmas * se + 1e-12, (mean, se, exact)


@pytest.mark.parametrize("method", WALKS)
def test_two_cones_sharing_one_load_have_beta_moments(method):
    """``fn1 + fn2 = 1``, ``|ft_i| <= mu fn_i``: the section at ``fn1`` has area ``4 mu^2 fn1
    fn2``, so ``fn1 ~ Beta(2, 2)`` (mean 1/2, second moment 3/10) and ``E ft1^2 = mu^2 E fn1^2
    / 3 = mu^2 / 10``; a square ``G`` (one facet pair per contact)."""
    mu = 0.7
    G = np.array([[-mu, 1, 0, 0], [-mu, -1, 0, 0], [0, 0, -mu, 1], [0, 0, -mu, -1]], float)
    s = Sampler.from_facets([[1.0, 0.0, 1.0, 0.0]], [1.0], G, np.zeros(4), method=method,
                            seed=3, keep_forces=True, max_records=1 << 16)
    s.run(steps=60000)
    assert s.lift.kind == "square"
    assert_near(s, lambda f: f[..., 0], 0.5)
    assert_near(s, lambda f: f[..., 0] ** 2, 0.3)
    assert_near(s, lambda f: f[..., 1] ** 2, mu**2 / 10)
    assert_near(s, lambda f: f[..., 1] * f[..., 3], 0.0)


@pytest.mark.parametrize("method", WALKS)
def test_a_box_with_oblique_facets_is_uniform(method):
    """``0 <= x1 + x2 <= 1``, ``0 <= x1 - x2 <= 1``: four facets on two unknowns (the dense
    construction); ``u = x1 + x2`` and ``v = x1 - x2`` are independent uniforms, so ``E x1 =
    1/2``, ``E x2 = 0``, ``var x1 = var x2 = 1/24`` and ``cov(x1, x2) = 0``."""
    G = np.array([[-1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [1.0, -1.0]])
    h = np.array([0.0, 1.0, 0.0, 1.0])
    s = Sampler.from_facets(np.zeros((0, 2)), [], G, h, method=method, seed=5,
                            keep_forces=True, max_records=1 << 16)
    s.run(steps=60000)
    assert s.lift.kind == "dense"
    assert_near(s, lambda f: f[..., 0], 0.5)
    assert_near(s, lambda f: f[..., 1], 0.0)
    assert_near(s, lambda f: (f[..., 0] - 0.5) ** 2, 1 / 24)
    assert_near(s, lambda f: f[..., 1] ** 2, 1 / 24)
    assert_near(s, lambda f: (f[..., 0] - 0.5) * f[..., 1], 0.0)


def test_the_positive_orthant_gives_the_walks_the_same_problem():
    """``G = -I``, ``h = 0``, unit scales: the lift is the identity, so a sampler from facets
    runs bit for bit the frictionless sampler of the same arrays."""
    net = ContactNetwork(banked_packing(64, 1e-2, 1))
    system = build_system(net, 6.0, net.packing.box / 2)
    n = system.n_unknowns
    a = Sampler.from_arrays(system.A, system.b, system.f0, "chr", seed=4).run(steps=3000)
    b = Sampler.from_facets(system.A, system.b, -np.eye(n), np.zeros(n), system.f0, "chr",
                            scale=np.ones(n), seed=4).run(steps=3000)
    for key in ("C", "eta", "mean_force"):
        assert a.estimates[key].mean == b.estimates[key].mean
        assert a.estimates[key].se == b.estimates[key].se


@pytest.fixture(scope="module")
def frictional():
    return ContactNetwork(jammed_frictional(banked_packing(64, 1e-2, 1), seed=5, n_sliding=12))


@pytest.mark.parametrize("size", [5.0, 100.0])
def test_frictional_networks_balance_and_stay_in_their_cones(frictional, size):
    """Every kept network of every walk solves ``A f = b`` and ``|ft| <= mu fn``, ``fn >= 0``
    to 1e-10 of the mean force, and the walks agree on C."""
    system = build_system(frictional, size, frictional.packing.box / 2)
    G, _ = coulomb_facets(frictional, system.contacts)
    scale = float(system.f0.mean())
    means = []
    for method in WALKS:
        s = Sampler.from_system(system, method, seed=7, keep_forces=True)
        r = s.run(steps=4000)
        f = s.networks().reshape(-1, system.n_unknowns)
        assert np.max(np.abs(f @ system.A.T - system.b)) < 1e-10 * scale
        assert np.max(f @ G.T) < 1e-10 * scale
        assert r.nullity == system.n_unknowns - np.linalg.matrix_rank(system.A.toarray())
        means.append((r.C.mean, r.C.se))
    (c1, s1), (c2, s2), (c3, s3) = means
    assert abs(c1 - c2) < 5 * np.hypot(s1, s2) and abs(c2 - c3) < 5 * np.hypot(s2, s3)


def test_the_overlap_weighs_tangential_forces_in_units_of_mu(frictional):
    """The slacks' overlap is ``sum fn fn0 + ft ft0 / mu^2`` over every contact (a sliding
    contact's tied ``ft = sigma mu fn`` included), their sum ``sqrt(2) sum fn``."""
    system = build_system(frictional, 100.0, frictional.packing.box / 2)
    lift = coulomb_lift(frictional, system.contacts, system.A, system.b, system.f0)
    rng = np.random.default_rng(0)
    f = system.f0 + 1e-4 * rng.standard_normal(system.n_unknowns)
    s, s0 = lift.slacks(f), lift.reference
    fn, ft = (frictional.grains.force(frictional), frictional.grains.tangential_force(
        frictional))

    def contact_vectors(x):
        counts = frictional.unknown_counts[system.contacts]
        first = np.concatenate([[0], np.cumsum(counts)[:-1]])
        mu = frictional.grains.friction(frictional)[system.contacts]
        sigma = np.sign(ft[system.contacts])
        n_ = x[first]
        t = np.where(counts == 2, x[np.minimum(first + 1, len(x) - 1)] / mu, sigma * n_)
        return n_, t

    n1, t1 = contact_vectors(f)
    n0, t0 = contact_vectors(system.f0)
    assert np.allclose(n0, fn[system.contacts])
    assert s @ s0 == pytest.approx(np.sum(n1 * n0 + t1 * t0), rel=1e-12)
    assert s @ s == pytest.approx(np.sum(n1**2 + t1**2), rel=1e-12)
    assert s.sum() == pytest.approx(np.sqrt(2) * n1.sum(), rel=1e-12)
    assert np.allclose(lift.x(s), f, atol=1e-15)
    assert np.allclose(lift.A @ s0, lift.b, atol=1e-10 * np.abs(lift.b).max())


def test_every_contact_sliding_at_mu_zero_is_the_frictionless_ensemble():
    """At ``mu = 0`` every loaded contact slides with ``ft = 0``: the frictional polytope is
    the frictionless one (the torque rows vanish), so C and the mean force agree with the
    frictionless sampler and eta is ``sqrt(2)`` times its value (the tied tangential force
    ``ft / mu = sigma fn`` counts in the overlap)."""
    p = banked_packing(64, 1e-2, 1)
    plain = ContactNetwork(p)
    fric = ContactNetwork(with_forces(p, plain.i, plain.j, plain.force,
                                      np.zeros(plain.n_contacts), 0.0))
    assert fric.unknown_counts.max() == 1
    out = []
    for net in (plain, fric):
        system = build_system(net, 100.0, net.packing.box / 2)  # the whole system
        out.append(Sampler.from_system(system, "billiard", seed=2).run(steps=20000))
    a, b = out
    assert a.nullity == b.nullity > 0
    for key, ratio in (("C", 1.0), ("mean_force", 1.0), ("eta", np.sqrt(2))):
        ea, eb = a.estimates[key], b.estimates[key]
        assert abs(eb.mean - ratio * ea.mean) < 5 * np.hypot(eb.se, ratio * ea.se), key


def test_bad_general_polytopes_are_refused(frictional):
    with pytest.raises(ParameterError, match="not bounded"):
        lift_facets(np.zeros((0, 2)), [], [[-1.0, 0.0], [0.0, -1.0], [1.0, 0.0]], [0, 0, 1])
    with pytest.raises(ParameterError, match="not a facet"):
        lift_facets(np.zeros((0, 2)), [], [[0.0, 0.0], [1.0, 0.0]], [1.0, 1.0])
    with pytest.raises(ParameterError, match="scale"):
        lift_facets(np.zeros((0, 1)), [], [[1.0], [-1.0]], [1.0, 1.0], scale=[1.0, -1.0])
    cone = np.array([[-0.5, 1.0], [-0.5, -1.0]])  # |ft| <= fn / 2 with fn = -1: empty
    with pytest.raises(ParameterError, match=r"polytope \{x : A x = b, G x <= h\}.* empty"):
        Sampler.from_facets([[1.0, 0.0]], [-1.0], cone, np.zeros(2)).run(steps=10)
    t = triangle(mu=0.0)  # every contact slides: fine
    coulomb_lift(ContactNetwork(t), np.arange(3), np.zeros((0, 3)), [])
    p = with_forces(t, [0, 0, 1], [1, 2, 2], [1.0, 1.0, 0.0], [0.0] * 3, 0.0)
    net = ContactNetwork(p)
    with pytest.raises(ParameterError, match="sticks with mu = 0"):
        coulomb_lift(net, np.arange(net.n_contacts), np.zeros((0, net.n_unknowns)), [])


def test_a_contact_at_its_cone_to_the_packings_precision_is_sampled_as_sliding(monkeypatch):
    """A sticking contact whose reference sits within the tie distance of its cone gets one
    slack (ft = sign(ft0) mu fn): the dimension drops by one, every sampled network keeps it
    on the facet, balances and stays in the cones."""
    import rigidpts.sampling.sampler as sampler_module

    base = jammed_frictional(banked_packing(64, 1e-2, 1), seed=5, n_sliding=0)
    net = ContactNetwork(base)
    t = base.contact_forces
    rows = net.grains.table_rows(net)
    fn, ft = t.fn[rows], t.ft[rows]
    c = int(np.argmax(np.abs(ft) / fn))
    mu = t.mu[rows].copy()
    mu[c] = abs(ft[c]) / fn[c] * (1 + 1e-7)  # sticking, 1e-7 of fn inside its cone
    near = ContactNetwork(with_forces(base, net.i, net.j, fn, ft, mu))
    assert near.unknown_counts[c] == 2
    system = build_system(near, 100.0, near.packing.box / 2)
    monkeypatch.setattr(sampler_module, "TIE_FLOOR", 1e-5)  # tie within 1e-4 mean forces
    s = Sampler.from_system(system, "billiard", seed=3, keep_forces=True)
    r = s.run(steps=2000)
    assert s.lift.tied == 1 and r.tied == 1
    exact = system.n_unknowns - np.linalg.matrix_rank(system.A.toarray())
    assert r.nullity == exact - 1
    f = s.networks().reshape(-1, system.n_unknowns)
    k = int(np.flatnonzero(system.contacts == c)[0])
    first = np.concatenate([[0], np.cumsum(near.unknown_counts[system.contacts])[:-1]])
    fn_c, ft_c = f[:, first[k]], f[:, first[k] + 1]
    assert np.allclose(ft_c, np.sign(ft[c]) * mu[c] * fn_c, rtol=1e-12, atol=0)
    scale = float(system.f0.mean())
    G, _ = coulomb_facets(near, system.contacts)
    assert np.max(np.abs(f @ system.A.T - system.b)) < 1e-9 * scale
    assert np.max(f @ G.T) < 1e-9 * scale
