"""Frictional disk packings from LAMMPS, the granular engine users already run.

Optional: ``pip install 'rigidpts[lammps]'`` installs the ``lammps`` and ``mpich`` wheels of
the package index; without them :func:`generate_frictional` raises
:class:`~rigidpts.errors.MissingDependencyError` naming the extra. No library path needs to be
set: the mpich wheel's MPI library is loaded globally (``ctypes.RTLD_GLOBAL``) before
``lammps`` is imported, which is what its shared library needs.

The protocol (:func:`generate_frictional`), in LAMMPS's Lennard-Jones units with the small
grain's diameter 1 and areal density 1:

1. the bidisperse random start of the frictionless generator
   (:func:`rigidpts.generate.starts.random_packing`) at packing fraction ``phi_start``;
2. ``pair_style granular`` with a linear normal spring ``kn`` and viscous normal damping,
   ``tangential linear_history`` with stiffness ``kt`` and Coulomb limit ``mu``
   (``damping mass_velocity``); ``fix nve/sphere disc`` and ``fix enforce2d``; a global drag
   ``fix viscous`` while anything moves;
3. a Berendsen barostat (``fix press/berendsen``, x and y coupled) to the target pressure
   ``P`` (in units of ``kn``), in rounds of ``round_steps`` steps, until ``P`` is within
   ``pressure_tol`` and the kinetic energy is small; then a fixed-box relaxation until the
   kinetic energy per grain is below ``ke_floor`` (repeated, barostat and relaxation, when
   the relaxed ``P`` has drifted from the target by more than ``pressure_tol``);
4. ``run 0`` without the drag, and the contacts read from ``compute pair/local``: ``force``
   is the normal force (damping included, negligible at the floor), ``p1, p2`` the
   tangential force on the first grain of the pair. LAMMPS puts a contact's force at the
   middle of the overlap, lever arms ``R_i - delta/2``, and the table stores that point
   (:attr:`rigidpts.packing.ContactForces.arm`). A contact slides when LAMMPS has cut its
   tangential force back to the cone, ``|ft| = mu fn`` within :data:`SLIDE_TOL`.
5. The relaxed forces balance each grain's force and torque to about ``1e-8`` of the mean
   normal force. They are then *polished* at fixed contact states: the smallest correction
   (least squares, sliding contacts kept on their cone) that brings ``A f = b`` of the
   whole system to round-off. Both the residuals before the polish and the largest
   correction are recorded in the metadata (``lammps_force_residual``,
   ``lammps_torque_residual``, ``polish``); they are the stated error of the forces. The
   correction is weighted by each force's own scale (``fn``, and ``mu fn`` for ``ft``), so
   ``polish`` is the largest *relative* change of a force. A residual along a mechanism of
   the frictional network (a motion that no change of the forces can balance, e.g. next to
   sliding contacts) cannot be polished away; then LAMMPS's forces are kept
   (``polished = False``) and the packing's residual is their stated error.

The set-up commands are :func:`lammps_input`; ``docs/friction.md`` has the protocol's
measured cost.
"""

from __future__ import annotations

import ctypes
import importlib
import importlib.metadata
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from rigidpts.errors import (
    ConvergenceError,
    InvalidPackingError,
    MissingDependencyError,
    ParameterError,
)
from rigidpts.grains import FrictionalDisks
from rigidpts.network import ContactNetwork
from rigidpts.packing import ContactForces, Packing
from rigidpts.packing.io_lammps import SLIDE_TOL, lammps_contact_forces

__all__ = ["LammpsSettings", "generate_frictional", "load_lammps", "lammps_input",
           "SLIDE_TOL"]

EXTRA = "pip install 'rigidpts[lammps]'"


def load_lammps() -> Any:
    """The ``lammps`` Python module, with the mpich wheel's MPI library loaded first.

    Raises
    ------
    MissingDependencyError
        ``lammps`` or ``mpich`` is not installed (the message names the extra).
    """
    try:
        dist = importlib.metadata.distribution("mpich")
    except importlib.metadata.PackageNotFoundError as exc:
        raise MissingDependencyError(f"frictional packings from LAMMPS need the mpich and"
                                     f" lammps wheels: {EXTRA}") from exc
    # the versioned library (libmpi.so.12); the bare libmpi.so of the wheel is a stub
    libs = [dist.locate_file(f) for f in dist.files or ()
            if f.name.startswith("libmpi.so.")]
    libs = [path for path in libs if path.exists() and path.stat().st_size > 4096]
    if not libs:
        raise MissingDependencyError(f"the mpich wheel has no libmpi.so.*; reinstall: {EXTRA}")
    ctypes.CDLL(str(libs[0]), mode=ctypes.RTLD_GLOBAL)
    try:
        return importlib.import_module("lammps")
    except ImportError as exc:
        raise MissingDependencyError(f"frictional packings from LAMMPS need the lammps wheel:"
                                     f" {EXTRA} ({exc})") from exc


@dataclass(frozen=True)
class LammpsSettings:
    """Contact law and protocol of :func:`generate_frictional` (LAMMPS LJ units: small
    diameter 1, areal density 1, so a small grain has mass ``pi / 4``)."""

    kn: float = 1.0
    """Normal spring constant (force per overlap); pressures are in units of ``kn``."""
    kt_ratio: float = 2.0 / 7.0
    """Tangential over normal stiffness, ``kt = kt_ratio kn``."""
    damp_normal: float = 0.5
    """Normal damping of ``pair_coeff ... hooke kn damp`` (``mass_velocity``)."""
    damp_tangential: float = 0.5
    """Tangential damping prefactor (``xgammat``)."""
    drag: float = 0.1
    """Global drag of ``fix viscous`` while relaxing."""
    timestep: float = 0.02
    """In units of ``sqrt(m / kn)`` of a small grain."""
    phi_start: float = 0.6
    """Packing fraction of the random start."""
    barostat_damp: float = 10.0
    """``Pdamp`` of ``fix press/berendsen``."""
    modulus: float = 0.01
    """``modulus`` of ``fix press/berendsen``."""
    round_steps: int = 2000
    """Steps per barostat round."""
    pressure_tol: float = 0.02
    """Relative distance to the target pressure that counts as reached."""
    ke_floor: float = 1e-20
    """Kinetic energy per grain (units ``kn d^2``) that counts as at rest."""
    max_steps: int = 2_000_000
    """Total step budget; :class:`~rigidpts.errors.ConvergenceError` beyond it."""


def lammps_input(packing: Packing, mu: float, pressure: float,
                 settings: LammpsSettings = LammpsSettings()) -> str:
    """The LAMMPS set-up of the protocol for a start ``packing``: box, atoms, contact law,
    integrator, drag, barostat and the computes the contacts are read from.
    :func:`generate_frictional` runs it, then the barostat and relaxation rounds."""
    s = settings
    lx, ly = (float(v) for v in packing.box)
    lines = [
        "units lj", "dimension 2", "atom_style sphere", "atom_modify map array",
        "boundary p p p", "comm_modify vel yes",
        f"region box block 0 {lx!r} 0 {ly!r} -0.5 0.5", "create_box 1 box",
    ]
    for x, y in packing.positions.tolist():
        lines.append(f"create_atoms 1 single {x!r} {y!r} 0.0")
    for k, r in enumerate(packing.radii.tolist()):
        lines.append(f"set atom {k + 1} diameter {2 * r!r}")
    lines += [
        "set group all density/disc 1.0",
        "pair_style granular",
        f"pair_coeff * * hooke {s.kn!r} {s.damp_normal!r} tangential linear_history"
        f" {s.kt_ratio * s.kn!r} {s.damp_tangential!r} {mu!r} damping mass_velocity",
        "fix integ all nve/sphere disc", "fix twod all enforce2d",
        f"fix visc all viscous {s.drag!r}", f"timestep {s.timestep!r}",
        "compute contacts all pair/local p1 p2 p3 force",
        "compute ends all property/local patom1 patom2",
        "thermo_style custom step ke press vol",
        f"fix baro all press/berendsen x {pressure!r} {pressure!r} {s.barostat_damp!r}"
        f" y {pressure!r} {pressure!r} {s.barostat_damp!r} couple xy modulus {s.modulus!r}"
        " dilate all",
    ]
    return "\n".join(lines) + "\n"


def generate_frictional(n: int, mu: float, pressure: float, *, seed: int = 0,
                        large_fraction: float | None = None, size_ratio: float = 1.4,
                        settings: LammpsSettings = LammpsSettings(),
                        polish: bool = True) -> Packing:
    """A frictional disk packing at pressure ``pressure`` (units of ``kn``) from LAMMPS.

    Parameters
    ----------
    n : int
        Number of disks (bidisperse: the mixture of
        :func:`rigidpts.generate.starts.random_packing`).
    mu : float
        Friction coefficient, ``>= 0``.
    pressure : float
        Target pressure ``P / kn > 0``.
    seed : int
        Seed of the random start.
    settings : LammpsSettings
        Contact law and protocol.
    polish : bool
        Bring force and torque balance to round-off at fixed contact states (module
        docstring); the corrections are recorded either way.

    Returns
    -------
    Packing
        Frictional disks (:class:`~rigidpts.grains.FrictionalDisks`) with their contact
        forces; metadata ``mu``, ``pressure_target``, ``pressure`` (of the listed forces),
        ``ke_per_grain``, ``steps``, ``seconds``, ``lammps_force_residual``,
        ``lammps_torque_residual`` (max over grains before the polish, over the mean normal
        force; torques over the radius), ``polished`` (the polish was kept), ``polish``
        (largest correction of a force relative to its own scale, ``fn`` or ``mu fn``; 0
        without it), ``polish_sliding`` (contacts the polish found at their cone),
        ``polish_rejected`` (why the polish was not used: it would have pushed a barely
        loaded contact below ``fn = 0``; empty otherwise), ``zero_force_contacts``
        (touching pairs LAMMPS leaves at ``fn = 0`` to its precision,
        :data:`rigidpts.packing.io_lammps.ZERO_FORCE_TOL`), ``kn``,
        ``kt``, ``seed``, ``protocol = "lammps"``, ``lammps_version``.

    Raises
    ------
    ParameterError
        ``n < 2``, ``mu < 0``, ``pressure <= 0``.
    MissingDependencyError
        The ``lammps`` extra is not installed.
    ConvergenceError
        The step budget ran out before the pressure and the kinetic-energy floor were met.
    """
    from rigidpts.generate.starts import random_packing

    if int(n) != n or n < 2:
        raise ParameterError(f"n must be an integer >= 2, got {n!r}")
    if not (np.isfinite(mu) and mu >= 0):
        raise ParameterError(f"mu must be >= 0, got {mu!r}")
    if not (np.isfinite(pressure) and pressure > 0):
        raise ParameterError(f"pressure must be > 0, got {pressure!r}")
    module = load_lammps()
    start = random_packing(int(n), settings.phi_start, seed, large_fraction, size_ratio)
    t0 = time.perf_counter()
    lmp = module.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        lmp.commands_string(lammps_input(start, float(mu), float(pressure), settings))
        steps, ke = _relax_to_pressure(lmp, int(n), float(pressure), settings)
        lmp.command("unfix visc")
        lmp.command("run 0")
        state = _read_state(lmp, module, int(n))
    finally:
        lmp.close()
    seconds = time.perf_counter() - t0
    return _packing_from_state(state, float(mu), float(pressure), settings, polish,
                               {"seed": int(seed), "steps": steps, "seconds": seconds,
                                "ke_per_grain": ke})


def _relax_to_pressure(lmp: Any, n: int, pressure: float, s: LammpsSettings
                       ) -> tuple[int, float]:
    """Barostat rounds, then fixed-box relaxation, repeated until P and the floor hold."""
    steps = 0
    barostat = True
    while True:
        while barostat:
            lmp.command(f"run {s.round_steps}")
            steps += s.round_steps
            p, ke = lmp.get_thermo("press"), lmp.get_thermo("ke")
            if abs(p / pressure - 1) < s.pressure_tol and ke < 1e-6 * pressure:
                break
            if steps > s.max_steps:
                raise ConvergenceError(f"LAMMPS barostat: P = {p:.4g} (target {pressure:g}),"
                                       f" KE = {ke:.3g} after {steps} steps")
        lmp.command("unfix baro")
        while True:  # thermo "ke" is per atom in LJ units (thermo_modify norm yes)
            lmp.command(f"run {5 * s.round_steps}")
            steps += 5 * s.round_steps
            ke = lmp.get_thermo("ke")
            if ke < s.ke_floor:
                break
            if steps > s.max_steps:
                raise ConvergenceError(f"LAMMPS relaxation: KE per grain {ke:.3g} above the"
                                       f" floor {s.ke_floor:g} after {steps} steps")
        p = lmp.get_thermo("press")
        if abs(p / pressure - 1) < s.pressure_tol:
            return steps, float(ke)
        lmp.command(f"fix baro all press/berendsen x {pressure!r} {pressure!r}"
                    f" {s.barostat_damp!r} y {pressure!r} {pressure!r} {s.barostat_damp!r}"
                    f" couple xy modulus {s.modulus!r} dilate all")
        barostat = True


def _read_state(lmp: Any, module: Any, n: int) -> dict[str, NDArray]:
    """Positions, radii, box, LAMMPS's own per-grain force and torque, and the pairs."""
    local, array = module.LMP_STYLE_LOCAL, module.LMP_TYPE_ARRAY
    pairs = np.array(lmp.numpy.extract_compute("contacts", local, array), dtype=float)
    ends = np.array(lmp.numpy.extract_compute("ends", local, array), dtype=float)
    ids = np.array(lmp.numpy.extract_atom("id"))[:n]
    order = np.argsort(ids)
    boxlo, boxhi, *_ = lmp.extract_box()
    return {
        "x": np.array(lmp.numpy.extract_atom("x"))[:n][order, :2],
        "radius": np.array(lmp.numpy.extract_atom("radius"))[:n][order],
        "force": np.array(lmp.numpy.extract_atom("f"))[:n][order, :2],
        "torque": np.array(lmp.numpy.extract_atom("torque"))[:n][order, 2],
        "box": np.array(boxhi[:2], float) - np.array(boxlo[:2], float),
        "lo": np.array(boxlo[:2], float),
        "pairs": pairs.reshape(-1, 4), "ends": ends.reshape(-1, 2).astype(np.int64) - 1,
        "version": np.array(lmp.version()),
    }


def _packing_from_state(state: dict[str, NDArray], mu: float, pressure: float,
                        s: LammpsSettings, polish: bool, meta: dict[str, Any]) -> Packing:
    """The frictional packing of a LAMMPS state: touching pairs, forces, arms, polish."""
    pos = state["x"] - state["lo"]
    rad, box = state["radius"], state["box"]
    pairs = state["pairs"]
    table = lammps_contact_forces(pos, rad, box, state["ends"][:, 0], state["ends"][:, 1],
                                  pairs[:, :2], pairs[:, 3], mu)
    scale = float(np.mean(table.fn)) if table.n else 1.0
    raw = {"zero_force_contacts": int(np.count_nonzero(table.fn == 0)),
           "lammps_force_residual": float(np.max(np.hypot(*state["force"].T)) / scale),
           "lammps_torque_residual": float(np.max(np.abs(state["torque"]) / rad) / scale)}
    metadata = {"protocol": "lammps", "mu": mu, "pressure_target": pressure, "kn": s.kn,
                "kt": s.kt_ratio * s.kn, "lammps_version": int(state["version"]),
                **meta, **raw}

    def packing(table: ContactForces, extra: dict[str, Any]) -> Packing:
        return Packing(pos, rad, box, s.kn, {**metadata, **extra},
                       grain_model=FrictionalDisks(), contact_forces=table)

    p = packing(table, {"polished": False, "polish": 0.0, "polish_sliding": 0,
                        "polish_rejected": ""})
    if polish:
        try:
            table, size, added = _polish(p)
            q = packing(table, {"polished": True, "polish": size, "polish_sliding": added,
                                "polish_rejected": ""})
        except InvalidPackingError as exc:
            # a contact LAMMPS barely loads (fn near round-off) can be corrected below zero:
            # then keep LAMMPS's forces, their residual the stated error, and say why
            p = packing(table, {"polished": False, "polish": 0.0, "polish_sliding": 0,
                                "polish_rejected": str(exc)})
        else:
            # a residual along a mechanism of the network (a motion no force change can
            # balance) stays; then the polish only moves it around: keep LAMMPS's forces
            if ContactNetwork(q).residual < ContactNetwork(p).residual:
                p = q
    keep = ("polished", "polish", "polish_sliding", "polish_rejected")
    return packing(p.contact_forces, {**{k: p.metadata[k] for k in keep},
                                      "pressure": ContactNetwork(p).pressure})


def _polish(p: Packing, rounds: int = 5) -> tuple[ContactForces, float, int]:
    """The smallest change of the unknowns (least squares) that balances every grain's
    force and torque to round-off, contact states kept (sliding contacts on their cone).

    A sticking contact that the correction would push onto or past its cone was at the cone
    within the precision of LAMMPS's forces: it is read as sliding and the polish repeated.
    Returns the new table, the largest correction relative to its force's scale, and how
    many contacts were read as sliding that way."""
    table = p.contact_forces
    added = 0
    for _ in range(rounds):
        fn, ft, size = _polished_forces(p)
        stick = ~table.sliding
        over = stick & (np.abs(ft) > table.mu * fn * (1.0 - SLIDE_TOL))
        if not over.any():
            return (ContactForces(table.i, table.j, fn, ft, table.mu, sliding=table.sliding,
                                  slide_tol=table.slide_tol, arm=table.arm), size, added)
        added += int(np.count_nonzero(over))
        ft_cone = np.where(over, np.sign(table.ft) * table.mu * table.fn, table.ft)
        table = ContactForces(table.i, table.j, table.fn, ft_cone, table.mu,
                              sliding=table.sliding | over, slide_tol=table.slide_tol,
                              arm=table.arm)
        p = Packing(p.positions, p.radii, p.box, p.k, p.metadata, grain_model=p.grains,
                    contact_forces=table)
    raise ConvergenceError(f"the force polish kept pushing contacts past their Coulomb cone"
                           f" after {rounds} rounds ({added} read as sliding)")


def _balance_matrix(net: ContactNetwork) -> sp.csr_matrix:
    """The force and torque rows of every non-rattler over every unknown of the network
    (the whole system's ``A`` without its stress rows; its ``b`` is zero)."""
    k = net.rows_per_grain
    at_i, at_j = net.row_entries()
    ends_i, ends_j = net.unknown_ends
    cols = np.arange(net.n_unknowns)
    rows = np.concatenate([k * ends_i + a for a in range(k)] + [k * ends_j + a
                                                                 for a in range(k)])
    vals = np.concatenate([at_i[:, a] for a in range(k)] + [at_j[:, a] for a in range(k)])
    A = sp.csr_matrix((vals, (rows, np.tile(cols, 2 * k))),
                      shape=(k * net.packing.n, net.n_unknowns))
    keep = np.repeat(~net.rattler, k)
    return A[keep]


def _polished_forces(p: Packing) -> tuple[NDArray, NDArray, float]:
    """``fn, ft`` (table order) after the weighted least-squares correction, and its size."""
    net = ContactNetwork(p)
    A_all = _balance_matrix(net)
    table = p.contact_forces
    rows = net.grains.table_rows(net)
    # each unknown corrected relative to its own scale (fn, and mu fn for ft), so that a weak
    # contact changes as little as a strong one, relatively, and stays inside its cone
    stick = net.unknown_counts == 2
    weight = np.repeat(table.fn[rows], net.unknown_counts)
    tangential = net.unknown_offsets[:-1][stick] + 1
    weight[tangential] *= np.maximum(table.mu[rows][stick], 1e-3)
    weight = np.maximum(weight, 1e-300)
    A = (A_all @ sp.diags(weight)).tocsc()
    f0 = net.unknown_forces
    # minimum-norm correction y = A^T z with (A A^T + lam I) z = -mismatch (sparse LU; lam
    # regularises the left null space: rigid motions and mechanisms, where no force helps)
    normal = (A @ A.T).tocsc()
    lam = 1e-13 * float(abs(normal).max())
    solve = spla.factorized((normal + lam * sp.identity(A.shape[0], format="csc")).tocsc())
    y = np.zeros(A.shape[1])
    for _ in range(3):  # and iterative refinement on the new mismatch
        mismatch = A_all @ (f0 + weight * y)
        y += A.T @ solve(-mismatch)
    unknowns = net.unknown_forces + weight * y
    fn, ft = table.fn.copy(), table.ft.copy()
    first = net.unknown_offsets[:-1]
    fn[rows] = unknowns[first]
    ft[rows[stick]] = unknowns[first[stick] + 1]
    slide = rows[~stick]
    ft[slide] = table.sign[slide] * table.mu[slide] * fn[slide]
    return fn, ft, float(np.max(np.abs(y))) if len(y) else 0.0
