"""Biased measures: what a tilt, gauss or shear bias costs the walks, against the flat chain.

On regions of one 900-grain packing (dphi = 0.01, the box centre) whose nullity is near 10,
50 and the whole system, ``billiard`` (reflective HMC under the linear measures), ``chr``
and ``hit-and-run`` run for the same wall budget under every measure they take, in one
process, one after another. Reported per run: steps per second, the ESS per second of C
(set-up included), tau, the SE of C and whether it is reliable; and the ratio of each
biased run's steps/s and ESS/s to the flat run of the same walk.

Run:  .venv/bin/python benchmarks/bench_biased.py [--seconds 6] [--quick]
Writes benchmarks/results/bench_biased.json.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from rigidpts.data import jammed_network  # noqa: E402
from rigidpts.nullity import sweep_nullity  # noqa: E402
from rigidpts.sampling import Sampler  # noqa: E402
from rigidpts.sampling.sampler import load_kernels  # noqa: E402
from rigidpts.system import build_system  # noqa: E402

OUT = Path(__file__).parent / "results" / "bench_biased.json"
MEASURES = ["flat", "tilt:1", "tilt:4", "gauss:1", "shear:3e4"]


def regions(net, targets):
    """Sizes at the box centre whose exact nullity is nearest each target, then the whole."""
    sweep = sweep_nullity(net, "all", net.packing.box / 2, "exact")
    sub = [r for r in sweep.records if not r.whole and r.nullity > 0]
    out = []
    for t in targets:
        best = min(sub, key=lambda r: abs(r.nullity - t))
        if best.size not in out:
            out.append(best.size)
    return [*out, float(net.packing.box.max())]


def one(system, method, bias, seconds, seed=1):
    t0 = time.perf_counter()
    r = Sampler.from_system(system, method, seed=seed, bias=bias).run(seconds=seconds)
    wall = time.perf_counter() - t0
    steps = r.samples / r.chains
    return {"method": r.method, "bias": r.bias, "dn": r.nullity, "C": r.C.mean,
            "C_se": r.C.se, "tau": r.C.tau, "ess_per_second": r.ess_per_second,
            "steps_per_second": steps / max(r.seconds - r.setup_seconds, 1e-9),
            "seconds": r.seconds, "setup_seconds": r.setup_seconds, "wall": wall,
            "reliable": bool(r.reliable)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=6.0, help="wall budget per run")
    p.add_argument("--quick", action="store_true", help="1 s runs, two regions")
    args = p.parse_args(argv)
    seconds = 1.0 if args.quick else args.seconds
    for walk in ("chr", "hit-and-run", "billiard"):
        load_kernels(walk)
    net = jammed_network(900, 0.01, seed=1)
    sizes = regions(net, [10] if args.quick else [10, 50])
    rows = []
    for R in sizes:
        system = build_system(net, R, net.packing.box / 2)
        for walk in ("billiard", "chr", "hit-and-run"):
            flat = None
            for bias in MEASURES:
                if walk == "billiard" and bias.startswith("gauss"):
                    continue  # a quadratic bias: chr or hit-and-run
                row = {"R": R, "n": system.n_contacts, **one(system, walk, bias, seconds)}
                if bias == "flat":
                    flat = row
                row["steps_ratio"] = row["steps_per_second"] / flat["steps_per_second"]
                row["ess_ratio"] = row["ess_per_second"] / flat["ess_per_second"]
                rows.append(row)
    head = (f"{'R':>6} {'dn':>4} {'walk':>11} {'measure':>10} {'C':>9} {'SE':>8} {'tau':>8}"
            f" {'steps/s':>9} {'ESS/s':>9} {'steps x':>7} {'ESS x':>6} rel")
    print(head)
    for r in rows:
        print(f"{r['R']:6.2f} {r['dn']:4d} {r['method']:>11} {r['bias']:>10} {r['C']:9.6f}"
              f" {r['C_se']:8.1e} {r['tau']:8.3g} {r['steps_per_second']:9.3g}"
              f" {r['ess_per_second']:9.3g} {r.get('steps_ratio', np.nan):7.2f}"
              f" {r.get('ess_ratio', np.nan):6.2f} {'yes' if r['reliable'] else 'no'}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    path = OUT.with_name("bench_biased_quick.json") if args.quick else OUT
    path.write_text(json.dumps({"seconds": seconds, "rows": rows}, indent=1) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
