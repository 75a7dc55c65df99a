"""General polytopes {A x = b, G x <= h}: Coulomb facets and the Chebyshev start."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.errors import ParameterError
from rigidpts.network import ContactNetwork
from rigidpts.sampling.facets import coulomb_facets, interior_point
from rigidpts.system import build_system
from tests.conftest import banked_packing
from tests.grains.frictional_cases import jammed_frictional


def test_a_slice_of_the_unit_cube_has_its_centre_in_the_middle():
    G = np.vstack([-np.eye(3), np.eye(3)])
    h = np.concatenate([np.zeros(3), np.ones(3)])
    p = interior_point([[0.0, 0.0, 1.0]], [0.5], G, h)
    assert np.allclose(p.x, 0.5, atol=1e-9) and p.margin == pytest.approx(0.5)
    assert np.allclose(p.distance, 0.5) and p.residual < 1e-12


def test_frictionless_facets_are_the_positive_orthant():
    net = ContactNetwork(banked_packing(64, 1e-2, 1))
    G, h = coulomb_facets(net, np.arange(10))
    assert (G.toarray() == -np.eye(10)).all() and not h.any()


@pytest.mark.parametrize("n_sliding", [0, 12])
def test_a_frictional_region_inside_its_cones(n_sliding):
    net = ContactNetwork(jammed_frictional(banked_packing(64, 1e-2, 1), seed=5,
                                           n_sliding=n_sliding))
    center = net.packing.box / 2
    s = build_system(net, 5.0, center)
    G, h = coulomb_facets(net, s.contacts)
    stick = int(np.count_nonzero(net.unknown_counts[s.contacts] == 2))
    assert G.shape == (s.n_contacts + 2 * stick, s.n_unknowns)
    assert np.all(G @ s.f0 <= 1e-12)  # the packing's own forces satisfy every cone
    p = interior_point(s.A, s.b, G, h)
    assert p.residual < 1e-9 and p.margin > 0
    assert np.all(G @ p.x <= h) and np.allclose(p.distance.min(), p.margin)
    # the Chebyshev centre is at least as far from the facets as the packing's forces
    norms = np.sqrt(np.asarray(G.multiply(G).sum(axis=1)).ravel())
    assert p.margin >= np.min((h - G @ s.f0) / norms) - 1e-12


def test_no_interior_is_an_error():
    G = -np.eye(2)
    with pytest.raises(ParameterError, match="no point strictly inside"):
        interior_point([[1.0, 1.0]], [-1.0], G, np.zeros(2))   # x >= 0, x1 + x2 = -1
    with pytest.raises(ParameterError, match="no point strictly inside"):
        interior_point([[1.0, 1.0]], [0.0], G, np.zeros(2))    # only the origin
    with pytest.raises(ParameterError, match="not a facet"):
        interior_point(np.zeros((0, 2)), [], [[0.0, 0.0]], [1.0])
    with pytest.raises(ParameterError, match="shapes"):
        interior_point([[1.0, 1.0]], [1.0, 2.0], G, np.zeros(2))
