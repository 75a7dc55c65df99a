"""One vocabulary (issue 25): ``shape``, ``grain_aspect`` (the grains' semi-major over
semi-minor axis) and ``box_aspect`` (the box's ``Lx / Ly``) in Python, on the command line and
in study files; the old names (``aspect`` for the box in the generator and for the grain in
:mod:`rigidpts.data`, ``ellipse_aspect``, ``--aspect``, the TOML key ``aspect``) are aliases
that give the same packings, specs, task ids and JSON, and both names with different values
is an error of the documented type.

An alias is marked one way everywhere (:func:`test_public_signatures_use_the_new_names`): a
keyword-only parameter with default None, beside the new name in the same signature, whose
docstring entry begins ``Alias of ``NEW````.
"""

from __future__ import annotations

import importlib
import inspect
import json
import pkgutil
import re
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import rigidpts
from rigidpts.cli.main import main
from rigidpts.data import ellipse_crystal, overlapping_ellipse_packing
from rigidpts.errors import ParameterError, StudyError, renamed
from rigidpts.generate.jamming import check_grain_count, find_jamming, generate_packing
from rigidpts.generate.starts import min_grains, random_packing
from rigidpts.packing import load_packings
from rigidpts.study.spec import canonical_study, parse_spec
from rigidpts.study.tasks import expand

ROOT = Path(__file__).resolve().parents[1]
REPRODUCTION = ROOT / "docs" / "reproduction"

# old name -> the new names it may be an alias of (``aspect`` was the box in the generator
# and the grain in rigidpts.data)
ALIASES = {"aspect": ("box_aspect", "grain_aspect"), "ellipse_aspect": ("grain_aspect",)}


def same_packing(a, b) -> None:
    """Equal bit for bit: every array, and the metadata."""
    for name in ("positions", "radii", "box", "aspect_ratios", "angles"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), name
    assert a.k == b.k and a.metadata.keys() == b.metadata.keys()
    assert all(a.metadata[k] == b.metadata[k] for k in a.metadata if k != "seconds")


# -- the helper ---------------------------------------------------------------------------
def test_renamed_takes_either_name_and_refuses_two_different_values():
    assert renamed("new", 2.0, "old", None) == 2.0
    assert renamed("new", None, "old", 2) == 2
    assert renamed("new", [1.5, 2], "old", [1.5, 2.0]) == [1.5, 2]  # equal: no conflict
    assert renamed("new", None, "old", None) is None
    with pytest.raises(ParameterError, match=r"new=2 and its alias old=1\.5"):
        renamed("new", 2, "old", 1.5)
    with pytest.raises(StudyError):
        renamed("new", 2, "old", 1.5, error=StudyError)


# -- Python: the same packing bit for bit -------------------------------------------------
@pytest.mark.parametrize(("new", "old"), [
    ({"box_aspect": 1.7}, {"aspect": 1.7}),
    ({"box_aspect": 0.6, "dim": 3}, {"aspect": 0.6, "dim": 3}),
    ({"grain_aspect": 1.5}, {"ellipse_aspect": 1.5}),
    ({"grain_aspect": 2.0, "box_aspect": 1.3, "shape": "ellipse"},
     {"ellipse_aspect": 2.0, "aspect": 1.3}),
    ({"shape": "sphere", "dim": 3}, {"dim": 3}),
    ({"shape": "disk"}, {}),
])
def test_random_starts_are_the_same_under_either_name(new, old):
    a = random_packing(120, 0.9, 3, **new)
    same_packing(a, random_packing(120, 0.9, 3, **old))
    box = new.get("box_aspect", 1.0)
    # the box: Lx / Ly = box_aspect (and Lz = Ly), at the density asked for
    assert a.box[0] / a.box[1] == pytest.approx(box, rel=1e-14)
    assert a.phi == pytest.approx(0.9, rel=1e-12)
    assert a.metadata["aspect"] == box  # the key files hold keeps its name
    if "grain_aspect" in new:
        assert np.all(a.aspect_ratios == new["grain_aspect"])
        assert a.metadata["ellipse_aspect"] == new["grain_aspect"]


def test_box_aspect_keeps_its_positional_place():
    same_packing(random_packing(30, 0.8, 1, None, 1.4, 1.5),
                 random_packing(30, 0.8, 1, aspect=1.5))
    assert min_grains(0.96, None, 1.4, 2.0, grain_aspect=1.5) == \
        min_grains(0.96, aspect=2.0, ellipse_aspect=1.5)


def test_generated_packings_are_the_same_under_either_name():
    """A small N through the whole generator (quench, bisection, FIRE, Newton)."""
    a = generate_packing(16, 0.05, 4, jamming_tol=1e-4, box_aspect=1.4)
    same_packing(a, generate_packing(16, 0.05, 4, jamming_tol=1e-4, aspect=1.4))
    assert a.box[0] / a.box[1] == pytest.approx(1.4, rel=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # hypostatic: maybe "not jammed"
        e = generate_packing(16, 0.1, 2, jamming_tol=1e-3, grain_aspect=1.5, shape="ellipse")
        same_packing(e, generate_packing(16, 0.1, 2, jamming_tol=1e-3, ellipse_aspect=1.5))
    assert e.shape == "ellipse" and np.all(e.aspect_ratios == 1.5)


@pytest.mark.parametrize("call", [
    lambda: random_packing(20, 0.8, 0, box_aspect=1.5, aspect=2.0),
    lambda: random_packing(20, 0.8, 0, 1.4, 1.4, 1.5, aspect=2.0),
    lambda: random_packing(20, 0.9, 0, grain_aspect=1.5, ellipse_aspect=2.0),
    lambda: min_grains(0.9, grain_aspect=1.5, ellipse_aspect=1.2),
    lambda: check_grain_count(40, 0.1, box_aspect=1.0, aspect=2.0),
    lambda: find_jamming(20, 0, grain_aspect=1.5, ellipse_aspect=2.0),
    lambda: generate_packing(20, 0.01, 0, box_aspect=1.2, aspect=1.3),
    lambda: overlapping_ellipse_packing(10, 5.0, 0, grain_aspect=1.5, aspect=2.0),
    lambda: ellipse_crystal(grain_aspect=1.5, aspect=2.0),
])
def test_both_names_with_different_values_is_a_parameter_error(call):
    with pytest.raises(ParameterError, match="alias"):
        call()


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"shape": "sphere"}, "dim=2"),
    ({"shape": "disk", "dim": 3}, "dim=3"),
    ({"shape": "ellipse"}, "grain_aspect"),
    ({"shape": "disk", "grain_aspect": 1.5}, "shape='ellipse'"),
    ({"shape": "cube"}, "'cube'"),
])
def test_a_shape_that_disagrees_with_dim_and_grain_aspect_is_refused(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        random_packing(20, 0.8, 0, **kwargs)


def test_the_data_cases_are_the_same_under_either_name():
    same_packing(overlapping_ellipse_packing(30, 6.0, 4, grain_aspect=1.7),
                 overlapping_ellipse_packing(30, 6.0, 4, aspect=1.7))
    same_packing(overlapping_ellipse_packing(30, 6.0, 4, 1.7),
                 overlapping_ellipse_packing(30, 6.0, 4, aspect=1.7))
    same_packing(overlapping_ellipse_packing(30, 6.0, 4), overlapping_ellipse_packing(
        30, 6.0, 4, grain_aspect=1.5))  # the default is unchanged
    c = ellipse_crystal(3, 5, grain_aspect=1.5)
    same_packing(c, ellipse_crystal(3, 5, aspect=1.5))
    # the lattice: x spacing is 15/16 of the major axis, y of the minor one
    assert c.box[0] / c.box[1] == pytest.approx((3 * 1.5) / 5, rel=1e-14)


# -- study files --------------------------------------------------------------------------
BASE = {"n": [32], "seeds": 2, "dphi": [0.01, 0.1], "jamming_tol": 1e-4}
NULLITY = {"measure": {"nullity": {}}}


def _ids(spec) -> list[str]:
    return [t.id for t in sum(expand(spec), [])]


@pytest.mark.parametrize(("new", "old"), [
    ({"grain_aspect": [1.5, 2]}, {"aspect": [1.5, 2]}),
    ({"grain_aspect": 1.5, "shape": "ellipse"}, {"aspect": 1.5}),
    ({"grain_aspect": 1.5, "aspect": 1.5}, {"aspect": 1.5}),  # both, equal: fine
    ({"shape": "disk", "box_aspect": 1.0}, {}),  # the defaults written out
    ({"shape": "sphere", "dim": 3}, {"dim": 3}),
])
def test_study_keys_parse_to_the_same_spec_and_tasks(new, old):
    a = parse_spec({"packings": {**BASE, **new}, **NULLITY})
    b = parse_spec({"packings": {**BASE, **old}, **NULLITY})
    assert a == b and canonical_study(a) == canonical_study(b) and _ids(a) == _ids(b)
    assert a.shape == new.get("shape", a.shape) and a.ellipse_aspect == a.grain_aspect


def test_a_box_aspect_makes_its_own_tasks_and_reaches_the_generator(monkeypatch):
    square = parse_spec({"packings": BASE, **NULLITY})
    long = parse_spec({"packings": {**BASE, "box_aspect": 1.5}, **NULLITY})
    assert long.box_aspect == 1.5 and canonical_study(long)["packings"]["box_aspect"] == 1.5
    assert "box_aspect" not in canonical_study(square)["packings"]
    assert not set(_ids(square)) & set(_ids(long))
    task = expand(long)[0][0]
    seen = {}

    def fake(*args, **kwargs):
        seen.update(kwargs)
        raise RuntimeError("stop")

    import rigidpts.generate.jamming as jamming
    from rigidpts.study.tasks import execute

    monkeypatch.setattr(jamming, "generate_trajectory", fake)
    with pytest.raises(RuntimeError, match="stop"):
        execute(task)
    assert seen["box_aspect"] == 1.5 and seen["grain_aspect"] is None


@pytest.mark.parametrize(("packings", "key"), [
    ({"grain_aspect": 1.5, "aspect": 2.0}, "packings.grain_aspect"),
    ({"grain_aspect": [1.5, 2.0], "aspect": [1.5]}, "packings.grain_aspect"),
    ({"grain_aspect": 0.5}, "packings.grain_aspect"),
    ({"aspect": 0.5}, "packings.aspect"),  # messages name the key the file uses
    ({"shape": "ellipse"}, "packings.shape"),
    ({"shape": "sphere"}, "packings.shape"),
    ({"shape": "disk", "grain_aspect": 1.5}, "packings.shape"),
    ({"shape": "round"}, "packings.shape"),
    ({"box_aspect": 0.0}, "packings.box_aspect"),
])
def test_bad_or_conflicting_study_keys_are_study_errors(packings, key):
    with pytest.raises(StudyError, match=re.escape(key)):
        parse_spec({"packings": {**BASE, **packings}})


@pytest.mark.parametrize("name", ["ellipses", "ellipses_n1024"])
def test_stored_ellipse_studies_keep_their_packing_ids(name):
    """docs/reproduction/NAME.toml, as written (``aspect``) and with the new key, gives the
    packing ids and aspect ratios of the states it stored (``NAME/states.csv``)."""
    data = tomllib.loads((REPRODUCTION / f"{name}.toml").read_text())
    renamed_data = {**data, "packings": {("grain_aspect" if k == "aspect" else k): v
                                         for k, v in data["packings"].items()}}
    assert "aspect" in data["packings"] and "aspect" not in renamed_data["packings"]
    specs = [parse_spec(d, name) for d in (data, renamed_data)]
    assert specs[0] == specs[1] and canonical_study(specs[0]) == canonical_study(specs[1])
    stored = pd.read_csv(REPRODUCTION / name / "states.csv")
    for spec in specs:
        aspect_of = {t.id: t.inputs["ellipse_aspect"] for t in expand(spec)[0]}
        assert set(stored["packing_id"]) <= set(aspect_of)
        assert (stored["packing_id"].map(aspect_of) == stored["aspect"]).all()


# -- the command line ---------------------------------------------------------------------
def _generate(tmp_path, name: str, *flags: str) -> Path:
    out = tmp_path / f"{name}.npz"
    assert main(["generate", "--n", "16", "--dphi", "0.1", "--seed", "3", *flags,
                 "-o", str(out), "--quiet"]) == 0
    return out


def _info_json(path: Path, capsys) -> dict:
    capsys.readouterr()
    assert main(["info", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    out.pop("file", None)
    return out


def test_cli_flags_and_their_aliases_give_the_same_files_and_json(tmp_path, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        new = _generate(tmp_path, "new", "--shape", "ellipse", "--grain-aspect", "1.5",
                        "--box-aspect", "1.25")
        old = _generate(tmp_path, "old", "--shape", "ellipse", "--aspect", "1.5",
                        "--box-aspect", "1.25")
    a, b = load_packings(new), load_packings(old)
    for p, q in zip(a, b, strict=True):
        same_packing(p, q)
        assert p.box[0] / p.box[1] == pytest.approx(1.25, rel=1e-12)
        assert np.all(p.aspect_ratios == 1.5)
    ja, jb = _info_json(new, capsys), _info_json(old, capsys)
    for r in ja["packings"] + jb["packings"]:
        r.pop("seconds", None)
    assert ja == jb and [r["shape"] for r in ja["packings"]] == ["ellipse"]


@pytest.mark.parametrize(("argv", "words"), [
    ("generate --n 16 --shape ellipse --grain-aspect 1.5 --aspect 2 -o {tmp}/t.npz",
     ["--grain-aspect", "--aspect", "disagree"]),
    ("generate --n 16 --grain-aspect 1.5 -o {tmp}/t.npz", ["--grain-aspect", "--shape"]),
    ("generate --n 16 --shape ellipse --grain-aspect 0.5 -o {tmp}/t.npz",
     ["--grain-aspect", "0.5"]),
    ("generate --n 16 --box-aspect 0 -o {tmp}/t.npz", ["--box-aspect", "0"]),
    ("generate --n 16 --box-aspect nan -o {tmp}/t.npz", ["--box-aspect", "nan"]),
])
def test_cli_conflicts_and_bad_values_are_parameter_errors(tmp_path, capsys, monkeypatch,
                                                           argv, words):
    import rigidpts.generate.jamming as jamming

    def trap(*args, **kwargs):
        raise AssertionError("work started before the arguments were checked")

    monkeypatch.setattr(jamming, "generate_trajectory", trap)
    code = main(argv.format(tmp=tmp_path).split())
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("rigidpts: ParameterError: ") and "Traceback" not in err
    for word in words:
        assert word in err, (word, err)


def test_a_conflicting_study_file_is_refused_like_any_bad_study(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text('[packings]\nn = [16]\nseeds = 1\ndphi = [0.1]\ngrain_aspect = 1.5\n'
                    'aspect = 2.0\n[measure.nullity]\n')
    code = main(["study", "run", str(path), "--out", str(tmp_path / "s"), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("rigidpts: StudyError: "), err
    assert "packings.grain_aspect" in err and "packings.aspect" in err
    assert not (tmp_path / "s").exists()


# -- the public signatures ----------------------------------------------------------------
def _public_callables():
    """Every function and class in the ``__all__`` of a rigidpts module, and the public
    methods of those classes, once each (with where it was found)."""
    seen: dict[int, tuple[str, object]] = {}
    names = [m.name for m in pkgutil.walk_packages(rigidpts.__path__, "rigidpts.")]
    for modname in ["rigidpts", *names]:
        module = importlib.import_module(modname)
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name, None)
            if inspect.isfunction(obj) or inspect.isclass(obj):
                seen.setdefault(id(obj), (f"{modname}.{name}", obj))
            if inspect.isclass(obj) and obj.__module__.startswith("rigidpts"):
                for attr, member in vars(obj).items():
                    func = getattr(member, "__func__", member)
                    if not attr.startswith("_") and inspect.isfunction(func):
                        seen.setdefault(id(func), (f"{modname}.{name}.{attr}", func))
    return list(seen.values())


def _signature(obj):
    try:
        return inspect.signature(obj)
    except (TypeError, ValueError):  # builtins, numba dispatchers
        return None


def test_public_signatures_use_the_new_names():
    """No public callable takes ``aspect`` or ``ellipse_aspect`` except as a marked alias:
    keyword-only, default None, next to the new name it aliases in the same signature, and
    documented by an entry ``NAME : ...`` whose text begins ``Alias of ``NEW````, where NEW
    is one of the new names NAME may stand for and a parameter of the same signature."""
    aliases, bad = [], []
    for where, obj in _public_callables():
        sig = _signature(obj)
        if sig is None:
            continue
        doc = inspect.getdoc(obj) or ""
        for p in sig.parameters.values():
            if p.name not in ALIASES:
                continue
            entry = re.search(rf"^{p.name} : [^\n]*\n\s+Alias of ``(\w+)``", doc, re.MULTILINE)
            ok = (p.kind is p.KEYWORD_ONLY and p.default is None and entry is not None
                  and entry.group(1) in ALIASES[p.name] and entry.group(1) in sig.parameters)
            (aliases if ok else bad).append(f"{where}({p.name})")
    assert not bad, bad
    # not vacuous: the generator's entry points and the data cases carry the aliases
    for name in ("random_packing(aspect)", "random_packing(ellipse_aspect)",
                 "find_jamming(aspect)", "generate_trajectory(ellipse_aspect)",
                 "check_grain_count(aspect)", "min_grains(ellipse_aspect)",
                 "overlapping_ellipse_packing(aspect)", "ellipse_crystal(aspect)"):
        assert any(a.endswith(f".{name}") for a in aliases), name
