"""``bench_sampler.py --setup-cost``: time every stage of a sampler's set-up, fit the model.

Regions: whole systems and sub-squares at the box centre of packings with N = 300 .. 4096.
For each: the sparse path of a packing's region (exact pivots, projected null space:
``Sampler.from_system``), its centring and rounding with the chr engine (``start``), and,
where ``n <= DENSE_MAX``, the dense path of bare arrays (Gram eigh, SVD). The constants of
:mod:`rigidpts.sampling.budget` are fitted as medians of time / size over the regions where
each term dominates, with their range. One BLAS thread.
"""

from __future__ import annotations

import os
import time

import numpy as np

from rigidpts.network import ContactNetwork
from rigidpts.sampling import Sampler
from rigidpts.system import build_system

POINTS = ((300, 0.01), (300, 0.001), (900, 0.01), (900, 0.001), (900, 0.1), (1600, 0.01),
          (1600, 0.001), (4096, 0.01))
FRACTIONS = (0.6, 0.9, 1.01)  # region sides as fractions of max(L); above 1: whole system
DENSE_MAX = 3500              # contacts up to which the dense path is timed too


def dense_times(system) -> tuple[float, float]:
    """Seconds of the Gram eigh and of the SVD null space of the region's ``A``."""
    import scipy.linalg as sla
    import scipy.sparse as sp

    from rigidpts.rank.numeric import null_space

    a = sp.csr_matrix(system.A)
    t0 = time.perf_counter()
    gram = (a.T @ a).tocsr()
    bound = float(np.max(np.abs(gram).sum(axis=1)))
    sla.eigh(gram.toarray(), subset_by_value=(-np.inf, 1e-6 * bound), driver="evr",
             check_finite=False)
    t_eigh = time.perf_counter() - t0
    t0 = time.perf_counter()
    null_space(a)
    return t_eigh, time.perf_counter() - t0


def setup_cost(dense_packing) -> dict:
    """Every stage on every region of :data:`POINTS` x :data:`FRACTIONS`, and the fit."""
    Sampler.from_arrays(np.ones((1, 4)), [1.0], seed=0).run(steps=10)  # load the kernels
    points = []
    for n_grains, dphi in POINTS:
        p = dense_packing(n_grains, dphi)
        net = ContactNetwork(p)
        for frac in FRACTIONS:
            system = build_system(net, float(p.box.max()) * frac, p.box / 2)
            s = Sampler.from_system(system, "chr", seed=0, force=True)
            s._setup(None, True)
            poly = s.poly
            sec = poly.seconds
            sparse = sec.get("pivots", 0.0) + sec["null_space"]
            m, n = system.A.shape
            t_eigh, t_svd = dense_times(system) if n <= DENSE_MAX else (None, None)
            row = {"n_grains": n_grains, "dphi": dphi, "size": float(p.box.max()) * frac,
                   "m": int(m), "n": int(n), "dn": poly.dn,
                   "null_method": poly.rank.method if poly.rank else None,
                   "sparse": sparse, "start": s.setup_seconds - poly.setup_seconds,
                   "prep": sec["face"] + sec["interior"], "eigh": t_eigh, "svd": t_svd}
            points.append(row)
            dense = "" if t_eigh is None else f", dense eigh {t_eigh:.3f} s, svd {t_svd:.3f} s"
            print(f"  N={n_grains} dphi={dphi} R={row['size']:.1f}: m={m} n={n} dn={poly.dn}"
                  f" sparse {sparse:.3f} s, start {row['start']:.3f} s,"
                  f" prep {row['prep']:.3f} s{dense}", flush=True)

    def ratio(key, scale, keep):
        vals = [r[key] / scale(r) for r in points if keep(r) and r[key] is not None]
        return float(np.median(vals)), float(np.min(vals)), float(np.max(vals))

    big = lambda r: r["n"] >= 1000  # noqa: E731 - the cubic terms dominate only there
    fit = {"sparse_per_n15_dn": ratio("sparse", lambda r: r["n"] ** 1.5 * r["dn"],
                                      lambda r: r["dn"] >= 20),
           "start_per_ndn2": ratio("start", lambda r: r["n"] * r["dn"] ** 2,
                                   lambda r: r["dn"] >= 50),
           "eigh_per_n3": ratio("eigh", lambda r: r["n"] ** 3, big),
           "svd_per_mn2": ratio("svd", lambda r: r["m"] * r["n"] ** 2, big),
           "prep_per_n": ratio("prep", lambda r: r["n"], big)}
    for k, (med, lo, hi) in fit.items():
        print(f"  {k}: median {med:.3g} (min {lo:.3g}, max {hi:.3g})")
    return {"points": points, "fit_median_min_max": fit,
            "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS")}
