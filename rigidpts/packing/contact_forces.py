"""Listed contact forces: the contacts of a frictional packing and what each one carries.

A frictionless packing's contacts and forces follow from its geometry (overlapping grains,
the spring law). A frictional packing's do not: the tangential force of a contact is the
history of its sliding, and measured data (photoelastic experiments) give a contact list with
forces. :class:`ContactForces` is that list: pairs ``(i, j)``, the normal force ``fn >= 0``
and the tangential force ``ft`` of each, the friction coefficient ``mu`` (per packing or per
contact) and which contacts slide.

Conventions (``docs/friction.md``): the unit normal ``n`` points from ``i`` to ``j`` and the
tangent is ``t = (-n_y, n_x)``; the force on ``j`` is ``fn n + ft t`` and the force on ``i`` its
opposite. Swapping ``i`` and ``j`` flips both ``n`` and ``t``, so ``fn`` and ``ft`` do not change:
the table stores every pair with ``i < j`` and in lexicographic order, whatever order it was
given in. A contact *slides* when it is flagged so, or when ``fn > 0`` and
``|ft| >= mu fn (1 - slide_tol)``; ``|ft| > mu fn (1 + slide_tol)`` is outside the Coulomb cone
and an error.

*Fixed* grains (``fixed``) are boundary bodies held by the apparatus: the walls of a shear
cell, or particles glued to them. The apparatus supplies whatever force and torque they
need, so they have no balance rows, are never interior to a region and do not count among
its constraint grains; the generic count takes them together as one rigid ground body
(``docs/friction.md``, "Walls").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import InvalidPackingError

__all__ = ["ContactForces", "SLIDE_TOL", "CONTACT_FORCE_KEYS"]

SLIDE_TOL = 1e-9
"""Default relative tolerance of the Coulomb condition: ``|ft| >= mu fn (1 - tol)`` slides,
``|ft| > mu fn (1 + tol)`` is an error."""

CONTACT_FORCE_KEYS = ("i", "j", "fn", "ft", "mu", "sliding")
"""The arrays of a :class:`ContactForces`, as files store them (``contacts/<key>``)."""


def _array(name: str, value: ArrayLike, kind: str, n: int | None = None) -> NDArray:
    arr = np.asarray(value)
    if arr.ndim != 1 or (n is not None and len(arr) != n):
        want = "a 1-d array" if n is None else f"{n} entries"
        raise InvalidPackingError(f"contact {name} must be {want}, got shape {arr.shape}")
    if kind == "int":
        if len(arr) and arr.dtype.kind not in "iu":
            raise InvalidPackingError(f"contact {name} must be integers, got {arr.dtype}")
        return arr.astype(np.int64)
    if kind == "bool":
        if len(arr) and arr.dtype.kind != "b":
            raise InvalidPackingError(f"contact {name} must be booleans, got {arr.dtype}")
        return arr.astype(bool)
    if len(arr) and arr.dtype.kind not in "fiu":
        raise InvalidPackingError(f"contact {name} must be real numbers, got {arr.dtype}")
    arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)):
        raise InvalidPackingError(f"contact {name} contains NaN or inf")
    return arr


@dataclass(frozen=True, eq=False)
class ContactForces:
    """The contacts of a packing with their normal and tangential forces.

    Parameters
    ----------
    i, j : array_like of int, shape (n,)
        Grain indices of each contact (any order; stored as ``i < j``, sorted).
    fn : array_like, shape (n,)
        Normal force, ``>= 0`` (repulsive), on ``j`` along ``+n``.
    ft : array_like, shape (n,)
        Tangential force on ``j`` along ``t = (-n_y, n_x)`` (either sign).
    mu : float or array_like, shape (n,)
        Friction coefficient, ``>= 0``: one for the packing or one per contact.
    sliding : array_like of bool, shape (n,), optional
        Contacts known to slide (a simulation's flag). Contacts at the Coulomb cone within
        ``slide_tol`` slide too.
    arm : array_like, shape (n,), optional
        Where each contact's force acts: the fraction ``0 < arm < 1`` of the centre line
        from ``i`` (lever arms ``arm r`` and ``(1 - arm) r``). By default the point divides
        the line in the ratio ``R_i : R_j``; LAMMPS's granular pairs put it in the middle of
        the overlap, ``arm = (R_i - delta / 2) / r`` (:mod:`rigidpts.generate.lammps`).
    slide_tol : float
        Relative tolerance of the Coulomb condition (:data:`SLIDE_TOL`).
    fixed : array_like of int, optional
        Grains that are fixed boundary bodies (walls): no balance rows (module docstring).
        Stored sorted and unique.

    Raises
    ------
    InvalidPackingError
        Wrong shapes or types, NaN or inf, ``i == j``, a pair listed twice, ``fn < 0``,
        ``mu < 0``, ``|ft| > mu fn (1 + slide_tol)``, or a sliding flag on a contact with
        ``fn = 0``, or negative ``fixed`` indices.

    Examples
    --------
    >>> c = ContactForces([2, 0], [1, 1], fn=[1.0, 2.0], ft=[0.5, -0.5], mu=0.5)
    >>> c.i.tolist(), c.j.tolist(), c.fn.tolist(), c.sliding.tolist()
    ([0, 1], [1, 2], [2.0, 1.0], [False, True])
    >>> c.n_sliding, c.sign.tolist()
    (1, [-1.0, 1.0])
    """

    i: NDArray[np.int64]
    j: NDArray[np.int64]
    fn: NDArray[np.float64]
    ft: NDArray[np.float64]
    mu: NDArray[np.float64]
    sliding: NDArray[np.bool_] | None = None
    slide_tol: float = SLIDE_TOL
    arm: NDArray[np.float64] | None = None
    fixed: NDArray[np.int64] | None = None

    def __post_init__(self) -> None:
        i = _array("i", self.i, "int")
        n = len(i)
        j = _array("j", self.j, "int", n)
        fn = _array("fn", self.fn, "float", n)
        ft = _array("ft", self.ft, "float", n)
        mu_in = np.asarray(self.mu)
        mu = _array("mu", np.full(n, float(mu_in)) if mu_in.ndim == 0 else mu_in, "float", n)
        flag = np.zeros(n, bool) if self.sliding is None else \
            _array("sliding", self.sliding, "bool", n)
        tol = float(self.slide_tol)
        if not (np.isfinite(tol) and 0 <= tol < 1):
            raise InvalidPackingError(f"slide_tol must be in [0, 1), got {self.slide_tol!r}")
        if np.any(i == j):
            raise InvalidPackingError(f"contact {int(np.flatnonzero(i == j)[0])} joins grain"
                                      f" {int(i[i == j][0])} to itself")
        if np.any(fn < 0):
            c = int(np.argmin(fn))
            raise InvalidPackingError(f"{int(np.count_nonzero(fn < 0))} contact(s) with a"
                                      f" tensile normal force, e.g. contact {c}: fn = {fn[c]:g}")
        if np.any(mu < 0):
            raise InvalidPackingError(f"friction coefficients must be >= 0 (min {mu.min():g})")
        outside = np.abs(ft) > mu * fn * (1.0 + tol)
        if np.any(outside):
            c = int(np.flatnonzero(outside)[0])
            raise InvalidPackingError(
                f"{int(np.count_nonzero(outside))} contact(s) outside the Coulomb cone, e.g."
                f" contact {c}: |ft| = {abs(ft[c]):.6g} > mu fn = {mu[c] * fn[c]:.6g}")
        if np.any(flag & (fn == 0)):
            raise InvalidPackingError("a contact with fn = 0 cannot be flagged as sliding")
        sliding = flag | ((fn > 0) & (np.abs(ft) >= mu * fn * (1.0 - tol)))
        arm = None
        if self.arm is not None:
            arm = _array("arm", self.arm, "float", n)
            if np.any((arm <= 0) | (arm >= 1)):
                raise InvalidPackingError("contact arms must lie strictly between 0 and 1")
            arm = np.where(i > j, 1.0 - arm, arm)  # measured from the smaller index
        lo, hi = np.minimum(i, j), np.maximum(i, j)
        order = np.lexsort((hi, lo))
        lo, hi = lo[order], hi[order]
        dup = (np.diff(lo) == 0) & (np.diff(hi) == 0)
        if np.any(dup):
            k = int(np.flatnonzero(dup)[0])
            raise InvalidPackingError(f"the pair ({lo[k]}, {hi[k]}) is listed twice")
        for name, arr in (("i", lo), ("j", hi), ("fn", fn[order]), ("ft", ft[order]),
                          ("mu", mu[order]), ("sliding", sliding[order])):
            arr = np.ascontiguousarray(arr)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "slide_tol", tol)
        if arm is not None:
            arm = np.ascontiguousarray(arm[order])
            arm.setflags(write=False)
            object.__setattr__(self, "arm", arm)
        if self.fixed is not None:
            fixed = np.unique(_array("fixed", self.fixed, "int"))
            if len(fixed) and fixed[0] < 0:
                raise InvalidPackingError(f"fixed grain indices must be >= 0, got {fixed[0]}")
            fixed.setflags(write=False)
            object.__setattr__(self, "fixed", fixed)

    @property
    def n(self) -> int:
        """Number of listed contacts."""
        return int(len(self.i))

    @property
    def n_sliding(self) -> int:
        """Contacts at the Coulomb cone (flagged or within ``slide_tol``)."""
        return int(np.count_nonzero(self.sliding))

    @property
    def sign(self) -> NDArray[np.float64]:
        """``sign(ft)`` of each contact (``+1`` where ``ft = 0``): a sliding contact's
        tangential force is ``sign * mu * fn``."""
        return np.where(self.ft < 0, -1.0, 1.0)

    def arrays(self) -> dict[str, NDArray]:
        """The table as plain arrays (:data:`CONTACT_FORCE_KEYS`, and ``arm`` and ``fixed``
        when given), for files."""
        out = {key: np.asarray(getattr(self, key)) for key in CONTACT_FORCE_KEYS}
        for key in ("arm", "fixed"):
            if getattr(self, key) is not None:
                out[key] = np.asarray(getattr(self, key))
        return out

    def fixed_mask(self, n_grains: int) -> NDArray[np.bool_]:
        """Per grain of a packing of ``n_grains``: is it a fixed boundary body."""
        mask = np.zeros(n_grains, dtype=bool)
        if self.fixed is not None:
            mask[self.fixed] = True
        return mask

    def index_of(self, i: ArrayLike, j: ArrayLike) -> NDArray[np.int64]:
        """Row of the table of each pair ``(i, j)`` (``i < j``); every pair must be listed."""
        i = np.asarray(i, dtype=np.int64)
        j = np.asarray(j, dtype=np.int64)
        n_grains = int(max(self.i.max(initial=0), self.j.max(initial=0), j.max(initial=0))) + 1
        keys = self.i * n_grains + self.j
        want = i * n_grains + j
        at = np.searchsorted(keys, want)
        if np.any(at >= len(keys)) or np.any(keys[np.minimum(at, len(keys) - 1)] != want):
            raise KeyError("a pair is not in the contact table")
        return at.astype(np.int64)
