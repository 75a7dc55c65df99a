"""The whole 2D N = 16384 system (dphi = 0.01, seed 1; n ~ 35000 contacts, dn ~ 2750) with
one walk for a fixed wall budget, set-up included: does it mix?

Above ``GRAM_MAX = 16384`` moving contacts the billiard computes its Gram rows on the fly
(its first pair of records is estimated at ~2000 s here), so the walk that fits a budget of
minutes is ``chr``: O(n) per step, a sweep of dn steps O(n dn). One run in this process
(one BLAS and numba thread: set them in the environment), ``force=True`` (the set-up's
estimate is reported beside its time). The packing is the cached
``benchmarks/results/packings/n16384_seed1.npz`` (``_packings.benchmark_packings``, made on
first use).

    OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python benchmarks/bench_sampler_16k.py \\
        [--method chr] [--seconds 900]

Prints and writes benchmarks/results/bench_sampler_16k.json.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

RESULTS = Path(__file__).parent / "results"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="chr")
    ap.add_argument("--seconds", type=float, default=900.0)
    args = ap.parse_args(argv)
    from _packings import benchmark_packings

    from rigidpts.network import ContactNetwork
    from rigidpts.sampling import Sampler
    from rigidpts.system import build_system

    p = benchmark_packings(16384, 1)[0.01]
    net = ContactNetwork(p)
    t0 = time.perf_counter()
    system = build_system(net, float(p.box.max()), p.box / 2)
    s = Sampler.from_system(system, args.method, seed=1)
    t0 += s.load_kernels()
    s.setup_seconds += time.perf_counter() - t0
    est = s.setup_estimate()
    r = s.run(seconds=args.seconds, force=True)
    out = {"method": r.method, "n": int(system.n_unknowns), "dn": int(r.nullity),
           "setup_estimate": est.total, "setup_seconds": r.setup_seconds,
           "sampling_seconds": r.sampling_seconds, "seconds": r.seconds,
           "budget": args.seconds, "C": r.C.mean, "se": r.C.se, "ess": r.C.ess,
           "tau": r.C.tau, "rhat": r.C.rhat, "reliable": bool(r.reliable),
           "steps": int(r.steps),
           "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
           "load_average": list(os.getloadavg())}
    print(json.dumps(out))
    (RESULTS / "bench_sampler_16k.json").write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
