"""The accounting identity on random frictional regions: any sliding set, size and centre
of a jammed frictional network (hypothesis), with dn from the independent frontal pass."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigidpts.analysis import RegionAnalysis
from rigidpts.errors import RegionError
from rigidpts.network import ContactNetwork
from rigidpts.nullity import nullity
from rigidpts.system import build_system
from tests.conftest import banked_packing
from tests.grains.frictional_cases import jammed_frictional


@lru_cache(maxsize=8)
def _network(n_sliding: int) -> ContactNetwork:
    return ContactNetwork(jammed_frictional(banked_packing(64, 1e-2, 1), seed=6,
                                            n_sliding=n_sliding))


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n_sliding=st.sampled_from([0, 10, 40, 80, 120]),
       size=st.floats(1.5, 9.0), cx=st.floats(0.0, 8.8), cy=st.floats(0.0, 8.8))
def test_identity_closes_on_random_frictional_regions(n_sliding, size, cx, cy):
    net = _network(n_sliding)
    try:
        a = RegionAnalysis(net, size, (cx, cy))
        a.check()
    except RegionError:  # an empty square
        return
    assert a.identity_residual == 0
    s = build_system(net, size, (cx, cy))
    assert a.nullity == nullity(s, "exact").nullity == nullity(s, "numeric").nullity
    assert a.nominal_nullity == s.nominal_nullity
    slide = net.grains.sliding(net)[s.contacts]
    assert s.A.shape[1] == 2 * int(np.count_nonzero(~slide)) + int(np.count_nonzero(slide))
