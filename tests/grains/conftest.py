"""One jammed case per registered grain model, for the tests every model must pass.

A new model registers itself (:func:`rigidpts.grains.register_grain_model`) and adds its case
to :data:`CASES`; ``test_every_registered_model_has_a_case`` fails until it does.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest

from rigidpts.network import ContactNetwork
from rigidpts.packing import Packing
from tests.conftest import banked_packing
from tests.grains.frictional_cases import jammed_frictional
from tests.grains.tangential import NAME as TANGENTIAL
from tests.grains.tangential import TangentialDisks


def _disks() -> Packing:
    return banked_packing(64, 1e-2, 1)


def _spheres() -> Packing:
    return banked_packing(64, 0.01, seed=1, jamming_tol=1e-4, dim=3)


def _ellipses() -> Packing:
    return banked_packing(40, 1e-2, 2, ellipse_aspect=1.4)


def _tangential() -> Packing:
    p = _disks()
    return Packing(p.positions, p.radii, p.box, p.k, p.metadata, grain_model=TangentialDisks())


def _frictional() -> Packing:
    return jammed_frictional(_disks(), seed=3)


CASES: dict[str, Callable[[], Packing]] = {
    "disk": _disks,
    "sphere": _spheres,
    "ellipse": _ellipses,
    TANGENTIAL: _tangential,
    "frictional-disk": _frictional,
}
"""Grain model name -> a jammed packing of that model (force balanced to ~1e-12)."""


@pytest.fixture(params=sorted(CASES), scope="module")
def grain_case(request) -> tuple[str, ContactNetwork]:
    """``(model name, network)`` for every registered grain model."""
    return request.param, ContactNetwork(CASES[request.param]())
