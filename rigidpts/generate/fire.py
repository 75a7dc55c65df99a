"""Energy minimisation of a packing, any grain kind: one FIRE 2.0 in numba, then Newton.

One minimiser for disks, spheres and ellipses, as jax-md's ``fire_descent`` works on any
state: FIRE runs over generalised coordinates ``q`` (the positions, (N, d), plus the angle
of each grain that has one: ellipses, ``q = (x, y, theta)``) with a mass per coordinate
(1 for a position, the moment of inertia ``I = (a^2 + b^2)/4`` of a uniform ellipse for an
angle) and the grain's pair kernel, which returns the generalised forces ``-dU/dq``. What
the minimiser needs from the grain kind (kernel, coordinates, masses, residual scale,
Newton Hessian) is decided in one place, :func:`_grain_hooks`. The loop itself is
:func:`rigidpts.generate._fire_kernels._fire_loop`; the pair kernels are
:mod:`rigidpts.grains._central_kernels` (harmonic disks and spheres, any d: the cell lists
have 9 neighbour cells in 2D, 27 in 3D) and :mod:`rigidpts.grains._ellipse_kernels`
(Perram-Wertheim ellipses); :mod:`rigidpts.packing.reference` holds the plain O(N^2)
formulas the tests compare them against. Units: small-grain diameter, ``k`` and the grain
mass are 1, so one time unit is ``d sqrt(m/k)``; FIRE's ``dt_max = 0.4`` is about 1/5 of
the fastest vibration period (stability limit of the integrator ``2/omega_max ~ 0.6``).

FIRE (Bitzek et al. 2006) with the FIRE 2.0 modifications of Guenole et al. (2020): a
semi-implicit Euler step, an initial delay before ``dt`` can shrink, and half a step back
uphill when the power ``G.v`` turns negative, in the mass-weighted coordinates ``sqrt(m) q``.
The convergence measure inside the loop is the one of
:attr:`rigidpts.network.ContactNetwork.residual` evaluated over all grains,
``max_g |G_g| / mean_c f_c`` with a torque divided by the grain's semi-major axis; the
reported residual is always the network's own, computed on the returned
:class:`~rigidpts.packing.model.Packing`.

FIRE converges only linearly, and close to jamming the softest modes make it slow. Once the
residual is small (``newton_switch``) the contact network no longer changes and a few
Newton steps ``H dq = G`` on the non-rattlers (sparse LU, one grain's position pinned to
remove the translations; the angles of round grains, which feel no torque, are not
unknowns) bring the residual to the float64 floor; see ``docs/generation.md``. ``H`` is
analytic for central forces (:func:`_hessian`) and a coloured finite-difference Hessian for
ellipses (:func:`rigidpts.generate.ellipse.newton_matrix`), whose full Newton step near
jamming often overshoots the residual while still lowering the energy: for them a step is
halved up to three times, and one that lowers the energy is kept.

Threads: sphere packings with ``N >= 512`` (:data:`_PARALLEL_MIN_N`) and disk packings with
``N >= 8192`` (:data:`DISK_PARALLEL_MIN_N`, the size from which :func:`minimize` renumbers
the grains anyway) run their FIRE loops (the main rounds and the rattler relaxation)
threaded on ``B = numba.get_num_threads()`` blocks of grains (:func:`_fire_chunks`,
:func:`rigidpts.generate._fire_kernels._fire_blocked`): the Verlet list, the forces, the
residual and the update are parallel loops over the blocks, two parallel regions per
step. Everything else (smaller packings, ellipses) runs the serial loop, so every disk
packing below 8192 grains is bit for bit what it always was. The threaded loop adds the
same terms in another order, so a threaded minimisation is reproducible bit for bit for a
fixed ``NUMBA_NUM_THREADS`` but differs from the serial one by round-off (which FIRE can
amplify into a slightly different path to the same minimum); on one block it is the serial
loop bit for bit. With ``NUMBA_NUM_THREADS=1`` (as in the study's worker processes) it is
the serial loop. :func:`energy_and_forces` and the Newton polish stay serial: they run a
handful of times per minimisation, not once per FIRE step. The threads meet twice per
FIRE step, so they need cores of their own: with both cores busy elsewhere, numba's
OpenMP layer (GNU libgomp, spin-waiting by default) was measured at ~7 ms per parallel
region against ~12 us with ``OMP_WAIT_POLICY=passive``, which ``import rigidpts`` sets
unless the user chose otherwise (on idle cores a passive region costs ~50 us, a spinning
one ~2 us: ``GOMP_SPINCOUNT=1000`` buys that back on a machine of one's own). On a shared
machine run with ``NUMBA_NUM_THREADS=1``.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace

import numba
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from rigidpts.errors import ConvergenceError, InvalidPackingError
from rigidpts.generate import ellipse
from rigidpts.generate._fire_kernels import (
    _CONVERGED,
    _MAX_STEPS,
    _ZERO_ENERGY,
    _fire_central,
    _fire_central_blocked,
    _fire_ellipse,
    box_tuple,
    generalised_forces,
    safe_skin,
)
from rigidpts.generate.result import MinimizeResult
from rigidpts.grains import CentralForces, Ellipses, GrainModel, _central_kernels, _ellipse_kernels
from rigidpts.network import ContactNetwork
from rigidpts.packing.model import Packing, require_grains

__all__ = ["MinimizeResult", "energy_and_forces", "minimize", "minimize_ellipses"]


# Smallest sphere packing whose FIRE loop runs threaded. One FIRE step of a 3D packing
# costs about 0.09 us per grain on the serial loop (375 us at N = 4096), so at N = 512 the
# step is ~45 us, against two parallel regions of a few us each (spinning) to ~50 us
# (passive, idle cores); below that the gain shrinks to nothing. Chosen, not measured on
# idle cores: benchmarks/bench_fire_parallel.py --n 512 checks it. Tests set it to 0 to
# force the threaded path on small systems (or very large to disable it).
_PARALLEL_MIN_N = 512

# Smallest disk packing whose FIRE loop runs threaded: the size from which minimize
# already renumbers the grains (SPATIAL_SORT_MIN_N), so every disk packing below it, and
# every stored 2D result, stays bit for bit what the serial loop made. Measured on the idle
# 2-core machine (benchmarks/bench_fire_parallel.py --kernel-only --interleaved 7,
# docs/generation.md): the bare FIRE step took 41.5 ns of wall time per grain on 2 threads
# against 46.5 serial at N = 16384, 42.2 against 58.9 at 65536 and 48.2 against 78.4 at
# 131072 (1.12x, 1.40x, 1.63x). With the cores busy elsewhere threads lose; on a shared
# machine run with NUMBA_NUM_THREADS=1. Tests set it to 0 to force the threaded path on
# small disk systems.
DISK_PARALLEL_MIN_N = 8192


def _fire_chunks(packing: Packing) -> int:
    """Blocks (threads) of the threaded FIRE loop for ``packing``: 0 means the serial loop.

    Spheres thread from :data:`_PARALLEL_MIN_N` grains, disks from
    :data:`DISK_PARALLEL_MIN_N` (below it their results stay bit-identical to the serial
    loop's), on ``B = numba.get_num_threads()`` blocks, unless that is 1.
    """
    threshold = _PARALLEL_MIN_N if packing.dim == 3 else DISK_PARALLEL_MIN_N
    if packing.n < threshold:
        return 0
    t = numba.get_num_threads()
    return t if t > 1 else 0


@dataclass(frozen=True, eq=False)
class _GrainHooks:
    """What the one FIRE and its Newton polish need from a kind of grain.

    ``fire`` is the FIRE loop specialised for the grain's pair kernel ``kernel`` (see
    :mod:`rigidpts.generate._fire_kernels`), ``params`` the kernel's per-grain parameters,
    ``reach`` the bounding radius of the neighbour list, ``mass`` and ``scale`` (N, c - d)
    the mass and the residual's length scale of each coordinate but the positions (whose
    mass and scale are 1), ``buf`` the thread buffers (its first axis: the blocks of the
    threaded loop).
    ``coords`` and ``with_coords`` map a packing to its coordinates ``q`` and back;
    ``network_forces`` gives the generalised forces of a contact network, ``hessian`` the
    Newton matrix over the free coordinates, ``fixed`` (N, c) the coordinates that are never
    Newton unknowns, ``tries`` the full step and its halvings the Newton polish tries, and
    ``descent`` whether a step that only lowers the energy is kept.
    """

    fire: Callable
    kernel: Callable
    params: object
    reach: NDArray[np.float64]
    mass: NDArray[np.float64]
    scale: NDArray[np.float64]
    buf: NDArray[np.float64]
    coords: Callable[[Packing], NDArray[np.float64]]
    with_coords: Callable[[Packing, NDArray[np.float64]], Packing]
    network_forces: Callable[[ContactNetwork], NDArray[np.float64]]
    hessian: Callable[[Packing, ContactNetwork, NDArray[np.bool_]], sp.csc_matrix]
    fixed: NDArray[np.bool_]
    tries: int
    descent: bool


def _ellipse_hooks(packing: Packing) -> _GrainHooks:
    """Ellipses, (x, y, theta): Perram-Wertheim pairs, forces and torques."""
    major, minor = ellipse.axes(packing)
    return _GrainHooks(
        fire=_fire_ellipse, kernel=_ellipse_kernels.fire_forces, params=(major, minor),
        reach=major,
        mass=_ellipse_kernels.inertia(major, minor)[:, None], scale=major[:, None].copy(),
        buf=np.empty((0, packing.n, 3)),
        coords=ellipse.coordinates,
        with_coords=lambda p, q: p.with_state(q[:, :2], q[:, 2]),
        network_forces=lambda net: np.column_stack([net.net_force, net.net_torque]),
        hessian=ellipse.newton_matrix,
        fixed=np.column_stack([np.zeros((packing.n, 2), bool),
                               packing.aspect_ratios == 1.0]),  # round: no torque
        tries=4, descent=True)


def _central_hooks(packing: Packing) -> _GrainHooks:
    """Disks and spheres: central forces on the positions."""
    chunks = _fire_chunks(packing)
    shape = (packing.n, packing.dim)
    return _GrainHooks(
        fire=_fire_central_blocked if chunks else _fire_central,
        kernel=_central_kernels.fire_forces, params=packing.radii, reach=packing.radii,
        mass=np.empty((packing.n, 0)), scale=np.empty((packing.n, 0)),
        buf=np.empty((chunks, 0)),  # its first axis: the blocks of the threaded loop
        coords=lambda p: np.array(p.positions, dtype=np.float64, order="C"),
        with_coords=lambda p, q: p.with_positions(q), network_forces=lambda net: net.net_force,
        hessian=_central_hessian, fixed=np.zeros(shape, bool), tries=1, descent=False)


GRAIN_HOOKS: dict[type[GrainModel], Callable[[Packing], _GrainHooks]] = {
    CentralForces: _central_hooks,
    Ellipses: _ellipse_hooks,
}
"""The grain models the minimiser can relax, by model class: what FIRE needs from each (its
pair kernel, coordinates, masses, Newton Hessian). A model absent here is analysed but not
generated (``docs/extending.md``)."""


def _grain_hooks(packing: Packing) -> _GrainHooks:
    """The grain kind's part of the minimiser: the one place that asks what the grains are
    (the packing's grain model, by class)."""
    hooks = GRAIN_HOOKS.get(type(packing.grains))
    if hooks is None:
        raise InvalidPackingError(f"the minimiser cannot relax {packing.shape} grains (no"
                                  f" FIRE kernel for {type(packing.grains).__name__})")
    return hooks(packing)


def _safe_skin(packing: Packing, skin: float) -> float:
    """Shrink the skin in tiny boxes so every listed pair is closer than L/2 (one image)."""
    return safe_skin(packing, skin)


def energy_and_forces(packing: Packing, skin: float = 0.3) -> tuple[float, NDArray[np.float64]]:
    """Total energy and the generalised force ``-dU/dq`` on every grain, via numba.

    For disks and spheres the forces ``-dU/dx_i``, (N, d): the same quantities as
    :func:`rigidpts.packing.reference.energy` and
    :func:`~rigidpts.packing.reference.grain_forces`, in O(N). For ellipses (N, 3): the
    forces and the torque ``-dU/dtheta``, as
    :func:`~rigidpts.generate.ellipse.ellipse_energy_forces_torques` returns them apart.

    Examples
    --------
    >>> p = Packing([[0.5, 0.5], [1.4, 0.5]], [0.5, 0.5], [3.0, 3.0])
    >>> e, f = energy_and_forces(p)
    >>> round(e, 6), f.round(6).tolist()
    (0.005, [[-0.1, 0.0], [0.1, 0.0]])

    Spheres (d = 3) the same way:

    >>> q = Packing([[0.5, 0.5, 0.5], [0.5, 0.5, 1.4]], [0.5, 0.5], [3.0, 3.0, 3.0])
    >>> energy_and_forces(q)[1].round(6).tolist()
    [[0.0, 0.0, -0.1], [0.0, 0.0, 0.1]]
    """
    hooks = _grain_hooks(packing)
    return generalised_forces(hooks.coords(packing), hooks.params, hooks.reach,
                              box_tuple(packing.box), packing.k, safe_skin(packing, skin),
                              hooks.kernel)


def _central_hessian(packing: Packing, net: ContactNetwork, free: NDArray[np.bool_]
                     ) -> sp.csc_matrix:
    """:func:`_hessian` over the free coordinates: the non-rattlers but the first."""
    h, _ = _hessian(net)
    d = net.dim
    assert int(free.sum()) == h.shape[0] - d  # the first non-rattler is pinned
    return h[d:, d:]


def _hessian(net: ContactNetwork) -> tuple[sp.csc_matrix, NDArray[np.int64]]:
    """Hessian of U over the non-rattlers' coordinates; returns it and their indices.

    Per contact with normal n: K = (k/s^2) n n^T - (f/r)(1 - n n^T) on (i,i), (j,j) and
    -K on (i,j), (j,i).
    """
    idx = np.flatnonzero(~net.rattler)
    local = -np.ones(net.packing.n, np.int64)
    local[idx] = np.arange(len(idx))
    n = net.normal
    s, r, f = net.contact_distance, net.distance, net.force
    stiff = net.packing.k / s**2
    tens = f / r
    nn = n[:, :, None] * n[:, None, :]
    d = net.dim
    kc = (stiff + tens)[:, None, None] * nn - tens[:, None, None] * np.eye(d)[None]
    li, lj = local[net.i], local[net.j]
    rows, cols, vals = [], [], []
    for a in range(d):
        for b in range(d):
            kab = kc[:, a, b]
            for p, q, sign in ((li, li, 1.0), (lj, lj, 1.0), (li, lj, -1.0), (lj, li, -1.0)):
                rows.append(d * p + a)
                cols.append(d * q + b)
                vals.append(sign * kab)
    m = d * len(idx)
    h = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(m, m))
    return h.tocsc(), idx


def _floor_force(packing: Packing) -> float:
    """Absolute force resolution of float64 positions: ~1.5 ulp(L/2) times k/d^2.

    Measured (docs/generation.md): the best representable state has
    ``max |F| ~ 1.4-1.6 ulp(L/2)`` for ``k = d = 1``.
    """
    s_min = 2.0 * float(packing.radii.min())
    return 1.5 * float(np.spacing(0.5 * packing.box.max())) * packing.k / s_min**2


def _factor(h: sp.spmatrix, dim: int) -> spla.SuperLU:
    """LU of the pinned Hessian; in 3D with a symmetric fill-reducing ordering.

    3D contact graphs fill in much more: at N = 2048 spheres the minimum-degree ordering
    of ``H + H^T`` with diagonal pivots preferred gives 4.8e6 factor entries against 8.8e6
    under SuperLU's default COLAMD, and factorises 2.5 times faster (docs/generation.md).
    In 2D it gains nothing measurable, and COLAMD keeps 2D packings bit-identical to the
    ones every committed 2D result was computed from.
    """
    if dim == 2:
        return spla.splu(h.tocsc())
    return spla.splu(h.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.01,
                     options={"SymmetricMode": True})


def _newton_polish(packing: Packing, hooks: _GrainHooks, tol: float, max_iter: int
                   ) -> tuple[Packing, float, int]:
    """Newton steps ``H dq = G`` on the network's generalised forces, with the energy as
    merit; returns the lowest-residual state seen, its residual and the accepted steps.

    A step is taken if it lowers the residual without raising the energy, or (grains with
    ``hooks.descent``: ellipses) lowers the energy, halved up to ``hooks.tries - 1`` times
    until it does. Near jamming the full ellipse step from a FIRE state at residual ~1e-5
    often overshoots the residual while still lowering the energy; the iteration then
    converges from the lower-energy state.
    """
    net = ContactNetwork.from_packing(packing)
    d = packing.dim
    cur, best, best_res, accepted = packing, packing, net.residual, 0
    cur_res = best_res
    cur_energy = energy_and_forces(packing)[0]
    for _ in range(max_iter):
        if best_res <= tol or net.n_contacts == 0:
            break
        grains = np.flatnonzero(~net.rattler)
        free = ~hooks.fixed
        free[net.rattler] = False
        free[grains[0], :d] = False  # pin one grain: the forces sum to zero (translations)
        h = hooks.hessian(cur, net, free)
        rhs = hooks.network_forces(net)[free]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", spla.MatrixRankWarning)
                dq = _factor(h, d).solve(rhs)
        except (RuntimeError, spla.MatrixRankWarning):
            break
        # Reject non-finite, ascent, or large steps (a wrong contact set far from the
        # minimum): FIRE then takes over again.
        if not np.all(np.isfinite(dq)) or rhs @ dq <= 0 or np.abs(dq).max() > 0.05:
            break
        step = np.zeros(free.shape)
        step[free] = dq
        q0 = hooks.coords(cur)
        for _halve in range(hooks.tries):
            trial = hooks.with_coords(cur, q0 + step)
            tnet = ContactNetwork.from_packing(trial)
            t_energy = energy_and_forces(trial)[0]
            if (tnet.residual < cur_res and t_energy <= cur_energy * (1 + 1e-9)) or \
                    (hooks.descent and t_energy < cur_energy * (1 - 1e-12)):
                break
            step *= 0.5
        else:
            break
        cur, cur_res, cur_energy, net = trial, tnet.residual, t_energy, tnet
        accepted += 1
        if cur_res < best_res:
            best, best_res = cur, cur_res
    return best, best_res, accepted


def _run_fire(packing: Packing, hooks: _GrainHooks, mobile: NDArray[np.bool_], tol: float,
              budget: int, opts: dict) -> tuple[int, int, Packing]:
    """One FIRE round from ``packing`` at rest; returns (status, steps, best state)."""
    q = hooks.coords(packing)
    best = np.empty_like(q)
    code, taken, _ = hooks.fire(q, hooks.params, hooks.reach, box_tuple(packing.box),
                                packing.k, hooks.mass, hooks.scale, mobile, tol, budget,
                                opts["dt_max"], opts["alpha0"], opts["n_delay"], opts["skin"],
                                opts["patience"], opts["energy_floor"], opts["floor_abs"],
                                best, hooks.buf)
    return code, taken, hooks.with_coords(packing, best)


def _relax_rattlers(packing: Packing, hooks: _GrainHooks, tol: float, budget: int,
                    opts: dict) -> tuple[Packing, int]:
    """FIRE on the rattlers alone (the network frozen) until they carry no force.

    Their contacts are outside the network, so this leaves the residual unchanged while
    making the whole packing, rattlers included, force-balanced.
    """
    net = ContactNetwork.from_packing(packing)
    if net.n_all_contacts == net.n_contacts or budget <= 0:
        return packing, 0
    local = {**opts, "patience": 1_000, "energy_floor": 0.0}
    _, taken, relaxed = _run_fire(packing, hooks, np.ascontiguousarray(net.rattler), tol,
                                  min(budget, 20_000), local)
    still = ContactNetwork.from_packing(relaxed)
    # Keep the relaxed state only if it leaves the network alone.
    if still.n_contacts == net.n_contacts and np.array_equal(still.rattler, net.rattler):
        return relaxed, taken
    return packing, taken


SPATIAL_SORT_MIN_N = 8192
"""From this many grains :func:`minimize` numbers the grains along the rows of a cell grid
while it works (and returns them in the caller's order), as LAMMPS sorts its atoms: the pair
loops then read memory in order. Measured at N = 16384 (one start, loaded 2-core machine):
102 -> 98 ns of CPU per grain and step, and 46.8 -> 37.9 s in all (27852 -> 23679 steps, a
path changed by round-off). Below it the order is the caller's, so results there are bit for
bit those of earlier versions; above it the pair sums run in another order (round-off)."""


def spatial_order(packing: Packing) -> NDArray[np.int64]:
    """Grain order along the rows of a grid of cells of side ``2 max(reach)`` (the last axis
    slowest), stable within a cell.

    Examples
    --------
    >>> p = Packing([[5.5, 0.5], [0.5, 0.5], [0.5, 5.5]], [0.5] * 3, [8.0, 8.0])
    >>> spatial_order(p).tolist()
    [1, 0, 2]
    """
    side = 2.0 * float(packing.reach.max())
    cells = np.maximum((packing.box // side).astype(np.int64), 1)
    idx = np.minimum((packing.positions / packing.box * cells).astype(np.int64), cells - 1)
    key = np.zeros(packing.n, dtype=np.int64)
    for axis in range(packing.dim - 1, -1, -1):
        key = key * cells[axis] + idx[:, axis]
    return np.argsort(key, kind="stable").astype(np.int64)


def permuted(packing: Packing, order: NDArray[np.int64]) -> Packing:
    """The same packing with grain ``k`` the former grain ``order[k]`` (every per-grain
    array permuted alike; metadata, box and grain model kept)."""
    per_grain = {name: getattr(packing, name)[order] for name in packing.grains.grain_arrays}
    return Packing(packing.positions[order], packing.radii[order], packing.box, packing.k,
                   packing.metadata, per_grain.get("aspect_ratios"), per_grain.get("angles"),
                   packing.grain_model)


def minimize(
    packing: Packing,
    *,
    tol: float = 1e-12,
    max_steps: int = 1_000_000,
    dt_max: float = 0.4,
    alpha0: float = 0.25,
    n_delay: int = 20,
    patience: int = 20_000,
    energy_floor: float = 1e-30,
    newton: bool = True,
    newton_switch: float = 1e-5,
    skin: float = 0.3,
    strict: bool = False,
) -> MinimizeResult:
    """Minimise the harmonic energy at fixed box: FIRE 2.0, then Newton polish.

    FIRE runs until the residual reaches ``newton_switch``; Newton steps on the contact
    network then take it to ``tol`` or to the float64 floor (``status == "floor"``). If
    Newton cannot improve, FIRE continues with a tenfold tighter hand-over. Finally the
    rattlers alone are relaxed, so that they carry no force either.

    Parameters
    ----------
    packing : Packing
        Start state (radii and box are kept), 2D or 3D.
    tol : float
        Target force-balance residual, ``ContactNetwork.residual``.
    max_steps : int
        FIRE step budget, summed over all FIRE rounds.
    dt_max : float
        Largest FIRE time step (units of d sqrt(m/k)). Above ~0.4 FIRE oscillates and
        needs 10-100 times more steps; 0.2 is the measured optimum (docs/generation.md).
    alpha0, n_delay : float, int
        FIRE 2.0 mixing parameter and delay (Guenole et al. 2020 defaults).
    patience : int
        FIRE gives up (``"stagnated"``) if in this many steps the residual has not halved
        and the energy has not dropped by a relative 1e-10; 40 times fewer steps once it is
        within 3x of the round-off floor.
    energy_floor : float
        Stop as unjammed (``"zero_energy"``) once the energy per grain falls below this.
    newton : bool
        Polish with sparse Newton steps once FIRE reaches ``newton_switch``.
    newton_switch : float
        Residual at which FIRE hands over to Newton.
    skin : float
        Verlet-list skin; the list is rebuilt when a grain moves half of it.
    strict : bool
        Raise :class:`~rigidpts.errors.ConvergenceError` instead of returning
        ``converged=False``.

    Returns
    -------
    MinimizeResult

    Raises
    ------
    ConvergenceError
        Only with ``strict=True``, when the residual stays above ``tol``.
    ValueError
        Non-positive ``tol``, ``dt_max`` or ``max_steps``.

    Examples
    --------
    Two overlapping grains in a box push apart until they no longer touch:

    >>> p = Packing([[1.0, 1.5], [1.8, 1.5]], [0.5, 0.5], [4.0, 3.0])
    >>> r = minimize(p)
    >>> r.converged, r.status, r.energy
    (True, 'zero_energy', 0.0)

    The same call minimises spheres: a 3D packing is one with (N, 3) positions.

    >>> q = Packing([[1.0, 1.5, 1.5], [1.8, 1.5, 1.5]], [0.5, 0.5], [4.0, 3.0, 3.0])
    >>> minimize(q).status
    'zero_energy'

    Ellipse packings the same way, over positions and angles:

    >>> e = Packing([[1.0, 2.0], [2.0, 2.0]], [0.5, 0.5], [5.0, 5.0],
    ...             aspect_ratios=[1.5, 1.5], angles=[0.0, 1.0])
    >>> minimize(e).status
    'zero_energy'
    """
    if not (tol > 0 and dt_max > 0 and max_steps > 0):
        raise ValueError(f"tol, dt_max and max_steps must be positive, got {tol}, {dt_max},"
                         f" {max_steps}")
    start = time.perf_counter()
    order = spatial_order(packing) if packing.n >= SPATIAL_SORT_MIN_N else None
    if order is not None and np.any(order != np.arange(packing.n)):
        # grains numbered along the cell rows: the pair loops then read memory in order
        res = minimize(permuted(packing, order), tol=tol, max_steps=max_steps, dt_max=dt_max,
                       alpha0=alpha0, n_delay=n_delay, patience=patience,
                       energy_floor=energy_floor, newton=newton, newton_switch=newton_switch,
                       skin=skin, strict=strict)
        back = np.empty_like(order)
        back[order] = np.arange(packing.n)
        mine = permuted(res.packing, back)
        residual = ContactNetwork.from_packing(mine).residual  # summed in the caller's order
        mine = mine.with_state(mine.positions, mine.angles, residual=residual)
        return replace(res, packing=mine, residual=residual,
                       seconds=time.perf_counter() - start)
    hooks = _grain_hooks(packing)
    floor_abs = _floor_force(packing)
    opts = {"dt_max": dt_max, "alpha0": alpha0, "n_delay": n_delay, "patience": patience,
            "energy_floor": energy_floor, "floor_abs": floor_abs,
            "skin": _safe_skin(packing, skin)}
    everyone = np.ones(packing.n, dtype=np.bool_)
    current = packing
    steps, newton_steps, code = 0, 0, _MAX_STEPS
    switch = max(tol, newton_switch) if newton else tol
    while steps < max_steps:
        code, taken, current = _run_fire(current, hooks, everyone, switch, max_steps - steps,
                                         opts)
        steps += taken
        if code == _ZERO_ENERGY:
            break
        # Rattlers still pressing on the network would spoil the network's Newton step.
        current, taken = _relax_rattlers(current, hooks, tol, max_steps - steps, opts)
        steps += taken
        net = ContactNetwork.from_packing(current)
        res = net.residual
        if newton and res > tol:
            current, res, acc = _newton_polish(current, hooks, tol, max_iter=12)
            newton_steps += acc
            net = ContactNetwork.from_packing(current) if acc else net
        mean_f = float(net.force.mean()) if net.n_contacts else 0.0
        if res <= max(tol, floor_abs / mean_f if mean_f > 0 else tol):
            break  # at tol, or at the floor estimate (one more FIRE round may still help)
        if code != _CONVERGED or switch <= 0.01 * tol:
            break  # FIRE stalled or out of budget, and Newton cannot go lower
        # FIRE's all-grain residual can sit below the network's: tighten, even below tol.
        switch = max(0.01 * tol, 0.1 * min(switch, res))
    if code != _ZERO_ENERGY:
        current, taken = _relax_rattlers(current, hooks, tol, max_steps - steps, opts)
        steps += taken
    net = ContactNetwork.from_packing(current)
    residual = net.residual
    energy, _ = energy_and_forces(current, skin)
    mean_f = float(net.force.mean()) if net.n_contacts else 0.0
    if code == _ZERO_ENERGY:
        status = "zero_energy"
    elif residual <= tol:
        status = "converged"
    elif mean_f > 0 and residual <= 3.0 * floor_abs / mean_f:
        status = "floor"
    else:
        status = "max_steps" if code == _MAX_STEPS else "stagnated"
    converged = status in ("zero_energy", "converged")
    current = current.with_state(current.positions, current.angles, residual=residual)
    result = MinimizeResult(current, steps, residual, energy, time.perf_counter() - start,
                            converged, status, newton_steps)
    if strict and not converged:
        raise ConvergenceError(
            f"minimize stopped ({status}) at residual {residual:.3g} > tol {tol:.3g}"
            f" after {steps} FIRE steps")
    return result


def minimize_ellipses(packing: Packing, **options) -> MinimizeResult:
    """:func:`minimize` for an ellipse packing (kept for the callers of the former ellipse
    minimiser); ``options`` are those of :func:`minimize`.

    Raises
    ------
    InvalidPackingError
        ``packing`` is not an ellipse packing.

    Examples
    --------
    >>> p = Packing([[1.0, 2.0], [2.0, 2.0]], [0.5, 0.5], [5.0, 5.0],
    ...             aspect_ratios=[1.5, 1.5], angles=[0.0, 1.0])
    >>> r = minimize_ellipses(p)
    >>> r.converged, r.status, r.energy
    (True, 'zero_energy', 0.0)
    """
    require_grains(packing, Ellipses, "the ellipse minimiser")
    return minimize(packing, **options)
