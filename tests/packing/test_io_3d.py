"""Sphere packings in files: lossless 3D round trips (.npz, .gsd), mixed-dimension
trajectories, the dimension checked against the box, foreign 3D GSD frames."""

from __future__ import annotations

import tempfile
import warnings
import zipfile

import gsd.hoomd
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigidpts.errors import InvalidPackingError, PackingFormatError
from rigidpts.packing import Packing
from rigidpts.packing.io import (
    PrecisionWarning,
    load_packing,
    load_packings,
    save_packing,
    save_packings,
)
from rigidpts.packing.io_gsd import _frame
from tests.conftest import banked_packing

EXTS = ["npz", "gsd"]


def spheres(rng, n=20, box=None, metadata=None, edges=True) -> Packing:
    """Random spheres in a periodic box, with coordinates at the edges of [0, L)."""
    box = np.asarray(box if box is not None else rng.uniform(3.0, 9.0, 3))
    pos = rng.uniform(-box, 2 * box, (n, 3))
    if edges:
        pos[0] = 0.0
        pos[1] = np.nextafter(box, 0.0)  # largest coordinates below L
        pos[2] = [-1e-300, 0.5 * box[1], box[2]]  # wraps onto 0.0; exactly L wraps too
    return Packing(pos, rng.choice([0.5, 0.7], n), box, 1.0, metadata or {})


def assert_same(q: Packing, p: Packing) -> None:
    assert q.dim == p.dim
    for a, b in ((q.positions, p.positions), (q.radii, p.radii), (q.box, p.box)):
        assert a.dtype == np.float64 and a.tobytes() == b.tobytes()
    assert q.k == p.k
    assert q.metadata == {key: v for key, v in p.metadata.items() if key != "k"}


@pytest.mark.parametrize("ext", EXTS)
@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dphi=st.floats(1e-9, 0.3))
def test_3d_round_trip_is_bit_identical(ext, seed, dphi):
    rng = np.random.default_rng(seed)
    p = spheres(rng, metadata={"dphi": dphi, "seed": seed})
    with warnings.catch_warnings():
        # the float64 state is read: no PrecisionWarning (random spheres are out of force
        # balance: ForceBalanceWarning is expected)
        warnings.simplefilter("error", PrecisionWarning)
        with tempfile.TemporaryDirectory() as d:
            save_packing(f"{d}/p.{ext}", p)
            assert_same(load_packing(f"{d}/p.{ext}"), p)


@pytest.mark.parametrize("ext", EXTS)
def test_trajectory_may_mix_dimensions(ext, tmp_path):
    rng = np.random.default_rng(1)
    frames = [spheres(rng, 30), Packing(rng.uniform(0, 6, (12, 2)), np.full(12, 0.5), [6, 6]),
              spheres(rng, 8, box=[3.5, 4.0, 5.0])]
    save_packings(tmp_path / f"t.{ext}", frames)
    back = load_packings(tmp_path / f"t.{ext}")
    assert [q.dim for q in back] == [3, 2, 3]
    for q, p in zip(back, frames, strict=True):
        assert_same(q, p)
    assert_same(load_packing(tmp_path / f"t.{ext}", frame=-1), frames[-1])


def test_gsd_standard_chunks_of_a_3d_frame(tmp_path):
    p = spheres(np.random.default_rng(2), box=[4.0, 5.0, 6.0])
    save_packing(tmp_path / "p.gsd", p)
    with gsd.hoomd.open(tmp_path / "p.gsd") as traj:
        frame = traj[0]
    assert frame.configuration.dimensions == 3
    assert frame.configuration.box.tolist() == [4.0, 5.0, 6.0, 0.0, 0.0, 0.0]
    pos = frame.particles.position
    assert pos.dtype == np.float32 and pos.shape == (p.n, 3)
    assert np.all(pos >= -p.box.astype(np.float32) / 2)
    assert np.all(pos < p.box.astype(np.float32) / 2)
    delta = pos + p.box / 2 - p.positions  # a coordinate just below L may round onto -L/2
    delta -= np.round(delta / p.box) * p.box
    assert np.abs(delta).max() <= 1e-5
    assert frame.log["rigidpts/positions"].shape == (p.n, 3)


def _write_npz(path, **arrays) -> None:
    with zipfile.ZipFile(path, "w") as zf:
        for key, arr in arrays.items():
            with zf.open(key + ".npy", "w") as member:
                np.lib.format.write_array(member, np.asarray(arr))


@pytest.mark.parametrize(("positions", "box", "match"), [
    (np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 2.0]]), [5.0, 5.0], "3D .* box has 2 lengths"),
    (np.array([[0.5, 0.5], [1.5, 0.5]]), [5.0, 5.0, 5.0], "2D .* box has 3 lengths"),
    (np.zeros((2, 4)) + [[0], [1]], [5.0] * 4, r"shape \(N, 2\) or \(N, 3\)"),
])
def test_npz_dimension_must_match_the_box(tmp_path, positions, box, match):
    _write_npz(tmp_path / "p.npz", positions=positions, radii=[0.5, 0.5], box=box)
    with pytest.raises(InvalidPackingError, match=match) as info:
        load_packing(tmp_path / "p.npz")
    assert "p.npz" in str(info.value)


def test_gsd_float64_state_must_match_the_box(tmp_path):
    p = spheres(np.random.default_rng(3))
    frame = _frame(p, 0)
    frame.log = dict(frame.log)
    frame.log["rigidpts/box"] = p.box[:2].copy()
    with gsd.hoomd.open(tmp_path / "p.gsd", mode="w") as traj:
        traj.append(frame)
    with pytest.raises(InvalidPackingError, match="box has 2 lengths"):
        load_packing(tmp_path / "p.gsd")


def test_gsd_dimensions_must_match_the_float64_state(tmp_path):
    p = spheres(np.random.default_rng(4))
    frame = _frame(p, 0)
    frame.configuration.dimensions = 2  # another program flattened it
    frame.configuration.box = [p.box[0], p.box[1], 0, 0, 0, 0]
    frame.particles.position[:, 2] = 0.0
    with gsd.hoomd.open(tmp_path / "p.gsd", mode="w") as traj:
        traj.append(frame)
    with pytest.raises(PackingFormatError, match="3D but configuration/dimensions says 2D"):
        load_packing(tmp_path / "p.gsd")


def _hoomd_3d_frame(p: Packing, box6=None) -> gsd.hoomd.Frame:
    frame = gsd.hoomd.Frame()
    frame.configuration.dimensions = 3
    frame.configuration.box = box6 if box6 is not None else [*p.box, 0, 0, 0]
    frame.particles.N = p.n
    frame.particles.position = (p.positions - p.box / 2).astype(np.float32)
    frame.particles.diameter = (2 * p.radii).astype(np.float32)
    return frame


def test_foreign_3d_gsd_reads_with_precision_warning(tmp_path):
    p = spheres(np.random.default_rng(5), edges=False)
    with gsd.hoomd.open(tmp_path / "h.gsd", mode="w") as traj:
        traj.append(_hoomd_3d_frame(p))
    with pytest.warns(PrecisionWarning, match="float64"):
        q = load_packing(tmp_path / "h.gsd")
    assert q.dim == 3 and np.array_equal(q.box, p.box.astype(np.float32))
    delta = q.positions - p.positions
    delta -= np.round(delta / p.box) * p.box
    assert np.abs(delta).max() <= 1e-6 * p.box.max()


@pytest.mark.parametrize(("box6", "match"), [
    ([5.0, 5.0, 0.0, 0, 0, 0], "dimensions is 3 but Lz = 0"),
    ([5.0, 5.0, 5.0, 0, 0.2, 0], "tilted"),
    ([5.0, 5.0, 5.0, 0, 0, 0.1], "tilted"),
])
def test_bad_foreign_3d_boxes(tmp_path, box6, match):
    p = Packing([[0.5, 0.5, 0.5], [2.0, 1.0, 1.5]], [0.5, 0.5], [5.0, 5.0, 5.0])
    with gsd.hoomd.open(tmp_path / "h.gsd", mode="w") as traj:
        traj.append(_hoomd_3d_frame(p, box6))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PrecisionWarning)
        with pytest.raises(PackingFormatError, match=match):
            load_packing(tmp_path / "h.gsd")


def test_generated_3d_packing_round_trips_in_equilibrium(tmp_path):
    from rigidpts.network import ContactNetwork

    p = banked_packing(64, 0.01, seed=1, jamming_tol=1e-4, dim=3)
    for ext in EXTS:
        save_packing(tmp_path / f"p.{ext}", p)
        q = load_packing(tmp_path / f"p.{ext}")
        assert_same(q, p.with_positions(p.positions))  # the metadata "k" is Packing.k
        assert ContactNetwork.from_packing(q).residual == p.metadata["residual"]
