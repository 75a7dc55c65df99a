"""The BLAS threading policy of the library's own solves (a sampler's set-up).

A sampler's set-up is dense and sparse linear algebra: the sparse LU and its triangular
solves with ``2 dn`` right-hand sides (:func:`~rigidpts.sampling.null_space.projected_null_space`),
thin QRs, the Gram eigh or the SVD of bare arrays, the analytic centre's Newton steps and
the Dikin rounding (:mod:`rigidpts.sampling.polytope`), the billiard's Gram matrix. On a
machine whose cores are busy, an OpenBLAS that starts one thread per core spins in its
thread wait while the threads fight for the cores: a 633 x 633 eigh took 2-4 s against
0.05 s on one thread, and the N = 4096 whole-system set-up of issue 26 went from seconds to
minutes. So the policy is:

- **one BLAS thread by default** inside the set-up (:func:`blas_limits`, through
  ``threadpoolctl``), whatever the machine: a time budget must hold on a loaded machine;
- ``RIGIDPTS_BLAS_THREADS=K`` (the environment) or the sampler's keyword
  ``blas_threads=K`` (it wins over the environment) asks for ``K`` threads, for a user who
  knows the cores are free; ``0`` leaves the BLAS as it was configured (e.g. by
  ``OPENBLAS_NUM_THREADS``);
- outside the set-up nothing is changed (the walks are numba kernels and use no BLAS).

The measured effect (``benchmarks/bench_budget.py --blas``, N = 4096 whole system at
``phi_J + 0.01``: the set-up on 1 and 2 BLAS threads, on an idle machine and with the
other core loaded by a busy loop) is in docs/sampling.md, "Budgets".

Examples
--------
>>> resolve_blas_threads(3), resolve_blas_threads(0), resolve_blas_threads(None) >= 0
(3, 0, True)
>>> with blas_limits(1) as n:
...     n
1
"""

from __future__ import annotations

import contextlib
import numbers
import os
from collections.abc import Iterator
from typing import Any

from rigidpts.errors import ParameterError, show

__all__ = ["BLAS_THREADS_ENV", "DEFAULT_BLAS_THREADS", "blas_limits", "resolve_blas_threads"]

BLAS_THREADS_ENV = "RIGIDPTS_BLAS_THREADS"
"""The environment variable that sets the BLAS threads of the set-up (``0``: leave as is)."""
DEFAULT_BLAS_THREADS = 1
"""BLAS threads inside the set-up when neither the keyword nor the environment says."""

_CONTROLLER: Any = None


def resolve_blas_threads(threads: int | None = None) -> int:
    """The BLAS threads of a set-up: ``threads`` if given, else :data:`BLAS_THREADS_ENV`,
    else :data:`DEFAULT_BLAS_THREADS`; ``0`` means leave the BLAS as configured.

    Raises
    ------
    ParameterError
        Not an integer ``>= 0`` (the keyword or the environment variable, named).
    """
    where, value = "blas_threads", threads
    if value is None:
        env = os.environ.get(BLAS_THREADS_ENV, "").strip()
        if not env:
            return DEFAULT_BLAS_THREADS
        where = BLAS_THREADS_ENV
        try:
            value = int(env)
        except ValueError:
            raise ParameterError(f"{where} must be an integer >= 0, got {env!r}") from None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise ParameterError(f"{where} must be an integer >= 0, got {show(value)}")
    return int(value)


@contextlib.contextmanager
def blas_limits(threads: int | None = None) -> Iterator[int]:
    """Run the block with the set-up's BLAS threads (:func:`resolve_blas_threads`); yields
    the number (0: unchanged). The previous limits are restored on exit."""
    n = resolve_blas_threads(threads)
    if n == 0:
        yield 0
        return
    global _CONTROLLER
    if _CONTROLLER is None:  # one inspection of the loaded libraries per process
        import scipy.linalg  # noqa: F401 (load SciPy's BLAS before the inspection)
        from threadpoolctl import ThreadpoolController

        _CONTROLLER = ThreadpoolController()
    with _CONTROLLER.limit(limits=n, user_api="blas"):
        yield n
