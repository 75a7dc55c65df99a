"""One-time loading of the sampler's compiled (numba) kernels, outside any timed run."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["load_kernels"]

_LOADED: set[tuple[str, str]] = set()


def load_kernels(method: str = "chr", rounding: str = "dikin", biased: bool = False) -> None:
    """Load (compile on a cold cache) the numba kernels of ``method`` once per process
    (``biased``: its kernels under a bias too).

    :meth:`Sampler.run` calls it before its clock starts, so that a time budget measures the
    sampling, not the one-time loading of machine code (about 0.2 s from the on-disk cache).

    Examples
    --------
    >>> load_kernels("chr")          # idempotent: the second call returns at once
    >>> load_kernels("chr")
    """
    key = (method, rounding, biased)
    if key in _LOADED:
        return
    _LOADED.add(key)
    from rigidpts.rank.frontal import DEFAULT_PRIME, basis_pivots_mod_p

    def pivots() -> tuple[NDArray, NDArray]:  # the exact pass of a region's sparse null space
        return basis_pivots_mod_p([0, 0, 0], [0, 1, 2], [1, 1, 1], (1, 3), DEFAULT_PRIME)

    from rigidpts.sampling.sampler import Sampler  # the sampler imports this module

    A, b = np.ones((1, 3)), np.ones(1)  # a triangle: the smallest polytope with dn = 2
    Sampler.from_arrays(A, b, method=method, rounding=rounding, chains=2, seed=0,
                        pivots=pivots).run(steps=8)
    if biased:
        Sampler.from_arrays(A, b, method=method, rounding=rounding, chains=2, seed=0,
                            pivots=pivots, bias="tilt:1").run(steps=8)
