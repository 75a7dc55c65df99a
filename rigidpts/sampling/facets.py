"""General polytopes ``{x : A x = b, G x <= h}``: the Coulomb facets of a frictional region,
and a start point strictly inside with its distance to every facet.

The force network ensemble of a frictionless region is bounded by the coordinate facets
``f >= 0`` (``G = -I``, ``h = 0``). With friction every sticking contact has three facets,
``fn >= 0`` and ``|ft| <= mu fn`` (``ft - mu fn <= 0``, ``-ft - mu fn <= 0``), and a sliding
contact one, ``fn >= 0`` (its tangential force is tied to ``fn``): still a polytope, with
oblique facets. :func:`coulomb_facets` builds ``G`` (sparse) for the columns of ``A(R)``;
:func:`interior_point` finds the point of ``{A x = b}`` farthest from the nearest facet (a
Chebyshev centre, distances ``(h - G x)_i / |g_i|`` in unknown space) by one linear program,
and reports every facet's distance.

This is the description the samplers will take for frictional regions; they still sample
``f >= 0`` only (``rigidpts.sampling`` refuses frictional regions).

Examples
--------
A square turned by 45 degrees, ``|x1 + x2| <= 1``, ``|x1 - x2| <= 1``: its centre is the
origin, at distance ``1 / sqrt(2)`` from every side.

>>> import numpy as np
>>> G = np.array([[1.0, 1.0], [-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0]])
>>> p = interior_point(np.zeros((0, 2)), np.zeros(0), G, np.ones(4))
>>> np.allclose(p.x, 0.0, atol=1e-9), round(p.margin, 6)
(True, 0.707107)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linprog

from rigidpts.errors import ConvergenceError, ParameterError
from rigidpts.network import ContactNetwork

__all__ = ["InteriorPoint", "coulomb_facets", "interior_point", "implicit_equalities"]


def coulomb_facets(network: ContactNetwork, contacts: ArrayLike
                   ) -> tuple[sp.csr_matrix, NDArray[np.float64]]:
    """``(G, h)`` of the Coulomb cones of ``contacts``' unknowns, in the column order of
    ``A(R)`` (contact-major: ``fn, ft`` of a sticking contact, ``fn`` of a sliding one).

    Rows: ``-fn <= 0`` for every contact, then for a sticking one ``ft - mu fn <= 0`` and
    ``-ft - mu fn <= 0``; ``h = 0``. For a model with one unknown per contact (frictionless)
    it is ``G = -I``.

    Examples
    --------
    >>> from rigidpts.grains import FrictionalDisks
    >>> from rigidpts.network import ContactNetwork
    >>> from rigidpts.packing import ContactForces, Packing
    >>> t = ContactForces([0, 0, 1], [1, 2, 2], [1.0, 1.0, 1.0], [0.0, 0.5, 0.1], 0.5)
    >>> net = ContactNetwork(Packing([[2, 2], [3, 2], [2.5, 2.866]], [0.5] * 3, [8, 8],
    ...                              grain_model=FrictionalDisks(), contact_forces=t))
    >>> G, h = coulomb_facets(net, np.arange(3))
    >>> G.shape          # contact 1 slides (|ft| = mu fn): 2 + 1 + 2 columns, 3 + 1 + 3 rows
    (7, 5)
    >>> G.toarray()[[0, 3, 4], :2].tolist()      # contact 0 sticks: its 3 facets on (fn, ft)
    [[-1.0, 0.0], [-0.5, 1.0], [-0.5, -1.0]]
    """
    contacts = np.asarray(contacts, dtype=np.int64).ravel()
    counts = network.unknown_counts[contacts]
    first = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    n_cols = int(counts.sum())
    rows, cols, vals = [np.arange(len(contacts))], [first], [-np.ones(len(contacts))]
    stick = np.flatnonzero(counts == 2)
    if len(stick):
        mu = network.grains.friction(network)[contacts[stick]]
        base = len(contacts) + 2 * np.arange(len(stick))
        for sign, offset in ((1.0, 0), (-1.0, 1)):
            r = base + offset
            rows += [r, r]
            cols += [first[stick], first[stick] + 1]
            vals += [-mu, np.full(len(stick), sign)]
    n_rows = len(contacts) + 2 * len(stick)
    G = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n_rows, n_cols))
    return G, np.zeros(n_rows)


@dataclass(frozen=True)
class InteriorPoint:
    """A point of ``{A x = b, G x <= h}`` far from every facet.

    Attributes
    ----------
    x : ndarray
        The point.
    distance : ndarray
        ``(h - G x)_i / |g_i|``: its distance to every facet (in unknown space).
    margin : float
        The smallest distance (``> 0``: strictly inside).
    residual : float
        ``max |A x - b|`` over ``max(|b|, 1)``.
    """

    x: NDArray[np.float64]
    distance: NDArray[np.float64]
    margin: float
    residual: float


def interior_point(A: ArrayLike, b: ArrayLike, G: ArrayLike, h: ArrayLike, *,
                   max_margin: float | None = None) -> InteriorPoint:
    """The Chebyshev centre of ``{x : A x = b, G x <= h}`` within the affine set: maximise
    ``t`` subject to ``A x = b`` and ``G x + t |g| <= h`` (one LP, HiGHS).

    Parameters
    ----------
    A, b : array_like or sparse, shapes (m, n) and (m,)
    G, h : array_like or sparse, shapes (k, n) and (k,)
    max_margin : float, optional
        A cap on ``t`` (a cone, unbounded along its axis, has no largest ball; default
        ``1e6`` times the scale of ``b`` and ``h``).

    Raises
    ------
    ParameterError
        Mismatched shapes, a zero row of ``G``, or a polytope with no interior in ``{A x =
        b}`` (the LP's best ``t`` is not positive: empty, or every point on a facet).
    """
    A = sp.csr_matrix(A, dtype=float)
    G = sp.csr_matrix(G, dtype=float)
    b = np.asarray(b, dtype=float).ravel()
    h = np.asarray(h, dtype=float).ravel()
    n = A.shape[1]
    if A.shape[0] != len(b) or G.shape != (len(h), n):
        raise ParameterError(f"shapes do not match: A {A.shape}, b {b.shape}, G {G.shape},"
                             f" h {h.shape}")
    norms = np.sqrt(np.asarray(G.multiply(G).sum(axis=1)).ravel())
    if np.any(norms == 0):
        raise ParameterError(f"row {int(np.argmin(norms))} of G is zero: not a facet")
    scale = max(float(np.max(np.abs(b), initial=0.0)), float(np.max(np.abs(h), initial=0.0)),
                1.0)
    cap = 1e6 * scale if max_margin is None else float(max_margin)
    cost = np.zeros(n + 1)
    cost[-1] = -1.0  # maximise t
    a_ub = sp.hstack([G, sp.csr_matrix(norms[:, None])]).tocsr()
    a_eq = sp.hstack([A, sp.csr_matrix((A.shape[0], 1))]).tocsr() if A.shape[0] else None
    bounds = [(None, None)] * n + [(None, cap)]
    res = linprog(cost, A_ub=a_ub, b_ub=h, A_eq=a_eq, b_eq=b if A.shape[0] else None,
                  bounds=bounds, method="highs")
    if res.status != 0 or res.x[-1] <= 0:
        why = res.message if res.status != 0 else f"the best margin is {res.x[-1]:.3g}"
        raise ParameterError(f"no point strictly inside the polytope: {why}")
    x = res.x[:n]
    distance = (h - G @ x) / norms
    residual = float(np.max(np.abs(A @ x - b), initial=0.0) / max(np.max(np.abs(b),
                                                                          initial=0.0), 1.0))
    return InteriorPoint(x, distance, float(distance.min()), residual)


def implicit_equalities(A: ArrayLike, b: ArrayLike, G: ArrayLike, h: ArrayLike, *,
                        tol: float = 1e-3) -> NDArray[np.bool_]:
    """The facets of ``{x : A x = b, G x <= h}`` that hold with equality at every point
    (the polytope lies in them: a contact no network can load, an extra force at its bound
    in every network), by a few LPs (HiGHS IPM): maximise ``sum t_i`` over the candidate
    facets subject to ``A x = b``, ``G x + t_i |g_i| <= h``, ``0 <= t_i <= eps`` (``eps``
    ``1e-3`` of the scale of ``b`` and ``h``); a facet with ``t_i > tol eps`` can be strict
    (``tol eps`` is ``1e-6`` of that scale: far above the solver's round-off on the slack,
    far below any facet the polytope really leaves)
    and leaves the candidates, and the LP is solved again until none leaves. The polytope
    is convex, so the facets that can be strict one at a time are strict together at some
    point; the candidates left cannot be strict anywhere. Moved into the equations, they
    leave a polytope with an interior in its affine hull.

    Raises
    ------
    ParameterError
        Mismatched shapes, a zero row of ``G``, or an empty polytope.
    ConvergenceError
        An LP failed otherwise.

    Examples
    --------
    ``0 <= x_1 <= 1`` and ``0 <= x_2 <= 0``: the second pair holds with equality.

    >>> G = [[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]]
    >>> implicit_equalities(np.zeros((0, 2)), [], G, [0.0, 1.0, 0.0, 0.0]).tolist()
    [False, False, True, True]
    """
    from scipy.optimize import linprog

    A = sp.csr_matrix(A, dtype=float)
    G = sp.csr_matrix(G, dtype=float)
    b = np.asarray(b, dtype=float).ravel()
    h = np.asarray(h, dtype=float).ravel()
    n, k = A.shape[1], G.shape[0]
    if A.shape[0] != len(b) or G.shape != (len(h), n):
        raise ParameterError(f"shapes do not match: A {A.shape}, b {b.shape}, G {G.shape},"
                             f" h {h.shape}")
    norms = np.sqrt(np.asarray(G.multiply(G).sum(axis=1)).ravel())
    if np.any(norms == 0):
        raise ParameterError(f"row {int(np.argmin(norms))} of G is zero: not a facet")
    unit = max(float(np.max(np.abs(b), initial=0.0)), float(np.max(np.abs(h), initial=0.0)))
    eps = 1e-3 * (unit if unit > 0 else 1.0)
    a_ub = sp.hstack([G, sp.diags(norms)]).tocsr()
    a_eq = sp.hstack([A, sp.csr_matrix((A.shape[0], k))]).tocsr() if A.shape[0] else None
    candidate = np.ones(k, dtype=bool)
    while candidate.any():
        cost = np.concatenate([np.zeros(n), -candidate.astype(float)])
        bounds = [(None, None)] * n + [(0.0, eps if c else 0.0) for c in candidate]
        res = linprog(cost, A_ub=a_ub, b_ub=h, A_eq=a_eq, b_eq=b if A.shape[0] else None,
                      bounds=bounds, method="highs-ipm")
        if res.status == 2:
            raise ParameterError(f"the polytope is empty: {res.message}")
        if res.status != 0:
            raise ConvergenceError(f"implicit_equalities: the LP failed: {res.message}")
        strict = candidate & (res.x[n:] > tol * eps)
        if not strict.any():
            break
        candidate &= ~strict
    return candidate
