"""Hand-built configurations with known cluster structure (triangular lattice pieces); the
constructions live in :mod:`rigidpts.data`, these are the tests' historical parameters."""

from __future__ import annotations

import numpy as np

from rigidpts import data
from rigidpts.network import ContactNetwork
from rigidpts.packing import Packing

A = data.CRYSTAL_SPACING  # compressed lattice spacing (dyadic): neighbours overlap only


def wheel_glued_by_determined_contacts() -> tuple[ContactNetwork, dict]:
    """A hexagonal patch of 19 equal disks (7 wheel stresses, one stressed block) and a
    complete wheel glued to it through three determined contacts
    (:func:`rigidpts.data.glued_wheel`)."""
    return data.glued_wheel()


def triangular_crystal(nx: int = 8, ny: int = 8, a: float = A) -> Packing:
    """Equal disks on a compressed triangular lattice filling a periodic box, the row height
    ``a sqrt(3) / 2`` rounded to float64 and grain 0 at (0.1, 0.1)."""
    return data.triangular_crystal(nx, ny, spacing=a, height=a * np.sqrt(3) / 2,
                                   origin=(0.1, 0.1))
