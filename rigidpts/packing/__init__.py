"""Packings: the model, file formats, and (in :mod:`rigidpts.packing.generate`) the generator.

The generator and the FIRE kernels are not imported here, so that ``import rigidpts`` does not
compile numba code.
"""

from rigidpts.packing.io import (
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
    "wrap_positions",
    "load_packing",
    "load_packings",
    "save_packing",
    "save_packings",
    "file_format",
    "PrecisionWarning",
]
