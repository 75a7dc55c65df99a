"""The force-balance system ``A(R) f(R) = b(R)`` inside a boundary.

Rows: ``d`` (x, y[, z]) per constraint grain, in ascending grain index; for the whole system
``d(d+1)/2`` more rows fix the stress, ``sum_c f_c r^a r^b / r = V sigma_ab`` for
``ab = xx, xy, yy`` in 2D (:func:`rigidpts.network.stress_components`). Ellipses have three
rows per grain, x, y and the torque, whose entry is the lever arm ``(p - x_g) x n`` of the
contact point ``p`` (``-`` at end ``i``, ``+`` at end ``j``), and stress rows
``(n^a r^b + n^b r^a) / 2`` (:meth:`rigidpts.network.ContactNetwork.row_entries`). The
entries are the grain model's (:mod:`rigidpts.grains`).
Columns: the unknowns of each variable contact (one, its normal force, for disks, spheres
and ellipses; ``u`` per contact, contact-major, for a model with ``u`` unknowns per contact),
in ascending network order. Contact ``(i, j)`` with unit
normal ``n`` from ``i`` to ``j`` pushes ``i`` along ``-n`` and ``j`` along ``+n``, so grain
``i``'s rows get ``-n`` and grain ``j``'s rows get ``+n``.

``b(R)`` is zero for interior grains; for a boundary grain it is minus the sum of the fixed
forces ``f0 n`` of its contacts that are not variable. The spring forces ``f0(R)`` solve the
system to the packing's force-balance residual; building a system checks this.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import ConsistencyError, RegionError
from rigidpts.indexing import inverse_index
from rigidpts.network import ContactNetwork, stress_components
from rigidpts.region import Boundary, Region

__all__ = ["ForceBalanceSystem", "build_system", "force_matrix", "region_loads"]


def force_matrix(
    network: ContactNetwork,
    contacts: NDArray[np.int64],
    grains: NDArray[np.int64],
    stress_rows: bool = False,
) -> sp.csr_matrix:
    """Sparse ``A`` for the unknowns of the given contacts (columns) and constraint grains
    (rows).

    Both ends of every contact must be among ``grains``. Columns are the contacts'
    unknowns, contact-major (one per contact for normal forces). With ``stress_rows`` the
    ``d(d+1)/2`` stress rows (``r^a r^b / r``: xx, xy, yy in 2D) are appended.
    """
    k = network.rows_per_grain
    row_of = inverse_index(grains, network.packing.n)
    ri, rj = row_of[network.i[contacts]], row_of[network.j[contacts]]
    if np.any(ri < 0) or np.any(rj < 0):
        raise ValueError("every end of a variable contact must be a constraint grain")
    if network.unknowns_per_contact != 1:
        u = network.unknown_counts[contacts]
        ri, rj = np.repeat(ri, u), np.repeat(rj, u)
    at_i, at_j = network.row_entries(contacts)
    cols = np.arange(len(ri))
    rows = [k * ri + a for a in range(k)] + [k * rj + a for a in range(k)]
    vals = [at_i[:, a] for a in range(k)] + [at_j[:, a] for a in range(k)]
    n_rows = k * len(grains)
    if stress_rows:
        entries = network.stress_entries(contacts)
        for col in range(entries.shape[1]):
            rows.append(np.full_like(cols, n_rows))
            vals.append(entries[:, col])
            n_rows += 1
    return sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.tile(cols, len(rows)))),
        shape=(n_rows, len(cols)),
    )


@dataclass(frozen=True, eq=False)
class ForceBalanceSystem:
    """``A(R) f = b(R)`` for one region, with ``f0(R)`` and the counts.

    Build it with :func:`build_system`. ``A`` is a ``scipy.sparse.csr_matrix``; ``b`` and
    ``f0`` are dense. ``balance_error`` is ``max_g |(A f0 - b)_g| / mean(f0)`` over constraint
    grains (and the stress rows, relative to ``V |sigma|``).

    Examples
    --------
    >>> net = overlapping_network(60, 6, seed=1)
    >>> s = build_system(net, 6.0, (3.0, 3.0), check=False)   # whole system
    >>> s.A.shape == (2 * s.n_grains + 3, s.n_contacts)
    True
    >>> s.nominal_nullity == s.n_contacts - 2 * s.n_grains - 3
    True
    """

    region: Region
    A: sp.csr_matrix
    b: NDArray[np.float64]
    f0: NDArray[np.float64]
    balance_error: float

    @property
    def network(self) -> ContactNetwork:
        """The contact network the region lives on."""
        return self.region.network

    @property
    def contacts(self) -> NDArray[np.int64]:
        """Network indices of the columns."""
        return self.region.contacts

    @property
    def grains(self) -> NDArray[np.int64]:
        """Grain indices of the row pairs."""
        return self.region.grains

    @property
    def is_whole(self) -> bool:
        """Whole periodic system (stress rows present)."""
        return self.region.is_whole

    @property
    def wraps(self) -> bool:
        """Periodic framework (two trivial motions): wrapped region or whole system."""
        return self.region.wraps

    @property
    def n_contacts(self) -> int:
        """n(R)."""
        return self.region.n_contacts

    @property
    def n_unknowns(self) -> int:
        """Columns of ``A``: ``unknowns_per_contact * n(R)`` (the unknowns of the variable
        contacts)."""
        return self.region.n_unknowns

    @property
    def n_grains(self) -> int:
        """m(R)."""
        return self.region.n_grains

    @property
    def n_interior(self) -> int:
        """Number of interior grains."""
        return self.region.n_interior

    @property
    def nominal_nullity(self) -> int:
        """``n - d m`` (whole system ``n - (d m + d(d+1)/2)``)."""
        return self.region.nominal_nullity

    @property
    def dim(self) -> int:
        """Space dimension d."""
        return self.region.dim

    @cached_property
    def interior_mask(self) -> NDArray[np.bool_]:
        """Per constraint grain (row pair): is it interior?"""
        return np.isin(self.grains, self.region.interior)


def region_loads(network: ContactNetwork, region: Region,
         unknown_forces: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """b(R): minus the fixed contact forces on each boundary grain (plus V sigma if whole);
    the forces are the packing's, or ``unknown_forces`` (one per unknown of the network)."""
    row_of = region.row_of
    fixed = np.flatnonzero(region.col_of < 0)
    ext = np.zeros((region.n_grains, network.rows_per_grain))
    forces = network.unknown_forces if unknown_forces is None else unknown_forces
    if len(forces) != network.n_unknowns:
        raise ValueError(f"{len(forces)} forces for the network's {network.n_unknowns}"
                         " unknowns")
    f = forces[network.unknowns(fixed), None]
    ends_i, ends_j = network.i[fixed], network.j[fixed]
    if network.unknowns_per_contact != 1:
        u = network.unknown_counts[fixed]
        ends_i, ends_j = np.repeat(ends_i, u), np.repeat(ends_j, u)
    for ends, entries in zip((ends_i, ends_j), network.row_entries(fixed), strict=True):
        rows = row_of[ends]
        on = rows >= 0
        np.add.at(ext, rows[on], (f * entries)[on])
    b = -ext.reshape(-1)
    if region.is_whole:
        sig = network.stress * network.packing.volume
        b = np.concatenate([b, [sig[a, c] for a, c in stress_components(network.dim)]])
    return b


def build_system(
    network: ContactNetwork,
    size: float,
    center: ArrayLike,
    *,
    check: bool = True,
) -> ForceBalanceSystem:
    """Build ``A(R)``, ``b(R)`` and ``f0(R)`` for the square of side ``size`` at ``center``.

    Parameters
    ----------
    network : ContactNetwork
    size : float
        Side ``R`` of the square; ``R >= max(L)`` gives the whole system.
    center : (float, float)
        Centre in box coordinates (any real numbers; compared by minimum image).
    check : bool
        Verify ``A f0 = b`` to the packing's residual (plus round-off) and raise
        :class:`~rigidpts.errors.ConsistencyError` otherwise.

    Raises
    ------
    RegionError
        ``size <= 0``, a non-finite centre, ``min(L) <= R < max(L)``, or an empty region
        (no interior grain).
    """
    region = Region(network, Boundary(size, tuple(np.asarray(center, dtype=float))))
    if region.n_interior == 0:
        raise RegionError(
            f"the square of side {region.boundary.size:g} at {region.boundary.center} contains"
            " no non-rattler grain centre"
        )
    A = force_matrix(network, region.contacts, region.grains, stress_rows=region.is_whole)
    f0 = network.unknown_forces[network.unknowns(region.contacts)]
    b = region_loads(network, region)
    mismatch = A @ f0 - b
    scale = float(np.mean(network.force)) if network.n_contacts else 1.0
    d, n_s = network.rows_per_grain, region.n_stress_rows
    per_grain = mismatch[:d * region.n_grains].reshape(-1, d)
    # each row's residual as a force (a torque over a length), as the network's residual
    per_grain = per_grain / network.grains.residual_scale(network.packing)[region.grains]
    per_grain = np.hypot.reduce(per_grain, axis=1)
    err = float(per_grain.max() / scale) if len(per_grain) else 0.0
    if region.is_whole:
        stress_scale = max(float(np.abs(b[-n_s:]).max()), np.finfo(float).tiny)
        err = max(err, float(np.abs(mismatch[-n_s:]).max() / stress_scale))
    if check:
        limit = network.residual * (1.0 + 1e-6) + 1e-11
        if not err <= limit:
            raise ConsistencyError(
                f"A f0 - b = {err:.3g} (relative) exceeds the packing residual"
                f" {network.residual:.3g}"
            )
    return ForceBalanceSystem(region, A, b, f0, err)
