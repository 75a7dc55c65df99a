"""The result every rank back-end returns: :class:`RankResult`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

__all__ = ["RankResult"]


@dataclass(frozen=True)
class RankResult:
    """Rank of a matrix whose columns are unknowns (contact forces), with diagnostics.

    Parameters
    ----------
    rank : int
        The rank found.
    n_columns : int
        Number of columns (unknowns).
    nullity : int
        ``n_columns - rank``, the dimension of the null space; checked on construction.
    method : str
        Which back-end produced it, e.g. ``"svd"``, ``"qr"``, ``"modp"``, ``"fmpz"``.
    seconds : float
        Wall-clock time spent.
    gap : float or None
        Numeric methods: ``sigma_r / sigma_(r+1)``, ``inf`` when there is no
        ``sigma_(r+1)`` (full rank) or it is exactly zero; ``None`` for exact methods and
        for rank 0.
    relative_sigma : float or None
        Numeric methods: ``sigma_r / sigma_1``; ``None`` for exact methods and for rank 0.
    ambiguous : bool
        True when a numeric rank could not be told apart from its tolerance (see
        :func:`rigidpts.rank.numeric_rank`); always False for exact methods.
    details : dict
        Back-end specific information (tolerance, primes, block sizes, ...).

    Raises
    ------
    ValueError
        If ``rank`` is outside ``[0, n_columns]`` or ``nullity != n_columns - rank``.

    Examples
    --------
    >>> r = RankResult(rank=2, n_columns=3, nullity=1, method="svd", seconds=0.0)
    >>> r.nullity, r.ambiguous, r.gap
    (1, False, None)
    """

    rank: int
    n_columns: int
    nullity: int
    method: str
    seconds: float
    gap: float | None = None
    relative_sigma: float | None = None
    ambiguous: bool = False
    details: dict[str, Any] = field(default_factory=dict)

    def __repr__(self) -> str:
        extra = "".join(f", {k}={v:.3g}" for k, v in (("gap", self.gap),
                                                      ("relative_sigma", self.relative_sigma))
                        if v is not None)
        amb = ", ambiguous" if self.ambiguous else ""
        return (f"RankResult(rank={self.rank}, n_columns={self.n_columns},"
                f" nullity={self.nullity}, method={self.method!r}{extra}{amb},"
                f" {self.seconds:.3g} s)")

    def __post_init__(self) -> None:
        for name in ("rank", "n_columns", "nullity"):
            object.__setattr__(self, name, int(getattr(self, name)))
        if not 0 <= self.rank <= self.n_columns:
            raise ValueError(f"rank {self.rank} outside [0, n_columns={self.n_columns}]")
        if self.nullity != self.n_columns - self.rank:
            raise ValueError(
                f"nullity {self.nullity} != n_columns - rank = {self.n_columns - self.rank}"
            )
        object.__setattr__(self, "ambiguous", bool(self.ambiguous))
        object.__setattr__(self, "seconds", float(self.seconds))
        for name in ("gap", "relative_sigma"):
            value = getattr(self, name)
            if value is not None:
                value = float(value)
                if math.isnan(value):
                    raise ValueError(f"{name} is NaN")
                object.__setattr__(self, name, value)
