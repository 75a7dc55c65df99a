"""Packings: the model, the generator, and file formats."""

from rigidpts.packing.model import Packing, wrap_positions

__all__ = ["Packing", "wrap_positions"]
