"""Polytopes with general facets, ``{x : A x = b, G x <= h}``, sampled in slack coordinates.

Every walk of :mod:`rigidpts.sampling` samples the positive-orthant form ``{s >= 0 : A_s s =
b_s}``. A polytope with general (oblique) facets is brought to that form by its *slacks*

    ``s = D (h - G x)``,  ``D = diag(scale) > 0``,

one per facet: ``s_i / scale_i`` is how far ``x`` is inside facet ``i`` (with the default
``scale_i = 1 / |g_i|`` it is the Euclidean distance to the facet). The map ``x -> s`` is
affine and, on a bounded polytope, injective on the affine set ``{A x = b}``, so the uniform
measure on the polytope in ``x`` is the uniform measure on its image in ``s`` (the Jacobian
is constant) and every walk, the face detection, the null space, the rounding and the
boundedness check apply unchanged. :class:`FacetLift` holds the slack problem and the way
back, ``x = X s + x_offset``.

Two constructions, chosen by :func:`lift_facets`:

- **square** (``G`` is ``n x n`` and invertible: one facet per unknown, e.g. the Coulomb
  cones of a frictional region): ``x = G^-1 (h - D^-1 s)``, and ``A x = b`` becomes ``A_s =
  -A G^-1 D^-1``, ``b_s = b - A G^-1 h``. ``G^-1`` is computed by a sparse LU; for the
  block-diagonal Coulomb facets it has no fill, ``A_s`` has the sparsity of ``A``, and the
  rows of ``A`` that are independent are those of ``A_s`` (the exact pivots of a region
  carry over).
- **dense** (more facets than unknowns, e.g. a box with oblique sides): ``x = x_p + N c``
  with ``N`` an orthonormal null-space basis of ``A``, ``s = s_p - M c`` with ``M = D G N``
  (full column rank exactly when the polytope is bounded), and the slacks satisfy ``P s =
  P s_p`` with ``P`` the left null space of ``M``. Dense linear algebra: at most
  :data:`DENSE_MAX` unknowns and facets.

The observables of the walks (``C = s0^ . s^``, ``eta = |s - s0|``, the mean) are then
those of the slacks. For the Coulomb lift of a frictional region (:func:`coulomb_lift`) the
scales are chosen so that they are the physical ones (see there).

Examples
--------
The square turned by 45 degrees, ``|x1 + x2| <= 1`` and ``|x1 - x2| <= 1``: four facets on two
unknowns, lifted to four slacks on two equations.

>>> import numpy as np
>>> G = np.array([[1.0, 1.0], [-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0]])
>>> lift = lift_facets(np.zeros((0, 2)), np.zeros(0), G, np.ones(4))
>>> lift.kind, lift.A.shape
('dense', (2, 4))
>>> s = lift.slacks(np.array([0.25, 0.5]))
>>> bool(np.all(s > 0)), np.allclose(lift.A @ s, lift.b), np.allclose(lift.x(s), [0.25, 0.5])
(True, True, True)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import ParameterError

__all__ = ["DENSE_MAX", "FacetLift", "coulomb_lift", "lift_facets"]

DENSE_MAX = 4000
"""The most unknowns and facets of the dense construction (``n x k`` dense matrices)."""

SQRT2 = float(np.sqrt(2.0))


@dataclass(frozen=True, eq=False)
class FacetLift:
    """``{x : A x = b, G x <= h}`` as the orthant problem ``{s >= 0 : A s = b}`` of its
    slacks (see the module docstring).

    Attributes
    ----------
    A, b : sparse (m_s, k), ndarray (m_s,)
        The equations of the slacks.
    G, h : sparse (k, n), ndarray (k,)
        The facets, scaled: ``s = h - G x`` (``D G`` and ``D h`` of the input).
    X, x_offset : sparse or ndarray (n, k), ndarray (n,)
        The way back, ``x = X s + x_offset``.
    reference : ndarray (k,) or None
        The slacks of the reference point ``x0``, when one was given.
    kind : str
        ``"square"`` or ``"dense"`` (:func:`lift_facets`), ``"coulomb"``
        (:func:`coulomb_lift`: one slack per sticking-contact facet, the way back in closed
        form).
    tied : int
        Sticking contacts tied to a facet of their cone (:func:`coulomb_lift`).
    tied_contacts : ndarray of int
        Their network indices.
    mean_divisor : float
        The walks' ``mean_force`` observable is ``sum(s) / mean_divisor``: ``k`` (the mean
        slack) unless the lift says otherwise (:func:`coulomb_lift`: the mean normal force).
    """

    A: sp.csr_matrix
    b: NDArray[np.float64]
    G: sp.csr_matrix
    h: NDArray[np.float64]
    X: sp.csr_matrix | NDArray[np.float64]
    x_offset: NDArray[np.float64]
    reference: NDArray[np.float64] | None
    kind: str
    mean_divisor: float
    tied: int = 0
    tied_contacts: NDArray[np.int64] = dataclasses.field(
        default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def n(self) -> int:
        """Unknowns ``x``."""
        return int(self.G.shape[1])

    @property
    def k(self) -> int:
        """Facets (slacks)."""
        return int(self.G.shape[0])

    def x(self, s: ArrayLike) -> NDArray[np.float64]:
        """The points ``x`` of slacks ``s`` (last axis ``k``)."""
        s = np.asarray(s, dtype=float)
        return np.asarray((self.X @ s.reshape(-1, self.k).T).T, dtype=float).reshape(
            s.shape[:-1] + (self.n,)) + self.x_offset

    def slacks(self, x: ArrayLike) -> NDArray[np.float64]:
        """The slacks ``h - G x`` of points ``x`` (last axis ``n``)."""
        x = np.asarray(x, dtype=float)
        return self.h - np.asarray((self.G @ x.reshape(-1, self.n).T).T).reshape(
            x.shape[:-1] + (self.k,))


def _checked(A, b, G, h, x0, scale):
    A = sp.csr_matrix(A, dtype=float)
    G = sp.csr_matrix(G, dtype=float)
    b = np.asarray(b, dtype=float).ravel()
    h = np.asarray(h, dtype=float).ravel()
    n = G.shape[1]
    if A.shape[1] != n or A.shape[0] != len(b) or G.shape[0] != len(h):
        raise ParameterError(f"shapes do not match: A {A.shape}, b {b.shape}, G {G.shape},"
                             f" h {h.shape}")
    if not (np.all(np.isfinite(A.data)) and np.all(np.isfinite(G.data))
            and np.all(np.isfinite(b)) and np.all(np.isfinite(h))):
        raise ParameterError("A, b, G and h must be finite")
    norms = np.sqrt(np.asarray(G.multiply(G).sum(axis=1)).ravel())
    if np.any(norms == 0):
        raise ParameterError(f"row {int(np.argmin(norms))} of G is zero: not a facet")
    scale = 1.0 / norms if scale is None else np.asarray(scale, dtype=float).ravel()
    if scale.shape != (len(h),) or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
        raise ParameterError(f"scale must hold one finite value > 0 per facet ({len(h)})")
    ref = None if x0 is None else np.asarray(x0, dtype=float).ravel()
    if ref is not None and ref.shape != (n,):
        raise ParameterError(f"x0 has {ref.shape[0]} entries, the polytope {n} unknowns")
    return A, b, G, h, ref, scale


def _square(A: sp.csr_matrix, b: NDArray, Gs: sp.csr_matrix, hs: NDArray, X: sp.csr_matrix,
            offset: NDArray, ref: NDArray | None, divisor: float) -> FacetLift:
    """The square construction from ``X = -Gs^-1`` and ``offset = Gs^-1 hs``."""
    s0 = None if ref is None else hs - Gs @ ref
    return FacetLift(sp.csr_matrix(A @ X), b - A @ offset, Gs, hs, X, np.asarray(offset,
                     dtype=float).ravel(), s0, "square", divisor)


def lift_facets(A: ArrayLike, b: ArrayLike, G: ArrayLike, h: ArrayLike,
                x0: ArrayLike | None = None, *, scale: ArrayLike | None = None,
                mean_divisor: float | None = None) -> FacetLift:
    """The slack problem of ``{x : A x = b, G x <= h}`` (see the module docstring).

    Parameters
    ----------
    A, b : array_like or sparse, shapes (m, n) and (m,)
    G, h : array_like or sparse, shapes (k, n) and (k,)
        The facets ``G x <= h``; no zero rows.
    x0 : array_like, shape (n,), optional
        A reference point (e.g. the packing's own forces): its slacks are the reference of
        the observables.
    scale : array_like, shape (k,), optional
        ``D``: ``s = D (h - G x)``. Default ``1 / |g_i|`` (slack = distance to the facet).
    mean_divisor : float, optional
        Divisor of the walks' mean observable (default ``k``).

    Raises
    ------
    ParameterError
        Mismatched shapes, non-finite entries, a zero row of ``G``, a non-positive scale, a
        polytope that is not bounded within ``{A x = b}`` (one LP on the slacks), or a dense
        construction above :data:`DENSE_MAX`.

    Examples
    --------
    A sticking contact's cone ``|ft| <= mu fn`` at fixed ``fn = 1`` (``mu = 0.5``): a square
    ``G``, two slacks on one equation.

    >>> G = np.array([[-0.5, 1.0], [-0.5, -1.0]])
    >>> lift = lift_facets([[1.0, 0.0]], [1.0], G, np.zeros(2))
    >>> lift.kind, lift.A.toarray().round(4).tolist(), lift.b.round(4).tolist()
    ('square', [[1.118, 1.118]], [1.0])
    """
    A, b, G, h, ref, scale = _checked(A, b, G, h, x0, scale)
    k, n = G.shape
    Gs = sp.diags(scale) @ G
    hs = scale * h
    divisor = float(k if mean_divisor is None else mean_divisor)
    if k == n and n <= DENSE_MAX:
        inv = None
        if n:
            try:
                inv = spla.splu(sp.csc_matrix(Gs)).solve(np.eye(n))
            except RuntimeError:
                inv = None  # singular: several facets share a direction somewhere
        if inv is not None or n == 0:
            X = sp.csr_matrix(-inv) if n else sp.csr_matrix((0, 0))
            X.eliminate_zeros()
            return _bounded(_square(A, b, sp.csr_matrix(Gs), hs, X, -(X @ hs), ref, divisor))
    if max(n, k) > DENSE_MAX:
        raise ParameterError(f"the dense lift of {k} facets on {n} unknowns needs dense"
                             f" matrices above DENSE_MAX = {DENSE_MAX}")
    a = A.toarray()
    N = sla.null_space(a) if a.shape[0] else np.eye(n)
    xp = (np.linalg.lstsq(a, b, rcond=None)[0] if a.shape[0] else np.zeros(n))
    if a.shape[0] and np.max(np.abs(a @ xp - b), initial=0.0) > 1e-9 * max(
            float(np.max(np.abs(b), initial=0.0)), 1.0):
        raise ParameterError("A x = b has no solution")
    M = np.asarray(Gs @ N)
    dn = N.shape[1]
    if dn and np.linalg.matrix_rank(M) < dn:
        raise ParameterError("the polytope is not bounded: a direction of {A x = b} meets"
                             " no facet")
    sp_ = hs - Gs @ xp
    P = sla.null_space(M.T).T if dn else np.eye(k)
    pinv = np.linalg.pinv(M) if dn else np.zeros((0, k))
    X = -N @ pinv
    offset = xp + N @ (pinv @ sp_)
    s0 = None if ref is None else hs - Gs @ ref
    return _bounded(FacetLift(sp.csr_matrix(P), P @ sp_, sp.csr_matrix(Gs), hs, X, offset, s0,
                              "dense", divisor))


def _bounded(lift: FacetLift) -> FacetLift:
    """``lift``, once one LP has shown that its slack polytope is bounded (no ray ``s >= 0``,
    ``s != 0`` with ``A s = 0``)."""
    from rigidpts.sampling.polytope import is_bounded

    if lift.k and not is_bounded(lift.A):
        raise ParameterError("the polytope is not bounded: a direction of {A x = b} meets"
                             " no facet")
    return lift


def coulomb_lift(network, contacts: ArrayLike, A: ArrayLike, b: ArrayLike,
                 f0: ArrayLike | None = None, *, tie_within: float | None = None
                 ) -> FacetLift:
    """The force network ensemble of a frictional region as the orthant problem of its
    Coulomb slacks.

    The unknowns of ``A(R)`` are, contact-major, ``(fn, ft)`` of a sticking contact and
    ``fn`` of a sliding one (whose ``ft = sigma mu fn`` is tied to it). A sticking contact's
    cone ``|ft| <= mu fn`` has two facets (``fn >= 0`` follows from them when ``mu > 0``); a
    sliding contact has one, ``fn >= 0``. The slacks are

        sticking: ``s_-, s_+ = (fn -+ ft / mu) / sqrt(2)``;  sliding: ``s = sqrt(2) fn``,

    so that ``|s|^2 = sum_c fn_c^2 + (ft_c / mu_c)^2`` over every contact, a sliding
    contact's tied tangential force included (``ft / mu = sigma fn``), and ``sum s =
    sqrt(2) sum_c fn_c``. The walks' observables are then

    - ``C = sum_c (fn fn0 + ft ft0 / mu^2) / (|f~| |f~0|)``: the overlap of the contact
      forces ``f~ = (fn, ft / mu)``, the tangential force in units of its Coulomb bound
      (``|ft / mu| <= fn``), so that neither component dominates at any ``mu``. When every
      contact slides (``mu -> 0``) each contributes ``2 fn fn0``, and ``C`` is the paper's
      ``f0^ . f^`` of the normal forces exactly;
    - ``eta = |f~ - f~0|`` in the same units (``sqrt(2)`` times the normal forces' ``eta``
      when every contact slides);
    - ``mean_force`` = the mean normal force per contact (``mean_divisor = sqrt(2) n``).

    Parameters
    ----------
    network : ContactNetwork
        Of a :class:`~rigidpts.grains.FrictionalDisks` packing.
    contacts : array_like of int
        The region's variable contacts (the columns' contacts, ``ForceBalanceSystem.contacts``).
    A, b : the region's system; f0 : its reference unknowns (the packing's forces).
    tie_within : float, optional
        A sticking contact whose reference is within this distance (a force: ``fn - |ft| /
        mu``) of its cone is tied to that facet, as if it slid: one slack, ``ft = sign(ft0)
        mu fn``. The polytope then loses the sliver, that thin, along that facet; a
        reference closer to a facet than the packing's own balance residual cannot be told
        from a sliding contact, and the sliver would make the polytope numerically
        degenerate (:meth:`~rigidpts.sampling.sampler.Sampler.from_system` ties contacts
        within ten times that residual).

    Raises
    ------
    ParameterError
        A sticking contact with ``mu = 0`` (its cone ``|ft| <= 0`` has no interior).

    Examples
    --------
    >>> from rigidpts.grains import FrictionalDisks
    >>> from rigidpts.network import ContactNetwork
    >>> from rigidpts.packing import ContactForces, Packing
    >>> t = ContactForces([0, 0, 1], [1, 2, 2], [1.0, 1.0, 1.0], [0.0, 0.5, 0.1], 0.5)
    >>> net = ContactNetwork(Packing([[2, 2], [3, 2], [2.5, 2.866]], [0.5] * 3, [8, 8],
    ...                              grain_model=FrictionalDisks(), contact_forces=t))
    >>> f = net.unknown_forces                      # (fn, ft), fn of the sliding one, (fn, ft)
    >>> lift = coulomb_lift(net, np.arange(3), np.zeros((0, 5)), np.zeros(0), f)
    >>> lift.reference.round(4).tolist()
    [0.7071, 0.7071, 1.4142, 0.5657, 0.8485]
    >>> np.allclose(lift.x(lift.reference), f)
    True
    """
    contacts = np.asarray(contacts, dtype=np.int64).ravel()
    counts = network.unknown_counts[contacts]
    first = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    n = int(counts.sum())
    mu_all = network.grains.friction(network)[contacts]
    stick_all = counts == 2
    if np.any(mu_all[stick_all] <= 0):
        c = int(contacts[stick_all][np.argmin(mu_all[stick_all])])
        raise ParameterError(f"contact {c} sticks with mu = 0: its cone |ft| <= 0 has no"
                             " interior (a packing with mu = 0 slides at every contact)")
    f_ref = None if f0 is None else np.asarray(f0, dtype=float).ravel()
    sigma = np.ones(len(contacts))  # the tied tangential force's sign
    tied = np.zeros(len(contacts), dtype=bool)
    if tie_within is not None and f_ref is not None and stick_all.any():
        fn0, ft0 = f_ref[first[stick_all]], f_ref[first[stick_all] + 1]
        gap = mu_all[stick_all] * fn0 - np.abs(ft0)  # mu times the distance in fn units
        tied[stick_all] = gap <= float(tie_within) * mu_all[stick_all]
        sigma[stick_all] = np.where(ft0 < 0, -1.0, 1.0)
    two = stick_all & ~tied  # contacts with two slacks
    width = np.where(two, 2, 1)
    slack0 = np.concatenate([[0], np.cumsum(width)[:-1]]).astype(np.int64)
    k = int(width.sum())
    st, one = np.flatnonzero(two), np.flatnonzero(~two)
    mu = mu_all[st]
    rows, cols, vals, scale = [], [], [], np.empty(k)
    for sign, offset in ((1.0, 0), (-1.0, 1)):  # ft - mu fn <= 0, -ft - mu fn <= 0
        r = slack0[st] + offset
        rows += [r, r]
        cols += [first[st], first[st] + 1]
        vals += [-mu, np.full(len(st), sign)]
        scale[r] = 1.0 / (SQRT2 * mu)
    rows.append(slack0[one])  # -fn <= 0: sliding contacts, and sticking ones tied to a facet
    cols.append(first[one])
    vals.append(-np.ones(len(one)))
    scale[slack0[one]] = SQRT2
    G = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(k, n))
    # the way back in closed form (block diagonal): fn = (s_- + s_+) / sqrt(2), ft = mu (s_+ -
    # s_-) / sqrt(2) for a sticking contact, fn = s / sqrt(2) for a sliding one, and ft =
    # sigma mu fn too for a sticking one tied to its facet
    tie = np.flatnonzero(tied)
    r = np.concatenate([first[st], first[st], first[st] + 1, first[st] + 1, first[one],
                        first[tie] + 1])
    c = np.concatenate([slack0[st], slack0[st] + 1, slack0[st], slack0[st] + 1, slack0[one],
                        slack0[tie]])
    v = np.concatenate([np.full(len(st), 1 / SQRT2), np.full(len(st), 1 / SQRT2),
                        -mu / SQRT2, mu / SQRT2, np.full(len(one), 1 / SQRT2),
                        sigma[tie] * mu_all[tie] / SQRT2])
    X = sp.csr_matrix((v, (r, c)), shape=(n, k))
    A, b, G, h, ref, scale = _checked(A, b, G, np.zeros(k), f0, scale)
    lift = _square(A, b, sp.csr_matrix(sp.diags(scale) @ G), np.zeros(k), X, np.zeros(n), ref,
                   SQRT2 * len(contacts))
    return dataclasses.replace(lift, kind="coulomb", tied=int(tied.sum()),
                               tied_contacts=contacts[tied])
