"""``hit-and-run``: random directions in the rounded null space (the robust fallback).

One step: ``z ~ N(0, I_dn)`` (an isotropic direction in the rounded coordinates ``y``), the
force-space direction ``v = W z`` (O(n dn)), the chord ``{t : f + t v >= 0}`` (O(n)) and
``t`` uniform on it. Like :mod:`rigidpts.sampling.chr` it is exactly uniform (the line
through the current point is chosen independently of the point on it, and the new point is
uniform on the chord), has no step size and rejects nothing; it costs ``dn`` times more per
step than CHRR but mixes in fewer steps when the rounding is poor.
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
from rigidpts.sampling.polytope import Polytope

__all__ = ["HitAndRun", "hit_and_run_reference"]


@njit(cache=True)
def _hr_chain(f, y, acc, since, bacc, bpos, nout, Wt, W, x, f0, consts, refresh, block_len, u,
              out_mean, out_sq, snap_y, snap_f, gw, hw, qc, biased, stream):
    dn, n = Wt.shape
    obs = np.zeros(N_OBS)
    v = np.zeros(n)
    _observe(acc, consts, obs)
    for s in range(u.shape[0]):
        v[:] = 0.0
        for k in range(dn):
            zk = u[s, k]
            for i in range(n):
                v[i] += zk * Wt[k, i]
        lo = -np.inf
        hi = np.inf
        fv = 0.0
        f0v = 0.0
        v2 = 0.0
        vs = 0.0
        for i in range(n):
            vi = v[i]
            fv += f[i] * vi
            f0v += f0[i] * vi
            v2 += vi * vi
            vs += vi
            if vi > 0.0:
                r = -f[i] / vi
                if r > lo:
                    lo = r
            elif vi < 0.0:
                r = -f[i] / vi
                if r < hi:
                    hi = r
        if lo == -np.inf or hi == np.inf:
            return ERR_UNBOUNDED
        if hi < lo:
            hi = lo
        if biased:  # g.v = z.(W^T g) and (f - h).v = f.v - z.(W^T h): O(dn)
            gv = 0.0
            hv = 0.0
            for k in range(dn):
                gv += u[s, k] * gw[k]
                hv += u[s, k] * hw[k]
            t = _biased_step(lo, hi, gv + 2.0 * qc * (fv - hv), qc * v2, u[s, dn], stream)
        else:
            t = lo + u[s, dn] * (hi - lo)
        for i in range(n):
            w = f[i] + t * v[i]
            f[i] = w if w > 0.0 else 0.0
        for k in range(dn):
            y[k] += t * u[s, k]
        _move_sums(acc, t, fv, f0v, v2, vs)
        _close_step(f, y, W, x, f0, acc, since, refresh, consts, obs, bacc, bpos, nout,
                    block_len, out_mean, out_sq, snap_y, snap_f)
    return 0


@njit(cache=True)
def _hr_serial(F, Y, ACC, SINCE, BACC, BPOS, NOUT, Wt, W, x, f0, consts, refresh, block_len,
               U, OUT_MEAN, OUT_SQ, SNAP_Y, SNAP_F, gw, hw, qc, biased, STREAMS):
    err = 0
    for c in range(F.shape[0]):
        e = _hr_chain(F[c], Y[c], ACC[c], SINCE[c:c + 1], BACC[c], BPOS[c:c + 1],
                      NOUT[c:c + 1], Wt, W, x, f0, consts, refresh, block_len, U[c],
                      OUT_MEAN[c], OUT_SQ[c], SNAP_Y[c], SNAP_F[c], gw, hw, qc, biased,
                      STREAMS[c])
        err = max(err, e)
    return err


@njit(cache=True, parallel=True)
def _hr_parallel(F, Y, ACC, SINCE, BACC, BPOS, NOUT, Wt, W, x, f0, consts, refresh,
                 block_len, U, OUT_MEAN, OUT_SQ, SNAP_Y, SNAP_F, gw, hw, qc, biased, STREAMS):
    errs = np.zeros(F.shape[0], dtype=np.int64)
    for c in prange(F.shape[0]):
        errs[c] = _hr_chain(F[c], Y[c], ACC[c], SINCE[c:c + 1], BACC[c], BPOS[c:c + 1],
                            NOUT[c:c + 1], Wt, W, x, f0, consts, refresh, block_len, U[c],
                            OUT_MEAN[c], OUT_SQ[c], SNAP_Y[c], SNAP_F[c], gw, hw, qc,
                            biased, STREAMS[c])
    return errs.max()


class HitAndRun(Engine):
    """``K`` hit-and-run chains with isotropic directions in the rounded coordinates."""

    name = "hit-and-run"
    method = "hit-and-run"

    def __init__(self, poly, rounding, y0, rngs, **kw):
        super().__init__(poly, rounding, y0, rngs, **kw)
        self.Wt = np.ascontiguousarray(self.W.T)
        self.randoms_per_step = poly.dn + 1
        self.gw = self.Wt @ self.g
        self.hw = self.Wt @ self.h

    _draw = Engine._draw_directions

    def _kernel(self, n_steps, block_len, u, nout, out_mean, out_sq, snap_y, snap_f) -> int:
        fn = _hr_parallel if self.parallel else _hr_serial
        return int(fn(self.F, self.Y, self.acc, self.since, self.bacc, self.bpos, nout,
                      self.Wt, self.W, self.x, self.f0, self.consts, self.refresh,
                      block_len, u, out_mean, out_sq, snap_y, snap_f, self.gw, self.hw,
                      self.qc, self.biased, self.streams))


def hit_and_run_reference(poly: Polytope, W: NDArray, y: NDArray,
                          u: NDArray) -> tuple[NDArray, NDArray]:
    """Plain NumPy hit-and-run for one chain (tests): ``u`` (steps, dn + 1) = normals, uniform.

    Examples
    --------
    >>> from rigidpts.sampling.polytope import prepare_polytope
    >>> p = prepare_polytope(np.ones((1, 3)), [1.0])
    >>> rng = np.random.default_rng(0)
    >>> u = np.column_stack([rng.normal(size=(20, 2)), rng.random(20)])
    >>> y, obs = hit_and_run_reference(p, p.G, np.zeros(2), u)
    >>> bool(np.all(p.x + p.G @ y >= -1e-12))
    True
    """
    y = np.array(y, dtype=float)
    dn = W.shape[1]
    out = np.zeros((len(u), N_OBS))
    f = poly.x + W @ y
    for s, us in enumerate(u):
        z = us[:dn]
        v = W @ z
        pos, neg = v > 0, v < 0
        lo = np.max(-f[pos] / v[pos]) if pos.any() else -np.inf
        hi = np.min(-f[neg] / v[neg]) if neg.any() else np.inf
        t = lo + us[dn] * (max(hi, lo) - lo)
        y += t * z
        f = np.maximum(f + t * v, 0.0)
        out[s] = observe_reference(f, poly)
    return y, out
