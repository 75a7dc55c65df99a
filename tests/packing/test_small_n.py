"""The smallest N the generator supports: the box of the densest state must exceed twice
the largest contact distance. The documented minimum, the refusal before any work and the
generator's own behaviour agree."""

from __future__ import annotations

import pytest

from rigidpts.cli.main import main
from rigidpts.errors import InvalidPackingError, ParameterError
from rigidpts.generate import generate_trajectory, random_packing
from rigidpts.generate.jamming import check_grain_count
from rigidpts.generate.starts import PHI_START, PHI_START_ELLIPSE, min_grains

MIXTURES = [
    {"dim": 2}, {"dim": 3}, {"dim": 2, "ellipse_aspect": 1.5}, {"dim": 2, "ellipse_aspect": 2.0},
    {"dim": 2, "large_fraction": 0.0}, {"dim": 2, "large_fraction": 1.0, "size_ratio": 2.0},
    {"dim": 3, "large_fraction": 0.25, "aspect": 1.5},
]


def fits(n: int, phi: float, kw: dict) -> bool:
    try:
        random_packing(n, phi, 0, **kw)
    except InvalidPackingError:
        return False
    return True


@pytest.mark.parametrize("kw", MIXTURES)
@pytest.mark.parametrize("phi", [0.6, 0.91, 1.2])
def test_min_grains_is_the_first_n_from_which_every_start_fits(kw, phi):
    m = min_grains(phi, **kw)
    assert all(fits(n, phi, kw) for n in range(m, m + 40))
    assert m == 2 or not fits(m - 1, phi, kw)


@pytest.mark.parametrize("kw, dphi, expected", [
    ({}, 0.01, 8), ({}, 0.1, 8), ({}, 0.3, 10),
    ({"dim": 3}, 0.01, 17), ({"dim": 3}, 0.1, 19), ({"dim": 3}, 0.3, 23),
    ({"ellipse_aspect": 1.5}, 0.01, 11), ({"ellipse_aspect": 1.5}, 0.1, 12),
    ({"ellipse_aspect": 2.0}, 0.3, 20),
])
def test_documented_minimum(kw, dphi, expected):
    """The table of docs/generation.md and the --n help: the quench density plus dphi."""
    start = PHI_START_ELLIPSE if "ellipse_aspect" in kw else PHI_START[kw.get("dim", 2)]
    assert min_grains(start + dphi, **kw) == expected
    assert check_grain_count(expected, dphi, **kw) == expected
    with pytest.raises(ParameterError, match=f"use n >= {expected}"):
        check_grain_count(expected - 1, dphi, **kw)


def test_the_minimum_generates_and_one_less_is_refused_up_front():
    t = generate_trajectory(8, [0.01], seed=1, jamming_tol=1e-5)
    assert t.packings[0].n == 8 and t.packings[0].metadata["jammed"]
    with pytest.raises(ParameterError, match="n=7 grains is too few.*use n >= 8"):
        generate_trajectory(7, [0.01], seed=1, jamming_tol=1e-5)


@pytest.mark.parametrize("argv, need", [
    ("--n 2", 8), ("--n 7", 8), ("--n 0", 8), ("--n 9 --dphi 0.3", 10), ("--dim 3 --n 16", 17),
    ("--shape ellipse --aspect 1.5 --n 10", 11),
])
def test_cli_refuses_too_few_grains_before_any_work(tmp_path, capsys, monkeypatch, argv, need):
    import rigidpts.generate.jamming as jamming

    def trap(*args, **kwargs):
        raise AssertionError("generation started")

    monkeypatch.setattr(jamming, "generate_trajectory", trap)
    code = main(["generate", *argv.split(), "-o", str(tmp_path / "p.npz"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("rigidpts: ParameterError: --n ")
    assert f"use n >= {need}" in err


def test_cli_help_states_the_minimum_and_the_centre_rule(capsys):
    with pytest.raises(SystemExit):
        main(["generate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "8 disks, 19 spheres, 12 ellipses of aspect 1.5" in text
    for command in ("nullity", "sample", "clusters", "draw", "correlate"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "any finite numbers, wrapped into the periodic box" in text, command
