"""Shared fixtures: small random configurations that need no minimisation."""

from __future__ import annotations

import pytest

from rigidpts.data import overlapping_bidisperse_packing
from rigidpts.network import ContactNetwork
from rigidpts.packing import Packing


def dense_random_packing(n: int, L: float, seed: int, large_fraction: float = 1 / 3) -> Packing:
    """Random overlapping bidisperse disks: a contact network with many contacts per grain
    (:func:`rigidpts.data.overlapping_bidisperse_packing`).

    Not mechanically stable; fine for anything that is a statement about geometry or
    linear algebra rather than about equilibrium.
    """
    return overlapping_bidisperse_packing(n, L, seed, large_fraction)


@pytest.fixture
def random_network() -> ContactNetwork:
    return ContactNetwork.from_packing(dense_random_packing(80, 7.5, seed=11))
