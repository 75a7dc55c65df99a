"""The grain-model seam: what kinds of grains differ in, asked by the pipeline through one object.

A :class:`GrainModel` says, for one kind of grain, everything the rest of the library must not
branch on:

- the **rows** of ``A`` per grain (:attr:`~GrainModel.rows_per_grain`: ``d`` force rows for
  central forces, 3 for ellipses and frictional disks: x, y and the torque) and the
  **unknowns** per contact (:attr:`~GrainModel.unknowns_per_contact`: 1 for a normal force, 2
  with a tangential one), so ``A(R)`` has ``u n(R)`` columns;
- the contact geometry: which bounding-sphere pairs touch, the normal, the contact distance,
  the spring force ``f0`` and the lever arms (:meth:`~GrainModel.touching`,
  :meth:`~GrainModel.contact_geometry` ...);
- the entries of each unknown's column on the rows of the two grains and on the stress rows
  (:meth:`~GrainModel.column_entries`, :meth:`~GrainModel.stress_entries`), and the same
  columns as exact integers, for the stored and for generic geometry
  (:meth:`~GrainModel.integer_columns`);
- the scale that makes a torque residual a force (:meth:`~GrainModel.residual_scale`), the
  rattler rule, the isostatic and nominal counts (:meth:`~GrainModel.n_isostatic_contacts`,
  :meth:`~GrainModel.nominal_nullity`);
- the per-grain arrays the model stores in files (:attr:`~GrainModel.grain_arrays`).

Columns are ordered contact-major: unknown ``a`` of contact ``c`` is column ``u c + a``
(:func:`unknown_columns`), so a model with one unknown per contact has exactly the columns of
the contacts. Models are small immutable objects: plain functions on the packing's and the
network's arrays, no state of their own.

Adding a model: subclass :class:`GrainModel`, implement its abstract methods, register it
with :func:`rigidpts.grains.register_grain_model`, and run ``tests/grains`` over it (the fixture
there runs the accounting identity, the file round trip and the agreement of the rank
methods on every registered model); ``docs/extending.md`` walks through it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

__all__ = ["GrainModel", "unknown_columns", "ranges", "stress_components"]


def stress_components(dim: int) -> list[tuple[int, int]]:
    """The independent components ``(a, b)``, ``a <= b``, of a symmetric stress tensor, in
    the order of the stress rows of ``A``: ``xx, xy, yy`` in 2D, ``xx, xy, xz, yy, yz, zz``
    in 3D.

    Examples
    --------
    >>> stress_components(2)
    [(0, 0), (0, 1), (1, 1)]
    >>> len(stress_components(3))
    6
    """
    return [(a, b) for a in range(dim) for b in range(a, dim)]


def unknown_columns(contacts: NDArray[np.int64], unknowns_per_contact: int,
                    offsets: NDArray[np.int64] | None = None) -> NDArray[np.int64]:
    """Column indices of the unknowns of ``contacts``: ``u c + a`` for ``a < u``, contact-major.

    With ``offsets`` (length ``n + 1``: contact ``c`` owns unknowns ``offsets[c]`` to
    ``offsets[c + 1] - 1``) the contacts may have different numbers of unknowns, as a
    frictional packing's sticking (2) and sliding (1) contacts do.

    Examples
    --------
    >>> unknown_columns(np.array([0, 3]), 1).tolist()
    [0, 3]
    >>> unknown_columns(np.array([0, 3]), 2).tolist()
    [0, 1, 6, 7]
    >>> unknown_columns(np.array([0, 2]), 2, offsets=np.array([0, 2, 3, 5])).tolist()
    [0, 1, 3, 4]
    """
    contacts = np.asarray(contacts, dtype=np.int64).ravel()
    if offsets is not None:
        return ranges(offsets[contacts], offsets[contacts + 1] - offsets[contacts])
    u = int(unknowns_per_contact)
    if u == 1:
        return contacts
    return (contacts[:, None] * u + np.arange(u, dtype=np.int64)).ravel()


def ranges(starts: NDArray[np.int64], lengths: NDArray[np.int64]) -> NDArray[np.int64]:
    """The concatenated integer ranges ``starts[k] .. starts[k] + lengths[k] - 1``.

    Examples
    --------
    >>> ranges(np.array([5, 0]), np.array([2, 3])).tolist()
    [5, 6, 0, 1, 2]
    """
    starts = np.asarray(starts, dtype=np.int64)
    lengths = np.asarray(lengths, dtype=np.int64)
    total = int(lengths.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    begin = np.cumsum(lengths) - lengths  # where each range starts in the output
    return np.arange(total, dtype=np.int64) - np.repeat(begin - starts, lengths)


class GrainModel(ABC):
    """One kind of grain: rows, unknowns, contact geometry, columns of ``A`` and counts.

    Subclasses set :attr:`name`, :attr:`dim`, :attr:`rows_per_grain`,
    :attr:`unknowns_per_contact` and implement the abstract methods; every method takes
    the packing or its contact network (any object with their arrays) and returns arrays.
    Two models are equal when their class and :attr:`dim` are.
    """

    name: ClassVar[str]
    """Shape name reported as ``Packing.shape`` and in files and JSON (``"disk"``, ...)."""
    unknowns_per_contact: ClassVar[int] = 1
    """Force unknowns per contact: columns of ``A`` per contact (the most a contact has,
    when :meth:`unknown_counts` differs between contacts)."""
    grain_arrays: ClassVar[tuple[str, ...]] = ()
    """Names of the per-grain arrays (``Packing`` fields) this model needs and files store."""
    jams_hypostatic: ClassVar[bool] = False
    """Jammed packings of this model may have fewer contacts than the isostatic count
    (ellipses: stabilised at quartic order; frictional disks: below the frictionless count,
    with one unknown fewer per sliding contact); the generator then does not test the count,
    and the exact ranks keep the equilibrium self-stress of a region with no boundary
    (:func:`rigidpts.rank.integer.keeps_equilibrium_stress`)."""
    pebble_game: ClassVar[bool] = False
    """The generic rank of a non-wrapping region is the (2,3) pebble game's (2D central
    forces: Laman's theorem)."""
    lists_contacts: ClassVar[bool] = False
    """The packing lists its contacts and their forces (``Packing.contact_forces``) instead
    of the network detecting them from overlaps (:meth:`listed_contacts`)."""
    body_bar_game: ClassVar[bool] = False
    """The generic rank of a non-wrapping region is the (3,3) pebble game's on the bodies
    (the constraint grains) with one bar per unknown (plane body-bar frameworks: Tay's
    theorem; frictional disks)."""
    angular: ClassVar[bool] = False
    """Grains have an orientation (a rotational coordinate in the generator)."""
    nonnegative_unknowns: ClassVar[bool] = True
    """Every unknown is a normal (repulsive) force, so the force network ensemble is the
    polytope ``{f >= 0 : A f = b}``; a model with tangential unknowns needs its friction
    cone instead (:attr:`coulomb_cones`), and the samplers refuse it without one."""
    coulomb_cones: ClassVar[bool] = False
    """The unknowns are ``(fn, ft)`` of sticking and ``fn`` of sliding contacts, bounded by
    Coulomb cones ``|ft| <= mu fn`` with the model's ``friction(network)``: the samplers take
    its ensemble through :func:`rigidpts.sampling.lift.coulomb_lift`."""

    def __init__(self, dim: int) -> None:
        self._dim = int(dim)

    @property
    def dim(self) -> int:
        """Space dimension ``d``."""
        return self._dim

    @property
    def rows_per_grain(self) -> int:
        """Rows of ``A`` per constraint grain."""
        return self._dim

    @property
    def n_stress_rows(self) -> int:
        """Rows fixing the stress of the whole periodic system: ``d(d+1)/2``."""
        return self._dim * (self._dim + 1) // 2

    @property
    def n_rigid_motions(self) -> int:
        """Rigid motions of a cluster, ``d(d+1)/2`` (translations and rotations: 3 in 2D),
        its left null vectors of ``A``; also the stress-tensor dependencies of a
        central-force cluster."""
        return self._dim * (self._dim + 1) // 2

    @property
    def min_contacts(self) -> int:
        """A grain with fewer network contacts is a rattler (removed recursively)."""
        return self._dim + 1

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.dim == self.dim

    def __hash__(self) -> int:
        return hash((type(self).__name__, self._dim))

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(name={self.name!r}, dim={self.dim},"
                f" rows_per_grain={self.rows_per_grain},"
                f" unknowns_per_contact={self.unknowns_per_contact})")

    # -- grains -------------------------------------------------------------------------
    def validate(self, packing: Any) -> None:
        """Raise :class:`~rigidpts.errors.InvalidPackingError` if the packing's arrays do
        not fit the model (called by ``Packing``). Default: nothing to check."""
        return None

    def semi_axes(self, packing: Any) -> NDArray[np.float64]:
        """Semi-major and semi-minor axis of each grain, shape (N, 2)."""
        return np.column_stack([packing.radii, packing.radii])

    def packing_fraction(self, packing: Any) -> float:
        """Total grain area (2D: ``pi a b`` each) or volume (3D: ``4 pi R^3 / 3``) over the
        box's."""
        if self.dim == 2:
            return float(np.pi * np.sum(np.prod(self.semi_axes(packing), axis=1))
                         / packing.volume)
        return float(4.0 / 3.0 * np.pi * np.sum(packing.radii**3) / packing.volume)

    # -- contacts -----------------------------------------------------------------------
    def touching(self, packing: Any, i: NDArray, j: NDArray, vector: NDArray) -> NDArray[np.bool_]:
        """Which pairs whose bounding spheres overlap (``|vector| < reach_i + reach_j``)
        are contacts. Default: all of them."""
        return np.ones(len(i), dtype=bool)

    def listed_contacts(self, packing: Any) -> tuple[NDArray[np.int64], NDArray[np.int64]] | None:
        """The contacts as the packing lists them, ``(i, j)`` with ``i < j`` sorted, or None
        when contacts are detected from the geometry (overlapping grains, the default).
        Frictional packings list theirs: which pairs touch and what they carry is history,
        not geometry."""
        return None

    def fixed_mask(self, packing: Any) -> NDArray[np.bool_]:
        """Per grain: a fixed boundary body (a wall), with no balance rows. None by default;
        frictional packings list theirs (:class:`~rigidpts.packing.ContactForces`)."""
        return np.zeros(packing.n, dtype=bool)

    def unknown_counts(self, network: Any) -> NDArray[np.int64]:
        """Force unknowns of each contact, shape (n,): :attr:`unknowns_per_contact` each by
        default; a frictional sliding contact has one (its tangential force is tied to the
        normal one)."""
        return np.full(network.n_contacts, self.unknowns_per_contact, dtype=np.int64)

    def contact_geometry(self, network: Any) -> Any:
        """Model-specific per-contact geometry, computed once per network (None if the
        model needs none)."""
        return None

    @abstractmethod
    def normal(self, network: Any) -> NDArray[np.float64]:
        """Unit normal of each contact from ``i`` to ``j``, shape (n, d)."""

    @abstractmethod
    def contact_distance(self, network: Any) -> NDArray[np.float64]:
        """Centre distance at which each pair would just touch, shape (n,)."""

    @abstractmethod
    def force(self, network: Any) -> NDArray[np.float64]:
        """Normal spring force magnitude ``f0 >= 0`` of each contact, shape (n,)."""

    def lever_arms(self, network: Any) -> NDArray[np.float64]:
        """Torque per unit normal force at ends ``i`` and ``j``, shape (n, 2) (2D)."""
        return np.zeros((network.n_contacts, 2))

    def unknown_forces(self, network: Any) -> NDArray[np.float64]:
        """The packing's value of every unknown, shape (u n,), contact-major: the spring
        forces (and zero tangential forces: a frictionless packing has none)."""
        f = self.force(network)
        if self.unknowns_per_contact == 1:
            return f
        out = np.zeros((len(f), self.unknowns_per_contact))
        out[:, 0] = f
        return out.ravel()

    @abstractmethod
    def column_entries(self, network: Any, contacts: NDArray[np.int64]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Entries of the columns of ``contacts``' unknowns on the rows of end ``i`` and of
        end ``j``: two arrays of shape (u len(contacts), rows_per_grain), contact-major."""

    @abstractmethod
    def stress_entries(self, network: Any, contacts: NDArray[np.int64]) -> NDArray[np.float64]:
        """Entries on the stress rows, shape (u len(contacts), n_stress_rows): unknown
        ``f`` contributes ``f * entry`` to ``V sigma_ab``."""

    @abstractmethod
    def integer_columns(self, network: Any, generic_prime: int | None, seed: int | None
                        ) -> tuple[NDArray, NDArray, NDArray]:
        """Exact integer entries ``(Ei, Ej, S)`` of every unknown's column, shape
        (u n, rows), (u n, rows), (u n, n_stress_rows): each column of ``A`` times a
        positive factor, so ranks and null-vector supports are those of ``A``. With
        ``generic_prime`` the geometry is random modulo that prime (seeded): the generic
        matrix."""

    # -- per-grain sums and counts ------------------------------------------------------
    def grain_loads(self, network: Any, forces: NDArray[np.float64] | None = None
                    ) -> NDArray[np.float64]:
        """Net generalised force on every grain, shape (N, rows_per_grain): ``A f`` on all
        grains, for the packing's forces (default) or the given unknowns."""
        f = self.unknown_forces(network) if forces is None else np.asarray(forces, float)
        every = np.arange(network.n_contacts, dtype=np.int64)
        at_i, at_j = self.column_entries(network, every)
        ends_i, ends_j = network.unknown_ends
        out = np.zeros((network.packing.n, self.rows_per_grain))
        np.add.at(out, ends_i, f[:, None] * at_i)
        np.add.at(out, ends_j, f[:, None] * at_j)
        return out

    def residual_scale(self, packing: Any) -> NDArray[np.float64]:
        """Per grain and row, the length that turns the row's residual into a force
        (1 for force rows; the semi-major axis for a torque row), shape (N, rows)."""
        return np.ones((packing.n, self.rows_per_grain))

    def stress_tensor(self, network: Any) -> NDArray[np.float64]:
        """``sigma`` (d, d) of the packing's forces: the stress rows, made symmetric."""
        every = np.arange(network.n_contacts, dtype=np.int64)
        s = self.unknown_forces(network) @ self.stress_entries(network, every) \
            if network.n_contacts else np.zeros(self.n_stress_rows)
        out = np.zeros((self.dim, self.dim))
        for k, (a, b) in enumerate(stress_components(self.dim)):
            out[a, b] = out[b, a] = s[k]
        return out / network.packing.volume

    def n_isostatic_contacts(self, n_nonrattlers: int) -> int:
        """Fewest contacts of a stable periodic packing in a fixed box: the rows
        ``k N'`` less the ``d`` global translations, plus one for positive pressure,
        shared among ``u`` unknowns per contact (rounded up)."""
        rows = self.rows_per_grain * n_nonrattlers - self.dim + 1
        return -(-rows // self.unknowns_per_contact)

    def nominal_nullity(self, n_contacts: Any, n_grains: Any, whole: Any = False,
                        n_unknowns: Any = None) -> Any:
        """Unknowns minus rows: ``u n - k m`` (less :attr:`n_stress_rows` for the whole
        system), or ``n_unknowns - k m`` when the unknowns are counted (contacts with
        different numbers of unknowns). Works elementwise on arrays."""
        if n_unknowns is not None:
            return (np.asarray(n_unknowns) - self.rows_per_grain * np.asarray(n_grains)
                    - np.where(whole, self.n_stress_rows, 0))
        return (self.unknowns_per_contact * np.asarray(n_contacts)
                - self.rows_per_grain * np.asarray(n_grains)
                - np.where(whole, self.n_stress_rows, 0))
