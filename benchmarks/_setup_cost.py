"""``bench_sampler.py --setup-cost``: time every stage of a sampler's set-up, fit the model.

Regions: squares (cubes) of side ``0.3, 0.5, 0.75 L`` at the box centre and the whole
system, of 2D packings with N = 300 .. 4096 (dphi = 0.01, 0.1) and 3D packings of N = 2048
(dphi = 0.01, 0.1; the packings of ``bench_sampler_large.py``). Each region runs in a fresh
interpreter (one BLAS thread, serial numba) and times the stages of a billiard walk's
set-up apart:

- ``prep``: the face check and the start point;
- ``null``: the exact pivots and the sparse projected null space (LU, ``2 dn`` solves, QR);
- ``start``: the analytic centre and the Dikin rounding;
- ``gram``: the billiard's engine, i.e. ``W W^T`` (upper half and mirror);
- and, up to :data:`DENSE_MAX` contacts of the 2D regions, the dense path of bare arrays
  (Gram eigh, SVD).

The constants of :mod:`rigidpts.sampling.budget` are fitted per spatial dimension where the
sparse factors' fill enters (``null = a n dn + q n dn^2``: ``2 dn`` sparse solves and the
thin QR; ``start`` of the same form: the sparse Newton centring and the dense rounding) and
jointly otherwise, by non-negative least squares on the *relative* error (each region
weighs the same whatever its time), over the regions where the terms matter (stage time
``>= MIN_SECONDS``; ``dn >= 20``; ``n >= 1000`` for the cubic dense terms and ``prep``).
Every region's model-over-measured ratio is written next to the fit.

``python benchmarks/_setup_cost.py --refit`` fits the points of the committed JSON again.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import nnls

DENSE_MAX = 3500              # contacts up to which the dense path is timed too
MIN_SECONDS = 0.02            # stages shorter than this are the call overhead, not the terms
FRACTIONS = (0.3, 0.5, 0.75, 1.0)  # region sides as fractions of max(L); 1: whole system
SMALL = ((300, 0.01), (300, 0.1), (900, 0.01), (900, 0.1), (1600, 0.01), (1600, 0.1))
LARGE = ((2, 4096, 0.01, 1), (2, 4096, 0.1, 2), (3, 2048, 0.01, 1), (3, 2048, 0.1, 1))

WORKER = r'''
import json, sys, time
import numpy as np
from scipy.linalg import solve_triangular
from rigidpts.network import ContactNetwork
from rigidpts.packing import load_packing
from rigidpts.sampling import Sampler
from rigidpts.sampling.polytope import analytic_center, rounding_from_hessian
from rigidpts.system import build_system

path, frac, dense_max = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
p = load_packing(path)
L = float(p.box.max())
system = build_system(ContactNetwork(p), L * frac if frac < 1 else 2 * L, p.box / 2)
m, n = system.A.shape
s = Sampler.from_system(system, "billiard", seed=0, force=True)
s.load_kernels()
t0 = time.perf_counter()
s._prepare(None)
poly = s.poly
sec = poly.seconds
row = {"dim": int(p.dim), "N": int(p.n), "dphi": float(p.metadata["dphi"]),
       "fraction": frac, "m": int(m), "n": int(poly.n_free), "n_region": int(n),
       "dn": int(poly.dn), "null_method": poly.rank.method if poly.rank else None,
       "prep": sec["face"] + sec["interior"],
       "null": sec.get("pivots", 0.0) + sec["null_space"],
       "lu_nnz": (poly.rank.details or {}).get("lu_nnz") if poly.rank else None}
if poly.dn > 0:
    s._resolve(poly.dn)
    t0 = time.perf_counter()
    c, H, _ = analytic_center(poly.x, poly.G, rows=poly.pivot_rows)
    rounding = rounding_from_hessian(H, poly.G)
    row["start"] = time.perf_counter() - t0
    y = np.tile(solve_triangular(rounding.T, c, lower=True), (s.K, 1))
    t0 = time.perf_counter()
    s._make_engine(rounding, y)
    row["gram"] = time.perf_counter() - t0
if p.dim == 2 and n <= dense_max:
    import scipy.linalg as sla
    import scipy.sparse as sp
    from rigidpts.rank.numeric import null_space
    a = sp.csr_matrix(system.A)
    t0 = time.perf_counter()
    gram = (a.T @ a).tocsr()
    bound = float(np.max(np.abs(gram).sum(axis=1)))
    sla.eigh(gram.toarray(), subset_by_value=(-np.inf, 1e-6 * bound), driver="evr",
             check_finite=False)
    row["eigh"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    null_space(a)
    row["svd"] = time.perf_counter() - t0
print(json.dumps(row))
'''


def time_region(path: Path, frac: float) -> dict:
    """Every stage of one region's set-up, in a fresh interpreter."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
               MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-c", WORKER, str(path), str(frac), str(DENSE_MAX)],
                          capture_output=True, text=True, env=env, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def fit_terms(rows: list[dict], key: str, features) -> tuple[list[float], list[float]]:
    """Non-negative coefficients of ``t = sum_k c_k x_k`` minimising the relative error, and
    the model-over-measured ratio of every row."""
    X = np.array([features(r) for r in rows], dtype=float)
    t = np.array([r[key] for r in rows], dtype=float)
    coef, _ = nnls(X / t[:, None], np.ones(len(t)))
    return [float(c) for c in coef], [float(v) for v in (X @ coef) / t]


def fit(points: list[dict]) -> dict:
    """The constants of the set-up cost model, with each region's model / measured ratio.

    Regions count where the stage takes at least :data:`MIN_SECONDS` (below, the fixed
    overhead of a call dominates) and, for the terms in ``dn``, where ``dn >= 20``."""
    out: dict = {}

    def term(name, key, features, keep):
        rows = [r for r in points if keep(r) and r.get(key) and r[key] >= MIN_SECONDS]
        coef, ratio = fit_terms(rows, key, features)
        out[name] = {"coefficients": coef, "regions": len(rows),
                     "ratio_min_median_max": [min(ratio), float(np.median(ratio)),
                                              max(ratio)]}

    for dim in (2, 3):
        in_dim = lambda r, d=dim: r["dim"] == d and r["dn"] >= 20  # noqa: E731
        term(f"null[{dim}]: SPARSE_PER_NDN, QR_PER_NDN2", "null",
             lambda r: (r["n"] * r["dn"], r["n"] * r["dn"] ** 2), in_dim)
        term(f"start[{dim}]: START_PER_NDN, START_PER_NDN2", "start",
             lambda r: (r["n"] * r["dn"], r["n"] * r["dn"] ** 2), in_dim)
    term("gram: GRAM_PER_N2DN", "gram", lambda r: (r["n"] ** 2 * r["dn"],),
         lambda r: r["dn"] >= 20)
    dense = lambda r: r["n_region"] >= 1000  # noqa: E731 - the cubic terms dominate there
    term("eigh: EIGH_PER_N3", "eigh", lambda r: (r["n_region"] ** 3,), dense)
    term("svd: SVD_PER_MN2", "svd", lambda r: (r["m"] * r["n_region"] ** 2,), dense)
    term("prep: PREP_PER_N", "prep", lambda r: (r["n"],), dense)
    return out


def setup_cost(dense_packing) -> dict:
    """Every stage on every region, and the fit (see the module docstring)."""
    from bench_sampler_large import packing_path

    from rigidpts.packing import save_packing

    paths = []
    for n_grains, dphi in SMALL:
        path = Path(f"/tmp/rigidpts_setup_cost_n{n_grains}_dphi{dphi}.npz")
        save_packing(path, dense_packing(n_grains, dphi))
        paths.append(path)
    paths += [packing_path(dim, n, dphi, seed) for dim, n, dphi, seed in LARGE]
    points = []
    for path in paths:
        for frac in FRACTIONS:
            row = time_region(path, frac)
            points.append(row)
            print("  " + ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}"
                                   for k, v in row.items()), flush=True)
    result = fit(points)
    for k, v in result.items():
        lo, med, hi = v["ratio_min_median_max"]
        print(f"  {k}: {', '.join(f'{c:.3g}' for c in v['coefficients'])}"
              f"  ({v['regions']} regions, model / measured {lo:.2f} .. {med:.2f} .. {hi:.2f})")
    return {"points": points, "fit": result, "blas_threads": 1,
            "load_average": list(os.getloadavg())}


if __name__ == "__main__":
    if sys.argv[1:] == ["--refit"]:
        path = Path(__file__).parent / "results" / "bench_setup_cost.json"
        data = json.loads(path.read_text())
        data["fit"] = fit(data["points"])
        path.write_text(json.dumps(data, indent=1))
        for k, v in data["fit"].items():
            lo, med, hi = v["ratio_min_median_max"]
            print(f"{k}: {', '.join(f'{c:.3g}' for c in v['coefficients'])}"
                  f"  ({v['regions']} regions, model / measured {lo:.2f} .. {med:.2f} .."
                  f" {hi:.2f})")
