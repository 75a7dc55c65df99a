"""Disks (d = 2) and spheres (d = 3) with central forces: one normal force per contact.

A contact's force acts along the centre line, so its column of ``A`` has ``-n`` on the ``d``
rows of end ``i`` and ``+n`` on those of end ``j``, and ``r^a r^b / r`` on the stress rows.
The pair energy is harmonic, ``U = (k/2)(1 - r/s)^2`` for ``r < s = R_i + R_j``, so the spring
force is ``f0 = (k/s)(1 - r/s)``. In exact arithmetic column ``c`` is ``1/|d_c|`` times the
integer column ``(-D, +D, D^a D^b)`` with ``D = 2^K d`` the exact separation
(:mod:`rigidpts.rank.integer`).
"""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rigidpts.grains.base import GrainModel, stress_components
from rigidpts.grains.exact import exact_integer_state, separations_from_positions

__all__ = ["CentralForces", "exact_separations", "random_separations", "separation_stress"]

_SEPARATIONS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _norms(vectors: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row norms; ``np.hypot`` pairwise, so 2D values are exactly ``hypot(x, y)``."""
    return np.hypot.reduce(vectors, axis=1) if len(vectors) else np.zeros(0)


def exact_separations(network: Any) -> tuple[NDArray[np.object_], int]:
    """Exact integer separations ``D = 2^K d`` of every contact, and ``K`` (cached per
    network; nothing is rounded anywhere).

    Examples
    --------
    >>> D, K = exact_separations(ContactNetwork(k4_packing()))
    >>> D.tolist(), K
    ([[3, 0], [0, 3], [3, 3], [-3, 3], [0, 3], [3, 0]], 2)
    """
    cached = _SEPARATIONS.get(network)
    if cached is None:
        X, L, K = exact_integer_state(network.packing)
        cached = (separations_from_positions(network.i, network.j, network.shift, X, L), K)
        _SEPARATIONS[network] = cached
    return cached


def random_separations(network: Any, p: int, seed: int | None = 0) -> NDArray[np.object_]:
    """Separations ``P_j + shift * Lambda - P_i`` for random positions ``P`` and a random
    lattice ``Lambda`` in ``F_p``: the same combinatorics and periodic shifts, generic
    geometry. The rank of these columns is the generic rank with probability at least
    ``1 - (r + d + 1) / p`` (Schwartz-Zippel: an ``r x r`` minor has degree at most
    ``r + d + 1`` in the coordinates, stress entries being quadratic).

    Examples
    --------
    >>> random_separations(ContactNetwork(k4_packing()), 101, seed=1).shape
    (6, 2)
    """
    rng = np.random.default_rng(seed)
    d = network.dim
    P = rng.integers(0, p, size=(network.packing.n, d)).astype(object)
    lam = rng.integers(0, p, size=d).astype(object)
    return separations_from_positions(network.i, network.j, network.shift, P, lam)


def separation_stress(D: NDArray[np.object_]) -> NDArray[np.object_]:
    """Integer stress entries ``D^a D^b`` of central columns, shape (n, d(d+1)/2)."""
    d = D.shape[1]
    S = np.empty((len(D), d * (d + 1) // 2), dtype=object)
    for k, (a, b) in enumerate(stress_components(d)):
        S[:, k] = D[:, a] * D[:, b]
    return S


class CentralForces(GrainModel):
    """Round grains with central forces in ``d`` dimensions: ``d`` rows per grain, one
    normal force per contact.

    Examples
    --------
    >>> m = CentralForces(2)
    >>> m.name, m.rows_per_grain, m.unknowns_per_contact, m.n_isostatic_contacts(10)
    ('disk', 2, 1, 19)
    >>> CentralForces(3).name, CentralForces(3).n_stress_rows
    ('sphere', 6)
    """

    def __init__(self, dim: int = 2) -> None:
        if dim not in (2, 3):
            raise ValueError(f"central-force grains are 2D or 3D, got dim={dim}")
        super().__init__(dim)

    @property
    def name(self) -> str:  # type: ignore[override]
        """``"disk"`` in 2D, ``"sphere"`` in 3D."""
        return "disk" if self.dim == 2 else "sphere"

    @property
    def pebble_game(self) -> bool:  # type: ignore[override]
        """Laman: the (2,3) pebble game gives the generic rank of 2D bar frameworks."""
        return self.dim == 2

    def normal(self, network: Any) -> NDArray[np.float64]:
        return network.vector / network.distance[:, None]

    def contact_distance(self, network: Any) -> NDArray[np.float64]:
        return network.packing.radii[network.i] + network.packing.radii[network.j]

    def force(self, network: Any) -> NDArray[np.float64]:
        s = network.packing.radii[network.i] + network.packing.radii[network.j]
        return (network.packing.k / s) * (1.0 - network.distance / s)

    def column_entries(self, network: Any, contacts: NDArray[np.int64]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        nrm = network.normal[contacts]
        return -nrm, nrm

    def stress_entries(self, network: Any, contacts: NDArray[np.int64]) -> NDArray[np.float64]:
        vec, r = network.vector[contacts], network.distance[contacts]
        return np.column_stack([vec[:, a] ** 2 / r if a == b else vec[:, a] * vec[:, b] / r
                                for a, b in stress_components(self.dim)]
                               ).reshape(len(contacts), self.n_stress_rows)

    def integer_columns(self, network: Any, generic_prime: int | None, seed: int | None
                        ) -> tuple[NDArray, NDArray, NDArray]:
        if generic_prime is None:
            D, _ = exact_separations(network)
        else:
            D = random_separations(network, generic_prime, seed)
        return -D, D, separation_stress(D)

    def grain_loads(self, network: Any, forces: NDArray[np.float64] | None = None
                    ) -> NDArray[np.float64]:
        if forces is None:
            return network.net_force
        return super().grain_loads(network, forces)

    def stress_tensor(self, network: Any) -> NDArray[np.float64]:
        """``sigma_ab = (1/V) sum_c f_c r^a r^b / r``, shape (d, d)."""
        w = (network.force / network.distance)[:, None, None]
        outer = network.vector[:, :, None] * network.vector[:, None, :]
        return np.sum(w * outer, axis=0) / network.packing.volume
