"""CLI contracts: commands, flags, JSON keys, exit codes."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from rigidpts.cli.main import main
from rigidpts.packing import load_packings, save_packing

from .conftest import dense_random_packing

NULLITY_KEYS = ["file", "method", "center", "R0", "R0_nominal", "saturated", "seconds",
                "records"]
RECORD_KEYS = ["size", "n_contacts", "n_grains", "n_interior", "nominal_nullity", "nullity",
               "gap", "ambiguous", "wraps", "seconds"]


@pytest.fixture(scope="module")
def traj_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "traj.npz"
    assert main(["generate", "--n", "24", "--dphi", "0.05", "0.01", "--seed", "3",
                 "--large-fraction", "1/2", "-o", str(path), "--quiet"]) == 0
    return path


def _json(capsys) -> dict:
    return json.loads(capsys.readouterr().out)


def test_generate_writes_every_state(traj_file, capsys):
    packings = load_packings(traj_file)
    assert [p.metadata["dphi"] for p in packings] == [0.05, 0.01]
    assert all(p.metadata["residual"] <= 1e-12 for p in packings)
    assert np.count_nonzero(packings[0].radii > 0.6) == 12
    assert main(["info", str(traj_file), "--json"]) == 0
    rows = _json(capsys)["packings"]
    assert [r["dphi"] for r in rows] == [0.05, 0.01]
    assert rows[0]["pressure"] > rows[1]["pressure"] > 0


def test_nullity_json_contract(traj_file, capsys):
    for method in ("auto", "numeric", "exact", "generic"):
        assert main(["nullity", str(traj_file), "--frame", "0", "--center", "2", "2",
                     "--sizes", "1", "2", "3", "4", "--method", method, "--json"]) == 0
        out = _json(capsys)
        assert list(out)[: len(NULLITY_KEYS)] == NULLITY_KEYS  # contract first, extras after
        assert out["method"] == method and out["center"] == [2.0, 2.0]
        assert [list(r) for r in out["records"]] == [RECORD_KEYS] * 4
        assert [r["size"] for r in out["records"]] == [1.0, 2.0, 3.0, 4.0]
        if method == "auto":
            auto = [r["nullity"] for r in out["records"]]
        assert [r["nullity"] for r in out["records"]] == auto
        hits = [r["size"] for r in out["records"] if r["nullity"] > 0]
        if hits:
            assert out["R0"] == min(hits) and out["saturated"] is False
        else:
            L = load_packings(traj_file)[0].box.max()
            assert out["R0"] == L and out["saturated"] is True
        assert all(isinstance(r["gap"], float | type(None)) for r in out["records"])
        assert isinstance(out["seconds"], float) and 0 < out["seconds"] < 60


def test_nullity_events_gives_the_exact_threshold(traj_file, capsys):
    from rigidpts.network import ContactNetwork
    from rigidpts.nullity import sweep_nullity
    from rigidpts.system import build_system

    packing = load_packings(traj_file)[1]
    center = [1.3, 2.7]
    assert main(["nullity", str(traj_file), "--frame", "1", "--center", *map(str, center),
                 "--sizes", "events", "--json"]) == 0
    out = _json(capsys)
    assert list(out)[: len(NULLITY_KEYS)] == NULLITY_KEYS
    assert all(list(r) == RECORD_KEYS for r in out["records"])
    sizes = [r["size"] for r in out["records"]]
    assert sizes == sorted(sizes) and sizes[-1] == packing.box.max()
    dn = [r["nullity"] for r in out["records"][:-1]]
    assert dn == sorted(dn)  # below the whole system dn never decreases
    net = ContactNetwork(packing)
    assert out["R0"] == sweep_nullity(net, "events", center).R0
    if not out["saturated"]:
        # the threshold is exact: dn = 0 just below R0, dn > 0 just above (fresh ranks)
        from rigidpts.nullity import nullity

        below = build_system(net, float(np.nextafter(out["R0"], 0)), center)
        above = build_system(net, float(np.nextafter(out["R0"], np.inf)), center)
        assert nullity(below, "exact").nullity == 0 < nullity(above, "exact").nullity


def test_nullity_numeric_tolerance(traj_file, capsys):
    base = ["nullity", str(traj_file), "--frame", "0", "--method", "numeric", "--json"]
    assert main(base) == 0
    default = _json(capsys)
    assert main([*base, "--tol", "0.05"]) == 0
    loose = _json(capsys)
    assert loose["tol"] == 0.05 and "tol" not in default
    assert [list(r) for r in loose["records"]] == [RECORD_KEYS] * len(default["records"])
    assert all(a["nullity"] >= b["nullity"]
               for a, b in zip(loose["records"], default["records"], strict=True))
    assert loose["R0"] <= default["R0"]


def test_nullity_default_sizes_end_with_whole_system(traj_file, capsys):
    assert main(["nullity", str(traj_file), "--frame", "-1", "--json"]) == 0
    out = _json(capsys)
    L = load_packings(traj_file)[-1].box.max()
    assert out["records"][-1]["size"] == L
    assert out["records"][-1]["n_interior"] == max(r["n_interior"] for r in out["records"])


def test_centers_random_needs_a_positive_count(traj_file, capsys):
    assert main(["nullity", str(traj_file), "--frame", "0", "--centers-random", "0"]) == 2
    assert "K >= 1" in capsys.readouterr().err


def test_nullity_random_centers(traj_file, capsys):
    assert main(["nullity", str(traj_file), "--frame", "0", "--centers-random", "3", "--seed",
                 "5", "--sizes", "2", "3", "--json"]) == 0
    out = _json(capsys)
    assert len(out["center"]) == 3 and len(out["per_center"]) == 3
    assert out["R0"] == pytest.approx(np.mean([s["R0"] for s in out["per_center"]]))
    assert out["n_saturated"] == sum(s["saturated"] for s in out["per_center"])


def test_nullity_table_output(traj_file, capsys):
    assert main(["nullity", str(traj_file), "--frame", "0", "--sizes", "2", "3"]) == 0
    text = capsys.readouterr().out
    assert "R0 =" in text and "nominal_nullity" in text


@pytest.mark.parametrize("args, needle", [
    (["--sizes", "0"], "positive"),
    (["--sizes", "-2"], "positive"),
    (["--center", "nan", "1", "--sizes", "2"], "finite"),
    (["--sizes", "0.001", "--center", "0.123", "0.456"], "no size"),
    (["--sizes", "events", "3"], "stands alone"),
    (["--sizes", "events", "--centers-random", "2"], "own sizes"),
    (["--tol", "1e-3"], "numeric"),
    (["--method", "numeric", "--tol", "3"], "(0, 1)"),
])
def test_nullity_errors_exit_2(traj_file, capsys, args, needle):
    assert main(["nullity", str(traj_file), "--frame", "0", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_bad_files_exit_2(tmp_path, traj_file, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip file")
    assert main(["nullity", str(bad)]) == 2
    assert main(["info", str(tmp_path / "missing.npz")]) == 2
    assert main(["nullity", str(traj_file)]) == 2  # two frames, no --frame
    capsys.readouterr()
    nan_file = tmp_path / "nan.npz"
    p = dense_random_packing(20, 6.0, seed=0)
    save_packing(nan_file, p)
    data = dict(np.load(nan_file))
    data["positions"][0, 0] = np.nan
    np.savez(nan_file, **data)
    assert main(["info", str(nan_file)]) == 2
    assert "NaN" in capsys.readouterr().err


# ------------------------------------------------------------ issue 9: shared arguments

REGION_COMMANDS = {"nullity": "sizes", "clusters": "size", "draw": "size", "sample": "size",
                   "correlate": "sizes"}


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_region_arguments_are_one_helper():
    from rigidpts.cli.common import CENTER_HELP, add_region_args  # noqa: F401
    from rigidpts.cli.main import build_parser

    subs = _subparsers(build_parser())
    for name, size in REGION_COMMANDS.items():
        acts = {a.dest: a for a in subs[name]._actions}
        assert acts["file"].help and acts["frame"].type is int, name
        assert acts["center"].nargs == "+" and "X Y Z" in acts["center"].help, name
        assert acts[size].metavar == "R" and acts[size].help, name
        assert (acts[size].nargs == "+") == (size == "sizes"), name
    assert {a.dest: a for a in subs["clusters"]._actions}["size"].required
    assert {a.dest: a for a in subs["sample"]._actions}["size"].required
    assert not {a.dest: a for a in subs["draw"]._actions}["size"].required


def test_every_option_has_help_text():
    from rigidpts.cli.main import build_parser

    missing = []

    def walk(parser: argparse.ArgumentParser, where: str) -> None:
        for action in parser._actions:
            if isinstance(action, argparse._HelpAction | argparse._VersionAction):
                continue
            if isinstance(action, argparse._SubParsersAction):
                if not action.help:
                    missing.append(f"{where} (sub-commands)")
                for choice in action._choices_actions:
                    if not choice.help:
                        missing.append(f"{where} {choice.dest}")
                for name, sub in action.choices.items():
                    walk(sub, f"{where} {name}")
                continue
            if not action.help:
                missing.append(f"{where} {'/'.join(action.option_strings) or action.dest}")

    walk(build_parser(), "rigidpts")
    assert not missing, missing


# ------------------------------------------------------------ issue 10: honest output

def test_nullity_marks_sizes_past_the_box_as_the_whole_system(traj_file, capsys):
    L = load_packings(traj_file)[0].box.max()
    assert main(["nullity", str(traj_file), "--frame", "0", "--sizes", "2", "100"]) == 0
    text = capsys.readouterr().out
    assert "whole periodic system" in text
    header, *rows = [line.split() for line in text.splitlines() if not line.startswith("#")]
    assert header[-1] == "whole" and [r[-1] for r in rows] == ["no", "yes"]
    assert main(["nullity", str(traj_file), "--frame", "0", "--sizes", "2", "100",
                 "--json"]) == 0
    out = _json(capsys)
    assert [list(r) for r in out["records"]] == [RECORD_KEYS] * 2  # the contract stays
    assert out["whole"] == [False, True] and out["system_size"] == pytest.approx(L)


def test_nullity_text_marks_a_saturated_R0(traj_file, capsys):
    L = load_packings(traj_file)[0].box.max()
    assert main(["nullity", str(traj_file), "--frame", "0", "--sizes", "1"]) == 0
    text = capsys.readouterr().out
    assert f"R0 = {L:.4g} (saturated: no size has dn > 0; the box side)" in text
    assert f"R0_nominal = {L:.4g} (saturated: no size has n - 2m > 0; the box side)" in text


def test_generic_method_says_it_is_a_lower_bound(traj_file, capsys):
    with pytest.raises(SystemExit):
        main(["nullity", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "generic positions" in help_text and "lower bound" in help_text
    assert main(["nullity", str(traj_file), "--frame", "0", "--sizes", "2", "3", "--method",
                 "generic"]) == 0
    text = capsys.readouterr().out
    assert "generic positions" in text and "lower bound" in text
    assert main(["nullity", str(traj_file), "--frame", "0", "--sizes", "2", "3"]) == 0
    assert "lower bound" not in capsys.readouterr().out


def test_info_shows_box_and_convergence(traj_file, capsys):
    packings = load_packings(traj_file)
    assert main(["info", str(traj_file)]) == 0
    header = capsys.readouterr().out.splitlines()[1].split()
    assert "box" in header and "converged" in header
    assert main(["info", str(traj_file), "--json"]) == 0
    rows = _json(capsys)["packings"]
    assert [r["box"] for r in rows] == [p.box.tolist() for p in packings]
    assert [r["converged"] for r in rows] == [p.metadata["converged"] for p in packings]


@pytest.mark.parametrize("ext", ["npz", "gsd"])
def test_info_json_gives_the_dimension_of_every_frame(tmp_path, traj_file, capsys, ext):
    from rigidpts.packing import Packing, save_packings

    assert main(["info", str(traj_file), "--json"]) == 0
    assert [r["dim"] for r in _json(capsys)["packings"]] == [2, 2]
    rng = np.random.default_rng(0)
    spheres = Packing(rng.uniform(0, 4.5, (40, 3)), np.full(40, 0.6), [4.5, 4.0, 5.0])
    disks = dense_random_packing(20, 6.0, seed=0)
    path = tmp_path / f"mixed.{ext}"
    save_packings(path, [spheres, disks])
    assert main(["info", str(path), "--json"]) == 0
    rows = _json(capsys)["packings"]
    assert [r["dim"] for r in rows] == [3, 2]
    assert [list(r)[:2] for r in rows] == [["n", "dim"]] * 2
    assert rows[0]["n"] == 40 and rows[0]["box"] == [4.5, 4.0, 5.0]
    assert main(["info", str(path)]) == 0  # the table of a 3D frame prints too
    assert "4.5 x 4 x 5" in capsys.readouterr().out


def test_generate_warns_about_a_state_that_did_not_converge(tmp_path, monkeypatch, capsys):
    import dataclasses

    import rigidpts.generate.jamming as jamming

    real = jamming.generate_trajectory

    def unconverged(*args, **kwargs):
        traj = real(*args, **kwargs)
        bad = dataclasses.replace(traj.results[0], converged=False, status="stagnated",
                                  residual=7.7e-9)
        return dataclasses.replace(traj, results=[bad, *traj.results[1:]])

    monkeypatch.setattr(jamming, "generate_trajectory", unconverged)
    assert main(["generate", "--n", "16", "--dphi", "0.05", "0.02", "--seed", "2", "-o",
                 str(tmp_path / "t.npz"), "--quiet"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rigidpts: warning: ")
    assert "dphi=0.05" in err[0] and "7.7e-09 > tol 1e-12" in err[0]


def test_gsd_precision_warning_is_one_line(tmp_path, capsys):
    import gsd.hoomd

    p = dense_random_packing(20, 6.0, seed=0)
    frame = gsd.hoomd.Frame()
    frame.configuration.dimensions = 2
    frame.configuration.box = [6.0, 6.0, 0, 0, 0, 0]
    frame.particles.N = p.n
    pos = np.zeros((p.n, 3), np.float32)
    pos[:, :2] = p.positions - p.box / 2
    frame.particles.position = pos
    frame.particles.diameter = (2 * p.radii).astype(np.float32)
    with gsd.hoomd.open(tmp_path / "h.gsd", mode="w") as traj:
        traj.append(frame)
    assert main(["info", str(tmp_path / "h.gsd")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    # one line per warning: the random packing is also out of force balance
    assert len(err) == 2 and err[0].startswith("rigidpts: warning: PrecisionWarning: "), err
    assert err[1].startswith("rigidpts: warning: ForceBalanceWarning: ")
    assert "rigidpts minimize FILE -o OUT" in err[1]


def test_run_prints_q0_and_an_unreliable_q0_makes_connected_unreliable(tmp_path, monkeypatch,
                                                                       capsys):
    import rigidpts.plotting
    import rigidpts.sampling

    real_correlate, real_draw = rigidpts.sampling.correlate, rigidpts.plotting.draw_packing
    titles = []

    def unreliable_q0(*args, **kwargs):
        import warnings

        res = real_correlate(*args, **kwargs)
        warnings.warn("q0 of packing 0 is not reliable: give a larger seconds",
                      rigidpts.sampling.ReliabilityWarning, stacklevel=2)
        for q in res.q0:
            q["reliable"] = False  # as when the set-up eats the budget of the q0 run
        for row in res.summary:
            if "connected_reliable" in row:
                row["connected_reliable"] = False
        return res

    def draw(*args, **kwargs):
        titles.append(kwargs.get("title"))
        return real_draw(*args, **kwargs)

    monkeypatch.setattr(rigidpts.sampling, "correlate", unreliable_q0)
    monkeypatch.setattr(rigidpts.plotting, "draw_packing", draw)
    figure = tmp_path / "c.png"
    assert main(["run", "--n", "40", "--dphi", "0.05", "--sampler-seconds", "0.05",
                 "--figure", str(figure)]) == 0
    captured = capsys.readouterr()
    text = captured.out
    # the warning is one line in the command's own flag names
    assert captured.err.strip().splitlines() == [
        "rigidpts run: warning: q0 of packing 0 is not reliable: give a larger"
        " --sampler-seconds"], captured.err
    stage4 = text.split("== 4.")[1].splitlines()
    q0 = next(line for line in stage4 if line.startswith("q0 ="))
    assert "+-" in q0 and "NOT reliable" in q0
    at = next(k for k, line in enumerate(stage4) if line.split()[:1] == ["size"])
    col = stage4[at].split().index("connected_reliable")
    rows = [line.split() for line in stage4[at + 1:] if line.split()
            and line.split()[0][0].isdigit()]
    assert rows and all(r[col] == "no" for r in rows)
    assert figure.stat().st_size > 0 and "R0 + 2" in text
    # the picture's path is said in full, wherever the command was run from
    written = next(line for line in text.splitlines() if "cluster picture" in line)
    assert written.endswith(f"written to {figure.resolve()}"), written
    assert titles and "{" not in titles[0] and "R0 + 2" in titles[0]


@pytest.mark.parametrize("command", [["nullity", "--sizes", "3"], ["correlate", "--sizes", "3",
                                                                  "--steps", "10"],
                                     ["sample", "--size", "3", "--steps", "10"],
                                     ["clusters", "--size", "3"]])
def test_center_must_match_the_packing_dimension(tmp_path, capsys, command):
    from rigidpts.cli.main import main
    from rigidpts.generate import generate_packing
    from rigidpts.packing.io import save_packing

    path = tmp_path / "spheres.npz"
    save_packing(path, generate_packing(64, 0.05, seed=1, dim=3))
    # a 2-number centre on a 3D file: one clear line, exit code 2
    assert main([command[0], str(path), "--center", "2", "2", *command[1:]]) == 2
    assert "--center needs 3 numbers for this 3D packing" in capsys.readouterr().err
    assert main([command[0], str(path), "--center", "2", "2", "2", "2", *command[1:]]) == 2
    assert "two (2D) or three (3D)" in capsys.readouterr().err
    assert main([command[0], str(path), "--center", "2.5", "2.5", "2.5", *command[1:]]) == 0


@pytest.fixture(scope="module")
def sphere_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("spheres") / "s.npz"
    assert main(["generate", "--dim", "3", "--n", "64", "--dphi", "0.1", "--seed", "2",
                 "-o", str(path)]) == 0
    return path


@pytest.mark.parametrize("command", [
    ["nullity", "--sizes", "2", "3"],
    ["nullity", "--sizes", "2", "3", "--centers-random", "2"],
    ["sample", "--size", "3", "--steps", "20"],
    ["correlate", "--sizes", "3", "--steps", "20", "--no-q0"],
    ["clusters", "--size", "3"],
])
def test_every_region_json_says_its_dimension(command, traj_file, sphere_file, capsys):
    for path, dim in ((sphere_file, 3), (traj_file, 2)):
        frame = [] if dim == 3 else ["--frame", "0"]
        assert main([command[0], str(path), *frame, *command[1:], "--json"]) == 0
        assert _json(capsys)["dim"] == dim, (command, dim)
