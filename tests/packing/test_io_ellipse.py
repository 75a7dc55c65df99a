"""Ellipse packings in the .npz and .gsd files: lossless round trips, the HOOMD viewer chunks
(quaternions, Ellipsoid type shapes), foreign GSD ellipses, malformed files, and disk files
unchanged."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import gsd.fl
import gsd.hoomd
import numpy as np
import pytest

from rigidpts.errors import InvalidPackingError, PackingFormatError
from rigidpts.packing import Packing
from rigidpts.packing._io_common import STRUCTURAL_KEYS
from rigidpts.packing.io import (
    PrecisionWarning,
    load_packing,
    load_packings,
    save_packing,
    save_packings,
)
from rigidpts.packing.io_gsd import z_rotation_quaternions

EXTS = ["npz", "gsd"]
# Angles far outside [0, pi), negative zero and values next to multiples of pi.
SPECIAL_ANGLES = [-0.0, np.pi, -np.pi, 2 * np.pi, np.nextafter(np.pi, 0), 100.0, -37.5, 1e-300]


def ellipses(seed=0, n=20, metadata=None, k=1.0, box=10.0):
    """Bidisperse semi-minor axes, mixed aspect ratios, angles in (-4, 4) plus specials."""
    rng = np.random.default_rng(seed)
    radii = np.r_[np.full(n // 2, 0.5), np.full(n - n // 2, 0.7)]
    ratios = rng.choice([1.0, 1.2, 1.5, 1.0 + 1 / 3], n)
    angles = rng.uniform(-4, 4, n)
    angles[: len(SPECIAL_ANGLES)] = SPECIAL_ANGLES[:n]
    return Packing(rng.uniform(0, box, (n, 2)), radii, [box, 1.1 * box], k, metadata or {},
                   aspect_ratios=ratios, angles=angles)


def disks(seed=0, n=16):
    rng = np.random.default_rng(seed)
    return Packing(rng.uniform(0, 9, (n, 2)), rng.choice([0.5, 0.7], n), [9.0, 9.0],
                   metadata={"seed": seed})


def spheres(seed=0, n=12):
    rng = np.random.default_rng(seed)
    return Packing(rng.uniform(0, 6, (n, 3)), rng.choice([0.5, 0.7], n), [6.0, 6.0, 6.5])


def bits(a):
    return None if a is None else (np.asarray(a).dtype, np.asarray(a).shape,
                                   np.asarray(a).tobytes())


def assert_same(q: Packing, p: Packing) -> None:
    assert q.shape == p.shape
    for name in ("positions", "radii", "box", "aspect_ratios", "angles"):
        assert bits(getattr(q, name)) == bits(getattr(p, name)), name
    assert q.k == p.k and q.metadata == p.metadata


def read_frames(path):
    with gsd.hoomd.open(path) as traj:
        return [traj[i] for i in range(len(traj))]


def write_frames(path, frames):
    with gsd.hoomd.open(path, mode="w") as traj:
        for frame in frames:
            traj.append(frame)


def strip_rigidpts(path, out):
    """The file as another program would rewrite it: standard chunks only."""
    frames = read_frames(path)
    for frame in frames:
        frame.log = {}
    write_frames(out, frames)


# ------------------------------------------------------------------ round trips


@pytest.mark.parametrize("ext", EXTS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_single_round_trip_is_bit_identical(tmp_path, ext, seed):
    p = ellipses(seed, metadata={"seed": seed, "dphi": 1e-4}, k=2.5)
    save_packing(tmp_path / f"p.{ext}", p)
    q = load_packing(tmp_path / f"p.{ext}")
    assert_same(q, p)
    assert np.signbit(q.angles[0]) and q.angles[5] == 100.0  # -0.0 and far angles kept


@pytest.mark.parametrize("ext", EXTS)
def test_trajectory_round_trip_mixes_shapes(tmp_path, ext):
    frames = [ellipses(3), disks(4), ellipses(5, n=14), spheres(6), ellipses(7, n=14)]
    save_packings(tmp_path / f"t.{ext}", frames)
    back = load_packings(tmp_path / f"t.{ext}")
    for q, p in zip(back, frames, strict=True):
        assert_same(q, p)
    assert_same(load_packing(tmp_path / f"t.{ext}", frame=-1), frames[-1])


@pytest.mark.parametrize("ext", EXTS)
def test_aspect_ratio_one_stays_an_ellipse(tmp_path, ext):
    d = disks(8)
    e = Packing(d.positions, d.radii, d.box, aspect_ratios=np.ones(d.n), angles=np.zeros(d.n))
    save_packing(tmp_path / f"p.{ext}", e)
    q = load_packing(tmp_path / f"p.{ext}")
    assert_same(q, e)
    assert q.shape == "ellipse" and np.array_equal(q.radii, d.radii)


# ------------------------------------------------------------------ layouts


def test_npz_layout(tmp_path):
    p = ellipses(9, metadata={"seed": 9})
    save_packing(tmp_path / "p.npz", p)
    with np.load(tmp_path / "p.npz") as f:
        assert sorted(f.files) == ["angles", "aspect_ratios", "box", "format_version", "k",
                                   "positions", "radii", "seed"]
        for name in ("angles", "aspect_ratios"):
            assert f[name].dtype == np.float64 and f[name].shape == (p.n,)
    save_packings(tmp_path / "t.npz", [disks(1), p])
    with np.load(tmp_path / "t.npz") as f:
        assert "frame1/angles" in f.files and "frame1/aspect_ratios" in f.files
        assert not any(key.startswith("frame0/a") for key in f.files)
        assert np.array_equal(f["frame1/angles"], p.angles)


@pytest.mark.parametrize("ext", EXTS)
def test_disk_and_sphere_files_have_no_ellipse_data(tmp_path, ext):
    frames = [disks(10), spheres(11)]
    save_packings(tmp_path / f"t.{ext}", frames)
    if ext == "npz":
        with np.load(tmp_path / "t.npz") as f:
            assert not [key for key in f.files if "angle" in key or "aspect" in key]
    else:
        with gsd.fl.open(tmp_path / "t.gsd", mode="r") as f:
            names = {n for i in range(f.nframes) for n in f.find_matching_chunk_names("")
                     if f.chunk_exists(frame=i, name=n)}
        assert not {"particles/orientation", "particles/type_shapes",
                    "log/rigidpts/aspect_ratios", "log/rigidpts/angles"} & names
        assert [f.particles.types for f in read_frames(tmp_path / "t.gsd")] == [["A", "B"]] * 2
    for q, p in zip(load_packings(tmp_path / f"t.{ext}"), frames, strict=True):
        assert_same(q, p)
        assert q.aspect_ratios is None and q.angles is None


def test_ellipse_keys_are_structural(tmp_path):
    assert {"aspect_ratios", "angles"} <= STRUCTURAL_KEYS
    d = disks(12)
    bad = Packing(d.positions, d.radii, d.box, metadata={"angles": 1.0})
    for ext in EXTS:
        with pytest.raises(PackingFormatError, match="reserved"):
            save_packing(tmp_path / f"p.{ext}", bad)


def test_gsd_viewer_chunks(tmp_path):
    p = ellipses(13)
    save_packing(tmp_path / "p.gsd", p)
    (frame,) = read_frames(tmp_path / "p.gsd")
    assert frame.configuration.dimensions == 2
    assert frame.configuration.box.tolist()[2:] == [0.0, 0.0, 0.0, 0.0]
    q = frame.particles.orientation
    assert q.dtype == np.float32 and q.shape == (p.n, 4)
    assert np.array_equal(q, z_rotation_quaternions(p.angles))
    assert np.all(q[:, 1:3] == 0)
    # A viewer rotates the body x axis by q: v' = v + 2w (u x v) + 2 u x (u x v).
    w, u = q[:, :1].astype(np.float64), q[:, 1:].astype(np.float64)
    x = np.tile([1.0, 0.0, 0.0], (p.n, 1))
    rotated = x + 2 * w * np.cross(u, x) + 2 * np.cross(u, np.cross(u, x))
    major = np.column_stack([np.cos(p.angles), np.sin(p.angles), np.zeros(p.n)])
    assert np.allclose(np.abs(np.sum(rotated * major, axis=1)), 1.0, atol=1e-6)  # up to sign
    assert np.allclose(np.linalg.norm(rotated, axis=1), 1.0, atol=1e-6)
    # One type per (semi-minor, aspect ratio); Ellipsoid a = major (body x), b = c = minor.
    shapes = frame.particles.type_shapes
    assert len(shapes) == len(frame.particles.types)
    kinds = {(b, r) for b, r in zip(p.radii, p.aspect_ratios, strict=True)}
    assert len(shapes) == len(kinds) and len(set(frame.particles.types)) == len(kinds)
    for i in range(p.n):
        shape = shapes[frame.particles.typeid[i]]
        assert shape == {"type": "Ellipsoid", "a": p.reach[i], "b": p.radii[i],
                         "c": p.radii[i]}
    assert np.array_equal(frame.particles.diameter, (2 * p.reach).astype(np.float32))
    for name in ("aspect_ratios", "angles"):
        chunk = frame.log[f"rigidpts/{name}"]
        assert chunk.dtype == np.float64 and np.array_equal(chunk, getattr(p, name))


def test_gsd_round_frame_after_an_ellipse_frame_states_no_shapes(tmp_path):
    """HOOMD readers fall back to frame 0 for a missing chunk: a disk frame after an
    ellipse frame 0 must not inherit its Ellipsoid shapes and rotations."""
    e, d = ellipses(14, n=16), disks(15, n=16)
    save_packings(tmp_path / "t.gsd", [e, d])
    frames = read_frames(tmp_path / "t.gsd")
    assert frames[1].particles.type_shapes == [{}, {}]
    assert np.all(frames[1].particles.orientation == [1, 0, 0, 0])
    strip_rigidpts(tmp_path / "t.gsd", tmp_path / "h.gsd")
    with pytest.warns(PrecisionWarning):
        back = load_packings(tmp_path / "h.gsd")
    assert [q.shape for q in back] == ["ellipse", "disk"]


# ------------------------------------------------------------------ GSD from other programs


def test_foreign_gsd_ellipses_read_from_float32(tmp_path):
    p = ellipses(16)
    save_packings(tmp_path / "p.gsd", [p, p.scaled_to_phi(0.3)])
    strip_rigidpts(tmp_path / "p.gsd", tmp_path / "h.gsd")
    with pytest.warns(PrecisionWarning, match=r"frame\(s\) \[0, 1\]"):
        back = load_packings(tmp_path / "h.gsd")
    for q, ref in zip(back, [p, p.scaled_to_phi(0.3)], strict=True):
        assert q.shape == "ellipse" and q.metadata == {}
        assert np.array_equal(q.radii, ref.radii)  # exact: the JSON shapes keep float64
        assert np.allclose(q.aspect_ratios, ref.aspect_ratios, rtol=1e-15, atol=0)
        assert np.abs(np.sin(q.angles - ref.angles)).max() < 1e-6  # same axis, mod pi
        delta = q.positions - ref.positions
        assert np.abs(delta - np.round(delta / ref.box) * ref.box).max() < 1e-5


def hoomd_ellipse_frame(n=4, shapes=None, typeid=None, orientation=None, dimensions=2):
    frame = gsd.hoomd.Frame()
    frame.configuration.dimensions = dimensions
    frame.configuration.box = [8, 8, 0 if dimensions == 2 else 8, 0, 0, 0]
    frame.particles.N = n
    pos = np.zeros((n, 3), np.float32)
    pos[:, 0] = np.linspace(-3, 3, n)
    if dimensions == 3:
        pos[:, 2] = 1.0
    frame.particles.position = pos
    frame.particles.diameter = np.full(n, 1.2, np.float32)
    shapes = shapes or [{"type": "Ellipsoid", "a": 0.6, "b": 0.4, "c": 0.4}]
    frame.particles.types = [chr(ord("A") + i) for i in range(len(shapes))]
    frame.particles.type_shapes = shapes
    frame.particles.typeid = np.zeros(n, np.uint32) if typeid is None else typeid
    if orientation is not None:
        frame.particles.orientation = orientation
    return frame


def load_quietly(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PrecisionWarning)
        return load_packing(path)


def test_foreign_gsd_shape_conventions(tmp_path):
    t = np.array([0.3, -1.0, 2.0, 0.0])
    shapes = [{"type": "Ellipsoid", "a": 0.6, "b": 0.4, "c": 0.4},
              {"type": "Ellipsoid", "a": 0.4, "b": 0.8, "c": 0.1},  # major axis along body y
              {"type": "Sphere", "diameter": 0.9}, {}]
    frame = hoomd_ellipse_frame(shapes=shapes, typeid=np.arange(4, dtype=np.uint32),
                                orientation=z_rotation_quaternions(t))
    write_frames(tmp_path / "h.gsd", [frame])
    q = load_quietly(tmp_path / "h.gsd")
    assert q.shape == "ellipse"
    assert q.radii.tolist() == [0.4, 0.4, 0.45, np.float32(1.2) / 2]
    assert np.allclose(q.aspect_ratios, [1.5, 2.0, 1.0, 1.0])
    assert np.abs(np.sin(q.angles - (t + [0, np.pi / 2, 0, 0]))).max() < 1e-6
    # No orientation chunk: the schema default, the identity.
    write_frames(tmp_path / "i.gsd", [hoomd_ellipse_frame()])
    assert load_quietly(tmp_path / "i.gsd").angles.tolist() == [0.0] * 4
    # Shapes that are not Ellipsoids (or unused Ellipsoid types) keep the disk reading.
    frame = hoomd_ellipse_frame(shapes=[{"type": "Sphere", "diameter": 1.0},
                                        {"type": "Ellipsoid", "a": 1, "b": 0.5, "c": 0.5}])
    write_frames(tmp_path / "s.gsd", [frame])
    q = load_quietly(tmp_path / "s.gsd")
    assert q.shape == "disk" and np.all(q.radii == np.float32(0.6))


@pytest.mark.parametrize(
    ("frame", "match"),
    [
        (hoomd_ellipse_frame(dimensions=3), "3D frame with Ellipsoid type shapes"),
        (hoomd_ellipse_frame(orientation=np.tile([0.8, 0.6, 0, 0], (4, 1))),
         "not a rotation about z"),
        (hoomd_ellipse_frame(orientation=np.zeros((4, 4))), "zero or non-finite"),
        (hoomd_ellipse_frame(shapes=[{"type": "Ellipsoid", "a": 0.6, "b": 0.4, "c": 0.4},
                                     {"type": "Polygon", "vertices": [[0, 0]]}],
                             typeid=np.array([0, 1, 0, 0], np.uint32)), "'Polygon'"),
        (hoomd_ellipse_frame(shapes=[{"type": "Ellipsoid", "a": -1, "b": 0.4, "c": 0.4}]),
         "positive 'a'"),
        (hoomd_ellipse_frame(shapes=[{"type": "Ellipsoid", "a": 0.6, "c": 0.4}]),
         "positive 'b'"),
    ],
)
def test_bad_foreign_gsd_ellipses(tmp_path, frame, match):
    write_frames(tmp_path / "h.gsd", [frame])
    with pytest.raises(PackingFormatError, match=match):
        load_quietly(tmp_path / "h.gsd")


# ------------------------------------------------------------------ malformed files


def ellipse_arrays(**changes):
    p = ellipses(17, n=6, box=6.0)
    arrays = {"positions": p.positions, "radii": p.radii, "box": p.box,
              "aspect_ratios": p.aspect_ratios, "angles": p.angles}
    arrays.update(changes)
    return {key: value for key, value in arrays.items() if value is not None}


@pytest.mark.parametrize(
    ("changes", "error", "match"),
    [
        ({"angles": None}, PackingFormatError, "has aspect_ratios but no angles"),
        ({"aspect_ratios": None}, PackingFormatError, "has angles but no aspect_ratios"),
        ({"angles": np.zeros(5)}, InvalidPackingError, "angles has 5 entries"),
        ({"aspect_ratios": np.ones(7)}, InvalidPackingError, "aspect_ratios has 7 entries"),
        ({"aspect_ratios": np.full(6, 0.9)}, InvalidPackingError, "aspect ratios must be >= 1"),
        ({"angles": np.full(6, np.nan)}, InvalidPackingError, "angles contains NaN"),
        ({"angles": np.zeros((6, 1))}, InvalidPackingError, "angles must have 1 dimension"),
        ({"angles": np.zeros(6, np.longdouble)}, InvalidPackingError, "angles has dtype"),
        ({"positions": np.c_[np.arange(6.0), np.zeros(6), np.zeros(6)],
          "box": np.full(3, 6.0)}, InvalidPackingError, "ellipses are two-dimensional"),
        ({"aspect_ratios": np.full(6, 4.0)}, InvalidPackingError, "too small"),
    ],
)
def test_bad_npz_ellipses(tmp_path, changes, error, match):
    arrays = ellipse_arrays(**changes)
    np.savez(tmp_path / "p.npz", **arrays)
    with pytest.raises(error, match=match) as info:
        load_packing(tmp_path / "p.npz")
    assert str(tmp_path / "p.npz") in str(info.value)
    framed = {"n_frames": np.array(2)}
    framed.update({f"frame0/{key}": value for key, value in ellipse_arrays().items()})
    framed.update({f"frame1/{key}": value for key, value in arrays.items()})
    np.savez(tmp_path / "t.npz", **framed)
    with pytest.raises(error, match=f"frame 1: .*{match}"):
        load_packings(tmp_path / "t.npz")


def edit_log(path, changes):
    (frame,) = read_frames(path)
    frame.log = dict(frame.log)
    for name, value in changes.items():
        if value is None:
            del frame.log[name]
        else:
            frame.log[name] = value
    write_frames(path, [frame])


@pytest.mark.parametrize(
    ("changes", "error", "match"),
    [
        ({"rigidpts/angles": None}, PackingFormatError, "has aspect_ratios but no angles"),
        ({"rigidpts/aspect_ratios": None}, PackingFormatError,
         "has angles but no aspect_ratios"),
        ({"rigidpts/angles": np.zeros(19)}, InvalidPackingError, "angles has 19 entries"),
        ({"rigidpts/aspect_ratios": np.ones(21)}, InvalidPackingError,
         "aspect_ratios has 21 entries"),
        # The float64 state no longer matches the viewer chunks: refused, not guessed.
        ({"rigidpts/angles": ellipses(18).angles + 0.1}, PackingFormatError, "disagree"),
        ({"rigidpts/aspect_ratios": None, "rigidpts/angles": None}, PackingFormatError,
         "disagree"),
    ],
)
def test_bad_gsd_ellipse_chunks(tmp_path, changes, error, match):
    save_packing(tmp_path / "p.gsd", ellipses(18))
    edit_log(tmp_path / "p.gsd", changes)
    with pytest.raises(error, match=match):
        load_packing(tmp_path / "p.gsd")


def test_gsd_rotated_by_another_program_is_refused(tmp_path):
    p = ellipses(19)
    save_packing(tmp_path / "p.gsd", p)
    (frame,) = read_frames(tmp_path / "p.gsd")
    frame.particles.orientation = z_rotation_quaternions(p.angles + np.r_[0.5, np.zeros(19)])
    write_frames(tmp_path / "q.gsd", [frame])
    with pytest.raises(PackingFormatError, match="disagree"):
        load_packing(tmp_path / "q.gsd")
    frame.particles.orientation = z_rotation_quaternions(p.angles + np.pi)  # same ellipses
    write_frames(tmp_path / "r.gsd", [frame])
    assert_same(load_packing(tmp_path / "r.gsd"), p)


# ------------------------------------------------------------------ docs


def test_docs_ellipse_example_prints_what_it_says(tmp_path, monkeypatch, capsys):
    text = (Path(__file__).resolve().parents[2] / "docs" / "files.md").read_text()
    section = text.split("## Ellipses\n", 1)[1].split("\n## ", 1)[0]
    (code, expected), = re.findall(r"```python\n(.*?)```\n\n```text\n(.*?)```", section,
                                   flags=re.S)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs/files.md", "exec"), {})
    assert capsys.readouterr().out == expected
