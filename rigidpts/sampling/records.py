"""The records of ``K`` chains: block means, bounded memory, estimates with errors.

A record is the mean of ``block_len`` consecutive states of each observable, and of its
square (the per-state variance, so that the ESS is in states whatever the block length),
plus optionally a snapshot of the moving forces at the block's end. When a chain holds more
than ``max_records`` records, neighbouring pairs are merged and ``block_len`` doubles (the
snapshots are thinned: every other one is still a valid series), so memory stays bounded
however long the run.

Burn-in rule: the first ``burn_fraction`` of every chain's records is discarded at every
evaluation, so the discarded part grows with the run.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rigidpts.sampling._kernels import OBSERVABLES, Blocks
from rigidpts.sampling.diagnostics import Estimate, summarize

__all__ = ["ChainRecords"]


class ChainRecords:
    """Block records of ``K`` chains (see the module docstring).

    Examples
    --------
    >>> from rigidpts.sampling._kernels import Blocks
    >>> r = ChainRecords(max_records=64)
    >>> x = np.random.default_rng(0).normal(size=(2, 128, 4))
    >>> r.append(Blocks(x, x**2 + 1.0, None, None))
    >>> r.count, r.block_len          # 128 records merged pairwise into 64 of 2 states
    (64, 2)
    >>> bool(abs(r.estimates(0.0, "sokal")[0]["C"].mean - x[..., 0].mean()) < 1e-12)
    True
    """

    def __init__(self, max_records: int = 4096, block_len: int = 1):
        self.max_records = max(int(max_records), 64) // 2 * 2
        self.block_len = int(block_len)
        self.mean: NDArray[np.float64] | None = None   # (K, records, observables)
        self.sq: NDArray[np.float64] | None = None
        self.forces: NDArray[np.float64] | None = None  # (K, records, moving contacts)

    def __repr__(self) -> str:
        chains = 0 if self.mean is None else len(self.mean)
        snaps = "" if self.forces is None else f", snapshots={self.forces.shape[1]}"
        return (f"ChainRecords(chains={chains}, records={self.count},"
                f" block_len={self.block_len}, max_records={self.max_records}{snaps})")

    @property
    def count(self) -> int:
        """Records per chain."""
        return 0 if self.mean is None else int(self.mean.shape[1])

    def append(self, blocks: Blocks) -> None:
        """Add one advance's records; merge pairs while above ``max_records``."""
        if self.mean is None:
            self.mean, self.sq, self.forces = blocks.mean, blocks.sq, blocks.f
        else:
            self.mean = np.concatenate([self.mean, blocks.mean], axis=1)
            self.sq = np.concatenate([self.sq, blocks.sq], axis=1)
            if blocks.f is not None:
                self.forces = np.concatenate([self.forces, blocks.f], axis=1)
        while self.mean.shape[1] > self.max_records and self.mean.shape[1] % 2 == 0:
            k, r, o = self.mean.shape
            self.mean = self.mean.reshape(k, r // 2, 2, o).mean(axis=2)
            self.sq = self.sq.reshape(k, r // 2, 2, o).mean(axis=2)
            if self.forces is not None:
                self.forces = self.forces[:, 1::2]  # thinning keeps a valid series
            self.block_len *= 2

    def summaries(self, observable: str, burn_fraction: float, window: str,
                  pooled: bool) -> list[Estimate]:
        """One estimate of all chains pooled, or one per chain, after the burn-in."""
        if self.mean is None:
            raise ValueError("run the sampler first")
        j = OBSERVABLES.index(observable)
        burn = int(burn_fraction * self.count)
        mean, sq = self.mean[:, burn:, j], self.sq[:, burn:, j]
        groups = [(mean, sq)] if pooled else [(mean[k], sq[k]) for k in range(len(mean))]
        return [summarize(m, self.block_len, max(float(q.mean() - m.mean() ** 2), 0.0),
                          window) for m, q in groups]

    def estimates(self, burn_fraction: float, window: str) -> tuple[dict[str, Estimate], int]:
        """Every observable, chains pooled, and the burn-in in states per chain."""
        burn = int(burn_fraction * self.count)
        out = {name: self.summaries(name, burn_fraction, window, pooled=True)[0]
               for name in OBSERVABLES}
        return out, burn * self.block_len

    def kept_forces(self, burn_fraction: float) -> NDArray[np.float64]:
        """The force snapshots after the burn-in, shape (K, S, moving contacts)."""
        if self.forces is None:
            raise ValueError("no snapshots: build the sampler with keep_forces=True and run it")
        return self.forces[:, int(burn_fraction * self.forces.shape[1]):]
