"""Packings: the model, file formats, and the generator.

The generator and FIRE names (``generate_trajectory``, ``minimize``, ...) are loaded on first
use, so ``import rigidpts`` neither compiles numba code nor imports the network module
through this package (the FIRE polish uses :mod:`rigidpts.network`, which imports the model).
"""

from importlib import import_module
from typing import Any

from rigidpts.packing.io import (
    PrecisionWarning,
    file_format,
    load_packing,
    load_packings,
    save_packing,
    save_packings,
)
from rigidpts.packing.model import Packing, wrap_positions

_LAZY = {
    "MinimizeResult": "rigidpts.packing.fire",
    "energy_and_forces": "rigidpts.packing.fire",
    "minimize": "rigidpts.packing.fire",
    "JammingResult": "rigidpts.packing.generate",
    "Trajectory": "rigidpts.packing.generate",
    "find_jamming": "rigidpts.packing.generate",
    "generate_packing": "rigidpts.packing.generate",
    "generate_trajectory": "rigidpts.packing.generate",
    "random_packing": "rigidpts.packing.generate",
}

__all__ = [
    "Packing",
    "wrap_positions",
    "load_packing",
    "load_packings",
    "save_packing",
    "save_packings",
    "file_format",
    "PrecisionWarning",
    *_LAZY,
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'rigidpts.packing' has no attribute {name!r}")
