"""Grain models: what disks, spheres, ellipses and frictional disks differ in.

A packing owns one :class:`GrainModel` (``packing.grains``); the network, ``A(R)``, the
counts, the rank methods and the generator ask it and never a shape name. The models:

======================  ========================  =====  ==============  ========================
``name``                class                     rows   unknowns        per-grain data
======================  ========================  =====  ==============  ========================
``"disk"``              :class:`CentralForces`    2      1               --
``"sphere"``            :class:`CentralForces`    3      1               --
``"ellipse"``           :class:`Ellipses`         3      1               aspect_ratios, angles
``"frictional-disk"``   :class:`FrictionalDisks`  3      2 (sliding: 1)  listed contact forces
======================  ========================  =====  ==============  ========================

A new kind of grain is a subclass of :class:`GrainModel` registered with
:func:`register_grain_model`; files then store its name and read it back
(``docs/extending.md``).

Examples
--------
>>> from rigidpts.packing import Packing
>>> p = Packing([[0.5, 0.5], [1.4, 0.5]], [0.5, 0.5], [3.0, 3.0])
>>> p.grains
CentralForces(name='disk', dim=2, rows_per_grain=2, unknowns_per_contact=1)
>>> grain_model("ellipse", 2).rows_per_grain
3
"""

from __future__ import annotations

from collections.abc import Callable

from rigidpts.errors import InvalidPackingError
from rigidpts.grains.base import GrainModel, stress_components, unknown_columns
from rigidpts.grains.central import CentralForces
from rigidpts.grains.ellipse import Ellipses
from rigidpts.grains.frictional import FrictionalDisks

__all__ = ["GrainModel", "CentralForces", "Ellipses", "FrictionalDisks", "GRAIN_MODELS",
           "grain_model", "register_grain_model", "default_grain_model", "unknown_columns",
           "stress_components"]

GRAIN_MODELS: dict[str, Callable[[int], GrainModel]] = {
    "disk": lambda dim: CentralForces(dim),
    "sphere": lambda dim: CentralForces(dim),
    "ellipse": lambda dim: Ellipses(dim),
    "frictional-disk": lambda dim: FrictionalDisks(dim),
}
"""Shape name -> factory ``dim -> model``: the models files and the CLI can name."""


def register_grain_model(name: str, factory: Callable[[int], GrainModel]) -> None:
    """Make ``name`` a grain model files can store and read back.

    Raises
    ------
    ValueError
        ``name`` is taken by another factory.
    """
    if name in GRAIN_MODELS and GRAIN_MODELS[name] is not factory:
        raise ValueError(f"grain model {name!r} is registered already")
    GRAIN_MODELS[name] = factory


def grain_model(name: str, dim: int) -> GrainModel:
    """The registered model called ``name`` in ``dim`` dimensions.

    Raises
    ------
    InvalidPackingError
        An unknown name, or a model that does not exist in ``dim`` dimensions.
    """
    if name not in GRAIN_MODELS:
        raise InvalidPackingError(f"unknown grain model {name!r}; known:"
                                  f" {', '.join(sorted(GRAIN_MODELS))}")
    model = GRAIN_MODELS[name](dim)
    if model.name != name:
        raise InvalidPackingError(f"grain model {name!r} does not exist in {dim}D"
                                  f" (that is {model.name!r})")
    return model


def default_grain_model(dim: int, has_orientations: bool) -> GrainModel:
    """The model a packing's arrays imply: ellipses when aspect ratios and angles are given,
    else central forces in ``dim`` dimensions."""
    return Ellipses(dim) if has_orientations else CentralForces(dim)
