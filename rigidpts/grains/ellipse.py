"""Ellipses (2D): one normal force per contact on a line of action that need not pass through
the centres, so each grain has three rows, x, y and the torque.

Two ellipses touch where the Perram-Wertheim contact function is below 1
(:mod:`rigidpts.grains.perram_wertheim`); the normal is the common normal of the touching
scaled ellipses and the force acts at their contact point ``p``, so a column of ``A`` has
``-n`` and ``-(p - x_i) x n`` at end ``i``, ``+n`` and ``+(p - x_j) x n`` at end ``j``, and the
stress entries ``(n^a r^b + n^b r^a) / 2``. A circle (aspect ratio exactly 1) has its
contact's anchor at its centre, so its lever arm is exactly 0, and a pair of circles gives the
disk column, force and normal bit for bit. Rattlers are grains with fewer than 3 contacts:
three forces can balance a force and a torque when their lines of action meet in one point.
"""

from __future__ import annotations

import weakref
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from rigidpts.errors import InvalidPackingError
from rigidpts.grains.base import GrainModel, stress_components
from rigidpts.grains.central import CentralForces
from rigidpts.grains.exact import cross2, exact_ints, separations_from_positions
from rigidpts.grains.perram_wertheim import EllipseContacts, cross, shape_matrices

__all__ = ["Ellipses"]

_COLUMNS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _geometry(packing: Any, i: NDArray, j: NDArray, vector: NDArray) -> EllipseContacts:
    m = shape_matrices(packing.radii * packing.aspect_ratios, packing.radii, packing.angles)
    return EllipseContacts.compute(m[i], m[j], vector)


class Ellipses(GrainModel):
    """Ellipses with semi-minor axes ``radii``, ``aspect_ratios >= 1`` and ``angles``:
    3 rows per grain (force and torque), one normal force per contact.

    Examples
    --------
    >>> m = Ellipses()
    >>> m.name, m.rows_per_grain, m.unknowns_per_contact, m.min_contacts, m.grain_arrays
    ('ellipse', 3, 1, 3, ('aspect_ratios', 'angles'))
    >>> m.n_isostatic_contacts(10)
    29
    """

    name: ClassVar[str] = "ellipse"
    grain_arrays: ClassVar[tuple[str, ...]] = ("aspect_ratios", "angles")
    jams_hypostatic: ClassVar[bool] = True
    angular: ClassVar[bool] = True

    def __init__(self, dim: int = 2) -> None:
        if dim != 2:
            raise InvalidPackingError(f"ellipses are two-dimensional; got dim={dim}")
        super().__init__(2)

    @property
    def rows_per_grain(self) -> int:
        """3: x, y and the torque (even at aspect ratio 1, where the torque row is zero)."""
        return 3

    @property
    def min_contacts(self) -> int:
        return 3

    def validate(self, packing: Any) -> None:
        asp = packing.aspect_ratios
        if np.any(asp < 1.0):
            raise InvalidPackingError(f"aspect ratios must be >= 1 (semi-major over"
                                      f" semi-minor), min {float(asp.min()):g}")

    def semi_axes(self, packing: Any) -> NDArray[np.float64]:
        return np.column_stack([packing.radii * packing.aspect_ratios, packing.radii])

    # -- contacts -----------------------------------------------------------------------
    def touching(self, packing: Any, i: NDArray, j: NDArray, vector: NDArray) -> NDArray[np.bool_]:
        return _geometry(packing, i, j, vector).F < 1.0

    def contact_geometry(self, network: Any) -> EllipseContacts:
        return _geometry(network.packing, network.i, network.j, network.vector)

    @staticmethod
    def round_ends(network: Any) -> NDArray[np.bool_]:
        """Per contact: is end i, end j a circle (aspect ratio exactly 1)? Shape (n, 2)."""
        round_ = network.packing.aspect_ratios == 1.0
        return np.column_stack([round_[network.i], round_[network.j]])

    def normal(self, network: Any) -> NDArray[np.float64]:
        central = network.vector / network.distance[:, None]
        both = self.round_ends(network).all(axis=1)[:, None]  # two circles: the disk normal
        return np.where(both, central, network.grain_geometry.normal)

    def contact_distance(self, network: Any) -> NDArray[np.float64]:
        s = network.packing.radii[network.i] + network.packing.radii[network.j]
        both = self.round_ends(network).all(axis=1)
        return np.where(both, s, network.distance / np.sqrt(network.grain_geometry.F))

    def force(self, network: Any) -> NDArray[np.float64]:
        central = CentralForces(2).force(network)
        g = network.grain_geometry
        both = self.round_ends(network).all(axis=1)  # two circles: the disk force, bit for bit
        return np.where(both, central, network.packing.k * (1.0 - np.sqrt(g.F)) * g.scale)

    def lever_arms(self, network: Any) -> NDArray[np.float64]:
        """``(a - x_i) x n`` and ``(a - x_j) x n`` with ``a`` the centre of a circular end if
        the contact has one (exactly 0), else the Perram-Wertheim contact point; any point of
        the line of action gives the same torques, and one point per contact keeps rigid
        rotations exact (:mod:`rigidpts.rank.integer`)."""
        round_ends = self.round_ends(network)
        anchor = network.grain_geometry.point.copy()
        ri, rj = round_ends.T
        anchor[rj] = network.vector[rj]
        anchor[ri] = 0.0
        lever = np.column_stack([cross(anchor, network.normal),
                                 cross(anchor - network.vector, network.normal)])
        lever[round_ends] = 0.0  # exactly, not to round-off
        return lever

    def column_entries(self, network: Any, contacts: NDArray[np.int64]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        nrm = network.normal[contacts]
        lev = network.lever_arms[contacts]
        return (np.column_stack([-nrm, -lev[:, 0]]), np.column_stack([nrm, lev[:, 1]]))

    def stress_entries(self, network: Any, contacts: NDArray[np.int64]) -> NDArray[np.float64]:
        """``(n^a r^b + n^b r^a) / 2``, and the disk entry ``r^a r^b / r`` for two circles."""
        vec, nrm = network.vector[contacts], network.normal[contacts]
        central = CentralForces(2).stress_entries(network, contacts)
        both = self.round_ends(network).all(axis=1)[contacts]
        cols = [0.5 * (nrm[:, a] * vec[:, b] + nrm[:, b] * vec[:, a])
                for a, b in stress_components(2)]
        return np.where(both[:, None], central, np.column_stack(cols).reshape(central.shape))

    def integer_columns(self, network: Any, generic_prime: int | None, seed: int | None
                        ) -> tuple[NDArray, NDArray, NDArray]:
        """A contact is a line of action: direction ``n`` and anchor ``a`` (relative to
        ``x_i``). Integer form: ``X, B, A = 2**K (x, L, a)`` with one ``K`` for all lengths,
        ``N = 2**J n``; force rows ``-/+ N``, torque rows ``-(A x N)``, ``+((A - D) x N)``,
        stress rows ``N^a D^b + N^b D^a``. Random ``X, B, N, A`` give the generic matrix."""
        if generic_prime is None:
            cached = _COLUMNS.get(network)
            if cached is None:
                g = network.grain_geometry
                _, K = exact_ints(np.concatenate([network.packing.positions.ravel(),
                                                  network.packing.box, g.point.ravel()]))
                X, _ = exact_ints(network.packing.positions, K)
                B, _ = exact_ints(network.packing.box, K)
                A, _ = exact_ints(g.point, K)
                N, _ = exact_ints(network.normal)
                cached = self._columns(network, X, B, N, A)
                _COLUMNS[network] = cached
            return cached
        rng = np.random.default_rng(seed)
        p, n = generic_prime, network.n_contacts
        X = rng.integers(0, p, size=(network.packing.n, 2)).astype(object)
        B = rng.integers(0, p, size=2).astype(object)
        N = rng.integers(0, p, size=(n, 2)).astype(object)
        A = rng.integers(0, p, size=(n, 2)).astype(object)
        return self._columns(network, X, B, N, A)

    def _columns(self, network: Any, X: NDArray, B: NDArray, N: NDArray,
                 anchor: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        i, j = network.i, network.j
        D = separations_from_positions(i, j, network.shift, X, B)
        round_ends = self.round_ends(network)
        ci, cj = round_ends[:, 0], round_ends[:, 1]
        N = N.copy()
        N[ci & cj] = D[ci & cj]  # two circles: the disk column
        A = anchor.copy()
        A[cj] = D[cj]
        A[ci] = 0
        zero = np.zeros(len(i), dtype=object)
        ti, tj = cross2(A, N), cross2(A - D, N)
        ti[ci], tj[cj] = zero[ci], zero[cj]
        Ei = np.column_stack([-N[:, 0], -N[:, 1], -ti]).astype(object)
        Ej = np.column_stack([N[:, 0], N[:, 1], tj]).astype(object)
        S = np.column_stack([2 * N[:, 0] * D[:, 0], N[:, 0] * D[:, 1] + N[:, 1] * D[:, 0],
                             2 * N[:, 1] * D[:, 1]]).astype(object)
        return Ei, Ej, S

    # -- per-grain sums -----------------------------------------------------------------
    def grain_loads(self, network: Any, forces: NDArray[np.float64] | None = None
                    ) -> NDArray[np.float64]:
        if forces is None:
            return np.column_stack([network.net_force, network.net_torque])
        return super().grain_loads(network, forces)

    def residual_scale(self, packing: Any) -> NDArray[np.float64]:
        """1 on the force rows, the semi-major axis ``a_i`` on the torque row: a torque over
        ``a_i`` counts as a force."""
        return np.column_stack([np.ones(packing.n), np.ones(packing.n),
                                packing.radii * packing.aspect_ratios])

    def stress_tensor(self, network: Any) -> NDArray[np.float64]:
        """The symmetric part of ``(1/V) sum_c f_c n^a r^b`` (its antisymmetric part is the
        sum of the torques, zero in equilibrium); the disk terms for two circles."""
        w = (network.force / network.distance)[:, None, None]
        outer = network.vector[:, :, None] * network.vector[:, None, :]
        terms = w * outer
        fn = network.force[:, None] * network.normal
        t = fn[:, :, None] * network.vector[:, None, :]
        t = 0.5 * (t + np.swapaxes(t, 1, 2))
        both = self.round_ends(network).all(axis=1)[:, None, None]  # circles: the disk terms
        terms = np.where(both, terms, t)
        return np.sum(terms, axis=0) / network.packing.volume
