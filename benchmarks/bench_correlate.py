"""The cost of a C(R) ensemble at N = 900: one packing's sweep, each method, extrapolated.

For N = 900 packings (generated once and cached) at several dphi this runs the sweep the
paper study (examples/paper.toml) takes per packing for its C(R) figure: ``correlate`` at
``--centers`` random centres over every integer size from 2 below ``min(L)``, plus the whole
system once (q0), each region stopped at ``target_se`` on C or after ``seconds``,
whichever first, with warm starts. It records the wall time per packing, the regions
sampled, how many ended reliable (and whether q0 did), the largest SE, and the walks
``auto`` chose, for ``auto`` and for ``chr``. The extrapolation to the paper's ensemble
(40 packings at each of the study's 18 dphi) gives every study dphi the time of the
nearest measured dphi (in log dphi) and divides by the cores a study spreads its tasks over.

    python benchmarks/bench_correlate.py [--dphi 0.001 0.003 0.01 0.03 0.1] [--centers 4]

Writes benchmarks/results/bench_correlate.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from bench_sampler import dense_packing  # noqa: E402

from rigidpts.network import ContactNetwork  # noqa: E402
from rigidpts.region import integer_sizes  # noqa: E402
from rigidpts.sampling import correlate  # noqa: E402
from rigidpts.sampling.sampler import load_kernels  # noqa: E402

OUT = Path(__file__).parent / "results" / "bench_correlate.json"
STUDY_DPHIS = (0.001, 0.002, 0.003, 0.004, 0.005, 0.006, 0.007, 0.008, 0.01, 0.02, 0.03,
               0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.1)  # examples/paper.toml


def sweep_cost(dphi: float, method: str, target_se: float, seconds: float,
               centers: int) -> dict:
    """One packing's C(R) sweeps (``centers`` centres and q0): time, reliability, errors."""
    net = ContactNetwork(dense_packing(900, dphi))
    sizes = integer_sizes(net.packing.box, 2)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sweep = correlate(net, sizes, centers_random=centers, method=method,
                          target_se=target_se, seconds=seconds, seed=1, force=True)
    wall = time.perf_counter() - t0
    bounded = [r for r in sweep.records if r.bounded]
    sampled = [r for r in bounded if not r.exact]
    q0 = sweep.q0[0]
    return {"dphi": dphi, "method": method, "wall_seconds": wall, "sizes": len(sizes),
            "centers": centers,
            "regions": len(sweep.records), "unbounded": len(sweep.records) - len(bounded),
            "sampled": len(sampled), "reliable": sum(r.reliable for r in bounded),
            "max_se": max((r.C_se for r in sampled), default=0.0),
            "max_nullity": max((r.nullity for r in bounded), default=0),
            "q0": q0["C"], "q0_se": q0["C_se"], "q0_reliable": bool(q0["reliable"]),
            "walks": sorted({r.method for r in sampled} | {q0.get("method", "")})}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dphi", type=float, nargs="+", default=[0.001, 0.003, 0.01, 0.03, 0.1])
    ap.add_argument("--methods", nargs="+", default=["auto", "chr"])
    ap.add_argument("--target-se", type=float, default=0.002)
    ap.add_argument("--seconds", type=float, default=2.0, help="per region")
    ap.add_argument("--centers", type=int, default=4, help="random centres per packing")
    ap.add_argument("--packings", type=int, default=40)
    ap.add_argument("--cores", type=int, default=2)
    args = ap.parse_args(argv)
    for m in ("chr", "billiard"):
        load_kernels(m)
    rows = []
    print(f"{'dphi':>6} {'method':8} {'wall s':>7} {'regions':>7} {'unbdd':>5} {'sampled':>7}"
          f" {'reliable':>8} {'max SE':>8} {'max dn':>6} {'q0 reliable':>11}  walks")
    for dphi in args.dphi:
        for method in args.methods:
            r = sweep_cost(dphi, method, args.target_se, args.seconds, args.centers)
            rows.append(r)
            print(f"{dphi:6g} {method:8} {r['wall_seconds']:7.1f} {r['regions']:7d}"
                  f" {r['unbounded']:5d} {r['sampled']:7d} {r['reliable']:8d}"
                  f" {r['max_se']:8.1e} {r['max_nullity']:6d} {str(r['q0_reliable']):>11}"
                  f"  {','.join(w for w in r['walks'] if w)}", flush=True)
    extrapolation = {}
    measured = np.log(np.asarray(args.dphi))
    for method in args.methods:
        t = {r["dphi"]: r["wall_seconds"] for r in rows if r["method"] == method}
        per_dphi = [t[args.dphi[int(np.argmin(np.abs(measured - np.log(d))))]]
                    for d in STUDY_DPHIS]
        cpu = float(np.sum(per_dphi)) * args.packings
        extrapolation[method] = {"seconds_per_study_dphi": per_dphi, "cpu_hours": cpu / 3600,
                                 "wall_minutes_on_cores": cpu / args.cores / 60}
        print(f"{method}: {args.packings} packings x {len(STUDY_DPHIS)} dphi ="
              f" {cpu / 3600:.2f} CPU-h, {cpu / args.cores / 60:.0f} min on {args.cores}"
              " cores")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"rows": rows, "extrapolation": extrapolation,
                               "settings": vars(args)}, indent=1))
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
