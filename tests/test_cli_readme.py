"""Every command of README.md: the fast checks parse them; the slow test runs them all, in
order, as a newcomer would (``.ci/run`` runs it: ``pytest -m slow tests/test_cli_readme.py``).
"""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import pytest

from rigidpts.cli.main import build_parser, main

ROOT = Path(__file__).parents[1]
README = ROOT / "README.md"
CI = ROOT / ".ci" / "run"
RIGIDPTS = ("rigidpts", ".venv/bin/rigidpts")


def blocks(language: str) -> list[str]:
    """The README's fenced code blocks in ``language``."""
    return re.findall(rf"```{language}\n(.*?)```", README.read_text(), flags=re.S)


def commands() -> tuple[list[list[str]], list[str]]:
    """``rigidpts`` commands (argv without the program) and the other shell commands."""
    ours, other = [], []
    for block in blocks("sh"):
        for line in block.splitlines():
            line = line.split(" #")[0].strip()
            if not line or line.startswith("#"):
                continue
            for part in line.split("&&"):
                argv = shlex.split(part)
                if argv[0] in RIGIDPTS:
                    ours.append(argv[1:])
                else:
                    other.append(" ".join(argv))
    return ours, other


def test_readme_shell_commands_are_run_by_ci():
    _, other = commands()
    ci = {" ".join(shlex.split(line.replace(" --quiet", "")))
          for line in CI.read_text().splitlines() if line and not line.startswith("#")}
    assert other and set(other) <= ci, set(other) - ci
    assert "tests/test_cli_readme.py" in CI.read_text()


def test_readme_commands_parse_and_centres_are_box_centres():
    """Every command parses; every --center of the tour is L/2 of the frame it uses, as
    the README says (``info`` prints L)."""
    ours, _ = commands()
    assert ["run"] in ours and len(ours) >= 10
    parser = build_parser()
    for argv in ours:
        parser.parse_args(argv)  # exits (fails the test) on an unknown command or flag
    text = README.read_text()
    L = float(re.search(r"L = ([\d.]+) for frame 0", text).group(1))
    for argv in ours:
        if "--center" in argv:
            k = argv.index("--center")
            assert argv[argv.index("--frame") + 1] == "0"
            assert [float(x) for x in argv[k + 1:k + 3]] == pytest.approx([L / 2] * 2, abs=0.05)


@pytest.mark.slow
def test_every_readme_command_runs(tmp_path, monkeypatch, capsys):
    """The whole README, in order, in a fresh directory (about 1.5 minutes on 2 cores)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    ours, _ = commands()
    outputs = {}
    for argv in ours:
        code = main(argv)
        out = capsys.readouterr()
        assert code == 0, (argv, out.err[-2000:])
        outputs[argv[0]] = out.out
        if argv[0] == "info":
            assert main(["info", argv[1], "--json"]) == 0
            rows = json.loads(capsys.readouterr().out)["packings"]
            L = rows[0]["box"][0]
            assert f"L = {L:.4g} for frame 0" in README.read_text()
        if argv[0] == "sample":
            dn = int(re.search(r"dn = (\d+)", out.out).group(1))
            assert dn > 0 and "reliable = True" in out.out, out.out
        if argv[0] == "nullity" and "--json" in argv:
            record = json.loads(out.out)
            R0 = record["R0"]
            assert f"positive at R = {R0:g}" in README.read_text()
    assert (tmp_path / "rigidpts_run_clusters.png").stat().st_size > 0
    assert (tmp_path / "fig.png").stat().st_size > 0
    assert (tmp_path / "out" / "quick" / "figures" / "correlation.png").exists()
    for code in blocks("python"):
        exec(compile(code, "README.md", "exec"), {})
