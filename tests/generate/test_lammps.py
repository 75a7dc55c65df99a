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
from tests._lammps import needs_lammps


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
def test_a_polish_that_would_make_fn_negative_is_not_used(monkeypatch):
    # the path of a contact LAMMPS barely loads: the correction would give fn < 0, so the
    # table must be LAMMPS's own, its residual the stated error, with the reason recorded
    def negative(p, rounds=5):
        t = p.contact_forces
        return ContactForces(t.i, t.j, t.fn - 2 * t.fn.max(), t.ft, t.mu), 0.0, 0

    monkeypatch.setattr(lammps_module, "_polish", negative)
    p = lammps_module.generate_frictional(32, 0.5, 1e-2, seed=1)
    m = p.metadata
    assert m["polished"] is False and "tensile" in m["polish_rejected"]
    monkeypatch.undo()
    raw = lammps_module.generate_frictional(32, 0.5, 1e-2, seed=1, polish=False)
    assert np.array_equal(p.contact_forces.fn, raw.contact_forces.fn)
    assert raw.metadata["polish_rejected"] == ""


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


@needs_lammps
def test_the_dump_reader_reads_what_lammps_wrote(tmp_path):
    """A LAMMPS run's own text dumps (write_dump, full precision) read back as the packing
    the Python interface gives: the same contacts, forces to 1e-12, force balance as LAMMPS
    left it."""
    from rigidpts.generate.starts import random_packing
    from rigidpts.packing.io_lammps import load_lammps_packing

    module = lammps_module.load_lammps()
    s = lammps_module.LammpsSettings()
    start = random_packing(48, s.phi_start, 7, None, 1.4)
    lmp = module.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        lmp.commands_string(lammps_module.lammps_input(start, 0.8, 1e-2, s))
        lammps_module._relax_to_pressure(lmp, 48, 1e-2, s)
        lmp.command("unfix visc")
        lmp.command("run 0")
        state = lammps_module._read_state(lmp, module, 48)
        atoms, pairs = tmp_path / "atoms.dump", tmp_path / "pairs.dump"
        lmp.command(f"write_dump all custom {atoms} id type x y z radius"
                    " modify format float %.17g")
        lmp.command(f"write_dump all local {pairs} c_ends[1] c_ends[2] c_contacts[1]"
                    " c_contacts[2] c_contacts[3] c_contacts[4] modify format float %.17g")
    finally:
        lmp.close()
    read = load_lammps_packing(atoms, pairs, mu=0.8)
    direct = lammps_module._packing_from_state(state, 0.8, 1e-2, s, False, {})
    a, b = read.contact_forces, direct.contact_forces
    assert np.array_equal(a.i, b.i) and np.array_equal(a.j, b.j)
    assert np.allclose(a.fn, b.fn, rtol=1e-12, atol=0)
    assert np.allclose(a.ft, b.ft, rtol=0, atol=1e-12 * np.abs(b.fn).max())
    assert np.array_equal(a.sliding, b.sliding)
    assert ContactNetwork(read).residual < 1e-6


def test_dump_errors_name_the_file(tmp_path):
    from rigidpts.errors import PackingFormatError
    from rigidpts.packing.io_lammps import load_lammps_packing

    head = "ITEM: TIMESTEP\n5\nITEM: NUMBER OF {what}\n{n}\nITEM: BOX BOUNDS pp pp pp\n" \
           "0 8\n0 8\n-0.5 0.5\n"
    atoms = tmp_path / "a.dump"
    atoms.write_text(head.format(what="ATOMS", n=2) + "ITEM: ATOMS id x y radius\n"
                     "1 2.0 2.0 0.6\n2 3.0 2.0 0.6\n")
    pairs = tmp_path / "c.dump"
    pairs.write_text(head.format(what="ENTRIES", n=1) + "ITEM: ENTRIES c_ends[1] c_ends[2]"
                     " c_contacts[1] c_contacts[2] c_contacts[3] c_contacts[4]\n"
                     "1 9 0 0 0 0.1\n")
    with pytest.raises(PackingFormatError, match="atom id 9 is not in"):
        load_lammps_packing(atoms, pairs, mu=0.5)
    pairs.write_text(head.format(what="ENTRIES", n=2) + "ITEM: ENTRIES c_ends[1] c_ends[2]"
                     " c_contacts[1] c_contacts[2] c_contacts[3] c_contacts[4]\n"
                     "1 2 0 0.01 0 0.1\n2 1 0 0.01 0 0.2\n")
    with pytest.raises(PackingFormatError, match="listed twice with different forces"):
        load_lammps_packing(atoms, pairs, mu=0.5)
    pairs.write_text(head.format(what="ENTRIES", n=2) + "ITEM: ENTRIES a b\n1 2\n")
    with pytest.raises(PackingFormatError, match="2 rows of 2 columns expected"):
        load_lammps_packing(atoms, pairs, mu=0.5)


def test_a_hair_of_tension_is_a_pair_carrying_nothing():
    # LAMMPS's normal damping on a pair separating at rest: fn = -4e-13 in an N = 1024 run
    from rigidpts.errors import PackingFormatError
    from rigidpts.packing.io_lammps import ZERO_FORCE_TOL, lammps_contact_forces

    h = np.sqrt(3) / 2
    pos = np.array([[2.0, 2.0], [2.999, 2.0], [2.5, 2.0 + 0.999 * h]])
    radii, box = np.full(3, 0.5), np.array([8.0, 8.0])
    i, j = np.array([0, 0, 1]), np.array([1, 2, 2])
    tangential = np.array([[0.0, 0.01], [0.0, 0.0], [0.0, 1e-14]])
    t = lammps_contact_forces(pos, radii, box, i, j, tangential, [1.0, 1.0, -4e-13], 0.5)
    assert t.fn.tolist() == [1.0, 1.0, 0.0] and t.ft[2] == 0.0 and not t.sliding[2]
    with pytest.raises(PackingFormatError, match="tensile normal force"):
        lammps_contact_forces(pos, radii, box, i, j, tangential,
                              [1.0, 1.0, -10 * ZERO_FORCE_TOL], 0.5)
