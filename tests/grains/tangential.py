"""A test-only grain model with two unknowns per contact: disks carrying a normal and a
tangential force, with torque rows (the statics of frictional disks without friction limits).

Contact ``(i, j)``, unit normal ``n = d / r`` from ``i`` to ``j`` and tangent ``t = (-n_y, n_x)``,
acts at the point dividing the centre line in the ratio ``R_i : R_j`` (lever arms
``l_i = r R_i / s``, ``l_j = r R_j / s``, ``s = R_i + R_j``). Its unknowns are ``f_n`` (on ``j``
along ``+n``) and ``f_t`` (on ``j`` along ``+t``); since ``n x t = 1`` the tangential force
gives both grains the torque ``-l f_t``. Columns on the rows (x, y, torque) of the two ends:

    f_n:  i: (-n, 0)        j: (+n, 0)
    f_t:  i: (-t, -l_i)     j: (+t, -l_j)

and on the stress rows ``(F^a r^b + F^b r^a) / 2`` with ``F = n`` or ``t``. Rigid motions
(translations, and the rotation ``(-y_g, x_g, 1)``) are left null vectors: ``t . perp(d) = r =
l_i + l_j``. A frictionless packing's forces are ``(f0, 0)``.

Exact integer columns (one scale per column, per row kind): with ``D = 2^K d`` exact and
``R = R_int / 2^J``, ``s_int = R_i,int + R_j,int``, the ``f_n`` column times ``2^(2K) r`` and the
``f_t`` column times ``2^(2K) r s_int``, force rows times ``2^-K``, stress rows times 2:

    f_n:  i: (-D, 0)                     j: (+D, 0)                    stress 2 D^a D^b
    f_t:  i: (-s perp D, -R_i (D.D))     j: (+s perp D, -R_j (D.D))    stress s (P^a D^b + P^b D^a)

with ``P = perp D = (-D_y, D_x)`` and ``s = s_int``. Generic: random ``D`` (positions, lattice)
and random integer radii.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from rigidpts.grains import CentralForces, GrainModel, register_grain_model, stress_components
from rigidpts.grains.central import exact_separations, random_separations
from rigidpts.grains.exact import exact_ints
from rigidpts.grains.frictional import sticking_integer_columns

__all__ = ["TangentialDisks", "NAME"]

NAME = "tangential-disk"


def _perp(v: NDArray) -> NDArray:
    return np.column_stack([-v[:, 1], v[:, 0]])


class TangentialDisks(GrainModel):
    """Disks with a normal and a tangential force per contact and torque rows."""

    name: ClassVar[str] = NAME
    unknowns_per_contact: ClassVar[int] = 2
    nonnegative_unknowns: ClassVar[bool] = False  # f_t takes either sign

    def __init__(self, dim: int = 2) -> None:
        if dim != 2:
            raise ValueError("tangential disks are 2D")
        super().__init__(2)
        self._central = CentralForces(2)

    @property
    def rows_per_grain(self) -> int:
        return 3

    def normal(self, network: Any) -> NDArray[np.float64]:
        return self._central.normal(network)

    def contact_distance(self, network: Any) -> NDArray[np.float64]:
        return self._central.contact_distance(network)

    def force(self, network: Any) -> NDArray[np.float64]:
        return self._central.force(network)

    def _levers(self, network: Any, contacts: NDArray[np.int64]) -> tuple[NDArray, NDArray]:
        r = network.packing.radii
        i, j = network.i[contacts], network.j[contacts]
        dist = network.distance[contacts]
        s = r[i] + r[j]
        return dist * r[i] / s, dist * r[j] / s

    def lever_arms(self, network: Any) -> NDArray[np.float64]:
        return np.zeros((network.n_contacts, 2))  # the normal forces pass through the centres

    def column_entries(self, network: Any, contacts: NDArray[np.int64]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        n = network.normal[contacts]
        t = _perp(n)
        li, lj = self._levers(network, contacts)
        zero = np.zeros(len(contacts))
        at_i = np.empty((len(contacts), 2, 3))
        at_j = np.empty((len(contacts), 2, 3))
        at_i[:, 0] = np.column_stack([-n, zero])
        at_j[:, 0] = np.column_stack([n, zero])
        at_i[:, 1] = np.column_stack([-t, -li])
        at_j[:, 1] = np.column_stack([t, -lj])
        return at_i.reshape(-1, 3), at_j.reshape(-1, 3)

    def stress_entries(self, network: Any, contacts: NDArray[np.int64]) -> NDArray[np.float64]:
        n, vec = network.normal[contacts], network.vector[contacts]
        out = np.empty((len(contacts), 2, 3))
        for k, (a, b) in enumerate(stress_components(2)):
            for u, F in enumerate((n, _perp(n))):
                out[:, u, k] = 0.5 * (F[:, a] * vec[:, b] + F[:, b] * vec[:, a])
        return out.reshape(-1, 3)

    def integer_columns(self, network: Any, generic_prime: int | None, seed: int | None
                        ) -> tuple[NDArray, NDArray, NDArray]:
        if generic_prime is None:
            D, _ = exact_separations(network)
            R, _ = exact_ints(network.packing.radii)
        else:
            D = random_separations(network, generic_prime, seed)
            rng = np.random.default_rng(None if seed is None else seed + 1)
            R = rng.integers(1, generic_prime, size=network.packing.n).astype(object)
        Ei, Ej, S = sticking_integer_columns(D, R[network.i], R[network.j])
        return Ei.reshape(-1, 3), Ej.reshape(-1, 3), S.reshape(-1, 3)

    def residual_scale(self, packing: Any) -> NDArray[np.float64]:
        return np.column_stack([np.ones(packing.n), np.ones(packing.n), packing.radii])


register_grain_model(NAME, TangentialDisks)
