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


def test_a_wrapped_region_with_every_contact_keeps_the_equilibrium_stress():
    """A square below L that wraps round the box and holds every contact has no boundary:
    f0 is a null vector of A. With 80 or 120 sliding contacts the count is negative, the
    stored floats lose that null vector (the exact rank of A comes out full), and the exact
    methods must count it back; found by the test above (n_sliding=80, R=8.5, centre (1, 0)).
    The SVD sees it: its smallest singular value is at round-off."""
    from rigidpts.nullity import sweep_nullity

    for n_sliding in (0, 80, 120):
        net = _network(n_sliding)
        s = build_system(net, 8.5, (1.0, 0.0))
        assert s.wraps and not s.is_whole and s.n_contacts == net.n_contacts
        sigma = np.linalg.svd(s.A.toarray(), compute_uv=False)
        numeric = nullity(s, "numeric").nullity
        assert numeric == s.A.shape[1] - int(np.count_nonzero(sigma > 1e-10 * sigma[0]))
        assert numeric >= 1 and (n_sliding == 0 or s.nominal_nullity < 0)
        assert nullity(s, "exact").nullity == numeric
        assert sweep_nullity(net, [8.5], (1.0, 0.0)).records[0].nullity == numeric


def test_a_wrapped_region_whose_last_column_carries_no_force():
    """Frictionless forces written as sticking frictional ones (every ft = 0): the frontal
    pass's last column is a tangential force with f0 = 0, so the equilibrium stress is
    counted by one exact rank without a loaded column (not the last column's shortcut);
    it agrees with the SVD, and the counts are hyperstatic, so nothing was lost."""
    from rigidpts.nullity import sweep_nullity
    from rigidpts.rank.incremental import incremental_ranks
    from tests.grains.frictional_cases import with_forces

    p = banked_packing(64, 1e-2, 1)
    plain = ContactNetwork(p)
    net = ContactNetwork(with_forces(p, plain.i, plain.j, plain.force,
                                     np.zeros(plain.n_contacts), 0.5))
    assert net.unknown_counts.min() == 2 and net.grains.jams_hypostatic
    s = build_system(net, 8.5, (1.0, 0.0))
    assert s.wraps and s.n_contacts == net.n_contacts
    numeric = nullity(s, "numeric").nullity
    assert sweep_nullity(net, [8.5], (1.0, 0.0)).records[0].nullity == numeric
    assert nullity(s, "exact").nullity == numeric
    ranks = incremental_ranks(net, (1.0, 0.0), [8.5])
    assert ranks.details == {}  # the stored geometry kept the null vector
