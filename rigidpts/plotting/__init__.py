"""Matplotlib pictures: the packing, the boundary, and the classification of
:mod:`rigidpts.analysis` (red local, yellow isostatic, green undetermined, blue wheel moves).
"""

from rigidpts.plotting.packing import (
    FILL,
    GREEN_SHADES,
    LAYERS,
    LINE,
    YELLOW_SHADES,
    draw_packing,
    required_analysis,
)

__all__ = [
    "LAYERS",
    "FILL",
    "LINE",
    "GREEN_SHADES",
    "YELLOW_SHADES",
    "draw_packing",
    "required_analysis",
]
