"""The Sphinx API reference (docs/reference) covers every public module of docs/api.md.

The build itself (``sphinx-build -W``, warnings as errors) runs in ``.ci/run``; these tests
check, without Sphinx, that its page list does not drift from the module table of
``docs/api.md`` and from the flat API of ``import rigidpts``.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
API_MD = ROOT / "docs" / "api.md"
REFERENCE = ROOT / "docs" / "reference"

# the command line is documented by ``rigidpts --help`` and the README, not by docstrings
NOT_IN_REFERENCE = {"rigidpts.cli"}


def _module_table() -> list[str]:
    """The modules named in the first column of api.md's ``| module | concept |`` table."""
    lines = API_MD.read_text().splitlines()
    start = lines.index("| module | concept |")
    modules = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        modules.append(re.match(r"\| `([\w.]+)` \|", line).group(1))
    return modules


def _toctree(page: Path) -> list[str]:
    """The entries of the (only) toctree of a page."""
    text = page.read_text()
    body = text.split(".. toctree::", 1)[1]
    return [ln.strip() for ln in body.splitlines()[1:]
            if ln.startswith("   ") and not ln.strip().startswith(":")]


def _autosummary(page: Path) -> list[str]:
    """The entries of the first autosummary table of a page."""
    body = page.read_text().split(".. autosummary::", 1)[1]
    entries = []
    for ln in body.splitlines()[1:]:
        if ln.strip() and not ln.startswith("   "):
            break
        if ln.strip() and not ln.strip().startswith(":"):
            entries.append(ln.strip())
    return entries


def test_module_table_is_read():
    modules = _module_table()
    assert modules[0] == "rigidpts.errors" and "rigidpts.sampling" in modules
    assert len(modules) == len(set(modules)) >= 17


def test_every_public_module_has_an_automodule_page_in_the_toctree():
    modules = ["rigidpts"] + [m for m in _module_table() if m not in NOT_IN_REFERENCE]
    toctree = _toctree(REFERENCE / "index.rst")
    assert toctree == modules  # the table's order: the order of the pipeline
    for module in modules:
        page = REFERENCE / f"{module}.rst"
        assert page.is_file(), module
        assert re.search(rf"^\.\. automodule:: {re.escape(module)}$", page.read_text(), re.M)
        importlib.import_module(module)  # autodoc must be able to import it


def test_index_summarises_the_same_modules_as_its_toctree():
    index = REFERENCE / "index.rst"
    assert _autosummary(index) == _toctree(index)


def test_flat_api_page_lists_each_name_at_its_home():
    import rigidpts

    listed = {f"rigidpts.{entry}" for entry in _autosummary(REFERENCE / "rigidpts.rst")}
    homes = {f"{home}.{name}" for name, home in rigidpts._HOMES.items()}
    assert listed == homes
    for qualified in listed:
        module, name = qualified.rsplit(".", 1)
        assert getattr(importlib.import_module(module), name) is getattr(rigidpts, name)
