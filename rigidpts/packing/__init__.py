"""Packings: the model and its files.

The generator lives one stage up, in :mod:`rigidpts.generate`.
"""

from rigidpts.packing.contact_forces import ContactForces
from rigidpts.packing.io import (
    FORCE_BALANCE_TOL,
    ForceBalanceWarning,
    PrecisionWarning,
    file_format,
    load_packing,
    load_packings,
    save_packing,
    save_packings,
)
from rigidpts.packing.model import Packing, wrap_positions

__all__ = [
    "Packing",
    "ContactForces",
    "wrap_positions",
    "load_packing",
    "load_packings",
    "save_packing",
    "save_packings",
    "file_format",
    "PrecisionWarning",
    "ForceBalanceWarning",
    "FORCE_BALANCE_TOL",
]
