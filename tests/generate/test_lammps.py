"""Frictional packings from LAMMPS (the ``lammps`` extra): the protocol's promises, the
contact-point convention against LAMMPS's own torques, the polish, and the error naming the
extra when it is absent. Tests that run LAMMPS skip, with the reason, where the extra is not
installed."""

from __future__ import annotations

import importlib.metadata

import numpy as np
import pytest

from rigidpts.cli.main import main
from rigidpts.errors import MissingDependencyError, ParameterError
from rigidpts.generate import lammps as lammps_module
from rigidpts.network import ContactNetwork
from rigidpts.packing import ContactForces, Packing, load_packings

try:
    lammps_module.load_lammps()
    HAVE_LAMMPS = True
except MissingDependencyError:
    HAVE_LAMMPS = False
needs_lammps = pytest.mark.skipif(
    not HAVE_LAMMPS, reason="the lammps extra is not installed: pip install 'rigidpts[lammps]'")


@pytest.fixture(scope="module")
def packing() -> Packing:
    return lammps_module.generate_frictional(64, 0.5, 1e-3, seed=2)


@needs_lammps
def test_pressure_rest_and_balance(packing):
    """At the target pressure, at rest, force and torque balanced to round-off after a
    polish that is as small as LAMMPS's own residuals."""
    m = packing.metadata
    net = ContactNetwork(packing)
    assert abs(net.pressure / 1e-3 - 1) < lammps_module.LammpsSettings().pressure_tol
    assert m["pressure"] == pytest.approx(net.pressure, rel=1e-12)
    assert m["ke_per_grain"] < 1e-20
    assert net.residual < 1e-13
    assert m["lammps_force_residual"] < 1e-6 and m["lammps_torque_residual"] < 1e-6
    assert m["polish"] < 1e-6
    t = packing.contact_forces
    assert np.all(t.fn > 0) and np.all(np.abs(t.ft) <= t.mu * t.fn * (1 + t.slide_tol))
    assert 3.0 <= net.z < 4.5  # mu = 0.5: between the frictional and frictionless limits


@needs_lammps
def test_lammps_acts_at_the_middle_of_the_overlap(packing):
    """The stored contact point reproduces LAMMPS's torques; the ratio R_i : R_j would
    leave torques of the order of the overlap times ft on unequal pairs."""
    t = packing.contact_forces
    assert t.arm is not None
    net = ContactNetwork(packing)
    ratio = ContactForces(t.i, t.j, t.fn, t.ft, t.mu, sliding=t.sliding)  # default point
    moved = Packing(packing.positions, packing.radii, packing.box, packing.k,
                    grain_model=packing.grains, contact_forces=ratio)
    assert ContactNetwork(moved).residual > 1e3 * max(net.residual, 1e-15)


@needs_lammps
def test_without_friction_every_contact_slides():
    p = lammps_module.generate_frictional(32, 0.0, 1e-2, seed=1)
    t = p.contact_forces
    assert t.n_sliding == t.n and np.all(t.ft == 0)
    net = ContactNetwork(p)
    assert net.n_unknowns == net.n_contacts and net.residual < 1e-13


@needs_lammps
def test_cli_generates_one_packing_per_pressure(tmp_path, capsys):
    out = tmp_path / "f.npz"
    assert main(["generate", "--friction", "1", "--pressure", "1e-2", "1e-3", "--n", "32",
                 "--seed", "4", "-o", str(out)]) == 0
    packings = load_packings(out)
    assert [p.metadata["pressure_target"] for p in packings] == [1e-2, 1e-3]
    assert all(p.shape == "frictional-disk" and p.contact_forces.arm is not None
               for p in packings)
    assert "n_sliding" in capsys.readouterr().out


def test_missing_extra_is_a_clear_error(monkeypatch):
    def absent(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "distribution", absent)
    with pytest.raises(MissingDependencyError, match=r"rigidpts\[lammps\]"):
        lammps_module.generate_frictional(32, 0.5, 1e-3)


@pytest.mark.parametrize(("argv", "match"), [
    (["--friction", "0.5"], "needs --pressure"),
    (["--pressure", "1e-3"], "needs --friction"),
    (["--friction", "0.5", "--pressure", "1e-3", "--dphi", "0.01"], "does not go with"),
    (["--friction", "-1", "--pressure", "1e-3"], ">= 0"),
    (["--friction", "0.5", "--pressure", "0"], "--pressure"),
    (["--friction", "0.5", "--pressure", "1e-3", "--dim", "3"], "2D disks"),
])
def test_cli_refuses_bad_friction_flags(argv, match, tmp_path, capsys):
    assert main(["generate", *argv, "--n", "32", "-o", str(tmp_path / "f.npz")]) != 0
    assert match in capsys.readouterr().err


def test_bad_parameters_are_refused_before_lammps():
    for kwargs in ({"n": 1, "mu": 0.5, "pressure": 1e-3}, {"n": 32, "mu": -1, "pressure": 1e-3},
                   {"n": 32, "mu": 0.5, "pressure": 0.0}):
        with pytest.raises(ParameterError):
            lammps_module.generate_frictional(**kwargs)
