"""Whether the ``lammps`` extra is installed, and the mark that skips a test without it."""

from __future__ import annotations

import pytest

from rigidpts.errors import MissingDependencyError
from rigidpts.generate import lammps as lammps_module

try:
    lammps_module.load_lammps()
    HAVE_LAMMPS = True
except MissingDependencyError:
    HAVE_LAMMPS = False

needs_lammps = pytest.mark.skipif(
    not HAVE_LAMMPS, reason="the lammps extra is not installed: pip install 'rigidpts[lammps]'")
