"""Ellipse contact geometry (Perram-Wertheim); its home is :mod:`rigidpts.grains.perram_wertheim`.

Kept as the name earlier releases documented.
"""

from rigidpts.grains.perram_wertheim import (
    EllipseContacts,
    contact_function,
    cross,
    shape_matrices,
)

__all__ = ["EllipseContacts", "shape_matrices", "contact_function", "cross"]
