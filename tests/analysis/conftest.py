"""Fixtures for the cluster analysis tests: small real jammed packings."""

from __future__ import annotations

import pytest

from rigidpts.network import ContactNetwork


@pytest.fixture(scope="session")
def jammed() -> list[ContactNetwork]:
    """Three small generated packings spanning dphi = 0.01 .. 0.001."""
    from rigidpts.generate.jamming import generate_trajectory

    out = []
    for n, dphis, seed, frac in ((48, [0.01, 0.001], 3, 1 / 3), (64, [0.005], 2, 0.5)):
        traj = generate_trajectory(n, dphis, seed, frac, jamming_tol=1e-5)
        out += [ContactNetwork.from_packing(p) for p in traj.packings]
    return out
