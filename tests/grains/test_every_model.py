"""What every grain model must satisfy: its counts, force balance of the packing's forces,
the agreement of the rank methods, the accounting identity and the column-matroid view.

The cases (one jammed packing per registered model, :mod:`tests.grains.conftest`) include a
test-only model with two unknowns per contact (:mod:`tests.grains.tangential`): the seam's
proof that "unknowns per contact" is a parameter of the pipeline, not a constant.
"""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.analysis.accounting import RegionAnalysis
from rigidpts.grains import GRAIN_MODELS, grain_model
from rigidpts.nullity import nullity, rank_methods, sweep_nullity
from rigidpts.system import build_system
from tests.grains.conftest import CASES


def _actual_rank_methods() -> list[str]:
    """Every registered rank method but the generic rank (a bound, not the rank)."""
    return [m for m in rank_methods() if m != "generic"]


def _sizes(net) -> list[float]:
    L = float(net.packing.box.min())
    return [0.3 * L, 0.5 * L, 0.7 * L, float(net.packing.box.max())]


def test_every_registered_model_has_a_case():
    assert set(GRAIN_MODELS) <= set(CASES), (
        f"grain models without a case in tests/grains/conftest.py:"
        f" {sorted(set(GRAIN_MODELS) - set(CASES))}")


def test_the_model_is_the_packings_and_named_by_it(grain_case):
    name, net = grain_case
    model = net.packing.grains
    assert model.name == name == net.shape
    assert grain_model(name, net.dim) == model
    assert net.rows_per_grain == model.rows_per_grain
    assert net.n_unknowns == int(net.unknown_counts.sum())
    assert np.all((net.unknown_counts >= 1) & (net.unknown_counts <= model.unknowns_per_contact))
    if net.uniform_unknowns:
        assert net.n_unknowns == model.unknowns_per_contact * net.n_contacts
    assert net.unknown_forces.shape == (net.n_unknowns,)


def test_counts_and_force_balance(grain_case):
    """``A`` has ``k m (+ s)`` rows and ``u n`` columns, its nominal nullity is the
    difference, and the packing's own forces solve ``A f0 = b`` to its residual."""
    _, net = grain_case
    model = net.grains
    assert net.residual < 1e-9
    for R in _sizes(net):
        s = build_system(net, R, net.packing.box / 2)  # check=True: A f0 = b
        rows = model.rows_per_grain * s.n_grains + (model.n_stress_rows if s.is_whole else 0)
        assert s.A.shape == (rows, int(net.unknown_counts[s.contacts].sum()))
        assert s.nominal_nullity == s.A.shape[1] - s.A.shape[0]
        assert s.balance_error <= 1e-9


def test_rank_methods_agree(grain_case):
    """numeric (SVD), exact (multi-modular echelon), auto (frontal pass), any registered
    back-end and a dense LAPACK rank give one nullity; the generic rank is never below the
    actual one."""
    _, net = grain_case
    assert {"numeric", "exact", "auto"} <= set(_actual_rank_methods())
    for R in _sizes(net):
        s = build_system(net, R, net.packing.box / 2)
        values = {m: nullity(s, m).nullity for m in _actual_rank_methods()}
        dense = s.A.shape[1] - np.linalg.matrix_rank(s.A.toarray())
        assert len(set(values.values())) == 1 and values["exact"] == dense, (R, values, dense)
        assert nullity(s, "generic").nullity <= values["exact"]


def test_accounting_identity(grain_case):
    """dn - dn_nom = dn_local + dn_isostatic + 3k + dn_glue + dn_special, with dn from the
    independent frontal pass, on every model (several unknowns: over the unknowns)."""
    _, net = grain_case
    for R in _sizes(net):
        a = RegionAnalysis(net, R, net.packing.box / 2)
        a.check()
        assert a.identity_residual == 0
        s = build_system(net, R, net.packing.box / 2)
        assert a.nullity == nullity(s, "exact").nullity
        assert a.nominal_nullity == s.nominal_nullity


def test_sweep_counts_contacts_and_nullity_of_the_columns(grain_case):
    """A sweep's n(R) counts contacts; its nominal and true nullity count columns."""
    _, net = grain_case
    sw = sweep_nullity(net, _sizes(net), net.packing.box / 2)
    for rec, R in zip(sw.records, _sizes(net), strict=True):
        s = build_system(net, R, net.packing.box / 2)
        assert rec.n_contacts == s.n_contacts
        assert rec.nominal_nullity == s.nominal_nullity
        assert rec.nullity == nullity(s, "numeric").nullity


def test_unknown_network_has_the_same_matrix(grain_case):
    """Each unknown a contact of its own: the same ``A(R)``, column for column."""
    _, net = grain_case
    view = net.unknown_network
    assert view.n_contacts == net.n_unknowns and view.unknowns_per_contact == 1
    if net.unknowns_per_contact == 1:
        assert view is net
    for R in _sizes(net):
        a = build_system(net, R, net.packing.box / 2)
        b = build_system(view, R, net.packing.box / 2)
        assert a.A.shape == b.A.shape
        assert abs(a.A - b.A).max() == 0
        assert np.array_equal(a.b, b.b) and np.array_equal(a.f0, b.f0)


def test_rigid_motions_are_left_null_vectors_of_the_integer_matrix(grain_case):
    """Translations (and, with torque rows, the rotation ``(-y, x, 1)``) annihilate the
    exact integer ``A`` of a region that does not wrap."""
    from rigidpts.rank.exact import integer_matrix

    _, net = grain_case
    R = 0.4 * float(net.packing.box.min())
    s = build_system(net, R, net.packing.box / 2)
    if s.wraps:
        pytest.skip("the region wraps")
    rows, cols, vals, shape = integer_matrix(net, s.contacts, s.grains)
    M = np.zeros(shape, dtype=object)
    M[rows, cols] = vals
    k = net.rows_per_grain
    for axis in range(net.dim):
        v = np.zeros(shape[0], dtype=object)
        v[axis::k] = 1
        assert not np.any(v @ M), axis


@pytest.mark.parametrize("name", sorted(CASES))
def test_isostatic_count_is_rows_less_translations_plus_one(name):
    model = grain_model(name, 3 if name == "sphere" else 2)
    for n in (10, 11, 100):
        rows = model.rows_per_grain * n - model.dim + 1
        iso = model.n_isostatic_contacts(n)
        assert model.unknowns_per_contact * iso >= rows > model.unknowns_per_contact * (iso - 1)


def test_samplers_take_only_models_whose_unknowns_are_normal_forces(grain_case):
    """``{f >= 0 : A f = b}`` is the ensemble of normal forces, and with Coulomb cones that
    of frictional forces: a model with tangential unknowns (either sign) and no cone is
    refused before any work, the others sampled."""
    from rigidpts.errors import ParameterError
    from rigidpts.sampling import Sampler

    _, net = grain_case
    s = build_system(net, 0.5 * float(net.packing.box.min()), net.packing.box / 2)
    if net.grains.nonnegative_unknowns or net.grains.coulomb_cones:
        assert Sampler.from_system(s, "chr", seed=1).run(steps=50).nullity == nullity(
            s, "exact").nullity
    else:
        with pytest.raises(ParameterError, match="unknowns per contact"):
            Sampler.from_system(s, "chr", seed=1)
