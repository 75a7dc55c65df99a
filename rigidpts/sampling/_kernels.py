"""Shared pieces of the three samplers: per-state observables, block records, re-projection,
and the :class:`Engine` that drives ``K`` chains through a numba kernel.

State of one chain: face forces ``f`` (n_free), rounded coordinates ``y`` (dn) with
``f = x + W y``, and the running sums ``acc = (f0.f, f.f, |f - f0|^2, sum f)`` from which the
observables follow in O(1):

- ``C = f0.f / (|f0| |f|)``
- ``eta^2 = |f - f0|^2`` (plus the constant ``|f0|^2`` on implicit zeros)
- ``eta = sqrt(eta^2)``
- ``[f] = sum f / n`` (the mean force per contact of this network)

Records are block means of ``block_len`` consecutive states of each observable and of its
square (the latter gives the per-state variance, hence an ESS in states whatever the block
length). Random numbers are drawn in Python from one ``numpy.random.Generator`` per chain
and handed to the kernels, so a chain's path depends only on its seed, not on threads or
on how a run is cut into calls. Kernel calls are *slices* whose length follows from the
measured cost per step (:mod:`rigidpts.sampling.slicing`), so that a deadline is kept
however slow one step is.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from rigidpts.errors import ConsistencyError
from rigidpts.sampling.polytope import Polytope, Rounding
from rigidpts.sampling.slicing import Slicer
from rigidpts.sampling.truncated import truncated_exponential, truncated_normal_stream

__all__ = ["OBSERVABLES", "Blocks", "Engine", "FaceBias", "uniform_streams"]

OBSERVABLES = ("C", "eta", "eta2", "mean_force")
N_OBS = len(OBSERVABLES)
MAX_BUFFER = 1 << 21  # random doubles per chain per kernel call (16 MB)

ERR_UNBOUNDED = 1
ACTIVE_ROW = 1e-12  # rows of W below this (relative) are round-off of a zero row


@njit(cache=True)
def _observe(acc, consts, obs):
    """Observables from the running sums of the moving forces plus the constant parts.

    consts = (|f0|, |f - f0|^2 const, n, f0.f const, f.f const, sum f const)."""
    ff = acc[1] + consts[4]
    if ff < 0.0:
        ff = 0.0
    denom = consts[0] * np.sqrt(ff)
    obs[0] = (acc[0] + consts[3]) / denom if denom > 0.0 else 1.0
    e2 = acc[2] + consts[1]
    if e2 < 0.0:
        e2 = 0.0
    obs[2] = e2
    obs[1] = np.sqrt(e2)
    obs[3] = (acc[3] + consts[5]) / consts[2]


@njit(cache=True)
def _record(obs, bacc, bpos, nout, block_len, out_mean, out_sq, snap_y, snap_f, y, f):
    """Add one state to the current block; close the block when it is full."""
    for j in range(obs.shape[0]):
        bacc[j] += obs[j]
        bacc[obs.shape[0] + j] += obs[j] * obs[j]
    bpos[0] += 1
    if bpos[0] == block_len:
        b = nout[0]
        for j in range(obs.shape[0]):
            out_mean[b, j] = bacc[j] / block_len
            out_sq[b, j] = bacc[obs.shape[0] + j] / block_len
            bacc[j] = 0.0
            bacc[obs.shape[0] + j] = 0.0
        if snap_y.shape[0] > 0:
            snap_y[b, :] = y
        if snap_f.shape[0] > 0:
            snap_f[b, :] = f
        bpos[0] = 0
        nout[0] = b + 1


@njit(cache=True)
def _sums(f, f0, acc):
    """The running sums from scratch: ``acc = (f0.f, f.f, |f - f0|^2, sum f)``.

    The one place they are computed in full: after a re-projection and after an accepted
    random-walk step (every other move updates them with :func:`_move_sums`)."""
    d0 = 0.0
    ff = 0.0
    e2 = 0.0
    s = 0.0
    for i in range(f.shape[0]):
        v = f[i]
        d0 += f0[i] * v
        ff += v * v
        d = v - f0[i]
        e2 += d * d
        s += v
    acc[0] = d0
    acc[1] = ff
    acc[2] = e2
    acc[3] = s


@njit(cache=True)
def _move_sums(acc, t, fv, f0v, v2, vs):
    """Exact update of the running sums for the move ``f -> f + t v``.

    ``fv = f.v`` (before the move), ``f0v = f0.v``, ``v2 = v.v`` and ``vs = sum v``: then
    ``f0.f += t f0v``, ``|f|^2 += 2 t fv + t^2 v2``, ``|f - f0|^2 += 2 t (fv - f0v) + t^2 v2``
    and ``sum f += t vs``. Shared by ``chr`` (a rounded coordinate direction) and
    ``hit-and-run`` (a random direction)."""
    acc[0] += t * f0v
    acc[1] += 2.0 * t * fv + t * t * v2
    acc[2] += 2.0 * t * (fv - f0v) + t * t * v2
    acc[3] += t * vs


@njit(cache=True)
def _refresh(f, y, W, x, f0, acc):
    """Re-project: ``f = x + W y`` exactly (stops round-off drift off ``A f = b``), clip at 0,
    and recompute the running sums from scratch."""
    n, dn = W.shape
    for i in range(n):
        v = x[i]
        for k in range(dn):
            v += W[i, k] * y[k]
        f[i] = v if v > 0.0 else 0.0
    _sums(f, f0, acc)


@njit(cache=True)
def _close_step(f, y, W, x, f0, acc, since, refresh, consts, obs, bacc, bpos, nout,
                block_len, out_mean, out_sq, snap_y, snap_f):
    """End of one step of any walk: count it, re-project every ``refresh`` steps
    (:func:`_refresh`), observe and record the state. Returns whether it re-projected."""
    since[0] += 1
    refreshed = since[0] >= refresh
    if refreshed:
        _refresh(f, y, W, x, f0, acc)
        since[0] = 0
    _observe(acc, consts, obs)
    _record(obs, bacc, bpos, nout, block_len, out_mean, out_sq, snap_y, snap_f, y, f)
    return refreshed


@njit(cache=True)
def _biased_step(lo, hi, lin, quad, u, state):
    """An exact draw of ``t`` on ``[lo, hi]`` with density ``∝ exp(-lin t - quad t^2)``.

    The conditional of a biased measure on a chord (``quad >= 0``): a truncated exponential
    drawn from the uniform ``u``, or for ``quad > 0`` a truncated normal with mean
    ``-lin / (2 quad)`` and sd ``1 / sqrt(2 quad)`` (its proposals come from the chain's
    SplitMix64 stream ``state``, :attr:`Engine.streams`, read in order whatever the slices).
    A ``quad`` so
    small that the sd overflows changes the log density by less than ``1e-300 (hi-lo)^2``
    on the chord: it is dropped."""
    if quad > 0.0:
        sd = 1.0 / np.sqrt(2.0 * quad)
        if np.isfinite(sd):
            return truncated_normal_stream(-lin / (2.0 * quad), sd, lo, hi, state)
    return truncated_exponential(lin, lo, hi, u)


def observe_reference(f: NDArray, poly: Polytope) -> NDArray:
    """Plain NumPy observables of a face network ``f`` (reference for tests)."""
    full = poly.full(f)
    f0 = poly.reference
    c = f0 @ full / (np.linalg.norm(f0) * np.linalg.norm(full))
    e2 = np.sum((full - f0) ** 2)
    divisor = poly.n if poly.mean_divisor is None else poly.mean_divisor
    return np.array([c, np.sqrt(e2), e2, full.sum() / divisor])


@dataclass(frozen=True)
class FaceBias:
    """A biased measure on the face coordinates: ``log p(f) = -linear.f - quadratic
    |f - center|^2`` (a scalar ``quadratic >= 0``; arrays of length ``n_free``), from
    :func:`rigidpts.sampling.bias.face_bias`."""

    linear: NDArray[np.float64]
    quadratic: float
    center: NDArray[np.float64]


@dataclass
class Blocks:
    """Records of one advance: block means (K, nb, N_OBS) of observables and squares, and
    optional snapshots of ``y`` and ``f`` at block ends."""

    mean: NDArray[np.float64]
    sq: NDArray[np.float64]
    y: NDArray[np.float64] | None
    f: NDArray[np.float64] | None


def uniform_streams(rngs: list[np.random.Generator]) -> list[np.random.Generator]:
    """Per chain, the generator of the uniforms of a direction walk, seeded by one draw
    (``integers(0, 2**63)``) from the chain's own generator.

    Examples
    --------
    >>> a = uniform_streams([np.random.default_rng(5)])[0].random(3)
    >>> b = uniform_streams([np.random.default_rng(5)])[0].random(3)
    >>> bool(np.all(a == b))
    True
    """
    return [np.random.default_rng(int(g.integers(0, 2**63))) for g in rngs]


class Engine:
    """``K`` chains of one sampler on a prepared polytope with a fixed rounding.

    Subclasses set ``name``, ``randoms_per_step`` and implement :meth:`_kernel`, which runs
    every chain ``n_steps`` steps with the given random numbers ``u`` (K, n_steps, r).

    Capabilities (class attributes, read by the registry :mod:`rigidpts.sampling.engines`
    and the :class:`~rigidpts.sampling.sampler.Sampler`; no code tests an engine's name):

    ``method``
        The ``method=`` value this engine carries out (several engines may share one, each
        for the measures it takes: ``billiard`` is :class:`BilliardWalk` when flat and
        :class:`~rigidpts.sampling.hmc.ReflectiveHMC` under a linear bias).
    ``flat``, ``linear_bias``, ``quadratic_bias``
        The measures it samples (orders 0, 1, 2: :attr:`~rigidpts.sampling.bias.Bias.order`).
    ``rounds``
        It starts at the analytic centre with a rounding (``rounding=`` applies); False:
        the orthonormal basis from ``f0``.
    ``auto_from``
        The dimension from which ``method="auto"`` may pick it (None: never); ``auto`` takes
        the largest that fits.
    ``options``
        Sampler options passed to it as keywords (e.g. ``("step",)``).
    ``reports_acceptance``
        Its results report the acceptance rate (a Metropolis walk).
    ``gram_matrix``
        Its set-up computes the force-space Gram matrix ``W W^T`` (O(n^2 dn), in the set-up
        cost model :func:`~rigidpts.sampling.budget.estimate_setup`).
    :meth:`start_block`
        States per record at the start of a run.
    """

    name = "engine"
    method = "engine"
    flat = True
    linear_bias = True
    quadratic_bias = True
    rounds = True
    auto_from: int | None = None
    options: tuple[str, ...] = ()
    reports_acceptance = False
    gram_matrix = False

    @classmethod
    def takes(cls, order: int) -> bool:
        """Whether this engine samples a measure of ``order`` (0 flat, 1 linear, 2
        quadratic)."""
        return bool((cls.flat, cls.linear_bias, cls.quadratic_bias)[order])

    @classmethod
    def start_block(cls, dn: int) -> int:
        """States per record at the start of a run on a polytope of dimension ``dn``."""
        return 1

    def __init__(self, poly: Polytope, rounding: Rounding, y0: NDArray, rngs: list,
                 *, refresh: int | None = None, parallel: bool = False,
                 bias: FaceBias | None = None):
        if poly.dn == 0:
            raise ValueError("nothing to sample: the polytope is a single point (dn = 0)")
        self.poly = poly
        self.rounding = rounding
        self.rngs = rngs
        self.K = len(rngs)
        self.parallel = parallel
        n_free, dn = poly.G.shape
        self.refresh = int(refresh) if refresh else max(1000, 10 * dn)
        # contacts whose force is the same in every network (zero row of G, to round-off)
        # never bound a chord: they leave the loops and enter the observables as constants
        rows = np.linalg.norm(rounding.W, axis=1)
        self.act = np.flatnonzero(rows > ACTIVE_ROW * max(float(rows.max(initial=0.0)), 1e-300))
        fixed = np.setdiff1d(np.arange(n_free), self.act)
        self.W = np.ascontiguousarray(rounding.W[self.act])
        self.x = np.ascontiguousarray(poly.x[self.act])
        f0_free = poly.reference[poly.free]
        self.f0 = np.ascontiguousarray(f0_free[self.act])
        xf, f0f = poly.x[fixed], f0_free[fixed]
        self.consts = np.array([
            np.linalg.norm(poly.reference),
            float(np.sum(poly.reference[poly.zero] ** 2) + np.sum((xf - f0f) ** 2)),
            float(poly.n if poly.mean_divisor is None else poly.mean_divisor),
            float(f0f @ xf), float(xf @ xf), float(xf.sum())])
        order = 0 if bias is None else (2 if bias.quadratic > 0 else 1)
        if not self.takes(order):
            raise ValueError(f"{self.name} does not sample a measure of order {order} in f"
                             " (0 flat, 1 linear, 2 quadratic): see its capabilities")
        # the bias on the moving contacts (the fixed ones only add a constant to log p)
        self.biased = bias is not None
        self.g = np.zeros(len(self.act)) if bias is None else bias.linear[self.act].copy()
        self.h = np.zeros(len(self.act)) if bias is None else bias.center[self.act].copy()
        self.qc = 0.0 if bias is None else float(bias.quadratic)
        self.Y = np.array(np.broadcast_to(y0, (self.K, dn)), dtype=float)
        self.F = np.zeros((self.K, len(self.act)))
        self.acc = np.zeros((self.K, 4))
        for k in range(self.K):
            _refresh(self.F[k], self.Y[k], self.W, self.x, self.f0, self.acc[k])
        self.since = np.zeros(self.K, dtype=np.int64)
        self.bacc = np.zeros((self.K, 2 * N_OBS))
        self.bpos = np.zeros(self.K, dtype=np.int64)
        self.steps = 0
        self.accepted = np.zeros(self.K, dtype=np.int64)
        self.seconds = 0.0
        self.streams = self._chain_streams()
        self.slicer = Slicer()
        self.timed_out = False

    randoms_per_step = 1

    def _draw(self, n_steps: int) -> NDArray[np.float64]:
        r = self.randoms_per_step
        return np.stack([g.random((n_steps, r)) for g in self.rngs])

    def _chain_streams(self) -> NDArray[np.uint64]:
        """Per chain, the state (one ``uint64``) of the SplitMix64 stream of the truncated
        normal of a quadratic bias, seeded by one draw from the chain's generator when the
        engine is built (before any step, so at a place of the chain's stream that does not
        depend on the slices); zeros, and no draw, for the other measures, so that their
        streams are those of the flat walks."""
        if self.qc <= 0.0:
            return np.zeros((self.K, 1), dtype=np.uint64)
        return np.array([[g.integers(0, 2**63)] for g in self.rngs], dtype=np.uint64)

    def _draw_directions(self, n_steps: int) -> NDArray[np.float64]:
        """Per step ``dn`` standard normals (an isotropic direction) and one uniform: the
        draws of the walks that move along random directions (``_draw`` for them).

        The normals come from the chain's generator, the uniforms from a second generator
        seeded from it at the first draw (:func:`uniform_streams`): each stream is read in
        order, so a chain's path after ``S`` steps does not depend on how the steps were
        cut into calls (a timed run replays exactly with ``steps=S``)."""
        dn = self.poly.dn
        if getattr(self, "_uniform_rngs", None) is None:
            self._uniform_rngs = uniform_streams(self.rngs)
        out = np.empty((self.K, n_steps, dn + 1))
        for k, (g, h) in enumerate(zip(self.rngs, self._uniform_rngs, strict=True)):
            out[k, :, :dn] = g.standard_normal((n_steps, dn))
            out[k, :, dn] = h.random(n_steps)
        return out

    def advance(self, n_steps: int, block_len: int, keep_y: bool = False,
                keep_f: bool = False, *, deadline: float | None = None,
                stops: tuple[int, int] | None = None) -> Blocks:
        """Run every chain ``n_steps`` (a multiple of ``block_len``) steps; return the records.

        The steps run in slices (one kernel call each) whose length follows from the
        measured cost per step (:class:`~rigidpts.sampling.slicing.Slicer`); the slices
        never change the result.

        Parameters
        ----------
        deadline : float, optional
            A :func:`time.perf_counter` value: stop early, at a point allowed by ``stops``,
            once the next allowed point cannot be reached before it at the measured cost
            (:attr:`timed_out` is then True and the records are those of the steps run).
        stops : (int, int), optional
            ``(first, every)``: the step counts within this call where an early stop is
            allowed, ``first, first + every, ...`` (the sampler allows whole pairs of
            records, so that a timed run replays with ``steps=``). Default: every block.
        """
        if n_steps % block_len or np.any(self.bpos):
            raise ValueError("advance whole blocks only")
        nb = n_steps // block_len
        K, dn, n_act = self.K, self.poly.dn, len(self.act)
        out_mean = np.zeros((K, nb, N_OBS))
        out_sq = np.zeros((K, nb, N_OBS))
        snap_y = np.zeros((K, nb if keep_y else 0, dn))
        snap_f = np.zeros((K, nb if keep_f else 0, n_act))
        nout = np.zeros(K, dtype=np.int64)
        per_call = max(1, MAX_BUFFER // max(self.randoms_per_step, 1))
        first, every = stops if stops is not None else (0, block_len)
        self.timed_out = False
        done = 0
        while done < n_steps:
            limit = min(per_call, n_steps - done)
            left = None if deadline is None else deadline - time.perf_counter()
            m = 0
            if left is not None:
                to_stop = first - done if done <= first else -(done - first) % every
                if to_stop == 0:  # the run may stop here: can it reach the next such point?
                    if not self.slicer.fits(min(every, n_steps - done), left):
                        self.timed_out = True
                        break
                elif not self.slicer.fits(to_stop, left):
                    m = min(to_stop, limit)  # the deadline comes first: straight to that point
            if m == 0:
                m = self.slicer.next_length(limit, left)
            t0 = time.perf_counter()
            u = self._draw(m)
            err = self._kernel(m, block_len, u, nout, out_mean, out_sq, snap_y, snap_f)
            self.slicer.record(m, time.perf_counter() - t0)
            if err == ERR_UNBOUNDED:
                raise ConsistencyError("a chord of the polytope is unbounded: the force network"
                                       " ensemble {f >= 0 : A f = b} is not bounded")
            done += m
        self.steps += done
        if done < n_steps:  # stopped early, at a whole block
            nb = done // block_len
            out_mean, out_sq = out_mean[:, :nb], out_sq[:, :nb]
            snap_y, snap_f = snap_y[:, :nb], snap_f[:, :nb]
        return Blocks(out_mean, out_sq, snap_y if keep_y else None, snap_f if keep_f else None)

    def _kernel(self, n_steps, block_len, u, nout, out_mean, out_sq, snap_y, snap_f) -> int:
        raise NotImplementedError

    @property
    def coefficients(self) -> NDArray[np.float64]:
        """Null-space coefficients ``c = T y`` of the current states, shape (K, dn)."""
        return self.Y @ self.rounding.T.T

    def embed(self, f_active: NDArray) -> NDArray[np.float64]:
        """Networks on all ``n`` coordinates from moving forces (last axis ``n_active``)."""
        face = np.broadcast_to(self.poly.x, f_active.shape[:-1] + (self.poly.n_free,)).copy()
        face[..., self.act] = f_active
        return self.poly.full(face)

    def forces(self) -> NDArray[np.float64]:
        """Current networks on all ``n`` coordinates, shape (K, n)."""
        return self.embed(self.F)
