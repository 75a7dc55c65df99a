"""Packing files: lossless round trips (.npz, .gsd), foreign GSD files, and every bad input."""

from __future__ import annotations

import os
import re
import tempfile
import warnings
from pathlib import Path

import gsd.fl
import gsd.hoomd
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigidpts.errors import InvalidPackingError, PackingFormatError
from rigidpts.packing import Packing, wrap_positions
from rigidpts.packing._io_common import STRUCTURAL_KEYS
from rigidpts.packing.io import (
    PrecisionWarning,
    load_packing,
    load_packings,
    save_packing,
    save_packings,
)

DOCS = Path(__file__).resolve().parents[2] / "docs" / "files.md"
EXTS = ["npz", "gsd"]


# ------------------------------------------------------------------ helpers


def random_packing(rng, n=12, box=None, metadata=None, k=1.0, spread=1.0, edges=True):
    """Random positions (optionally far outside the box), bidisperse radii, edge cases."""
    box = np.asarray(box if box is not None else rng.uniform(3.0, 12.0, 2))
    low = np.zeros(2) if spread == 1.0 else -spread * box
    pos = rng.uniform(low, spread * box, (n, 2))
    if edges and n >= 5:
        pos[0] = [0.0, 0.0]
        pos[1] = np.nextafter(box, 0.0)  # largest coordinates below L
        pos[2] = [-1e-300, 0.5 * box[1]]  # tiny negative: wraps onto 0.0
        pos[3] = [box[0], 0.75 * box[1] - 2 * box[1]]  # exactly L and a negative image
        pos[4] = [-2.5 * box[0], 3.25 * box[1]]
    radii = rng.choice([0.5, 0.7], n)
    return Packing(pos, radii, box, k, metadata or {})


def same_value(a, b) -> bool:
    """Bit-identical and of the expected type (NumPy int64/float64/bool/str become Python)."""
    native = {np.int64: int, np.float64: float, np.bool_: bool, np.str_: str}
    if type(b) is not native.get(type(a), type(a)):
        return False
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.tobytes() == b.tobytes()


def assert_same_packing(q: Packing, p: Packing) -> None:
    assert np.array_equal(q.positions, p.positions)
    assert np.array_equal(q.radii, p.radii)
    assert np.array_equal(q.box, p.box)
    assert q.positions.dtype == q.radii.dtype == q.box.dtype == np.float64
    assert q.k == p.k
    assert list(q.metadata) == list(p.metadata)
    for key, value in p.metadata.items():
        assert same_value(value, q.metadata[key]), (key, value, q.metadata[key])


def hoomd_frame(p: Packing, step: int = 0, lz: float = 0.0) -> gsd.hoomd.Frame:
    """A frame as HOOMD-blue writes it: box-centred float32 chunks, no rigidpts state.

    HOOMD-blue >= 3 marks 2D boxes with Lz = 0; HOOMD-blue 2 wrote Lz = 1, dimensions = 2.
    """
    frame = gsd.hoomd.Frame()
    frame.configuration.step = step
    frame.configuration.dimensions = 2
    frame.configuration.box = [p.box[0], p.box[1], lz, 0, 0, 0]
    frame.particles.N = p.n
    pos = np.zeros((p.n, 3), np.float32)
    pos[:, :2] = p.positions - p.box / 2
    frame.particles.position = pos
    frame.particles.diameter = (2 * p.radii).astype(np.float32)
    frame.particles.types = ["A", "B"]
    frame.particles.typeid = (p.radii > 0.6).astype(np.uint32)
    return frame


def write_hoomd(path, frames) -> None:
    with gsd.hoomd.open(path, mode="w") as traj:
        for frame in frames:
            traj.append(frame)


def good_arrays(n=4):
    return {
        "positions": np.array([[0.5, 0.5], [1.5, 0.5], [2.5, 2.5], [3.5, 1.0]][:n]),
        "radii": np.full(n, 0.5),
        "box": np.array([5.0, 4.0]),
    }


# ------------------------------------------------------------------ round trips

metadata_values = st.one_of(
    st.booleans(),
    st.integers(-(2**63), 2**63 - 1),
    st.floats(),
    st.text(st.characters(exclude_characters="\x00", exclude_categories=["Cs"]), max_size=12),
    st.floats(width=32).map(np.float32),
    st.integers(0, 2**64 - 1).map(np.uint64),
    st.integers(-128, 127).map(np.int8),
    st.sampled_from([np.True_, np.str_("phi"), np.float64(0.5), np.int64(-3)]),
)
metadata_dicts = st.dictionaries(
    st.text("abcdefXYZ_0129.+-", min_size=1, max_size=8).filter(
        lambda key: key not in STRUCTURAL_KEYS
    ),
    metadata_values,
    max_size=5,
)


@pytest.mark.parametrize("ext", EXTS)
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), metadata=metadata_dicts, k=st.floats(0.01, 100.0))
def test_single_round_trip_is_bit_identical(ext, seed, metadata, k):
    rng = np.random.default_rng(seed)
    p = random_packing(rng, n=int(rng.integers(5, 30)), metadata=metadata, k=k, spread=3.0)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "p." + ext)
        save_packing(path, p)
        with warnings.catch_warnings():
            # our own GSD files read without PrecisionWarning (these random packings are out
            # of force balance, so they do warn ForceBalanceWarning)
            warnings.simplefilter("error", PrecisionWarning)
            assert_same_packing(load_packing(path), p)
            (q,) = load_packings(path)
        assert_same_packing(q, p)


@pytest.mark.parametrize("ext", EXTS)
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_frames=st.integers(1, 4), metadata=metadata_dicts)
def test_trajectory_round_trip_is_bit_identical(ext, seed, n_frames, metadata):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 20))
    radii = rng.choice([0.5, 0.7], n)
    frames = []
    for i in range(n_frames):  # same N and radii, a different rectangular box per frame
        box = rng.uniform(3.0, 10.0, 2)
        meta = {**metadata, "dphi": float(10.0**-i)} if i % 2 else metadata
        frames.append(Packing(rng.uniform(-box, 2 * box, (n, 2)), radii, box, 1.0, meta))
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "t." + ext.upper())  # extensions are case-insensitive
        save_packings(path, frames)
        loaded = load_packings(path)
        assert len(loaded) == n_frames
        for q, p in zip(loaded, frames, strict=True):
            assert_same_packing(q, p)
        for i in (0, n_frames - 1, -1):
            assert_same_packing(load_packing(path, frame=i), frames[i])


@pytest.mark.parametrize("ext", EXTS)
def test_trajectory_frames_may_differ_in_n_and_size_classes(ext, tmp_path):
    rng = np.random.default_rng(1)
    mono = random_packing(rng, n=6, box=[4.0, 6.0])
    mono = Packing(mono.positions, np.full(6, 0.5), mono.box)
    poly = Packing(rng.uniform(0, 9, (9, 2)), rng.uniform(0.4, 0.8, 9), [9.0, 9.0])
    frames = [mono, random_packing(rng, n=15), poly]
    save_packings(tmp_path / f"t.{ext}", frames)
    for q, p in zip(load_packings(tmp_path / f"t.{ext}"), frames, strict=True):
        assert_same_packing(q, p)


def test_gsd_standard_chunks_follow_hoomd_conventions(tmp_path):
    p = random_packing(np.random.default_rng(2), n=20, box=[6.0, 9.0])
    save_packing(tmp_path / "p.gsd", p)
    with gsd.hoomd.open(tmp_path / "p.gsd") as traj:
        frame = traj[0]
    assert frame.configuration.dimensions == 2
    assert frame.configuration.box.tolist() == [6.0, 9.0, 0.0, 0.0, 0.0, 0.0]
    pos = frame.particles.position
    assert pos.dtype == np.float32 and np.all(pos[:, 2] == 0)
    half = frame.configuration.box[:2] / 2
    assert np.all(pos[:, :2] >= -half) and np.all(pos[:, :2] < half)
    delta = pos[:, :2] + p.box / 2 - p.positions
    assert np.abs(delta - np.round(delta / p.box) * p.box).max() < 1e-6
    assert np.array_equal(frame.particles.diameter, (2 * p.radii).astype(np.float32))
    assert frame.particles.types == ["A", "B"]
    assert np.array_equal(frame.particles.typeid, (p.radii == 0.7).astype(np.uint32))
    assert frame.log["rigidpts/positions"].dtype == np.float64


def test_npz_layouts(tmp_path):
    p = random_packing(np.random.default_rng(3), metadata={"phi_J": 0.84, "seed": 3})
    save_packing(tmp_path / "p.npz", p)
    with np.load(tmp_path / "p.npz") as f:
        assert sorted(f.files) == ["box", "format_version", "k", "phi_J", "positions", "radii",
                                   "seed"]
        assert f["format_version"].shape == () and int(f["format_version"]) == 1
        assert f["positions"].dtype == np.float64 and f["phi_J"].shape == ()
    save_packings(tmp_path / "t.npz", [p])  # a trajectory of one keeps the trajectory layout
    with np.load(tmp_path / "t.npz") as f:
        assert int(f["n_frames"]) == 1 and "frame0/positions" in f.files
    assert_same_packing(load_packing(tmp_path / "t.npz"), p)


def test_handwritten_npz_minimal_and_wrapped(tmp_path):
    arrays = good_arrays()
    raw = np.array([[-4.5, 0.5], [11.5, -3.5], [-1e-300, 2.5], [3.5, 9.0]])
    np.savez(tmp_path / "p.npz", positions=raw, radii=arrays["radii"], box=arrays["box"])
    q = load_packing(tmp_path / "p.npz")
    assert np.array_equal(q.positions, wrap_positions(raw, arrays["box"]))
    assert q.positions.tolist() == [[0.5, 0.5], [1.5, 0.5], [0.0, 2.5], [3.5, 1.0]]
    assert q.k == 1.0 and q.metadata == {}


def test_load_packing_frame_selection(tmp_path):
    rng = np.random.default_rng(4)
    frames = [random_packing(rng) for _ in range(3)]
    for ext in EXTS:
        path = tmp_path / f"t.{ext}"
        save_packings(path, frames)
        with pytest.raises(PackingFormatError, match=re.escape("3 packings (frames 0..2)")):
            load_packing(path)
        assert_same_packing(load_packing(path, frame=1), frames[1])
        assert_same_packing(load_packing(path, frame=-3), frames[0])
        for bad in (3, -4):
            with pytest.raises(PackingFormatError, match="out of range"):
                load_packing(path, frame=bad)
        with pytest.raises(TypeError):
            load_packing(path, frame="1")


@pytest.mark.parametrize("ext", EXTS)
def test_writes_are_atomic(ext, tmp_path, monkeypatch):
    rng = np.random.default_rng(5)
    path = tmp_path / f"p.{ext}"
    save_packing(path, random_packing(rng))
    newer = random_packing(rng)
    save_packing(path, newer)  # overwriting works
    assert_same_packing(load_packing(path), newer)
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    target = (np.lib.format, "write_array") if ext == "npz" else (gsd.hoomd.HOOMDTrajectory,
                                                                   "append")
    monkeypatch.setattr(*target, boom)
    with pytest.raises(RuntimeError, match="disk full"):
        save_packing(path, random_packing(rng))
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == [path.name]  # no temporary file left behind


# ------------------------------------------------------------------ foreign GSD files


@pytest.mark.parametrize("lz", [0.0, 1.0])
def test_hoomd_gsd_reads_with_precision_warning(tmp_path, lz):
    rng = np.random.default_rng(6)
    frames = [random_packing(rng, n=30, box=[7.0, 5.5], edges=False),
              random_packing(rng, n=30, edges=False)]
    write_hoomd(tmp_path / "h.gsd", [hoomd_frame(p, i, lz) for i, p in enumerate(frames)])
    with pytest.warns(PrecisionWarning, match=r"frame\(s\) \[0, 1\].*1e-7") as record:
        loaded = load_packings(tmp_path / "h.gsd")
    # one PrecisionWarning (these random packings also warn ForceBalanceWarning), and every
    # warning points at the caller's line
    assert sum(w.category is PrecisionWarning for w in record) == 1
    assert all(w.filename == __file__ for w in record)
    for q, p in zip(loaded, frames, strict=True):
        assert np.array_equal(q.box, p.box.astype(np.float32))
        assert np.allclose(q.radii, p.radii, rtol=1e-7, atol=0)
        delta = q.positions - p.positions
        delta -= np.round(delta / p.box) * p.box
        assert np.abs(delta).max() <= 1e-6 * p.box.max()
        assert np.all(q.positions >= 0) and np.all(q.positions < q.box)
        assert q.k == 1.0 and q.metadata == {}
    with pytest.warns(PrecisionWarning):
        load_packing(tmp_path / "h.gsd", frame=1)


def test_hoomd_frames_appended_to_a_rigidpts_file(tmp_path):
    rng = np.random.default_rng(7)
    ours = random_packing(rng, metadata={"dphi": 1e-6})
    theirs = random_packing(rng, edges=False)
    save_packing(tmp_path / "t.gsd", ours)
    with gsd.hoomd.open(tmp_path / "t.gsd", mode="r+") as traj:
        traj.append(hoomd_frame(theirs, 1))  # log chunks of frame 0 must not leak into frame 1
    with pytest.warns(PrecisionWarning, match=r"frame\(s\) \[1\]"):
        first, second = load_packings(tmp_path / "t.gsd")
    assert_same_packing(first, ours)
    assert second.metadata == {} and not np.array_equal(second.radii, ours.radii)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PrecisionWarning)  # (random: ForceBalanceWarning)
        assert_same_packing(load_packing(tmp_path / "t.gsd", frame=0), ours)


def test_gsd_edited_by_another_program_is_refused(tmp_path):
    p = random_packing(np.random.default_rng(8))
    save_packing(tmp_path / "p.gsd", p)
    with gsd.hoomd.open(tmp_path / "p.gsd") as traj:
        frame = traj[0]
    position = frame.particles.position.copy()
    position[0, 0] += 0.25  # moved, but the stale float64 log chunks are carried along
    frame.particles.position = position
    write_hoomd(tmp_path / "q.gsd", [frame])
    with pytest.raises(PackingFormatError, match="disagree"):
        load_packing(tmp_path / "q.gsd")


def edit_log(path, name, value):
    with gsd.hoomd.open(path) as traj:
        frame = traj[0]
    frame.log = dict(frame.log)
    if value is None:
        del frame.log[name]
    else:
        frame.log[name] = value
    write_hoomd(path, [frame])


@pytest.mark.parametrize(
    ("name", "value", "error", "match"),
    [
        ("rigidpts/format_version", np.array([2]), PackingFormatError, "format_version 2"),
        ("rigidpts/radii", None, PackingFormatError, r"missing \['radii'\]"),
        ("rigidpts/positions", np.full((12, 2), np.nan), InvalidPackingError, "NaN"),
        ("rigidpts/box", np.array([-1.0, 5.0]), InvalidPackingError, "positive"),
        ("rigidpts/k", np.array([1.0, 2.0]), InvalidPackingError, "k must be a real scalar"),
        ("rigidpts/metadata", np.frombuffer(b'{"x": "float64"}', np.uint8), PackingFormatError,
         "missing metadata chunk"),
        ("rigidpts/meta/seed", np.array([1.5]), PackingFormatError, "declared type 'int64'"),
        ("rigidpts/metadata", np.frombuffer(b"[1]", np.uint8), PackingFormatError,
         "JSON object"),
        ("rigidpts/metadata", np.frombuffer(b"\xff{", np.uint8), PackingFormatError,
         "malformed"),
    ],
)
def test_bad_rigidpts_gsd_chunks(tmp_path, name, value, error, match):
    p = random_packing(np.random.default_rng(9), box=[6.0, 6.0], metadata={"seed": 4})
    save_packing(tmp_path / "p.gsd", p)
    edit_log(tmp_path / "p.gsd", name, value)
    with pytest.raises(error, match=match):
        load_packing(tmp_path / "p.gsd")


@pytest.mark.parametrize(
    ("edit", "error", "match"),
    [
        (lambda f: setattr(f.configuration, "dimensions", 3), PackingFormatError, "2D"),
        (lambda f: setattr(f.configuration, "dimensions", 4), PackingFormatError,
         "dimensions is 4"),  # (a 3D frame is a sphere packing: tests/packing/test_io_3d.py)
        (lambda f: setattr(f.configuration, "box", [5, 4, 0, 0.1, 0, 0]), PackingFormatError,
         "tilted"),
        (lambda f: f.particles.position.__setitem__((0, 2), 0.5), PackingFormatError, "z = 0"),
        (lambda f: f.particles.position.__setitem__((1, 0), np.nan), InvalidPackingError, "NaN"),
        (lambda f: f.particles.diameter.__setitem__(2, 0.0), InvalidPackingError, "positive"),
    ],
)
def test_bad_foreign_gsd(tmp_path, edit, error, match):
    frame = hoomd_frame(Packing(**good_arrays()))
    edit(frame)
    write_hoomd(tmp_path / "h.gsd", [frame])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PrecisionWarning)
        with pytest.raises(error, match=match):
            load_packing(tmp_path / "h.gsd")


def test_foreign_gsd_with_one_particle(tmp_path):
    frame = gsd.hoomd.Frame()
    frame.configuration.box = [5, 5, 0, 0, 0, 0]
    frame.particles.N = 1
    frame.particles.position = [[0.0, 0.0, 0.0]]
    write_hoomd(tmp_path / "h.gsd", [frame])
    with pytest.raises(InvalidPackingError, match="at least 2"):
        load_packing(tmp_path / "h.gsd")


def test_gsd_not_hoomd_schema_or_empty(tmp_path):
    with gsd.fl.open(tmp_path / "o.gsd", "w", application="x", schema="other",
                     schema_version=[1, 0]) as f:
        f.write_chunk("a", np.zeros(3))
        f.end_frame()
    with pytest.raises(PackingFormatError, match="not a readable HOOMD GSD"):
        load_packing(tmp_path / "o.gsd")
    write_hoomd(tmp_path / "e.gsd", [])
    with pytest.raises(PackingFormatError, match="no frames"):
        load_packings(tmp_path / "e.gsd")


# ------------------------------------------------------------------ bad .npz contents


def _with(**changes):
    arrays = good_arrays()
    arrays.update(changes)
    return {key: value for key, value in arrays.items() if value is not None}


BAD_NPZ = {
    "nan": (_with(positions=np.array([[0.5, np.nan], [1.5, 0.5], [2.5, 2.5], [3.5, 1.0]])),
            InvalidPackingError, "positions contains NaN"),
    "inf": (_with(radii=np.array([0.5, np.inf, 0.5, 0.5])), InvalidPackingError,
            "radii contains NaN or inf"),
    "shape": (_with(positions=np.zeros((4, 4))), InvalidPackingError,
              r"shape \(N, 2\) or \(N, 3\)"),
    "dim-vs-box": (_with(positions=np.zeros((4, 3))), InvalidPackingError,
                   "positions are 3D .* box has 2 lengths"),
    "radii-length": (_with(radii=np.full(3, 0.5)), InvalidPackingError, "3 entries"),
    "box-shape": (_with(box=np.array([5.0, 4.0, 1.0])), InvalidPackingError,
                  "positions are 2D .* box has 3 lengths"),
    "box-2d-array": (_with(box=np.array([[5.0, 4.0]])), InvalidPackingError, "box must have"),
    "str-dtype": (_with(positions=np.array([["a", "b"]] * 4)), InvalidPackingError,
                  "positions must be a real numeric array"),
    "complex-dtype": (_with(radii=np.full(4, 0.5 + 0j)), InvalidPackingError,
                      "radii must be a real numeric array"),
    "longdouble": (_with(box=np.array([5.0, 4.0], dtype=np.longdouble)), InvalidPackingError,
                   "box has dtype"),
    "object-dtype": (_with(box=np.array([5.0, "x"], dtype=object)), PackingFormatError,
                     "'box' cannot be read"),
    "zero-radius": (_with(radii=np.array([0.5, 0.0, 0.5, 0.5])), InvalidPackingError,
                    "radii must be positive"),
    "negative-radius": (_with(radii=np.array([0.5, -0.5, 0.5, 0.5])), InvalidPackingError,
                        "radii must be positive"),
    "zero-box": (_with(box=np.array([0.0, 4.0])), InvalidPackingError, "box lengths"),
    "negative-box": (_with(box=np.array([5.0, -4.0])), InvalidPackingError, "box lengths"),
    "one-grain": (_with(positions=np.array([[0.5, 0.5]]), radii=np.array([0.5])),
                  InvalidPackingError, "at least 2 grains"),
    "no-grain": (_with(positions=np.zeros((0, 2)), radii=np.zeros(0)), InvalidPackingError,
                 "at least 2 grains"),
    "coincident": (_with(positions=np.array([[0.5, 0.5], [1.5, 0.5], [0.5, 0.5], [3.5, 1.0]])),
                   InvalidPackingError, "coincident"),
    "coincident-images": (_with(positions=np.array([[0.5, 0.5], [1.5, 0.5], [5.5, 4.5],
                                                    [3.5, 1.0]])), InvalidPackingError,
                          "coincident"),
    "bad-k": (_with(k=np.array(-1.0)), InvalidPackingError, "spring constant"),
    "k-array": (_with(k=np.array([1.0, 2.0])), InvalidPackingError, "k must be a real scalar"),
    "missing-key": (_with(radii=None), PackingFormatError, r"missing required key\(s\) \['radii'"),
    "version": (_with(format_version=np.array(2)), PackingFormatError,
                "unknown format_version 2"),
    "version-float": (_with(format_version=np.array(1.0)), PackingFormatError,
                      "format_version must be a 0-d integer"),
    "meta-array": (_with(phi_J=np.array([0.84, 0.85])), PackingFormatError,
                   "metadata 'phi_J' has shape"),
    "meta-complex": (_with(z=np.array(1j)), PackingFormatError, "metadata 'z' has dtype"),
    "trajectory-key": (_with(**{"frame0/positions": np.zeros((4, 2))}), PackingFormatError,
                       "no n_frames"),
    "n_frames-zero": ({"n_frames": np.array(0)}, PackingFormatError, "n_frames must be >= 1"),
    "frame-missing": ({"n_frames": np.array(2), "frame1/seed": np.array(1),
                       **{f"frame0/{k}": v for k, v in good_arrays().items()}},
                      PackingFormatError, "frame 1: missing required"),
    "n_frames-huge": ({"n_frames": np.array(10**12)}, PackingFormatError, "only 1 keys"),
    "frame-range": ({"n_frames": np.array(1), "frame3/positions": np.zeros((4, 2))},
                    PackingFormatError, "refers to frame 3"),
    "frame-stray": ({"n_frames": np.array(1), "seed": np.array(1)}, PackingFormatError,
                    "unexpected key 'seed'"),
}


@pytest.mark.parametrize("case", list(BAD_NPZ))
def test_bad_npz_contents(tmp_path, case):
    arrays, error, match = BAD_NPZ[case]
    with open(tmp_path / "p.npz", "wb") as fh:
        np.savez(fh, **arrays)
    with pytest.raises(error, match=match) as info:
        load_packings(tmp_path / "p.npz")
    assert str(tmp_path / "p.npz") in str(info.value)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"", "zip signature"),
        (b"this is not a packing\n" * 10, "zip signature"),
        (b"PK\x03\x04" + bytes(range(256)) * 4, "not a readable .npz"),
    ],
)
@pytest.mark.parametrize("ext", EXTS)
def test_garbage_bytes(tmp_path, ext, content, match):
    path = tmp_path / f"p.{ext}"
    path.write_bytes(content)
    with pytest.raises(PackingFormatError, match=match if ext == "npz" else "not a readable"):
        load_packings(path)


def test_truncated_and_wrong_kind_npz(tmp_path):
    p = random_packing(np.random.default_rng(10), n=200)
    save_packing(tmp_path / "p.npz", p)
    data = (tmp_path / "p.npz").read_bytes()
    start = data.find(p.positions.tobytes()[:64])
    assert start > 0
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(PackingFormatError):
        load_packing(tmp_path / "cut.npz")
    corrupt = bytearray(data)
    corrupt[start + 100 : start + 110] = b"\xff" * 10  # inside the positions data: bad CRC
    (tmp_path / "crc.npz").write_bytes(bytes(corrupt))
    with pytest.raises(PackingFormatError, match="cannot be read"):
        load_packing(tmp_path / "crc.npz")
    np.save(tmp_path / "a.npy", np.zeros(3))
    os.replace(tmp_path / "a.npy", tmp_path / "a.npz")
    with pytest.raises(PackingFormatError, match="zip signature"):
        load_packing(tmp_path / "a.npz")


@pytest.mark.parametrize("name", ["p.txt", "p", "p.npz.bak", "p.hdf5"])
def test_unknown_extension(tmp_path, name):
    p = random_packing(np.random.default_rng(11))
    with pytest.raises(PackingFormatError, match="unknown packing file extension"):
        save_packing(tmp_path / name, p)
    assert os.listdir(tmp_path) == []
    (tmp_path / name).write_bytes(b"x")
    with pytest.raises(PackingFormatError, match="unknown packing file extension"):
        load_packings(tmp_path / name)


@pytest.mark.parametrize("ext", EXTS)
def test_missing_file(tmp_path, ext):
    with pytest.raises(FileNotFoundError):
        load_packing(tmp_path / f"absent.{ext}")


@pytest.mark.parametrize("ext", EXTS)
@pytest.mark.parametrize(
    ("metadata", "match"),
    [
        ({"history": [1, 2]}, "type list"),
        ({"E": np.zeros(3)}, "shape"),
        ({"seed": 2**70}, "int64"),
        ({"box": 1.0}, "reserved"),
        ({"a/b": 1.0}, "not allowed"),
        ({"": 1.0}, "not allowed"),
        ({"z": 1j}, "type complex"),
        ({"s": "a\x00"}, "NUL"),
        ({"h": np.float16(1)}, "dtype float16"),
        ({"none": None}, "NoneType"),
    ],
)
def test_unstorable_metadata_is_refused(tmp_path, ext, metadata, match):
    p = random_packing(np.random.default_rng(12), metadata=metadata)
    with pytest.raises(PackingFormatError, match=match):
        save_packing(tmp_path / f"p.{ext}", p)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("ext", EXTS)
def test_metadata_k_duplicating_the_spring_constant(tmp_path, ext):
    rng = np.random.default_rng(14)
    p = random_packing(rng, k=2.5, metadata={"seed": 1, "k": 2.5})  # as the generator does
    save_packing(tmp_path / f"p.{ext}", p)
    q = load_packing(tmp_path / f"p.{ext}")
    assert q.k == 2.5 and q.metadata == {"seed": 1}  # k is stored once, as Packing.k
    for bad in (1.0, "2.5", True):
        with pytest.raises(PackingFormatError, match="conflicts with the spring constant"):
            save_packing(tmp_path / f"q.{ext}", random_packing(rng, k=2.5, metadata={"k": bad}))


@pytest.mark.parametrize("ext", EXTS)
def test_save_packings_arguments(tmp_path, ext):
    p = random_packing(np.random.default_rng(13))
    with pytest.raises(PackingFormatError, match="empty"):
        save_packings(tmp_path / f"t.{ext}", [])
    with pytest.raises(TypeError, match="save_packing"):
        save_packings(tmp_path / f"t.{ext}", p)
    with pytest.raises(TypeError, match="not a Packing"):
        save_packings(tmp_path / f"t.{ext}", [p, "p"])
    assert os.listdir(tmp_path) == []


# ------------------------------------------------------------------ docs


def test_docs_worked_example_runs(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", DOCS.read_text(), flags=re.S)
    assert blocks, "docs/files.md has no python blocks"
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(DOCS), "exec"), namespace)
