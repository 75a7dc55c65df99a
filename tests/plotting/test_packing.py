"""Pictures render headless, are not blank, show the expected colours, and only run the
computation their layers need."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402
from matplotlib.image import imread  # noqa: E402

from rigidpts.analysis import RegionAnalysis  # noqa: E402
from rigidpts.network import ContactNetwork  # noqa: E402
from rigidpts.packing import Packing  # noqa: E402
from rigidpts.plotting import FILL, GREEN_SHADES, LINE, draw_packing  # noqa: E402
from rigidpts.plotting.packing import _images  # noqa: E402

from ..analysis._geometry import wheel_glued_by_determined_contacts  # noqa: E402
from ..conftest import dense_random_packing  # noqa: E402


def _render(tmp_path, name="fig.png", **kwargs) -> np.ndarray:
    fig, ax = plt.subplots(figsize=(4, 4))
    draw_packing(ax=ax, legend=False, **kwargs)
    path = tmp_path / name
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return imread(path)[..., :3]


def _share(img: np.ndarray, colour: str, tol: float = 0.02) -> float:
    """Fraction of pixels within ``tol`` of ``colour`` in every channel."""
    return float(np.mean(np.abs(img - np.array(to_rgb(colour))).max(axis=-1) < tol))


def test_classes_picture_has_red_yellow_green_and_wheel_blue(tmp_path):
    net, info = wheel_glued_by_determined_contacts()
    img = _render(tmp_path, network=net, size=info["size"], center=info["center"])
    assert img.std() > 0.05  # not blank
    assert _share(img, GREEN_SHADES[0]) > 0.01  # the patch (first green cluster)
    assert _share(img, FILL["wheel"]) > 0.002  # the wheel-move block
    assert _share(img, LINE["boundary"], tol=0.15) > 0.0005  # the red square


def test_random_config_shows_every_class(tmp_path):
    net = ContactNetwork.from_packing(dense_random_packing(60, 8.0, 2))
    a = RegionAnalysis(net, 6.5, (5.0, 3.0))
    assert set(a.grain_class.tolist()) == {0, 1, 2}
    img = _render(tmp_path, network=net, size=6.5, center=(5.0, 3.0), analysis=a,
                  layers=("grains", "forces", "boundary", "classes"))
    for name in ("local", "isostatic", "undetermined", "outside"):
        assert _share(img, FILL[name]) > 0.002, name


def test_grains_and_forces_layers_run_no_analysis(tmp_path, monkeypatch):
    import rigidpts.analysis as analysis

    class Boom:
        def __init__(self, *args, **kwargs):
            raise AssertionError("an analysis was run")

    monkeypatch.setattr(analysis, "RegionAnalysis", Boom)
    net = ContactNetwork.from_packing(dense_random_packing(60, 8.0, 1))
    img = _render(tmp_path, network=net, size=4.0, center=(2.0, 2.0),
                  layers=("grains", "forces", "boundary"), view="box")
    assert img.std() > 0.05 and _share(img, FILL["outside"]) > 0.05
    with pytest.raises(AssertionError, match="an analysis was run"):
        _render(tmp_path, network=net, size=4.0, center=(2.0, 2.0), layers=("classes",))


def test_periodic_images_and_minimum_image_contacts():
    # two disks touching across the x edge of the box
    p = Packing([[0.2, 2.0], [5.8, 2.0], [0.2, 2.9], [5.8, 2.9]], [0.5] * 4, [6.0, 6.0])
    net = ContactNetwork.from_packing(p)
    assert net.n_contacts == 6 and np.all(np.abs(net.vector[:, 0]) < 1)
    idx, pos = _images(p.positions, p.box, (0.0, 6.0, 0.0, 6.0), 1.0)
    # every disk near the x edge appears on both sides of the box
    assert sorted(idx.tolist()) == [0, 0, 1, 1, 2, 2, 3, 3]
    assert np.isclose(pos[:, 0], -0.2).sum() == 2 and np.isclose(pos[:, 0], 6.2).sum() == 2
    fig, ax = plt.subplots()
    draw_packing(net, layers=("forces",), ax=ax, view="box")
    (lines,) = ax.collections
    seg = np.asarray(lines.get_segments())
    lengths = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
    assert lengths.max() < 1.0  # never drawn across the whole box
    plt.close(fig)


def test_unknown_layer_and_missing_size():
    net = ContactNetwork.from_packing(dense_random_packing(40, 6.0, 2))
    with pytest.raises(ValueError, match="unknown layer"):
        draw_packing(net, layers=("grains", "nope"))
    with pytest.raises(ValueError, match="size"):
        draw_packing(net, layers=("boundary",))
    plt.close("all")


def test_the_analysis_gives_size_and_centre(tmp_path):
    """draw_packing(net, analysis=a) draws a's region: the same picture as with a's size and
    centre given explicitly; a size or centre that disagrees with a is an error."""
    from rigidpts.errors import RegionError

    net = ContactNetwork.from_packing(dense_random_packing(60, 8.0, 2))
    a = RegionAnalysis(net, 6.5, (5.0, 3.0))
    layers = ("grains", "forces", "boundary", "classes")
    implicit = _render(tmp_path, "a.png", network=net, analysis=a, layers=layers)
    explicit = _render(tmp_path, "b.png", network=net, size=6.5, center=(5.0, 3.0),
                       analysis=a, layers=layers)
    assert np.array_equal(implicit, explicit)
    # the same centre given through a periodic image is the same region
    _render(tmp_path, "c.png", network=net, center=(5.0 + 8.0, 3.0), analysis=a,
            layers=layers)
    with pytest.raises(RegionError, match="disagrees"):
        draw_packing(net, size=6.0, analysis=a, layers=layers)
    with pytest.raises(RegionError, match="disagrees"):
        draw_packing(net, center=(4.0, 4.0), analysis=a, layers=layers)
    other = ContactNetwork.from_packing(dense_random_packing(60, 8.0, 2))
    with pytest.raises(RegionError, match="another contact network"):
        draw_packing(other, analysis=a, layers=layers)


def test_legend_names_rattlers_and_boundary_grains():
    net = ContactNetwork.from_packing(dense_random_packing(60, 8.0, 2))
    assert net.rattler.any()
    ax = draw_packing(net, analysis=RegionAnalysis(net, 6.5, (5.0, 3.0)))
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "rattler" in labels and "boundary grain" in labels
    plt.close(ax.figure)
