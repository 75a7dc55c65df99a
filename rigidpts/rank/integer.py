"""The integer matrix of ``A(R)``: exact separations and the one builder every exact rank uses.

Every float64 is a dyadic rational ``M * 2**E``. With ``K`` the largest number of binary
fraction digits among the coordinates and box lengths, ``X = 2**K x`` and ``B = 2**K L`` are
integers, and so is every contact separation ``D = X_j + shift * B - X_i = 2**K d``, computed
exactly (never from the rounded float ``vector``). Column ``c`` of ``A`` is ``1/|d_c|`` times
the column with force entries ``-/+ d_c`` and stress entries ``d^a d^b``; scaling columns by
``2**K |d_c|`` and the stress rows by ``2**K`` does not change the rank (nor the column
matroid, nor which null-vector entries vanish), and gives the integer matrix

    force rows of ``i``: ``-D``,  force rows of ``j``: ``+D``,  stress rows: ``D^a D^b``

free of square roots (:func:`integer_matrix_from_separations`). Replacing ``D`` by the
separations of random integer positions and a random lattice
(:func:`random_separations`) gives, with the same combinatorics and periodic shifts, the
matrix of generic geometry.

**Ellipses** (three rows per grain). A contact is a line of action: a direction ``n`` and an
anchor point ``a`` on it, stored relative to ``x_i``. Its column has force entries ``-/+ n``
and torque entries ``-(a x n)`` at ``i`` and ``+((a - d) x n)`` at ``j``. "Exact" means the
exact rank of this matrix for the geometry as stored: the float normal and contact point
converted to rationals, the separation ``d`` exact from the positions as above. The anchor is
the centre of a circular end when there is one (aspect ratio exactly 1: its torque entry is
then exactly 0, and a pair of circles has ``n = d / |d|``, the disk column), else the stored
Perram-Wertheim contact point. One anchor per contact keeps the rigid rotations of a region
exact left null vectors. Integer form: ``X, B, A = 2**K (x, L, a)`` with one ``K`` for all
lengths and ``N = 2**J n`` (a column factor); force rows ``-/+ N``, torque rows
``-(A x N)``, ``+((A - D) x N)``, stress rows ``(N^a D^b + N^b D^a) / 2`` times 2 (an integer;
all stress rows scaled alike) (:func:`integer_columns`). Random integer positions, lattice,
normals and anchors give the generic rank of the same body-bar framework.

**The equilibrium self-stress.** In a region with no boundary (every network contact
variable, no stress rows: ``b = 0``) the packing's own forces ``f0 > 0`` are a null vector of
``A``: the overall force scale is free. Ellipse packings jam hypostatic, so this null vector
exists only because the configuration is an energy minimum, and rounding the geometry to the
stored floats destroys it (the exact rank comes out full). For a force-balanced ellipse
packing, and likewise a balanced frictional one (:func:`keeps_equilibrium_stress`), the
exact methods therefore count it: any column ``c*`` where ``f0`` is not zero is a
combination of the others in the true geometry, so ``rank A = rank(A without c*)``, which
rounding does not change (:func:`equilibrium_column` names the one with the largest force:
a tangential force or a contact LAMMPS leaves unloaded may be exactly zero). Disks and
spheres jam hyperstatic (their generic null space already holds ``f0``) and are not touched.

Rows come in blocks of ``k`` per constraint grain (``k = d``, or 3 for ellipses; grain
``grains[m]`` owns rows ``k m .. k m + k - 1``), then the stress rows in the order of
:func:`rigidpts.network.stress_components`; entries are listed column by column.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.grains.central import exact_separations, random_separations, separation_stress
from rigidpts.grains.exact import (
    exact_integer_state,
    exact_ints,
    separations_from_positions,
)
from rigidpts.indexing import inverse_index
from rigidpts.network import ContactNetwork

__all__ = [
    "IntegerMatrix",
    "exact_integer_state",
    "exact_separations",
    "random_separations",
    "separations_from_positions",
    "integer_matrix_from_separations",
    "integer_matrix_from_entries",
    "integer_columns",
    "network_integer_matrix",
    "keeps_equilibrium_stress",
    "equilibrium_column",
    "EQUILIBRIUM_RESIDUAL",
]

EQUILIBRIUM_RESIDUAL = 1e-6
"""A packing whose force-balance residual is at most this is in equilibrium (the
generator's decision tolerance for a jammed state): its ``f0`` solves ``A f0 = b``."""

IntegerMatrix = tuple[NDArray[np.int64], NDArray[np.int64], list, tuple[int, int]]
"""``(rows, cols, values, shape)``: the nonzero entries, values exact Python ints."""

_ints = exact_ints  # the name the tests of earlier releases import


def integer_matrix_from_separations(
    D: ArrayLike, i: ArrayLike, j: ArrayLike, contacts: ArrayLike, grains: ArrayLike,
    n_grains: int, stress_rows: bool = False,
) -> IntegerMatrix:
    """The matrix of ``A(R)`` with column ``k`` built from the separation of
    ``contacts[k]``: ``-D`` on the rows of its end ``i``, ``+D`` on those of ``j`` (when
    they are constraint grains), ``D^a D^b`` on the stress rows.

    Parameters
    ----------
    D : array_like, shape (n_all, d)
        Separations of every network contact (exact ints, or floats for references).
    i, j : array_like of int, shape (n_all,)
        End grains of every network contact.
    contacts : array_like of int
        Network indices of the columns, in column order.
    grains : array_like of int
        Distinct constraint grains; ``grains[k]`` owns rows ``d k .. d k + d - 1``.
    n_grains : int
        Number of grains of the packing (the range of ``i``, ``j`` and ``grains``).
    stress_rows : bool
        Append the ``d(d+1)/2`` stress rows (xx, xy, yy in 2D).

    Returns
    -------
    rows, cols : ndarray of int64
        Coordinates of the nonzero entries, column by column (no duplicates).
    values : list
        The entries (exact Python ints for integer ``D``).
    shape : (int, int)
        ``(d len(grains) + d(d+1)/2 stress_rows, len(contacts))``.

    Examples
    --------
    A unit-spaced triangle of three grains, all rows kept:

    >>> D = [[2, 0], [1, 2], [-1, 2]]
    >>> r, c, v, shape = integer_matrix_from_separations(D, [0, 0, 1], [1, 2, 2], [0, 1, 2],
    ...                                                  [0, 1, 2], 3)
    >>> shape, len(v), v[:4]
    ((6, 3), 10, [-2, 2, -1, -2])
    """
    D = np.asarray(D, dtype=object)
    if D.ndim != 2:
        raise ValueError("D must have shape (n, d)")
    S = separation_stress(D)
    return integer_matrix_from_entries(-D, D, S, i, j, contacts, grains, n_grains, stress_rows)


def integer_matrix_from_entries(
    Ei: ArrayLike, Ej: ArrayLike, S: ArrayLike, i: ArrayLike, j: ArrayLike,
    contacts: ArrayLike, grains: ArrayLike, n_grains: int, stress_rows: bool = False,
) -> IntegerMatrix:
    """The matrix of ``A(R)`` from every contact's entries on the rows of its end ``i``
    (``Ei``, shape (n_all, k)), of its end ``j`` (``Ej``) and on the stress rows (``S``,
    shape (n_all, s)); ``k`` rows per grain (``d``, or 3 for ellipses). Arguments and
    return value otherwise as :func:`integer_matrix_from_separations`, which is this with
    ``Ei = -D``, ``Ej = D``, ``S = D^a D^b``.

    Examples
    --------
    >>> r, c, v, shape = integer_matrix_from_entries(
    ...     [[-1, 0, 0]], [[1, 0, 2]], [[1, 0, 0]], [0], [1], [0], [0, 1], 2, True)
    >>> shape, r.tolist(), v
    ((9, 1), [0, 3, 5, 6], [-1, 1, 2, 1])
    """
    Ei, Ej, S = (np.asarray(x, dtype=object) for x in (Ei, Ej, S))
    i = np.asarray(i, dtype=np.int64).ravel()
    j = np.asarray(j, dtype=np.int64).ravel()
    if not (Ei.ndim == 2 and Ei.shape == Ej.shape and len(Ei) == len(i) == len(j)
            and S.ndim == 2 and len(S) == len(i)):
        raise ValueError("the entries, i and j must describe the same number of contacts")
    d = Ei.shape[1]
    contacts = np.asarray(contacts, dtype=np.int64).ravel()
    grains = np.asarray(grains, dtype=np.int64).ravel()
    if len(contacts) and (contacts.min() < 0 or contacts.max() >= len(i)):
        raise ValueError(f"contact index out of range [0, {len(i)})")
    if len(grains) and (grains.min() < 0 or grains.max() >= n_grains):
        raise ValueError(f"grain index out of range [0, {n_grains})")
    if len(np.unique(grains)) != len(grains):
        raise ValueError("grains must be distinct")
    row_of = inverse_index(grains, n_grains)
    ii, jj = i[contacts], j[contacts]
    col = np.arange(len(contacts), dtype=np.int64)
    force = ii != jj  # a contact with its own image exerts no net force on its grain
    rows, cols, vals = [], [], []
    for end, E in ((ii, Ei[contacts]), (jj, Ej[contacts])):
        r = row_of[end]
        has = (r >= 0) & force
        for a in range(d):
            rows.append(d * r[has] + a)
            cols.append(col[has])
            vals.append(E[has, a])
    s0 = d * len(grains)
    if stress_rows:
        Sc = S[contacts]
        for k in range(S.shape[1]):
            rows.append(np.full(len(col), s0 + k, dtype=np.int64))
            cols.append(col)
            vals.append(Sc[:, k])
    shape = (s0 + (S.shape[1] if stress_rows else 0), len(contacts))
    if not rows:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), [], shape
    rows_a = np.concatenate(rows).astype(np.int64)
    cols_a = np.concatenate(cols).astype(np.int64)
    vals_a = np.concatenate(vals).astype(object)
    keep = np.flatnonzero((vals_a != 0).astype(bool))
    order = keep[np.argsort(cols_a[keep], kind="stable")]  # column by column
    return rows_a[order], cols_a[order], vals_a[order].tolist(), shape


def integer_columns(network: ContactNetwork, *, generic_prime: int | None = None,
                    seed: int | None = 0) -> tuple[NDArray, NDArray, NDArray]:
    """Exact integer entries ``(Ei, Ej, S)`` of every network unknown's column (see the
    module docstring): at end ``i``, at end ``j``, on the stress rows; one row per unknown
    (per contact for normal forces), from the grain model
    (:meth:`rigidpts.grains.GrainModel.integer_columns`).

    With ``generic_prime`` the geometry is random modulo that prime (positions, lattice
    and, for ellipses, normals and anchors), seeded by ``seed``: the generic matrix.

    Examples
    --------
    >>> Ei, Ej, S = integer_columns(ContactNetwork(k4_packing()))
    >>> Ei[0].tolist(), Ej[0].tolist(), S[0].tolist()
    ([-3, 0], [3, 0], [9, 0, 0])
    """
    return network.grains.integer_columns(network, generic_prime, seed)


def network_integer_matrix(network: ContactNetwork, contacts: ArrayLike, grains: ArrayLike,
                           stress_rows: bool = False, *, generic_prime: int | None = None,
                           seed: int | None = 0) -> IntegerMatrix:
    """The integer ``A(R)`` of the unknowns of ``contacts`` on the rows of ``grains``: the
    grain model's exact (or, with ``generic_prime``, generic) columns.

    Examples
    --------
    >>> net = ContactNetwork(k4_packing())
    >>> rows, cols, vals, shape = network_integer_matrix(net, range(6), range(4))
    >>> shape
    (8, 6)
    """
    Ei, Ej, S = integer_columns(network, generic_prime=generic_prime, seed=seed)
    ui, uj = network.unknown_ends
    columns = network.unknowns(np.asarray(contacts, dtype=np.int64).ravel())
    return integer_matrix_from_entries(Ei, Ej, S, ui, uj, columns, grains, network.packing.n,
                                       stress_rows)


def equilibrium_column(network: ContactNetwork) -> int:
    """The column of ``network.unknown_network`` (one per force unknown) where the packing's
    own forces are largest in magnitude: a ``c*`` of the equilibrium self-stress (module
    docstring), never one where ``f0`` is zero.

    Examples
    --------
    >>> net = ContactNetwork(overlapping_ellipse_packing(40, 6.0, 1))
    >>> c = equilibrium_column(net)
    >>> bool(net.unknown_forces[c] == np.abs(net.unknown_forces).max())
    True
    """
    return int(np.argmax(np.abs(network.unknown_forces)))


def keeps_equilibrium_stress(network: ContactNetwork) -> bool:
    """True when the exact methods must count the equilibrium self-stress of a region
    with no boundary (module docstring): a force-balanced ellipse or frictional packing.

    Examples
    --------
    >>> keeps_equilibrium_stress(ContactNetwork(overlapping_ellipse_packing(40, 6.0, 1)))
    False
    """
    return (network.grains.jams_hypostatic and network.n_contacts > 0
            and network.residual <= EQUILIBRIUM_RESIDUAL)
