"""``random-walk``: the paper's sampler, faithfully (Mailman & Chakraborty, after McNamara).

``f = f0 + G c`` with ``G`` the orthonormal null-space basis. Each step adds independent
uniform increments in ``[-step, step]`` to *every* coefficient ``c_j`` (``step = 0.05`` in
units of the mean contact force by default); a proposal with any negative force is rejected
and the current network is counted again. The walk starts at ``f0``.

Under a biased measure (:mod:`rigidpts.sampling.bias`) a proposal inside the polytope is
accepted with probability ``min(1, p(f') / p(f))`` (Metropolis, one extra uniform per step).

This is a Metropolis random walk with a symmetric proposal, so its stationary measure is the
uniform one, but every step costs O(n dn) (the product ``G du``) and its steps are tiny
compared with the polytope: the integrated autocorrelation time of ``C(R)`` is of order
``10^4`` steps already at ``dn ~ 35`` (docs/sampling.md has the measurements), and a
run of ``3 x 10^5`` steps from ``f0`` is still biased towards ``C = 1``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from rigidpts.sampling._kernels import N_OBS, Engine, _close_step, _observe, _sums
from rigidpts.sampling.polytope import Polytope, Rounding

__all__ = ["RandomWalk", "random_walk_reference", "DEFAULT_STEP"]

DEFAULT_STEP = 0.05


@njit(cache=True)
def _rw_chain(f, y, acc, since, bacc, bpos, nout, accepted, G, x, f0, consts, step, refresh,
              block_len, u, out_mean, out_sq, snap_y, snap_f, g, h, qc, biased):
    n, dn = G.shape
    obs = np.zeros(N_OBS)
    du = np.zeros(dn)
    prop = np.zeros(n)
    _observe(acc, consts, obs)
    for s in range(u.shape[0]):
        for j in range(dn):
            du[j] = step * (2.0 * u[s, j] - 1.0)
        ok = True
        dlog = 0.0  # log p(proposal) - log p(current) of a biased measure
        for i in range(n):
            v = f[i]
            for j in range(dn):
                v += G[i, j] * du[j]
            if v < 0.0:
                ok = False  # rejected: stop computing, the current state counts again
                break
            prop[i] = v
            if biased:
                a = v - h[i]
                b = f[i] - h[i]
                dlog -= g[i] * (v - f[i]) + qc * (a * a - b * b)
        if ok and biased and dlog < 0.0:
            ok = np.log(u[s, dn]) < dlog  # Metropolis: accept with probability p'/p
        if ok:
            accepted[0] += 1
            f[:] = prop
            _sums(f, f0, acc)
            for j in range(dn):
                y[j] += du[j]
            _observe(acc, consts, obs)
        _close_step(f, y, G, x, f0, acc, since, refresh, consts, obs, bacc, bpos, nout,
                    block_len, out_mean, out_sq, snap_y, snap_f)
    return 0


@njit(cache=True)
def _rw_serial(F, Y, ACC, SINCE, BACC, BPOS, NOUT, ACCEPTED, G, x, f0, consts, step, refresh,
               block_len, U, OUT_MEAN, OUT_SQ, SNAP_Y, SNAP_F, g, h, qc, biased):
    for c in range(F.shape[0]):
        _rw_chain(F[c], Y[c], ACC[c], SINCE[c:c + 1], BACC[c], BPOS[c:c + 1], NOUT[c:c + 1],
                  ACCEPTED[c:c + 1], G, x, f0, consts, step, refresh, block_len, U[c],
                  OUT_MEAN[c], OUT_SQ[c], SNAP_Y[c], SNAP_F[c], g, h, qc, biased)
    return 0


@njit(cache=True, parallel=True)
def _rw_parallel(F, Y, ACC, SINCE, BACC, BPOS, NOUT, ACCEPTED, G, x, f0, consts, step,
                 refresh, block_len, U, OUT_MEAN, OUT_SQ, SNAP_Y, SNAP_F, g, h, qc, biased):
    for c in prange(F.shape[0]):
        _rw_chain(F[c], Y[c], ACC[c], SINCE[c:c + 1], BACC[c], BPOS[c:c + 1], NOUT[c:c + 1],
                  ACCEPTED[c:c + 1], G, x, f0, consts, step, refresh, block_len, U[c],
                  OUT_MEAN[c], OUT_SQ[c], SNAP_Y[c], SNAP_F[c], g, h, qc, biased)
    return 0


class RandomWalk(Engine):
    """``K`` chains of the paper's walk; ``step`` is in units of the mean contact force."""

    name = "random-walk"
    method = "random-walk"
    rounds = False  # the orthonormal basis from f0, and the chains start at f0
    options = ("step",)
    reports_acceptance = True

    @classmethod
    def start_block(cls, dn: int) -> int:
        """16 steps per record at the start (a Metropolis step moves little)."""
        return 16

    def __init__(self, poly: Polytope, rounding: Rounding, y0: NDArray, rngs: list, *,
                 step: float = DEFAULT_STEP, **kw):
        super().__init__(poly, Rounding.identity(poly.G), y0, rngs, **kw)
        if not (np.isfinite(step) and step > 0):
            raise ValueError(f"step must be a positive number, got {step}")
        self.step = float(step)
        self.abs_step = self.step * poly.scale
        self.randoms_per_step = poly.dn + (1 if self.biased else 0)  # + the Metropolis test

    def _kernel(self, n_steps, block_len, u, nout, out_mean, out_sq, snap_y, snap_f) -> int:
        fn = _rw_parallel if self.parallel else _rw_serial
        fn(self.F, self.Y, self.acc, self.since, self.bacc, self.bpos, nout, self.accepted,
           self.W, self.x, self.f0, self.consts, self.abs_step, self.refresh, block_len, u,
           out_mean, out_sq, snap_y, snap_f, self.g, self.h, self.qc, self.biased)
        return 0


def random_walk_reference(poly: Polytope, c: NDArray, u: NDArray,
                          step: float = DEFAULT_STEP) -> tuple[NDArray, NDArray, int]:
    """Plain NumPy walk for one chain (tests): ``u`` (steps, dn) uniforms as in the kernel.

    Returns the final coefficients, the observables of every state (steps, 4) and the number
    of accepted steps.

    Examples
    --------
    >>> from rigidpts.sampling.polytope import prepare_polytope
    >>> p = prepare_polytope(np.ones((1, 3)), [1.0], [0.3, 0.3, 0.4])
    >>> c, obs, acc = random_walk_reference(p, np.zeros(2), np.full((10, 2), 0.5))
    >>> c.tolist(), round(float(obs[-1, 0]), 12), acc    # zero increments: f0 forever, C = 1
    ([0.0, 0.0], 1.0, 10)
    """
    from rigidpts.sampling._kernels import observe_reference

    c = np.array(c, dtype=float)
    out = np.zeros((len(u), N_OBS))
    f = poly.x + poly.G @ c
    obs = observe_reference(f, poly)
    accepted = 0
    for s, us in enumerate(u):
        du = step * poly.scale * (2.0 * us - 1.0)
        p = f + poly.G @ du
        if np.all(p >= 0):
            f, c, accepted = p, c + du, accepted + 1
            obs = observe_reference(f, poly)
        out[s] = obs
    return c, out, accepted
