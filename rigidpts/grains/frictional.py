"""Frictional disks: a normal and a tangential force per contact, force and torque rows.

A frictional disk packing lists its contacts and their forces (:class:`ContactForces`,
``packing.contact_forces``): which pairs touch, the normal force ``fn >= 0``, the tangential
force ``ft`` and the friction coefficient ``mu``. Every grain has three rows of ``A``, the
force ``(x, y)`` and the torque about its centre.

Contact ``(i, j)`` has unit normal ``n = d / r`` from ``i`` to ``j`` (``d`` the minimum-
image separation, ``r = |d|``) and tangent ``t = (-n_y, n_x)``. The force on ``j`` is ``fn n
+ ft t``, on ``i`` its opposite. It acts at the *contact point*, which divides the centre
line in the ratio ``R_i : R_j`` unless the table says where it is (``ContactForces.arm``:
LAMMPS puts it in the middle of the overlap): the lever arms are ``l_i = r R_i / (R_i +
R_j)`` and ``l_j = r R_j / (R_i + R_j)``. For touching disks (``r = R_i + R_j``) these are
the radii; for measured data, where centre distances are not exactly ``R_i + R_j``, the
point stays on the centre line and the arms add up to ``r``, so the rigid rotation of a
cluster is still an exact left null vector of ``A``. Since ``n x t = 1`` the tangential
force turns both grains the same way, with torques ``-l_i ft`` and ``-l_j ft``; the normal
force passes through both centres. A sticking contact has two unknowns, columns on the rows
``(x, y, torque)`` of its two ends:

    fn:  i: (-n, 0)        j: (+n, 0)
    ft:  i: (-t, -l_i)     j: (+t, -l_j)

A *sliding* contact (``|ft| = mu fn``, :class:`ContactForces`) has one unknown, ``fn``, and
its tangential force is tied to it, ``ft = sigma mu fn`` with ``sigma = sign(ft)``: its single
column is ``fn``'s plus ``sigma mu`` times ``ft``'s. The whole periodic system has three
stress rows, the symmetric part of ``sum_c F_c (x) d_c`` (the antisymmetric part is the sum of
the torques).

Counts: with ``n_stick`` sticking and ``n_slide`` sliding variable contacts and ``m``
constraint grains, the nominal nullity is ``2 n_stick + n_slide - 3 m`` (less 3 stress rows
for the whole system). A packing in a fixed periodic box needs ``2 n_stick + n_slide >=
3 N' - 1`` (3 rows per grain, less 2 translations, plus one for pressure): ``z -> 3 = d + 1``
for ``mu -> infinity`` with no sliding. Rattlers are grains with fewer than two contacts,
removed recursively: a grain held by one contact cannot be in equilibrium unless that contact
carries nothing, while two contacts can hold it with friction (the force along the chord of
the two contact points).

Exact integer columns (each column times a positive factor, each kind of row times a fixed
one; :mod:`rigidpts.rank.integer`): with ``D = 2^K d`` exact, radii ``R = R_int / 2^J`` and
``s = R_i,int + R_j,int``, ``P = (-D_y, D_x)``,

    fn:  i: (-D, 0)                     j: (+D, 0)                    stress 2 D^a D^b
    ft:  i: (-s P, -R_i,int (D.D))      j: (+s P, -R_j,int (D.D))     stress s (P^a D^b + P^b D^a)

and a sliding contact with ``mu = p / q`` exactly is ``q s`` times the ``fn`` column plus
``sigma p`` times the ``ft`` column. The *generic* columns (a random prime) are those of a
generic body-bar framework with the same combinatorics: every contact at a random point
(a pin) with random force directions, one bar per unknown. Their rank is the (3,3) count of
bodies and bars (Tay); where the true rank is lower the geometry is special, for example the
counter-rotating "gear" motion of disks around a contact cycle of even length
(``docs/friction.md``).
"""

from __future__ import annotations

import weakref
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from rigidpts.grains.base import GrainModel, stress_components
from rigidpts.grains.central import exact_separations, random_separations
from rigidpts.grains.exact import exact_ints, float_to_ratio

__all__ = ["FrictionalDisks", "NAME", "sticking_integer_columns"]

NAME = "frictional-disk"

_ROWS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _perp(v: NDArray) -> NDArray:
    return np.column_stack([-v[:, 1], v[:, 0]])


class FrictionalDisks(GrainModel):
    """Disks with Coulomb friction: 3 rows per grain, 2 unknowns per sticking contact and 1
    per sliding contact.

    Examples
    --------
    A triangle of touching disks, each contact sticking:

    >>> from rigidpts.packing import ContactForces, Packing
    >>> from rigidpts.network import ContactNetwork
    >>> h = np.sqrt(3) / 2
    >>> table = ContactForces([0, 0, 1], [1, 2, 2], fn=[1, 1, 1], ft=[0, 0, 0], mu=0.5)
    >>> p = Packing([[2, 2], [3, 2], [2.5, 2 + h]], [0.5] * 3, [8, 8],
    ...             grain_model=FrictionalDisks(), contact_forces=table)
    >>> net = ContactNetwork(p)
    >>> net.rows_per_grain, net.n_contacts, net.n_unknowns, int(net.rattler.sum())
    (3, 3, 6, 0)
    """

    name: ClassVar[str] = NAME
    unknowns_per_contact: ClassVar[int] = 2
    # jammed below the frictionless count, and a sliding contact takes an unknown away: a
    # region's equilibrium self-stress may exist only because the packing is balanced
    jams_hypostatic: ClassVar[bool] = True
    nonnegative_unknowns: ClassVar[bool] = False  # ft takes either sign
    coulomb_cones: ClassVar[bool] = True  # ... bounded by |ft| <= mu fn
    lists_contacts: ClassVar[bool] = True
    body_bar_game: ClassVar[bool] = True  # generic rank: the (3,3) pebble game

    def __init__(self, dim: int = 2) -> None:
        if dim != 2:
            raise ValueError(f"frictional disks are 2D, got dim={dim}")
        super().__init__(2)

    @property
    def rows_per_grain(self) -> int:
        """Three: the force ``(x, y)`` and the torque."""
        return 3

    @property
    def min_contacts(self) -> int:
        """Two: a grain with fewer contacts carries no load."""
        return 2

    # -- the listed contacts ------------------------------------------------------------
    def listed_contacts(self, packing: Any) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        table = packing.contact_forces
        return table.i, table.j

    def table_rows(self, network: Any) -> NDArray[np.int64]:
        """Row of ``packing.contact_forces`` of each network contact (cached per network)."""
        rows = _ROWS.get(network)
        if rows is None:
            rows = network.packing.contact_forces.index_of(network.i, network.j)
            _ROWS[network] = rows
        return rows

    def sliding(self, network: Any) -> NDArray[np.bool_]:
        """Which network contacts slide."""
        return network.packing.contact_forces.sliding[self.table_rows(network)]

    def fixed_mask(self, packing: Any) -> NDArray[np.bool_]:
        return packing.contact_forces.fixed_mask(packing.n)

    def _free_ends(self, network: Any, contacts: NDArray[np.int64]
                   ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """Per (contact, unknown) kept as a column: is end ``i`` / end ``j`` a grain with
        rows (not fixed)."""
        fixed, keep = network.fixed, self._keep(network, contacts)
        free_i = np.repeat(~fixed[network.i[contacts]], 2)[keep]
        free_j = np.repeat(~fixed[network.j[contacts]], 2)[keep]
        return free_i, free_j

    def friction(self, network: Any) -> NDArray[np.float64]:
        """``mu`` of each network contact."""
        return network.packing.contact_forces.mu[self.table_rows(network)]

    def tangential_force(self, network: Any) -> NDArray[np.float64]:
        """``ft`` of each network contact as listed."""
        return network.packing.contact_forces.ft[self.table_rows(network)]

    def unknown_counts(self, network: Any) -> NDArray[np.int64]:
        return np.where(self.sliding(network), 1, 2).astype(np.int64)

    def _keep(self, network: Any, contacts: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Mask over the (contact, unknown) pairs of ``contacts``: a sliding contact's
        second (tangential) unknown is not a column."""
        keep = np.ones((len(contacts), 2), dtype=bool)
        keep[:, 1] = ~self.sliding(network)[contacts]
        return keep.ravel()

    def _tie(self, network: Any, contacts: NDArray[np.int64]) -> NDArray[np.float64]:
        """``sigma mu`` of each contact's tangential force in its sliding column (0 when
        sticking)."""
        table = network.packing.contact_forces
        rows = self.table_rows(network)[contacts]
        return np.where(table.sliding[rows], table.sign[rows] * table.mu[rows], 0.0)

    # -- geometry and forces ------------------------------------------------------------
    def normal(self, network: Any) -> NDArray[np.float64]:
        return network.vector / network.distance[:, None]

    def contact_distance(self, network: Any) -> NDArray[np.float64]:
        return network.packing.radii[network.i] + network.packing.radii[network.j]

    def force(self, network: Any) -> NDArray[np.float64]:
        return network.packing.contact_forces.fn[self.table_rows(network)]

    def unknown_forces(self, network: Any) -> NDArray[np.float64]:
        """``(fn, ft)`` of each sticking contact and ``fn`` of each sliding one,
        contact-major."""
        out = np.column_stack([self.force(network), self.tangential_force(network)])
        every = np.arange(network.n_contacts, dtype=np.int64)
        return out.ravel()[self._keep(network, every)]

    def _levers(self, network: Any, contacts: NDArray[np.int64]) -> tuple[NDArray, NDArray]:
        dist = network.distance[contacts]
        arm = network.packing.contact_forces.arm
        if arm is not None:
            a = arm[self.table_rows(network)[contacts]]
            return dist * a, dist * (1.0 - a)
        r = network.packing.radii
        i, j = network.i[contacts], network.j[contacts]
        s = r[i] + r[j]
        return dist * r[i] / s, dist * r[j] / s

    def column_entries(self, network: Any, contacts: NDArray[np.int64]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        n = network.normal[contacts]
        t = _perp(n)
        li, lj = self._levers(network, contacts)
        tie = self._tie(network, contacts)[:, None]
        zero = np.zeros(len(contacts))
        at_i = np.empty((len(contacts), 2, 3))
        at_j = np.empty((len(contacts), 2, 3))
        at_i[:, 1] = np.column_stack([-t, -li])
        at_j[:, 1] = np.column_stack([t, -lj])
        at_i[:, 0] = np.column_stack([-n, zero]) + tie * at_i[:, 1]
        at_j[:, 0] = np.column_stack([n, zero]) + tie * at_j[:, 1]
        keep = self._keep(network, contacts)
        free_i, free_j = self._free_ends(network, contacts)  # a wall end has no rows
        return (at_i.reshape(-1, 3)[keep] * free_i[:, None],
                at_j.reshape(-1, 3)[keep] * free_j[:, None])

    def stress_entries(self, network: Any, contacts: NDArray[np.int64]) -> NDArray[np.float64]:
        n, vec = network.normal[contacts], network.vector[contacts]
        tie = self._tie(network, contacts)
        out = np.empty((len(contacts), 2, 3))
        for k, (a, b) in enumerate(stress_components(2)):
            for u, F in enumerate((n, _perp(n))):
                out[:, u, k] = 0.5 * (F[:, a] * vec[:, b] + F[:, b] * vec[:, a])
        out[:, 0] += tie[:, None] * out[:, 1]
        return out.reshape(-1, 3)[self._keep(network, contacts)]

    def integer_columns(self, network: Any, generic_prime: int | None, seed: int | None
                        ) -> tuple[NDArray, NDArray, NDArray]:
        every = np.arange(network.n_contacts, dtype=np.int64)
        keep = self._keep(network, every)
        free_i, free_j = self._free_ends(network, every)  # a wall end has no rows
        if generic_prime is not None:
            Ei, Ej, S = _generic_body_bar_columns(network, generic_prime, seed, keep)
            return Ei * free_i[:, None], Ej * free_j[:, None], S
        D, _ = exact_separations(network)
        table = network.packing.contact_forces
        rows = self.table_rows(network)
        if table.arm is None:  # the ratio R_i : R_j, exactly
            R, _ = exact_ints(network.packing.radii)
            arm_i, arm_j = R[network.i], R[network.j]
        else:  # arm = M / 2^E exactly: the ratio M : 2^E - M
            M, E = exact_ints(table.arm[rows])
            arm_i, arm_j = M, (1 << E) - M
        s = arm_i + arm_j
        Ei, Ej, S = sticking_integer_columns(D, arm_i, arm_j)
        for c in np.flatnonzero(table.sliding[rows]).tolist():
            # mu = M / 2^E exactly: 2^E s times the fn column plus sigma M times the ft one
            M, E = float_to_ratio(float(table.mu[rows[c]]))
            sig = -1 if table.ft[rows[c]] < 0 else 1
            for arr in (Ei, Ej, S):
                arr[c, 0] = (2**E) * s[c] * arr[c, 0] + sig * M * arr[c, 1]
        return (Ei.reshape(-1, 3)[keep] * free_i[:, None],
                Ej.reshape(-1, 3)[keep] * free_j[:, None], S.reshape(-1, 3)[keep])

    def residual_scale(self, packing: Any) -> NDArray[np.float64]:
        """The torque row over the radius counts as a force."""
        return np.column_stack([np.ones(packing.n), np.ones(packing.n), packing.radii])


def sticking_integer_columns(D: NDArray[np.object_], arm_i: NDArray[np.object_],
                             arm_j: NDArray[np.object_]) -> tuple[NDArray, NDArray, NDArray]:
    """Exact integer columns ``(Ei, Ej, S)``, shape (n, 2, 3) each (contact, unknown ``fn``
    or ``ft``, row), of sticking contacts with separations ``D`` and lever arms in the
    ratio ``arm_i : arm_j`` (integers; the arms are ``r arm_i / (arm_i + arm_j)``):
    ``fn``: ``(-D, 0)``, ``(+D, 0)``, stress ``2 D^a D^b``; ``ft``: ``(-s P, -arm_i D.D)``,
    ``(+s P, -arm_j D.D)``, stress ``s (P^a D^b + P^b D^a)``, with ``s = arm_i + arm_j`` and
    ``P = (-D_y, D_x)`` (the module docstring derives the scales)."""
    n = len(D)
    P = np.column_stack([-D[:, 1], D[:, 0]]).astype(object)
    DD = D[:, 0] * D[:, 0] + D[:, 1] * D[:, 1]
    s = arm_i + arm_j
    zero = np.zeros(n, dtype=object)
    Ei = np.empty((n, 2, 3), dtype=object)
    Ej = np.empty((n, 2, 3), dtype=object)
    S = np.empty((n, 2, 3), dtype=object)
    Ei[:, 0] = np.column_stack([-D[:, 0], -D[:, 1], zero])
    Ej[:, 0] = np.column_stack([D[:, 0], D[:, 1], zero])
    Ei[:, 1] = np.column_stack([-s * P[:, 0], -s * P[:, 1], -arm_i * DD])
    Ej[:, 1] = np.column_stack([s * P[:, 0], s * P[:, 1], -arm_j * DD])
    for k, (a, b) in enumerate(stress_components(2)):
        S[:, 0, k] = 2 * D[:, a] * D[:, b]
        S[:, 1, k] = s * (P[:, a] * D[:, b] + P[:, b] * D[:, a])
    return Ei, Ej, S


def _generic_body_bar_columns(network: Any, p: int, seed: int | None, keep: NDArray[np.bool_]
                              ) -> tuple[NDArray, NDArray, NDArray]:
    """Columns of a generic body-bar framework in ``F_p`` with the network's combinatorics:
    each contact a pin at a random point ``w`` (relative to grain ``i``) with a random force
    direction ``F`` per unknown. Rows of body ``i``: ``(-F, -(w x F))``; of body ``j``:
    ``(F, (w - D) x F)`` (``D`` the random separation, periodic shifts kept); stress
    ``F^a D^b + F^b D^a``. The rigid motions stay left null vectors."""
    rng = np.random.default_rng(None if seed is None else seed + 7)
    D = random_separations(network, p, seed)
    n = network.n_contacts
    W = rng.integers(0, p, size=(n, 2)).astype(object)
    F = rng.integers(0, p, size=(n, 2, 2)).astype(object)
    Ei = np.empty((n, 2, 3), dtype=object)
    Ej = np.empty((n, 2, 3), dtype=object)
    S = np.empty((n, 2, 3), dtype=object)
    for u in range(2):
        Fx, Fy = F[:, u, 0], F[:, u, 1]
        arm_j = W - D
        Ei[:, u] = np.column_stack([-Fx, -Fy, -(W[:, 0] * Fy - W[:, 1] * Fx)])
        Ej[:, u] = np.column_stack([Fx, Fy, arm_j[:, 0] * Fy - arm_j[:, 1] * Fx])
        Fu = np.column_stack([Fx, Fy])
        for k, (a, b) in enumerate(stress_components(2)):
            S[:, u, k] = Fu[:, a] * D[:, b] + Fu[:, b] * D[:, a]
    return Ei.reshape(-1, 3)[keep], Ej.reshape(-1, 3)[keep], S.reshape(-1, 3)[keep]
