"""``chr``: coordinate hit-and-run in rounded null-space coordinates (CHRR).

One step of one chain, with ``w_k = G T e_k`` the k-th rounded direction (column of ``W``):

1. pick ``k`` uniformly in ``0..dn-1``;
2. the chord ``{t : f + t w_k >= 0} = [lo, hi]`` with ``lo = max_{w_ki > 0} -f_i / w_ki`` and
   ``hi = min_{w_ki < 0} -f_i / w_ki``: one O(n) pass over the current forces (the
   reciprocals ``-1 / w_ki`` are precomputed);
3. ``t`` uniform in ``[lo, hi]``; ``f += t w_k`` and ``y_k += t``.

*Why it is exactly uniform.* For a fixed line the uniform density on the polytope, restricted
to the line, is uniform on the chord, and step 3 draws from exactly that conditional; the
line is chosen by ``k`` alone, with the same probability from every point on it. The kernel
is therefore reversible with respect to the uniform measure in ``y`` (a Gibbs sampler), and
``c = T y`` is linear with constant Jacobian, so the measure is uniform in ``f`` too. ``T``
is fixed before the run (learned in a discarded pilot), so there is no adaptation to
break this. There is no step size and nothing is rejected.

The observables are updated in O(1) from ``f.w_k = q_k`` with ``q = W^T f`` kept up to
date in O(dn) per step through the Gram matrix ``W^T W``, and precomputed ``f0.w_k`` and
``sum_i w_ki``; contacts whose force is the same in every network (zero rows of ``G``) are
left out of the loops. Every ``refresh`` steps the chain is
re-projected, ``f = x + W y``, which removes the round-off drift of the incremental updates
and keeps ``A f = b`` to machine precision.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from rigidpts.sampling._kernels import (
    ERR_UNBOUNDED,
    N_OBS,
    Engine,
    _biased_step,
    _close_step,
    _move_sums,
    _observe,
    observe_reference,
)
from rigidpts.sampling.polytope import Polytope, Rounding

__all__ = ["CoordinateHitAndRun", "chr_reference"]


FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}  # no nnan/ninf: sentinels stay finite
BIG = 1e300


@njit(cache=True, fastmath=FASTMATH)
def _chord(f, ninv_k):
    """``[lo, hi]`` of ``{t : f + t w >= 0}`` from ``ninv_k = -1/w`` (0 where ``w = 0``).

    ``r = f_i ninv_i`` bounds ``t`` from below where ``w_i > 0`` and from above where
    ``w_i < 0``. Four independent accumulators let the CPU overlap the max/min chains."""
    n = f.shape[0]
    m4 = n - n % 4
    lo0 = lo1 = lo2 = lo3 = -BIG
    hi0 = hi1 = hi2 = hi3 = BIG
    for i in range(0, m4, 4):
        a0 = ninv_k[i]
        a1 = ninv_k[i + 1]
        a2 = ninv_k[i + 2]
        a3 = ninv_k[i + 3]
        r0 = f[i] * a0
        r1 = f[i + 1] * a1
        r2 = f[i + 2] * a2
        r3 = f[i + 3] * a3
        lo0 = max(lo0, r0 if a0 < 0.0 else -BIG)
        hi0 = min(hi0, r0 if a0 > 0.0 else BIG)
        lo1 = max(lo1, r1 if a1 < 0.0 else -BIG)
        hi1 = min(hi1, r1 if a1 > 0.0 else BIG)
        lo2 = max(lo2, r2 if a2 < 0.0 else -BIG)
        hi2 = min(hi2, r2 if a2 > 0.0 else BIG)
        lo3 = max(lo3, r3 if a3 < 0.0 else -BIG)
        hi3 = min(hi3, r3 if a3 > 0.0 else BIG)
    for i in range(m4, n):
        a0 = ninv_k[i]
        r0 = f[i] * a0
        lo0 = max(lo0, r0 if a0 < 0.0 else -BIG)
        hi0 = min(hi0, r0 if a0 > 0.0 else BIG)
    return max(max(lo0, lo1), max(lo2, lo3)), min(min(hi0, hi1), min(hi2, hi3))


@njit(cache=True)
def _project_q(f, Wt, q):
    """``q = W^T f``: with it ``f . w_k = q_k`` costs O(1)."""
    for k in range(Wt.shape[0]):
        v = 0.0
        for i in range(f.shape[0]):
            v += Wt[k, i] * f[i]
        q[k] = v


@njit(cache=True)
def _chr_chain(f, y, q, acc, since, bacc, bpos, nout, Wt, ninv, W, M, x, f0, f0w, wsum,
               consts, refresh, block_len, u, out_mean, out_sq, snap_y, snap_f, gw, hw, qc,
               biased, stream):
    n = f.shape[0]
    dn = Wt.shape[0]
    obs = np.zeros(N_OBS)
    _observe(acc, consts, obs)
    for s in range(u.shape[0]):
        k = int(u[s, 0] * dn)
        if k >= dn:
            k = dn - 1
        lo, hi = _chord(f, ninv[k])
        if lo <= -BIG or hi >= BIG:
            return ERR_UNBOUNDED
        if hi < lo:  # the point sits on a face to round-off: do not move
            hi = lo
        if biased:  # log p(f + t w_k) = -t (g.w_k + 2 qc (f - h).w_k) - t^2 qc |w_k|^2
            t = _biased_step(lo, hi, gw[k] + 2.0 * qc * (q[k] - hw[k]), qc * M[k, k],
                             u[s, 1], stream)
        else:
            t = lo + u[s, 1] * (hi - lo)
        for i in range(n):
            v = f[i] + t * Wt[k, i]
            f[i] = v if v > 0.0 else 0.0
        y[k] += t
        _move_sums(acc, t, q[k], f0w[k], M[k, k], wsum[k])
        for j in range(dn):
            q[j] += t * M[j, k]
        if _close_step(f, y, W, x, f0, acc, since, refresh, consts, obs, bacc, bpos, nout,
                       block_len, out_mean, out_sq, snap_y, snap_f):
            _project_q(f, Wt, q)
    return 0


@njit(cache=True)
def _chr_serial(F, Y, Q, ACC, SINCE, BACC, BPOS, NOUT, Wt, ninv, W, M, x, f0, f0w, wsum,
                consts, refresh, block_len, U, OUT_MEAN, OUT_SQ, SNAP_Y, SNAP_F, gw, hw, qc,
                biased, STREAMS):
    err = 0
    for c in range(F.shape[0]):
        e = _chr_chain(F[c], Y[c], Q[c], ACC[c], SINCE[c:c + 1], BACC[c], BPOS[c:c + 1],
                       NOUT[c:c + 1], Wt, ninv, W, M, x, f0, f0w, wsum, consts, refresh,
                       block_len, U[c], OUT_MEAN[c], OUT_SQ[c], SNAP_Y[c], SNAP_F[c], gw, hw,
                       qc, biased, STREAMS[c])
        err = max(err, e)
    return err


@njit(cache=True, parallel=True)
def _chr_parallel(F, Y, Q, ACC, SINCE, BACC, BPOS, NOUT, Wt, ninv, W, M, x, f0, f0w, wsum,
                  consts, refresh, block_len, U, OUT_MEAN, OUT_SQ, SNAP_Y, SNAP_F, gw, hw, qc,
                  biased, STREAMS):
    errs = np.zeros(F.shape[0], dtype=np.int64)
    for c in prange(F.shape[0]):
        errs[c] = _chr_chain(F[c], Y[c], Q[c], ACC[c], SINCE[c:c + 1], BACC[c],
                             BPOS[c:c + 1], NOUT[c:c + 1], Wt, ninv, W, M, x, f0, f0w, wsum,
                             consts, refresh, block_len, U[c], OUT_MEAN[c], OUT_SQ[c],
                             SNAP_Y[c], SNAP_F[c], gw, hw, qc, biased, STREAMS[c])
    return errs.max()


def _reciprocals(Wt: NDArray) -> NDArray:
    with np.errstate(divide="ignore"):
        out = -1.0 / Wt
    out[Wt == 0.0] = 0.0  # zero entries do not bound the chord
    return out


class CoordinateHitAndRun(Engine):
    """``K`` CHRR chains (see the module docstring)."""

    name = "chr"
    method = "chr"
    auto_from = 0  # "auto" below the billiard's dimension, and under a quadratic bias
    randoms_per_step = 2

    @classmethod
    def start_block(cls, dn: int) -> int:
        """One sweep (``dn`` coordinate steps) per record at the start."""
        return max(1, dn)

    def __init__(self, poly: Polytope, rounding: Rounding, y0: NDArray, rngs: list, **kw):
        super().__init__(poly, rounding, y0, rngs, **kw)
        self.Wt = np.ascontiguousarray(self.W.T)
        self.ninv = _reciprocals(self.Wt)
        self.M = np.ascontiguousarray(self.Wt @ self.W)
        self.f0w = self.Wt @ self.f0
        self.wsum = self.Wt.sum(axis=1)
        self.Q = np.ascontiguousarray(self.F @ self.W)
        self.gw = self.Wt @ self.g  # the bias along each rounded direction
        self.hw = self.Wt @ self.h

    def _kernel(self, n_steps, block_len, u, nout, out_mean, out_sq, snap_y, snap_f) -> int:
        fn = _chr_parallel if self.parallel else _chr_serial
        return int(fn(self.F, self.Y, self.Q, self.acc, self.since, self.bacc, self.bpos, nout,
                      self.Wt, self.ninv, self.W, self.M, self.x, self.f0, self.f0w,
                      self.wsum, self.consts, self.refresh, block_len, u, out_mean, out_sq,
                      snap_y, snap_f, self.gw, self.hw, self.qc, self.biased,
                      self.streams))


def chr_reference(poly: Polytope, W: NDArray, y: NDArray, u: NDArray) -> tuple[NDArray, NDArray]:
    """Plain NumPy CHRR for one chain (tests): ``u`` (steps, 2) uniforms as in the kernel.

    Returns the final ``y`` and the observables of every state, shape (steps, 4), each
    computed from scratch from ``f = x + W y``.

    Examples
    --------
    >>> from rigidpts.sampling.polytope import prepare_polytope
    >>> p = prepare_polytope(np.ones((1, 3)), [1.0])
    >>> y, obs = chr_reference(p, p.G, np.zeros(2), np.random.default_rng(0).random((50, 2)))
    >>> bool(np.all(p.x + p.G @ y >= 0)), obs.shape
    (True, (50, 4))
    """
    y = np.array(y, dtype=float)
    dn = W.shape[1]
    out = np.zeros((len(u), N_OBS))
    f = poly.x + W @ y
    for s, (uk, ut) in enumerate(u):
        k = min(int(uk * dn), dn - 1)
        w = W[:, k]
        pos, neg = w > 0, w < 0
        lo = np.max(-f[pos] / w[pos]) if pos.any() else -np.inf
        hi = np.min(-f[neg] / w[neg]) if neg.any() else np.inf
        t = lo + ut * (max(hi, lo) - lo)
        y[k] += t
        f = np.maximum(f + t * w, 0.0)
        out[s] = observe_reference(f, poly)
    return y, out
