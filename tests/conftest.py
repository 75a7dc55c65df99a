"""Shared fixtures: small random configurations that need no minimisation, and the bank of
jammed packings every test that only reads one shares.

The bank (:func:`banked_packing`, :func:`banked_network`) generates each parameter set of
:func:`rigidpts.generate.generate_packing` once per test session (one pytest process) and
hands every caller a new, equal :class:`~rigidpts.packing.Packing`: its arrays are the
read-only arrays of the stored packing, its ``metadata`` a deep copy, so a test cannot change
what the next one gets. Use it only where a test reads the packing (builds a network, saves
it, samples it); a test *of* the generator (reproducibility, protocols, errors, progress
callbacks, monkeypatched generation) must call the generator itself.
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Any

import pytest

from rigidpts.data import overlapping_bidisperse_packing
from rigidpts.network import ContactNetwork
from rigidpts.packing import Packing

__all__ = ["banked_network", "banked_packing", "bank_size", "dense_random_packing"]

_BANK: dict[tuple, Packing] = {}


def dense_random_packing(n: int, L: float, seed: int, large_fraction: float = 1 / 3) -> Packing:
    """Random overlapping bidisperse disks: a contact network with many contacts per grain
    (:func:`rigidpts.data.overlapping_bidisperse_packing`).

    Not mechanically stable; fine for anything that is a statement about geometry or
    linear algebra rather than about equilibrium.
    """
    return overlapping_bidisperse_packing(n, L, seed, large_fraction)


def _key(n: int, dphi: float, seed: int, large_fraction: float | None,
         kwargs: dict[str, Any]) -> tuple:
    frac = None if large_fraction is None else float(large_fraction)
    return (int(n), float(dphi), int(seed), frac, tuple(sorted(kwargs.items())))


def banked_packing(n: int, dphi: float, seed: int, large_fraction: float | None = None,
                   **kwargs: Any) -> Packing:
    """``generate_packing(n, dphi, seed, large_fraction, **kwargs)``, generated once per
    test session.

    Parameters
    ----------
    n, dphi, seed, large_fraction
        As for :func:`rigidpts.generate.generate_packing`.
    **kwargs
        Its keyword arguments (``dim``, ``jamming_tol``, ``tol``, ``ellipse_aspect``, ...);
        hashable values only. ``dim=2`` and no ``dim`` are distinct keys of one packing.

    Returns
    -------
    Packing
        A new packing equal bit for bit to the generator's (same read-only arrays), with
        its own deep copy of ``metadata``.
    """
    key = _key(n, dphi, seed, large_fraction, kwargs)
    if key not in _BANK:
        from rigidpts.generate.jamming import generate_packing

        _BANK[key] = generate_packing(n, dphi, seed, large_fraction, **kwargs)
    stored = _BANK[key]
    return dataclasses.replace(stored, metadata=copy.deepcopy(stored.metadata))


def banked_network(n: int, dphi: float, seed: int, large_fraction: float | None = None,
                   **kwargs: Any) -> ContactNetwork:
    """A new :class:`~rigidpts.network.ContactNetwork` of :func:`banked_packing` (same
    arguments), rattlers removed: what ``jammed_network`` / ``ContactNetwork.from_packing(
    generate_packing(...))`` give."""
    return ContactNetwork.from_packing(banked_packing(n, dphi, seed, large_fraction, **kwargs))


def bank_size() -> int:
    """How many parameter sets the bank has generated in this session."""
    return len(_BANK)


@pytest.fixture
def random_network() -> ContactNetwork:
    return ContactNetwork.from_packing(dense_random_packing(80, 7.5, seed=11))
