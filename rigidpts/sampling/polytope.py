"""Preparation of the polytope ``P = {f >= 0 : A f = b}``: face, null space, start, rounding.

The force network ensemble of a region is the uniform (flat) measure on ``P``. Sampling it
needs, in order:

1. **The face.** Some coordinates may be zero in *every* point of ``P`` (an implicit
   equality): then ``P`` lies in a face of the positive orthant, has no interior in the
   affine set ``{A f = b}``, and a sampler must be restricted to the face. When a
   reference ``f0 > 0`` with ``A f0 = b`` is known (every spring network of a packing, since
   every contact overlaps), no coordinate can be an implicit zero and no test is needed.
   Otherwise one linear program on the homogenised cone ``{(f, l) : A f = l b, f >= 0}``
   (HiGHS, through :func:`scipy.optimize.linprog`)

       maximise ``sum_i t_i``  subject to  ``A f - l b = 0``, ``t <= f``, ``0 <= t <= 1``,
       ``l >= 0``

   finds them all at once: the cone is closed under sums and positive scaling, so its
   optimum has ``t_i = 1`` exactly for the coordinates that are positive somewhere in ``P``
   and ``t_i = 0`` for the implicit zeros. A second LP checks that ``P`` is bounded.
2. **The null space** ``G`` (orthonormal, ``n_free x dn``) of ``A`` restricted to the face:
   ``f = x + G c``. With exact pivots (a region of a packing: ``pivots=``), the sparse
   projection of :func:`rigidpts.sampling.null_space.projected_null_space`;
   otherwise the Gram eigenvectors or the SVD of
   :func:`rigidpts.sampling.null_space.fast_null_space`.
3. **A strictly interior start** ``x``: the reference ``f0`` when it is strictly positive on
   the face, otherwise the point that maximises the smallest force (one more LP). A start
   whose relative residual ``max |A x - b| / [f]`` exceeds ``1e-12`` (an LP solution, not a
   packing's ``f0``) is projected onto ``A f = b`` by least squares. Every sampled network
   ``x + G c`` has exactly the start's residual: ``A G = 0`` to round-off.
4. **Rounding** (used by ``chr`` and ``hit-and-run``): a fixed linear map ``c = T y`` with
   ``T`` the Cholesky factor of the covariance of ``c`` measured in a pilot run, so that
   ``P`` looks roughly isotropic in ``y``. :func:`rounding_from_samples` computes it; the
   pilot itself is run by :mod:`rigidpts.sampling.sampler`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linprog

from rigidpts.errors import ConsistencyError, ParameterError
from rigidpts.rank.numeric import null_space
from rigidpts.rank.result import RankResult
from rigidpts.sampling.null_space import (
    fast_null_space,
    normal_gram,
    normal_matrix_lu,
    projected_null_space,
)
from rigidpts.sampling.slicing import check_setup_deadline

__all__ = ["Polytope", "Rounding", "analytic_center", "is_bounded",
           "prepare_polytope", "relative_residual", "rounding_from_hessian",
           "rounding_from_samples", "validate_problem"]

Pivots = Callable[[], tuple[NDArray[np.int64], NDArray[np.int64]]]

FACES = ("auto", "lp", "none")
PROJECT_ABOVE = 1e-12  # relative residual of the start above which it is projected


def relative_residual(A: sp.csr_matrix, b: NDArray, f: NDArray, scale: float) -> float:
    """``max |A f - b| / scale`` (``scale``: the force unit, e.g. the mean contact force)."""
    if A.shape[0] == 0:
        return 0.0
    r = A @ f - b
    return float(np.max(np.abs(r)) / scale)


@dataclass(frozen=True, eq=False)
class Polytope:
    """A prepared polytope ``{f >= 0 : A f = b}`` with its face, null space and start.

    Attributes
    ----------
    A, b : the system (``A`` csr, shape (m, n)).
    reference : ndarray (n,)
        The reference network ``f0`` of the observables ``C = f0^ . f^`` and
        ``eta = |f - f0|`` (the start ``x``, embedded, when no ``f0`` was given).
    free, zero : ndarray of int
        Coordinates on the face, and the implicit zeros (``f_i = 0`` in every network).
    G : ndarray (n_free, dn)
        Orthonormal null-space basis of ``A[:, free]``.
    x : ndarray (n_free,)
        Strictly interior start with ``A[:, free] x = b`` to round-off.
    scale : float
        The force unit: the mean of ``f0`` (or of ``x``).
    rank : RankResult
        The numeric rank behind ``G`` (its ``ambiguous`` flag is worth reading).
    face_method : str
        ``"f0 > 0"`` (certificate, no LP), ``"lp"`` or ``"none"`` (skipped).
    seconds : dict
        Time of each preparation step.
    pivot_rows : sparse matrix, optional
        Independent rows of ``A[:, free]`` with the same null space (the exact pivots of the
        sparse projection), when known: the analytic centre then solves its Newton steps
        sparsely (:func:`analytic_center`).
    mean_divisor : float, optional
        The walks' ``mean_force`` observable is ``sum f / mean_divisor`` (default ``n``; a
        lifted polytope's own, :class:`~rigidpts.sampling.lift.FacetLift`).

    Examples
    --------
    The simplex ``{f >= 0 : f1 + f2 + f3 = 1}``:

    >>> p = prepare_polytope(np.ones((1, 3)), [1.0])
    >>> p.dn, p.zero.tolist(), p.face_method, bool(np.all(p.x > 0))
    (2, [], 'lp', True)
    """

    A: sp.csr_matrix
    b: NDArray[np.float64]
    reference: NDArray[np.float64]
    free: NDArray[np.int64]
    zero: NDArray[np.int64]
    G: NDArray[np.float64]
    x: NDArray[np.float64]
    scale: float
    rank: RankResult | None
    face_method: str
    seconds: dict = field(default_factory=dict)
    pivot_rows: sp.csr_matrix | None = None
    mean_divisor: float | None = None

    @property
    def n(self) -> int:
        """Number of coordinates (contacts)."""
        return int(self.A.shape[1])

    @property
    def n_free(self) -> int:
        """Coordinates on the face."""
        return int(len(self.free))

    @property
    def dn(self) -> int:
        """Dimension of the polytope (the nullity on the face)."""
        return int(self.G.shape[1])

    @property
    def setup_seconds(self) -> float:
        """Total preparation time."""
        return float(sum(self.seconds.values()))

    def full(self, f_free: ArrayLike) -> NDArray[np.float64]:
        """Embed face coordinates (last axis ``n_free``) into all ``n`` coordinates."""
        f_free = np.asarray(f_free, dtype=float)
        out = np.zeros(f_free.shape[:-1] + (self.n,))
        out[..., self.free] = f_free
        return out

    def residual(self, f: ArrayLike) -> float:
        """``max |A f - b| / scale`` for a full network ``f`` (shape (n,))."""
        return relative_residual(self.A, self.b, np.asarray(f, dtype=float), self.scale)

    def info(self) -> dict:
        """JSON-ready summary of the preparation."""
        return {"n": self.n, "n_free": self.n_free, "n_zero": int(len(self.zero)),
                "dn": self.dn, "face_method": self.face_method, "scale": self.scale,
                "min_start_force": float(self.x.min() / self.scale) if self.n_free else None,
                "rank_ambiguous": bool(self.rank.ambiguous) if self.rank else False,
                "null_method": self.rank.method if self.rank else None,
                "null_residual": (self.rank.details or {}).get("residual") if self.rank else None,
                "seconds": dict(self.seconds)}


def _lp_face(A: sp.csr_matrix, b: NDArray) -> NDArray[np.bool_]:
    """Coordinates positive somewhere in P (one LP on the homogenised cone)."""
    m, n = A.shape
    eye = sp.identity(n, format="csr")
    zcol = sp.csr_matrix((n, 1))
    # variables: f (n), t (n), l (1)
    a_eq = sp.hstack([A, sp.csr_matrix((m, n)), sp.csr_matrix(-b.reshape(-1, 1))], format="csr")
    a_ub = sp.hstack([-eye, eye, zcol], format="csr")
    cost = np.concatenate([np.zeros(n), -np.ones(n), [0.0]])
    bounds = [(0, None)] * n + [(0, 1)] * n + [(0, None)]
    res = linprog(cost, A_ub=a_ub, b_ub=np.zeros(n), A_eq=a_eq, b_eq=np.zeros(m),
                  bounds=bounds, method="highs")
    if res.status != 0:
        raise ValueError(f"face detection LP failed: {res.message}")
    return res.x[n:2 * n] > 0.5


def is_bounded(A: sp.csr_matrix) -> bool:
    """True when ``{f >= 0 : A f = 0} = {0}``, i.e. ``{f >= 0 : A f = b}`` is bounded.

    One LP (HiGHS): the largest ``sum d`` over ``{d : A d = 0, 0 <= d <= 1}`` is 0 exactly
    when no non-zero ``d >= 0`` has ``A d = 0`` (a recession direction).

    Examples
    --------
    >>> is_bounded(sp.csr_matrix([[1.0, 1.0]])), is_bounded(sp.csr_matrix([[1.0, -1.0]]))
    (True, False)
    """
    m, n = A.shape
    if m == 0:
        return n == 0
    res = linprog(-np.ones(n), A_eq=A, b_eq=np.zeros(m), bounds=[(0, 1)] * n, method="highs")
    return bool(res.status == 0 and -res.fun < 1e-7)


def _lp_interior(A: sp.csr_matrix, b: NDArray) -> NDArray[np.float64]:
    """A point of P maximising its smallest coordinate (all coordinates must be free)."""
    m, n = A.shape
    a_eq = sp.hstack([A, sp.csr_matrix((m, 1))], format="csr")
    a_ub = sp.hstack([-sp.identity(n, format="csr"), sp.csr_matrix(np.ones((n, 1)))],
                     format="csr")
    cost = np.concatenate([np.zeros(n), [-1.0]])
    res = linprog(cost, A_ub=a_ub, b_ub=np.zeros(n), A_eq=a_eq, b_eq=b,
                  bounds=[(0, None)] * (n + 1), method="highs")
    if res.status != 0:
        raise ValueError(f"interior-point LP failed: {res.message}")
    return np.asarray(res.x[:n], dtype=float)


def _project(A: sp.csr_matrix, b: NDArray, x: NDArray, scale: float) -> NDArray[np.float64]:
    """``x`` moved onto ``A x = b`` by a least-squares correction (kept only if it helps)."""
    before = relative_residual(A, b, x, scale)
    if before <= PROJECT_ABOVE or A.shape[0] == 0:
        return x  # e.g. a packing's f0: its force-balance residual is already this small
    r = A @ x - b
    dx = spla.lsqr(A, r, atol=1e-14, btol=1e-14, iter_lim=min(20 * max(A.shape), 2000))[0]
    y = x - dx
    after = relative_residual(A, b, y, scale)
    return y if after < before and np.all(y > 0) else x


def validate_problem(A: ArrayLike | sp.spmatrix, b: ArrayLike, f0: ArrayLike | None = None,
                     face: str = "auto") -> tuple[sp.csr_matrix, NDArray, NDArray | None]:
    """``(A, b, f0)`` as csr and float arrays, checked (cheap: no factorisation).

    Raises
    ------
    ValueError
        Shapes that do not match, non-finite entries, an unknown ``face``.
    """
    if face not in FACES:
        raise ParameterError(f"face must be one of {FACES}, got {face!r}")
    A = sp.csr_matrix(A, dtype=float)
    b = np.asarray(b, dtype=float).ravel()
    m, n = A.shape
    if b.shape != (m,):
        raise ParameterError(f"b has {b.shape[0]} entries but A has {m} rows")
    if not (np.all(np.isfinite(A.data)) and np.all(np.isfinite(b))):
        raise ParameterError("A and b must be finite")
    ref = None
    if f0 is not None:
        ref = np.asarray(f0, dtype=float).ravel()
        if ref.shape != (n,):
            raise ParameterError(f"f0 has {ref.shape[0]} entries but A has {n} columns")
    return A, b, ref


def prepare_polytope(
    A: ArrayLike | sp.spmatrix,
    b: ArrayLike,
    f0: ArrayLike | None = None,
    *,
    face: str = "auto",
    null: str = "auto",
    pivots: Pivots | None = None,
    before_svd: Callable[[int, int], None] | None = None,
    mean_divisor: float | None = None,
) -> Polytope:
    """Face, null space and strictly interior start of ``{f >= 0 : A f = b}``.

    Parameters
    ----------
    A : array_like or sparse, shape (m, n)
    b : array_like, shape (m,)
    f0 : array_like, shape (n,), optional
        Reference network (the spring forces of a packing). When it is strictly positive
        and solves ``A f0 = b`` to ``1e-8`` relative, it certifies that no force is an
        implicit zero and is used as the start.
    face : {"auto", "lp", "none"}
        ``"auto"``: LP face detection unless ``f0`` certifies the interior; ``"lp"``:
        always; ``"none"``: never (every coordinate is taken to be free).
    null : {"auto", "projected", "svd"}
        ``"svd"``: :func:`rigidpts.rank.null_space`; ``"projected"``: the sparse
        projection onto the null space of the pivot rows (an error without ``pivots``);
        ``"auto"``: ``"projected"`` when ``pivots`` are given and every coordinate is free,
        falling back (with ``details["fallback"]`` saying why) to
        :func:`~rigidpts.sampling.null_space.fast_null_space` (Gram eigenvectors, or the
        SVD when the spectrum is not clean), which is also the choice without pivots.
    pivots : callable, optional
        ``pivots() -> (rows, cols)`` of a non-singular ``r x r`` block of ``A`` with
        ``r = rank A`` (:func:`rigidpts.rank.exact.exact_basis`; only the rows are used);
        called, and timed as ``seconds["pivots"]``, only for the projected basis.
    before_svd : callable, optional
        Called as ``before_svd(m, n)`` just before a dense SVD of the ``m x n`` matrix
        ``A`` restricted to the face (``null="svd"``, or the fallback of
        :func:`fast_null_space`); it may raise to stop the preparation before that cost
        (the sampler's time-budget check, :mod:`rigidpts.sampling.budget`).
    mean_divisor : float, optional
        Divisor of the ``mean_force`` observable (default ``n``; see :class:`Polytope`).

    Raises
    ------
    ValueError
        Shapes that do not match, an empty or unbounded polytope, an LP failure.

    Examples
    --------
    ``f1 + f2 + f3 = 1`` and ``f1 + f2 - f4 = 1`` force ``f3 + f4 = 0``: a face.

    >>> p = prepare_polytope([[1, 1, 1, 0], [1, 1, 0, -1]], [1.0, 1.0])
    >>> p.zero.tolist(), p.free.tolist(), p.dn
    ([2, 3], [0, 1], 1)
    """
    if null not in ("auto", "projected", "svd"):
        raise ParameterError(f"null must be 'auto', 'projected' or 'svd', got {null!r}")
    if null == "projected" and pivots is None:
        raise ParameterError("null='projected' needs pivots")
    seconds: dict[str, float] = {}
    t0 = time.perf_counter()
    A, b, ref = validate_problem(A, b, f0, face)
    m, n = A.shape
    scale = float(ref.mean()) if ref is not None and ref.mean() > 0 else 1.0
    certified = (ref is not None and face != "lp" and np.all(ref > 0)
                 and relative_residual(A, b, ref, scale) <= 1e-8)
    if face == "none" or certified:
        free_mask = np.ones(n, dtype=bool)
        method = "f0 > 0" if certified else "none"
    else:
        free_mask = _lp_face(A, b) if n else np.zeros(0, dtype=bool)
        method = "lp"
    free, zero = np.flatnonzero(free_mask), np.flatnonzero(~free_mask)
    if method == "lp":
        if len(free) == 0 and np.max(np.abs(b), initial=0.0) > 0:
            raise ParameterError("the polytope {f >= 0 : A f = b} is empty")
        if not is_bounded(A[:, free]):
            raise ParameterError("the set {f >= 0 : A f = b} is unbounded")
    seconds["face"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    a_free = A[:, free]
    G, rank, fallback, pivot_rows = None, None, None, None
    if len(free) and pivots is not None and null in ("auto", "projected"):
        if len(zero):
            fallback = "implicit zeros: the pivots describe A, not its face"
        else:
            check_setup_deadline("the face check")
            rows, _ = pivots()
            check_setup_deadline("the exact pivots")
            seconds["pivots"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            try:
                G, rank = projected_null_space(a_free, rows)
                pivot_rows = sp.csr_matrix(a_free[np.asarray(rows, dtype=np.int64)])
            except ConsistencyError as exc:
                if null == "projected":
                    raise
                fallback = str(exc)
    if null == "projected" and G is None:
        raise ParameterError(f"null='projected' is not possible here: {fallback}")
    if G is None and len(free):
        if null == "svd":
            if before_svd is not None:
                before_svd(*a_free.shape)
            G, rank = null_space(a_free)
        else:
            G, rank = fast_null_space(a_free, before_svd=before_svd)
        if fallback is not None:
            rank = dataclasses.replace(rank, details={**(rank.details or {}),
                                                      "fallback": fallback})
    elif G is None:
        G = np.zeros((0, 0))
    seconds["null_space"] = time.perf_counter() - t0
    check_setup_deadline("the null space")

    t0 = time.perf_counter()
    if ref is not None and np.all(ref[free] > 0) and np.all(ref[zero] == 0):
        x = ref[free].copy()
    elif len(free):
        x = _lp_interior(a_free, b)
        if not np.all(x > 0):
            raise ValueError("no strictly interior point found on the face")
    else:
        x = np.zeros(0)
    if ref is None:
        scale = float(x.mean()) if len(x) and x.mean() > 0 else 1.0
    if len(free):
        x = _project(a_free, b, x, scale)
    reference = ref if ref is not None else _embed(x, free, n)
    seconds["interior"] = time.perf_counter() - t0
    return Polytope(A, b, reference, free, zero, np.ascontiguousarray(G), x, scale, rank,
                    method, seconds, pivot_rows, mean_divisor)


def _embed(x: NDArray, free: NDArray, n: int) -> NDArray[np.float64]:
    out = np.zeros(n)
    out[free] = x
    return out


@dataclass(frozen=True)
class Rounding:
    """A fixed rounding map ``c = T y`` (``T`` lower triangular) and its directions ``W = G T``.

    ``spread`` is ``sqrt(lambda_max / lambda_min)`` of the pilot covariance: the aspect ratio
    of the polytope that the rounding removed.
    """

    T: NDArray[np.float64]
    W: NDArray[np.float64]
    samples: int
    spread: float

    @classmethod
    def identity(cls, G: NDArray[np.float64]) -> Rounding:
        """No rounding: the orthonormal null-space basis itself."""
        dn = G.shape[1]
        return cls(np.eye(dn), np.ascontiguousarray(G), 0, 1.0)


def rounding_from_samples(c: ArrayLike, G: NDArray[np.float64], jitter: float = 1e-9) -> Rounding:
    """Rounding from samples ``c`` (shape (S, dn)) of the null-space coefficients.

    ``T = chol(Cov(c) + jitter * mean_eig * I)``: in ``y = T^-1 c`` the samples have unit
    covariance. The jitter keeps ``T`` invertible when a direction was barely explored.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> c = rng.normal(size=(4000, 2)) * [10.0, 0.1]
    >>> r = rounding_from_samples(c, np.eye(2))
    >>> round(r.spread, -1)
    100.0
    """
    c = np.asarray(c, dtype=float)
    dn = G.shape[1]
    if c.ndim != 2 or c.shape[1] != dn or c.shape[0] < 2:
        raise ValueError(f"need samples of shape (S >= 2, {dn}), got {c.shape}")
    cov = np.atleast_2d(np.cov(c, rowvar=False))
    eig = np.linalg.eigvalsh(cov)
    mean_eig = max(float(eig.mean()), np.finfo(float).tiny)
    cov = cov + jitter * mean_eig * np.eye(dn)
    T = np.linalg.cholesky(cov)
    eig = np.maximum(eig, jitter * mean_eig)
    return Rounding(T, np.ascontiguousarray(G @ T), int(c.shape[0]),
                    float(np.sqrt(eig.max() / eig.min())))


def _sparse_newton_step(rows: sp.csr_matrix, s: NDArray, G: NDArray) -> NDArray | None:
    """The Newton step of ``-sum log s`` on ``{A_P f = b}`` in coefficients of ``G``.

    In force space the step minimises the quadratic model ``-sum(d / s) + |d / s|^2 / 2``
    subject to ``A_P d = 0``: ``d = s - s^2 (A_P^T lam)`` with ``(A_P S^2 A_P^T) lam = A_P s``
    (``S = diag(s)``), one sparse LU of an ``r x r`` matrix with the sparsity of
    ``A_P A_P^T``. Since ``d`` lies in the null space, spanned by the orthonormal ``G``, its
    coefficients ``G^T d`` are the dense Newton step ``H^-1 g`` without forming ``H``
    (``O(n dn)`` instead of ``O(n dn^2)``). None when the LU fails (the caller goes dense).
    """
    try:
        lu = normal_matrix_lu(rows @ sp.diags(s))
    except ConsistencyError:
        return None
    lam = lu.solve(rows @ s)
    d = s - s * s * (rows.T @ lam)
    return G.T @ d


def analytic_center(x: NDArray, G: NDArray, max_iter: int = 100,
                    tol: float = 1e-8, *, rows: sp.spmatrix | None = None
                    ) -> tuple[NDArray, NDArray, int]:
    """Analytic centre of ``{c : x + G c >= 0}`` by Newton's method on ``-sum log(x + G c)``.

    Returns the coefficients ``c*``, the barrier Hessian ``H = G^T diag(1/s^2) G`` there
    (its inverse is the Dikin ellipsoid, a rounding: ``E subset P subset n E``) and the
    number of Newton steps. Each step is the Newton direction with a backtracking (Armijo)
    line search from ``min(1, 0.99 t_max)``, ``t_max`` the step to the nearest facet; it
    stops when the Newton decrement squared is below ``tol`` (``1e-8``: the centre to about
    ``1e-4`` in the local norm, plenty for a rounding). A Hessian costs ``O(n dn^2)`` (dense
    BLAS), so the step count matters: from a packing's ``f0`` the line search takes about
    10 steps where the classical damped step ``1 / (1 + lambda)`` took 41 (whole ``N = 900``
    system).

    With ``rows`` (independent rows ``A_P`` whose null space is spanned by ``G``, e.g.
    :attr:`Polytope.pivot_rows`) each Newton step is one sparse LU instead
    (:func:`_sparse_newton_step`), and only the returned Hessian is dense: on the whole
    3D ``N = 2048`` system at ``dphi = 0.1`` (``n = 9037``, ``dn = 2890``) a dense step
    took 11 s on a loaded core.

    Examples
    --------
    The segment ``{f1 + f2 = 1, f >= 0}`` from ``f = (0.9, 0.1)``: centre ``(0.5, 0.5)``.

    >>> G = np.array([[1.0], [-1.0]]) / np.sqrt(2)
    >>> c, H, it = analytic_center(np.array([0.9, 0.1]), G)
    >>> np.round(np.array([0.9, 0.1]) + G @ c, 6).tolist()
    [0.5, 0.5]
    """
    dn = G.shape[1]
    c = np.zeros(dn)
    s = x.copy()
    it = 0
    newton = 0.0  # seconds of the last Newton step: can the next one end in time?
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is returned
        check_setup_deadline("the analytic centre", newton)  # O(n dn^2) per Newton step
        t_step = time.perf_counter()
        inv = 1.0 / s
        g = G.T @ inv
        step = None if rows is None else _sparse_newton_step(rows, s, G)
        if step is None:
            H = normal_gram(G * inv[:, None])
            try:  # H is positive definite (G has full column rank): Cholesky, half of LU
                step = sla.cho_solve(sla.cho_factor(H, check_finite=False), g,
                                     check_finite=False)
            except np.linalg.LinAlgError:  # lost to round-off: the general solve decides
                step = np.linalg.solve(H, g)
        dec = float(g @ step)
        if dec < tol:
            break
        ds = G @ step
        neg = ds < 0
        t = min(1.0, 0.99 * float(np.min(-s[neg] / ds[neg]))) if neg.any() else 1.0
        phi = -float(np.sum(np.log(s)))
        for _ in range(60):  # Armijo: the barrier falls by a quarter of its linear model
            trial = s + t * ds
            if np.all(trial > 0) and -float(np.sum(np.log(trial))) <= phi - 0.25 * t * dec:
                break
            t *= 0.5
        c += t * step
        s = x + G @ c
        newton = time.perf_counter() - t_step
    inv = 1.0 / s
    Gs = G * inv[:, None]
    return c, normal_gram(Gs), it


def rounding_from_hessian(H: NDArray, G: NDArray) -> Rounding:
    """Rounding from a barrier Hessian: ``T = chol(H^-1)`` (the Dikin ellipsoid's axes).

    ``H^-1`` is scaled so that its mean eigenvalue matches a uniform distribution on the
    ellipsoid ``{c : c^T H c <= n}`` only roughly; a pilot refines it.
    """
    dn = G.shape[1]
    cov = np.linalg.inv(H)
    cov = 0.5 * (cov + cov.T)
    eig = np.linalg.eigvalsh(cov)
    T = np.linalg.cholesky(cov + 1e-12 * float(eig.mean()) * np.eye(dn))
    return Rounding(T, np.ascontiguousarray(G @ T), 0, float(np.sqrt(eig.max() / eig.min())))
