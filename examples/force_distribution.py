"""P(f) of the force network ensemble of whole packings, its tail by umbrella sampling,
against the packings' own force distributions.

For each packing (2D: bidisperse disks, N = 64; 3D: spheres, N = 48; dphi = 0.01, the
whole periodic system with its stress rows) the flat ensemble's marginal of
``x = f_c / fbar`` of every contact (or of a seeded subset, ``--contacts K``) is measured by
umbrella windows ``exp(lambda x)``, ``lambda = 0, 1, 2, 3, 4, 6``, joined by MBAR
(:mod:`rigidpts.sampling.umbrella`). ``P(x)`` of the ensemble is the mean of these
marginals over the contacts of each packing, then over packings, with the standard error
over packings (each marginal's own bootstrap error is in the JSON). Beside it: ``P(x)`` from plain
sampling (the unbiased windows, every contact pooled) and the packings' own ``f0 / fbar``.
The tails beyond ``x = 1`` are fitted with ``A exp(-c x^a)``.

Writes ``force_distribution.json``, ``.md`` and ``.png`` to ``--out`` (default
docs/reproduction/force_distribution/) and prints the markdown.

    python examples/force_distribution.py [--packings 4] [--contacts K] [--steps 2000]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from rigidpts.generate import generate_packing
from rigidpts.network import ContactNetwork
from rigidpts.sampling.umbrella import sample_windows, stretched_tail, umbrella_marginal
from rigidpts.serialize import to_jsonable
from rigidpts.system import build_system

OUT = Path(__file__).resolve().parents[1] / "docs" / "reproduction" / "force_distribution"
LAMBDAS = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 6.0])
EDGES = np.arange(0.0, 8.0001, 0.25)
SYSTEMS = {2: 64, 3: 48}
DPHI = 0.01


def measure(dim: int, seed: int, contacts: int | None, steps: int) -> dict:
    packing = generate_packing(SYSTEMS[dim], DPHI, seed, dim=dim)
    net = ContactNetwork.from_packing(packing)
    box = packing.box
    system = build_system(net, float(box.max()) + 1.0, box / 2)
    A, b, f0 = system.A, system.b, system.f0
    fbar = float(f0.mean())
    rng = np.random.default_rng(1000 * dim + seed)
    chosen = (np.arange(len(f0)) if contacts is None else
              np.sort(rng.choice(len(f0), size=min(contacts, len(f0)), replace=False)))
    marginals, flat = [], []
    for k, c in enumerate(chosen):
        ws = sample_windows(A, b, f0, int(c), LAMBDAS, steps=steps, chains=4,
                            seed=10_000 * seed + 100 * k)
        marginals.append(umbrella_marginal(ws, LAMBDAS, fbar, EDGES, n_boot=40, seed=k))
        flat.append(ws[0])
    from rigidpts.sampling.sampler import Sampler

    plain = Sampler.from_arrays(A, b, f0, method="chr", chains=4, seed=seed,
                                keep_forces=True)
    plain.run(steps=steps)
    nets = plain.networks()
    nets = nets[:, nets.shape[1] // 5:, :].reshape(-1, len(f0))
    return {"dim": dim, "seed": seed, "n_contacts": int(len(f0)),
            "nullity": int(len(f0) - np.linalg.matrix_rank(A.toarray())),
            "fbar": fbar, "contacts": chosen.tolist(),
            "marginals": [m.density for m in marginals],
            "marginal_se": [m.se for m in marginals],
            "plain_all": np.histogram(nets.ravel() / fbar, EDGES, density=True)[0],
            "plain_samples": int(nets.size),
            "own": f0 / fbar}


def summarise(rows: list[dict], dim: int) -> dict:
    sub = [r for r in rows if r["dim"] == dim]
    per_packing = np.array([np.mean(r["marginals"], axis=0) for r in sub])  # (packings, bins)
    P = per_packing.mean(axis=0)
    se = per_packing.std(axis=0, ddof=1) / np.sqrt(len(sub))
    pairs = sum(len(r["marginals"]) for r in sub)
    centers = 0.5 * (EDGES[1:] + EDGES[:-1])
    own = np.concatenate([r["own"] for r in sub])
    counts, _ = np.histogram(own, EDGES)
    own_p = counts / (len(own) * np.diff(EDGES))
    own_se = np.sqrt(np.maximum(counts, 1)) / (len(own) * np.diff(EDGES))
    plain = np.mean([r["plain_all"] for r in sub], axis=0)
    tail = stretched_tail(centers, P, se, 1.0, n_boot=200)
    own_tail = stretched_tail(centers, np.where(counts > 0, own_p, np.nan), own_se, 1.0,
                              n_boot=200)
    resolved = centers[(P > 0) & (se < P)]     # bins whose error is below their value
    return {"dim": dim, "N": SYSTEMS[dim], "packings": len(sub), "pairs": int(pairs),
            "n_contacts": [r["n_contacts"] for r in sub],
            "nullity": [r["nullity"] for r in sub],
            "x": centers.tolist(), "P": P.tolist(), "se": se.tolist(),
            "plain": plain.tolist(), "own": own_p.tolist(),
            "smallest_P": float(P[(P > 0) & (se < P)].min()) if len(resolved) else math.nan,
            "x_max_resolved": float(resolved.max()) if len(resolved) else math.nan,
            "smallest_plain": float(plain[plain > 0].min()),
            "tail": tail.to_dict(), "own_tail": own_tail.to_dict(),
            "own_contacts": int(len(own))}


def markdown(summaries: list[dict], seconds: float) -> str:
    lines = ["| dim | N | packings | contacts umbrella-sampled | smallest P resolved (x) | "
             "plain sampling reaches | a, ensemble [95 % CI] | c | chi2/dof | a, packings' "
             "own [95 % CI] |", "|---|---|---|---|---|---|---|---|---|---|"]
    for s in summaries:
        t, o = s["tail"], s["own_tail"]
        lines.append(
            f"| {s['dim']} | {s['N']} | {s['packings']} | {s['pairs']} | {s['smallest_P']:.1e}"
            f" (x = {s['x_max_resolved']:.2f}) | {s['smallest_plain']:.1e} | {t['a']:.2f} "
            f"[{t['a_ci'][0]:.2f}, {t['a_ci'][1]:.2f}] | {t['c']:.2f} | {t['chi2_dof']:.2f} | "
            f"{o['a']:.2f} [{o['a_ci'][0]:.2f}, {o['a_ci'][1]:.2f}] |")
    lines += ["", f"({seconds:.0f} s in all.)"]
    return "\n".join(lines)


def figure(summaries: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(summaries), figsize=(5 * len(summaries), 4), squeeze=False)
    for ax, s in zip(axes[0], summaries, strict=True):
        x, P, se = np.array(s["x"]), np.array(s["P"]), np.array(s["se"])
        ok = P > 0
        ax.errorbar(x[ok], P[ok], se[ok], fmt="o", ms=3, label="ensemble (umbrella)")
        pl = np.array(s["plain"])
        ax.plot(x[pl > 0], pl[pl > 0], "s", ms=3, mfc="none", label="ensemble (plain)")
        own = np.array(s["own"])
        ax.plot(x[own > 0], own[own > 0], "^", ms=4, label="packings' own f0")
        t = s["tail"]
        xx = np.linspace(1, x[ok].max(), 100)
        ax.plot(xx, t["A"] * np.exp(-t["c"] * xx ** t["a"]), "k-", lw=0.8,
                label=f"A exp(-c x^a), a = {t['a']:.2f}")
        ax.set(yscale="log", xlabel=r"$x = f / \bar f$", ylabel="P(x)",
               title=f"{s['dim']}D, N = {s['N']}, dphi = {DPHI:g}")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--packings", type=int, default=4)
    ap.add_argument("--contacts", type=int, default=None, help="a seeded subset (default all)")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    start = time.perf_counter()
    rows = [measure(dim, seed, args.contacts, args.steps) for dim in SYSTEMS
            for seed in range(1, args.packings + 1)]
    summaries = [summarise(rows, dim) for dim in SYSTEMS]
    seconds = time.perf_counter() - start
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "force_distribution.json").write_text(
        json.dumps(to_jsonable({"seconds": seconds, "lambdas": LAMBDAS, "edges": EDGES,
                                "steps": args.steps, "summaries": summaries}), indent=1))
    md = markdown(summaries, seconds)
    (args.out / "force_distribution.md").write_text(md + "\n")
    figure(summaries, args.out / "force_distribution.png")
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
