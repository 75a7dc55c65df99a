"""The sampling problem as given, before any factorisation: ``{f >= 0 : A f = b}`` with its
reference network, the measure on it, and warm-start networks mapped into a rounding."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.linalg import solve_triangular

from rigidpts.errors import ParameterError
from rigidpts.sampling.bias import Bias, BiasTerms, parse_bias
from rigidpts.sampling.polytope import Polytope, Rounding

__all__ = ["Problem", "resolve_bias", "warm_coordinates"]


@dataclass(frozen=True)
class Problem:
    """``{f >= 0 : A f = b}`` validated but not prepared yet (prepared by the first run)."""

    A: sp.csr_matrix
    b: NDArray[np.float64]
    f0: NDArray[np.float64] | None
    face: str
    pivots: Any = None  # () -> (rows, cols) of a non-singular block of A, for the sparse basis
    check_bounded: bool = False  # a wrapped region: its polytope may be unbounded
    dim: int | None = None  # the network's spatial dimension, for the set-up cost model
    mean_divisor: float | None = None  # of the mean_force observable (a lift's own)

    @property
    def nullity_bound(self) -> int:
        """``n - m <= dn``: a lower bound on the dimension, known before any factorisation."""
        return max(self.A.shape[1] - self.A.shape[0], 0)


def resolve_bias(bias: Any, n_contacts: int) -> tuple[Bias, BiasTerms | None]:
    """The measure of a sampler: ``(bias, terms)``, the terms None until they can be built
    from the prepared polytope's reference (``tilt``, ``gauss`` from arrays) or for flat.

    Raises
    ------
    ParameterError
        An unknown measure, ``shear`` without the region's terms, or terms whose length is
        not the number of contacts.
    """
    if isinstance(bias, BiasTerms):
        if bias.linear.shape != (n_contacts,):
            raise ParameterError(f"bias terms have {bias.linear.shape[0]} contacts, the"
                                 f" problem {n_contacts}")
        return bias.bias, bias
    b = parse_bias(bias)
    if b.kind == "shear" and not b.is_flat:
        raise ParameterError("shear:BETA needs the region's geometry: use Sampler.from_system"
                             " (or pass BiasTerms from rigidpts.sampling.bias.bias_terms)")
    return b, None


def warm_coordinates(start: NDArray, poly: Polytope, rounding: Rounding,
                     chains: int) -> NDArray[np.float64]:
    """Rounded coordinates of the ``start`` networks (checked: on ``A f = b``, inside).

    Raises
    ------
    ParameterError
        A start of the wrong shape, not strictly positive on the face, or off ``A f = b``.
    """
    if start.shape[1] != poly.n or len(start) not in (1, chains):
        raise ParameterError(f"start must have shape ({chains}, {poly.n}) or ({poly.n},), got"
                             f" {start.shape}")
    f = np.broadcast_to(start, (chains, poly.n))
    if np.any(f[:, poly.zero] != 0) or not np.all(f[:, poly.free] > 0):
        raise ParameterError("start networks must be strictly positive on the face")
    worst = max(poly.residual(row) for row in f)
    if not worst <= 1e-8:
        raise ParameterError(f"start networks miss A f = b by {worst:.3g} (relative)")
    c = (f[:, poly.free] - poly.x) @ poly.G  # G is orthonormal: exact coefficients
    return solve_triangular(rounding.T, c.T, lower=True).T
