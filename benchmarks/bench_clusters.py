"""Full cluster classification of every integer size of a 900-grain packing, step by step.

For the cached benchmark packings (N = 900 at dphi = 0.01 and 0.001, one centre at the box
centre) this classifies every integer size R = 1 .. floor(L) and the whole system:
local determination, the exact determined set, yellow/green clusters, matroid blocks,
generic ranks and actual ranks of every green cluster, plus the independent exact nullity
pass that checks the accounting identity at every size. It prints the seconds and the share
of each step, and times the numeric SVD null space (the obvious alternative for the
determined set) at a few sizes for comparison.

    python benchmarks/bench_clusters.py [--n 900] [--baseline 8 16 24 32]

Writes benchmarks/results/bench_clusters.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _packings import benchmark_packings  # noqa: E402

from rigidpts.analysis import STEPS, RegionAnalysis, sweep_terms  # noqa: E402
from rigidpts.network import ContactNetwork  # noqa: E402
from rigidpts.rank.numeric import null_space  # noqa: E402
from rigidpts.system import build_system  # noqa: E402

OUT = Path(__file__).parent / "results" / "bench_clusters.json"


def warm_up() -> None:
    """Compile the numba kernels outside the timings."""
    from rigidpts.packing import Packing

    rng = np.random.default_rng(0)
    net = ContactNetwork.from_packing(Packing(rng.uniform(0, 6, (50, 2)), np.full(50, 0.6),
                                              [6.0, 6.0]))
    for R in (4.0, 6.0):
        a = RegionAnalysis(net, R, (3.0, 3.0))
        a.check()


def baseline(net: ContactNetwork, sizes: list[float], center) -> list[dict]:
    rows = []
    for R in sizes:
        system = build_system(net, R, center)
        t0 = time.perf_counter()
        G, res = null_space(system.A)
        t_svd = time.perf_counter() - t0
        a = RegionAnalysis(net, R, center)
        t0 = time.perf_counter()
        det = a.determined
        t_exact = time.perf_counter() - t0
        row_norm = np.linalg.norm(G, axis=1)
        agree = bool(np.all((row_norm < 1e-9) == det)) and not res.ambiguous
        rows.append({"size": R, "n_contacts": system.n_contacts, "svd_seconds": t_svd,
                     "exact_seconds": t_exact, "agree": agree})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=900)
    ap.add_argument("--baseline", type=float, nargs="*", default=[8.0, 16.0, 24.0, 32.0])
    args = ap.parse_args()
    warm_up()
    results = {"platform": platform.platform(), "python": platform.python_version(),
               "n": args.n, "packings": []}
    print(f"# cluster classification of every integer size, N = {args.n}")
    for dphi, packing in sorted(benchmark_packings(args.n).items(), reverse=True):
        net = ContactNetwork.from_packing(packing)
        L = float(packing.box.max())
        sizes = [float(s) for s in range(1, int(np.ceil(packing.box.min())))] + [L]
        center = packing.box / 2
        t0 = time.perf_counter()
        sweep = sweep_terms(net, sizes, center, check=True)
        total = time.perf_counter() - t0
        steps = {k: float(sweep.timings.get(k, 0.0)) for k in STEPS}
        other = total - sum(steps.values())
        print(f"\n## dphi = {dphi:g}: P = {net.pressure:.3g}, {len(sizes)} sizes,"
              f" {net.n_contacts} contacts, total {total:.3f} s (identity checked at every"
              " size)")
        print(f"{'step':>24}  {'seconds':>8}  {'share':>6}")
        for k, v in [*steps.items(), ("other (region, records)", other)]:
            print(f"{k:>24}  {v:8.3f}  {100 * v / total:5.1f}%")
        rec = sweep.records
        print(f"{'R':>6} {'n':>5} {'m':>4} {'dn':>4} {'nom':>5} {'local':>5} {'iso':>4}"
              f" {'3k':>3} {'glue':>4} {'spec':>4} {'wheels':>6}")
        for r in rec:
            print(f"{r['size']:6.2f} {r['n_contacts']:5d} {r['n_grains']:4d} {r['nullity']:4d}"
                  f" {r['nominal_nullity']:5d} {r['local']:5d} {r['isostatic']:4d}"
                  f" {r['clusters']:3d} {r['glue']:4d} {r['special']:4d}"
                  f" {r['n_wheel_blocks']:6d}")
        base = baseline(net, [s for s in args.baseline if s < packing.box.min()], center)
        if base:
            print("# determined set: numeric SVD null space vs exact banded echelon")
            for b in base:
                print(f"  R = {b['size']:5.1f}  n = {b['n_contacts']:5d}  svd"
                      f" {b['svd_seconds']:7.3f} s   exact {b['exact_seconds']:7.3f} s"
                      f"   agree: {b['agree']}")
        results["packings"].append({
            "dphi": dphi, "pressure": net.pressure, "n_contacts": net.n_contacts,
            "sizes": sizes, "total_seconds": total, "step_seconds": steps,
            "other_seconds": other,
            "step_share": {k: v / total for k, v in steps.items()},
            "records": rec, "baseline": base})
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(results, indent=1, default=float))
    print(f"\nwrote {OUT}")


if __name__ == "__main__":
    main()
