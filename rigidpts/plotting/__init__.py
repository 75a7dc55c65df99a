"""Matplotlib pictures: the packing, the boundary, and the classification of
:mod:`rigidpts.analysis` (red local, yellow isostatic, green undetermined, blue wheel moves).

Disks: :func:`draw_packing`. Spheres: :func:`draw_slab` (a plane cut) and
:func:`draw_scatter` (an mplot3d view). :func:`save_gsd_classes` writes the grain classes
of a region to GSD for OVITO, in either dimension.
"""

from rigidpts.plotting.export import GRAIN_TYPES, save_gsd_classes
from rigidpts.plotting.packing import (
    FILL,
    GREEN_SHADES,
    LAYERS,
    LINE,
    YELLOW_SHADES,
    draw_packing,
    required_analysis,
)
from rigidpts.plotting.three_d import draw_scatter, draw_slab, slab_section

__all__ = [
    "LAYERS",
    "FILL",
    "LINE",
    "GREEN_SHADES",
    "YELLOW_SHADES",
    "draw_packing",
    "required_analysis",
    "draw_slab",
    "draw_scatter",
    "slab_section",
    "GRAIN_TYPES",
    "save_gsd_classes",
]
