"""Benchmark packings: generated once per (N, seed) and cached under benchmarks/results/."""

from __future__ import annotations

from pathlib import Path

from rigidpts.packing import Packing, load_packings, save_packings

CACHE = Path(__file__).parent / "results" / "packings"
DPHIS = (0.01, 0.001)


def benchmark_packings(n: int, seed: int = 1) -> dict[float, Packing]:
    """{dphi: packing} for dphi in DPHIS, from one trajectory (cached as npz)."""
    path = CACHE / f"n{n}_seed{seed}.npz"
    if path.exists():
        packings = load_packings(path)
    else:
        from rigidpts.generate.jamming import generate_trajectory

        packings = generate_trajectory(n, list(DPHIS), seed).packings
        CACHE.mkdir(parents=True, exist_ok=True)
        save_packings(path, packings)
    return {float(p.metadata["dphi"]): p for p in packings}
