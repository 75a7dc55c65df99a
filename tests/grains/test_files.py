"""Every grain model survives the file round trip (npz and GSD) bit for bit: the same arrays,
the same model, the same network and the same ``A(R)``."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.errors import InvalidPackingError
from rigidpts.network import ContactNetwork
from rigidpts.packing import Packing, load_packing, save_packing
from rigidpts.system import build_system
from tests.grains.tangential import TangentialDisks


@pytest.mark.parametrize("suffix", [".npz", ".gsd"])
def test_round_trip_keeps_the_model(grain_case, tmp_path, suffix):
    name, net = grain_case
    p = net.packing
    path = tmp_path / f"p{suffix}"
    save_packing(path, p)
    q = load_packing(path)
    assert q.grains == p.grains and q.shape == name
    for field in ("positions", "radii", "box", *p.grains.grain_arrays):
        assert np.array_equal(getattr(q, field), getattr(p, field)), field
    back = ContactNetwork(q)
    assert np.array_equal(back.i, net.i) and np.array_equal(back.j, net.j)
    assert np.array_equal(back.unknown_forces, net.unknown_forces)
    R = 0.5 * float(p.box.min())
    a, b = build_system(net, R, p.box / 2), build_system(back, R, p.box / 2)
    assert abs(a.A - b.A).max() == 0 and np.array_equal(a.b, b.b)


def test_an_unregistered_model_name_is_a_clear_error(tmp_path):
    p = Packing([[0.5, 0.5], [1.4, 0.5]], [0.5, 0.5], [3.0, 3.0], grain_model=TangentialDisks())
    path = tmp_path / "p.npz"
    save_packing(path, p)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["grain_model"] = np.array("no-such-grains")
    np.savez(path, **arrays)
    with pytest.raises(InvalidPackingError, match="unknown grain model 'no-such-grains'"):
        load_packing(path)


def test_default_models_store_no_name(tmp_path):
    """Disks, spheres and ellipses: files exactly as before (no grain_model key)."""
    p = Packing([[0.5, 0.5], [1.4, 0.5]], [0.5, 0.5], [3.0, 3.0])
    save_packing(tmp_path / "p.npz", p)
    with np.load(tmp_path / "p.npz") as z:
        assert "grain_model" not in z.files
