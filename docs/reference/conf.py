"""Sphinx configuration of the rigidpts API reference (built from the numpydoc docstrings).

Build from the repository root, warnings as errors::

    sphinx-build -W --keep-going -b html docs/reference docs/reference/_build

No network access: no intersphinx, and the builtin ``alabaster`` theme.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))  # the checkout's rigidpts, installed or not

import rigidpts  # noqa: E402

project = "rigidpts"
author = "rigidpts developers"
copyright = "rigidpts developers"
release = version = rigidpts.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
]

exclude_patterns = ["_build"]
html_theme = "alabaster"
html_static_path: list[str] = []

autosummary_generate = False  # the module pages are written by hand, one per module
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections already give the types

numpydoc_show_class_members = False  # autodoc's :members: documents them once
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
