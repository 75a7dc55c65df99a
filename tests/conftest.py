"""Shared fixtures: small random configurations that need no minimisation."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.network import ContactNetwork
from rigidpts.packing import Packing


def dense_random_packing(n: int, L: float, seed: int, large_fraction: float = 1 / 3) -> Packing:
    """Random overlapping bidisperse disks: a contact network with many contacts per grain.

    Not mechanically stable; fine for anything that is a statement about geometry or
    linear algebra rather than about equilibrium.
    """
    rng = np.random.default_rng(seed)
    radii = np.where(rng.random(n) < large_fraction, 0.7, 0.5)
    return Packing(rng.uniform(0, L, (n, 2)), radii, [L, L])


@pytest.fixture
def random_network() -> ContactNetwork:
    return ContactNetwork.from_packing(dense_random_packing(80, 7.5, seed=11))
