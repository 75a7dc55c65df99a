"""3D pictures (slab, scatter) and the GSD export of per-grain classes: the slab cuts exactly
the grains that meet the plane, at the right radii and colours; the scatter shows every grain
in view once; the classes survive a GSD round trip; the CLI draws 3D files; bad input raises
the documented errors."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

from collections import Counter  # noqa: E402

import gsd.hoomd  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from rigidpts.analysis import RegionAnalysis  # noqa: E402
from rigidpts.cli.main import main  # noqa: E402
from rigidpts.errors import InvalidPackingError, ParameterError, RegionError  # noqa: E402
from rigidpts.network import ContactNetwork  # noqa: E402
from rigidpts.packing import Packing, load_packing, save_packing  # noqa: E402
from rigidpts.plotting import FILL, draw_packing  # noqa: E402
from rigidpts.plotting.export import GRAIN_TYPES, grain_types, save_gsd_classes  # noqa: E402
from rigidpts.plotting.three_d import draw_scatter, draw_slab, slab_section  # noqa: E402

from ..conftest import dense_random_packing  # noqa: E402

SIZE = 3.5
L = 4.5


def _spheres(n: int = 120, side: float = L, seed: int = 0) -> Packing:
    """Random overlapping spheres (as in tests/test_dimension.py): 2 rattlers, and a cube of
    side 3.5 at the centre holds local, isostatic and undetermined grains."""
    rng = np.random.default_rng(seed)
    return Packing(rng.uniform(0, side, (n, 3)), np.full(n, 0.6), [side] * 3)


@pytest.fixture(scope="module")
def net3() -> ContactNetwork:
    return ContactNetwork.from_packing(_spheres())


@pytest.fixture(scope="module")
def analysis3(net3) -> RegionAnalysis:
    a = RegionAnalysis(net3, SIZE, net3.packing.box / 2)
    assert set(a.grain_class.tolist()) == {0, 1, 2} and net3.rattler.any()
    return a


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _cut_by_brute_force(p: Packing, axis: int, position: float):
    """Grains meeting the plane, by checking the three images of every centre."""
    grains, radii = [], []
    for g in range(p.n):
        x, r = p.positions[g, axis], p.radii[g]
        h = min(abs(x + k * p.box[axis] - position) for k in (-1, 0, 1))
        if h < r:
            grains.append(g)
            radii.append(np.sqrt(r * r - h * h))
    return np.array(grains), np.array(radii)


def _circles(ax) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Centres, radii, face colours and dashed flags of every drawn circle."""
    centres, radii, colours, dashed = [], [], [], []
    for coll in ax.collections:
        if not hasattr(coll, "get_paths") or type(coll).__name__ != "PatchCollection":
            continue
        dash = coll.get_linestyle()[0][1] is not None
        for path, colour in zip(coll.get_paths(), coll.get_facecolors(), strict=True):
            b = path.get_extents()
            centres.append(((b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2))
            radii.append(b.width / 2)
            colours.append(tuple(colour[:3]))
            dashed.append(dash)
    return np.array(centres), np.array(radii), np.array(colours), np.array(dashed)


def _in_box(points: np.ndarray, box: np.ndarray) -> np.ndarray:
    return np.all((points >= 0) & (points < box), axis=1)


def _match(centres: np.ndarray, projected: np.ndarray) -> np.ndarray:
    """For every drawn centre, the index of the projected grain centre it sits on."""
    d = np.linalg.norm(centres[:, None, :] - projected[None, :, :], axis=-1)
    idx = d.argmin(axis=1)
    assert np.all(d[np.arange(len(centres)), idx] < 1e-9)
    return idx


@pytest.mark.parametrize(("axis", "position"), [(2, None), (0, 0.1), (1, 4.4), (2, 0.0)])
def test_slab_cuts_exactly_the_grains_meeting_the_plane(net3, axis, position):
    p = net3.packing
    where = L / 2 if position is None else position
    grains, radii = _cut_by_brute_force(p, axis, where)
    plane = [k for k in range(3) if k != axis]
    ax = draw_slab(net3, axis=axis, position=position, layers=("grains", "forces"),
                   view="box", legend=False)
    centres, drawn_r, _, _ = _circles(ax)
    one = _in_box(centres, p.box[plane])  # one image of each cut grain lies in the box
    assert one.sum() == len(grains) > 0
    idx = _match(centres[one], p.positions[grains][:, plane])
    assert sorted(idx.tolist()) == list(range(len(grains)))
    np.testing.assert_allclose(drawn_r[one], radii[idx], rtol=1e-9, atol=1e-12)
    assert np.array_equal(slab_section(p, axis, where).grains, grains)
    # the contacts drawn are those between two cut grains (one image starts in the box)
    (lines,) = [c for c in ax.collections if type(c).__name__ == "LineCollection"]
    starts = np.array([s[0] for s in lines.get_segments()])
    cut = np.isin(np.arange(p.n), grains)
    assert _in_box(starts, p.box[plane]).sum() == int((cut[net3.i] & cut[net3.j]).sum())


def test_slab_colours_and_outlines_match_the_analysis(net3, analysis3):
    p = net3.packing
    grains, _ = _cut_by_brute_force(p, 2, L / 2)
    ax = draw_slab(net3, analysis=analysis3, layers=("grains", "classes"), view="box")
    centres, _, colours, dashed = _circles(ax)
    one = _in_box(centres, p.box[:2])
    drawn = grains[_match(centres[one], p.positions[grains][:, :2])]
    names = np.array(GRAIN_TYPES)[grain_types(net3, analysis3)[drawn]]
    expected = np.array([to_rgb(FILL[n]) for n in names])
    np.testing.assert_allclose(colours[one], expected)
    assert {"outside", "local", "undetermined"} <= set(names.tolist())
    boundary = np.isin(drawn, analysis3.region.boundary_grains)
    assert np.array_equal(dashed[one], boundary) and boundary.any()
    labels = {t.get_text() for t in ax.get_legend().get_texts()}
    assert labels == (set(names.tolist()) - {"outside"}) | {"boundary grain"}  # those drawn


def test_the_region_square_is_drawn_only_where_the_plane_cuts_the_cube(net3):
    c = net3.packing.box / 2
    inside = draw_slab(net3, SIZE, c, position=c[2] + 1.0, layers=("boundary",))
    assert sum(isinstance(q, Rectangle) for q in inside.patches) == 1
    outside = draw_slab(net3, SIZE, c, position=c[2] + SIZE / 2 + 0.1, layers=("boundary",))
    assert not any(isinstance(q, Rectangle) for q in outside.patches)


def test_scatter_has_one_point_per_grain_in_view(net3, analysis3):
    p, c, margin = net3.packing, net3.packing.box / 2, 0.2
    ax = draw_scatter(net3, analysis=analysis3, margin=margin, legend=False,
                      layers=("grains", "boundary", "classes"))
    points = np.column_stack(ax.collections[0]._offsets3d)
    d = p.positions - c
    d -= p.box * np.round(d / p.box)
    expected = np.flatnonzero(np.all(np.abs(d) <= SIZE / 2 + margin, axis=1))
    assert len(points) == len(expected) < p.n
    idx = _match(points, c + d[expected])
    assert sorted(idx.tolist()) == list(range(len(expected)))
    ax.figure.canvas.draw()  # the colours (depth-sorted) once drawn, as a multiset
    got = Counter(tuple(np.round(f[:3], 6)) for f in ax.collections[0].get_facecolors())
    names = np.array(GRAIN_TYPES)[grain_types(net3, analysis3)[expected]]
    assert got == Counter(tuple(np.round(to_rgb(FILL[n]), 6)) for n in names)
    whole = draw_scatter(net3, layers=("grains",), view="box")
    assert len(whole.collections[0]._offsets3d[0]) == p.n


def test_layers_without_colours_run_no_analysis(net3, monkeypatch):
    import rigidpts.analysis as analysis

    class Boom:
        def __init__(self, *args, **kwargs):
            raise AssertionError("an analysis was run")

    monkeypatch.setattr(analysis, "RegionAnalysis", Boom)
    draw_slab(net3, SIZE, layers=("grains", "forces", "boundary"))
    draw_scatter(net3, SIZE, layers=("grains", "forces", "boundary"))
    with pytest.raises(AssertionError, match="an analysis was run"):
        draw_slab(net3, SIZE, layers=("classes",))


def test_bad_input_raises_the_documented_errors(net3, analysis3):
    with pytest.raises(ParameterError, match="axis"):
        draw_slab(net3, axis=3, layers=("grains",))
    for bad in (-0.1, L + 0.1, float("nan")):
        with pytest.raises(ParameterError, match="slab position"):
            draw_slab(net3, position=bad, layers=("grains",))
    with pytest.raises(ParameterError, match="view"):
        draw_scatter(net3, view="nope", layers=("grains",))
    with pytest.raises(ParameterError, match="unknown layer"):
        draw_slab(net3, layers=("nope",))
    with pytest.raises(RegionError, match="size"):
        draw_slab(net3, layers=("classes",))
    with pytest.raises(RegionError, match="disagrees"):
        draw_scatter(net3, 3.0, analysis=analysis3)
    disks = ContactNetwork.from_packing(dense_random_packing(40, 6.0, 2))
    for draw in (draw_slab, draw_scatter):
        with pytest.raises(InvalidPackingError, match="3D packing"):
            draw(disks, layers=("grains",))
    with pytest.raises(InvalidPackingError, match="draw_slab"):  # points to the 3D pictures
        draw_packing(net3, layers=("grains",))


def _read(path):
    with gsd.hoomd.open(str(path)) as traj:
        assert len(traj) == 1
        return traj[0]


def test_gsd_round_trip_of_classes_and_positions(tmp_path, net3, analysis3):
    p = net3.packing
    path = tmp_path / "classes.gsd"
    save_gsd_classes(path, net3, SIZE, p.box / 2)  # its own analysis: the same classes
    f = _read(path)
    assert f.particles.types == list(GRAIN_TYPES) and f.configuration.dimensions == 3
    assert np.array_equal(f.particles.typeid, grain_types(net3, analysis3))
    back = np.asarray(f.particles.position, float) + p.box / 2
    delta = back - p.positions
    delta -= p.box * np.round(delta / p.box)
    assert np.abs(delta).max() < 1e-5
    np.testing.assert_allclose(f.particles.diameter, 2 * p.radii, rtol=1e-6)
    assert set(np.flatnonzero(f.log["particles/rigidpts_boundary"]).tolist()) \
        == set(analysis3.region.boundary_grains.tolist())
    cluster = f.log["particles/rigidpts_cluster"]
    assert np.array_equal(cluster[analysis3.region.grains], analysis3.grain_cluster)
    assert f.log["rigidpts_region/size"].tolist() == [SIZE]
    exact = load_packing(path)  # still a lossless rigidpts packing file
    assert np.array_equal(exact.positions, p.positions) and np.array_equal(exact.box, p.box)
    with pytest.raises(ParameterError, match=".gsd"):
        save_gsd_classes(tmp_path / "c.txt", net3, SIZE)
    with pytest.raises(RegionError, match="size"):
        save_gsd_classes(tmp_path / "c.gsd", net3)


def test_gsd_classes_of_a_2d_region(tmp_path):
    net = ContactNetwork.from_packing(dense_random_packing(60, 8.0, 2))
    a = RegionAnalysis(net, 6.5, (5.0, 3.0))
    save_gsd_classes(tmp_path / "d.gsd", net, analysis=a)
    f = _read(tmp_path / "d.gsd")
    assert f.configuration.dimensions == 2 and np.all(f.particles.position[:, 2] == 0)
    types = np.array(f.particles.types)[f.particles.typeid]
    assert set(types.tolist()) >= {"outside", "local", "isostatic", "undetermined"}
    assert np.array_equal(f.particles.typeid, grain_types(net, a))


@pytest.fixture(scope="module")
def sphere_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("three_d") / "spheres.npz"
    save_packing(path, _spheres())
    return path


def test_cli_draws_a_3d_file_and_writes_the_classes(tmp_path, sphere_file, capsys, net3,
                                                    analysis3):
    png, out = tmp_path / "slab.png", tmp_path / "classes.gsd"
    assert main(["draw", str(sphere_file), "--size", str(SIZE), "-o", str(png),
                 "--gsd-classes", str(out)]) == 0
    assert capsys.readouterr().out.split() == [str(png), str(out)]
    assert png.stat().st_size > 0
    assert np.array_equal(_read(out).particles.typeid, grain_types(net3, analysis3))
    for extra in (["--view", "scatter"], ["--slab-axis", "x", "--slab-position", "0.5"],
                  ["--view", "box", "--layers", "grains", "forces"]):
        fig = tmp_path / "more.png"
        assert main(["draw", str(sphere_file), "--size", str(SIZE), "-o", str(fig),
                     *extra]) == 0, extra
        assert fig.stat().st_size > 0
        fig.unlink()


@pytest.mark.parametrize(("extra", "error"), [
    (["--slab-position", "9"], "ParameterError: the slab position along z"),
    (["--slab-position", "nan"], "ParameterError: --slab-position"),
    (["--view", "scatter", "--slab-axis", "x"], "ParameterError: --slab-axis"),
    (["--gsd-classes", "c.txt"], "ParameterError: --gsd-classes"),
])
def test_cli_refuses_bad_3d_options(tmp_path, sphere_file, capsys, extra, error):
    args = [a if a != "c.txt" else str(tmp_path / a) for a in extra]
    assert main(["draw", str(sphere_file), "--size", str(SIZE), "-o",
                 str(tmp_path / "x.png"), *args]) == 2
    assert error in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_cli_refuses_slab_options_on_a_2d_file_and_keeps_2d_drawing(tmp_path, capsys):
    path = tmp_path / "disks.npz"
    save_packing(path, dense_random_packing(60, 8.0, 2))
    png = tmp_path / "d.png"
    for extra in (["--slab-axis", "x"], ["--slab-position", "1"], ["--view", "scatter"]):
        assert main(["draw", str(path), "--size", "6.5", "-o", str(png), *extra]) == 2
        assert "ParameterError" in capsys.readouterr().err and not png.exists()
    assert main(["draw", str(path), "-o", str(png), "--gsd-classes",
                 str(tmp_path / "d.gsd")]) == 2
    assert "RegionError: --gsd-classes needs --size" in capsys.readouterr().err
    assert main(["draw", str(path), "--size", "6.5", "--center", "5", "3", "-o", str(png),
                 "--gsd-classes", str(tmp_path / "d.gsd")]) == 0
    assert png.stat().st_size > 0 and _read(tmp_path / "d.gsd").configuration.dimensions == 2
