"""The session bank of jammed packings (tests/conftest.py): what a test gets from it is the
generator's packing bit for bit, generated once, and no test can change it for the next."""

from __future__ import annotations

import numpy as np
import pytest

import rigidpts.generate.jamming as jamming
from rigidpts.generate.jamming import generate_packing
from rigidpts.network import ContactNetwork
from tests.conftest import bank_size, banked_network, banked_packing

# Parameter sets no other test uses (one per test, so the order of the tests does not
# matter): the first call with FRESH is the one that generates.
FRESH = (24, 0.05, 9001)
ARGS = (24, 0.05, 9002)
KW = {"jamming_tol": 1e-4}


def _same(p, q) -> None:
    for name in ("positions", "radii", "box"):
        np.testing.assert_array_equal(getattr(p, name), getattr(q, name))
    assert p.k == q.k and p.metadata == q.metadata


def test_bank_generates_once_and_returns_the_generators_packing(monkeypatch):
    calls = []
    real = jamming.generate_trajectory

    def counting(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(jamming, "generate_trajectory", counting)
    size = bank_size()
    a = banked_packing(*FRESH, **KW)
    b = banked_packing(*FRESH, **KW)
    assert len(calls) == 1 and bank_size() == size + 1
    assert a is not b and a.metadata is not b.metadata
    _same(a, b)
    monkeypatch.undo()
    _same(a, generate_packing(*FRESH, **KW))  # an independent generation: the same bits
    # another keyword is another packing, generated on its own
    c = banked_packing(*FRESH, jamming_tol=1e-3)
    assert bank_size() == size + 2 and c.metadata != a.metadata


def test_bank_cannot_be_changed_by_a_test():
    a = banked_packing(*ARGS, **KW)
    a.metadata["note"] = "edited"
    a.metadata["dphi"] = -1.0
    with pytest.raises(ValueError, match="read-only"):
        a.positions[0, 0] = 0.0
    b = banked_packing(*ARGS, **KW)
    assert "note" not in b.metadata and b.metadata["dphi"] == 0.05
    net = banked_network(*ARGS, **KW)
    ref = ContactNetwork.from_packing(b)
    np.testing.assert_array_equal(net.i, ref.i)
    np.testing.assert_array_equal(net.force, ref.force)
