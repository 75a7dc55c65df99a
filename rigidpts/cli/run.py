"""``rigidpts run``: the whole pipeline on a built-in default packing.

1. generate a packing (N = 300, dphi = 0.01, seed 1) and print its summary;
2. sweep every integer boundary size at the box centre: true nullity (exact) against the
   nominal count, R0 against R0_nominal;
3. the cluster picture: every term of ``dn - dn_nom`` per size, and a figure of the
   classified packing at a size just above R0 (written to ``--figure``);
4. C(R) and eta(R) with error bars from the FNE sampler (when the sampler is installed).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rigidpts.cli.common import SUMMARY_COLUMNS, fraction, print_table, summary_row
from rigidpts.cli.nullity import RECORD_KEYS, default_sizes


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="the whole pipeline on a default packing",
                       description="Generate a packing, then the nullity sweep with R0 against"
                       " nominal counting, the cluster picture and C(R).")
    p.add_argument("--n", type=int, default=300)
    p.add_argument("--dphi", type=float, default=0.01)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--large-fraction", type=fraction, default=1 / 3)
    p.add_argument("-o", "--output", help="also save the packing (.npz or .gsd)")
    p.add_argument("--figure", default="rigidpts_run_clusters.png",
                   help="where to write the cluster picture (default: %(default)s)")
    p.add_argument("--sampler-seconds", type=float, default=2.0,
                   help="time budget of the FNE sampler per size (default: %(default)s)")
    p.set_defaults(func=run)


def _stage(title: str) -> None:
    print(f"\n== {title}")


def run(args: argparse.Namespace) -> int:
    from rigidpts.generate.jamming import generate_trajectory
    from rigidpts.network import ContactNetwork
    from rigidpts.nullity import sweep_nullity

    t0 = time.perf_counter()
    _stage(f"1. generate: N={args.n}, dphi={args.dphi}, seed={args.seed},"
           f" large fraction={args.large_fraction:.4g}")
    traj = generate_trajectory(args.n, [args.dphi], args.seed, args.large_fraction)
    packing, result = traj.packings[0], traj.results[0]
    if args.output:
        from rigidpts.packing.io import save_packing

        save_packing(args.output, packing)
        print(f"saved to {args.output}")
    print_table([summary_row(packing, result.seconds + traj.jamming.seconds)], SUMMARY_COLUMNS)

    _stage("2. nullity sweep at the box centre (exact frontal pass)")
    network = ContactNetwork.from_packing(packing)
    center = packing.box / 2
    sizes = default_sizes(packing.box)
    sweep = sweep_nullity(network, sizes, center, "auto")
    print(f"R0 = {sweep.R0:g} (saturated: {sweep.saturated}),"
          f" R0_nominal = {sweep.R0_nominal:g}; sweep {sweep.seconds:.3f} s")
    print_table([r.to_dict() for r in sweep.records], RECORD_KEYS)

    _stage("3. why dn differs from n - 2m: dn - dn_nom = local + isostatic + clusters + glue"
           " + special")
    _clusters(network, sizes, center, sweep, args.figure)

    _stage("4. point-to-set correlation C(R) and eta(R) (FNE sampler)")
    _correlation(network, sizes, center, sweep, args.sampler_seconds, args.seed)
    print(f"\ntotal {time.perf_counter() - t0:.1f} s")
    return 0


def _clusters(network, sizes, center, sweep, figure: str) -> None:
    from rigidpts.analysis import RegionAnalysis, sweep_terms

    terms = sweep_terms(network, sizes, center)
    cols = ("size", "nominal_nullity", "nullity", "local", "isostatic", "clusters", "glue",
            "special", "n_isostatic", "n_wheel_blocks")
    print_table(terms.records, cols)
    identity = terms.correction - sum(terms.column(k) for k in
                                      ("local", "isostatic", "clusters", "glue", "special"))
    print(f"identity residual over all sizes: max |.| = {int(np.abs(identity).max())}"
          f"; {terms.seconds:.2f} s")
    size = min(float(sweep.R0) + 2.0, sizes[-2]) if len(sizes) > 1 else sizes[0]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rigidpts.plotting import draw_packing

    analysis = RegionAnalysis(network, size, center)
    fig, ax = plt.subplots(figsize=(7, 7))
    draw_packing(network, size=size, center=center, analysis=analysis, ax=ax,
                 layers=("grains", "classes", "forces", "boundary", "wheels"),
                 title=f"R = {size:g}: dn = {analysis.nullity}, terms {analysis.terms}")
    fig.savefig(figure, dpi=120, bbox_inches="tight")
    plt.close(fig)
    print(f"cluster picture at R = {size:g} written to {figure}")


def _correlation(network, sizes, center, sweep, seconds: float, seed: int) -> None:
    from rigidpts.sampling import correlate

    # planar regions around R0 (a wrapped region's force polytope can be unbounded; the
    # whole system is bounded by its stress rows), every other size, and the whole system
    planar = [r.size for r in sweep.records[:-1] if not r.wraps]
    chosen = [s for s in planar if sweep.R0 - 3 <= s <= sweep.R0 + 8][::2] + [sizes[-1]]
    res = correlate(network, chosen, centers=[center], seconds=seconds, seed=seed)
    cols = ("size", "nullity", "C", "C_se_sampling", "connected", "eta_bar2",
            "eta_bar2_se_sampling", "C_model", "samples", "seconds", "all_reliable")
    print_table(res.summary, cols)
    print(f"C = 1 exactly where dn = 0; q0 = C(whole system); {res.seconds:.1f} s sampling")
