"""Rank back-ends for the force-balance matrix ``A(R)``: the only place that builds integer
matrices and computes ranks.

- :mod:`rigidpts.rank.numeric`: floating-point SVD / pivoted QR rank and null space.
- :mod:`rigidpts.rank.integer`: exact separations and the one integer-matrix builder.
- :mod:`rigidpts.rank.primes`: the primes (63-bit for python-flint, 50-bit for the numba
  kernels) and why.
- :mod:`rigidpts.rank.exact`: the exact rank of the stored configuration (rank modulo
  random 63-bit primes, or fraction-free over the integers).
- :mod:`rigidpts.rank.frontal` / :mod:`rigidpts.rank.incremental`: one exact frontal pass
  over F_p for every size of a nested sweep (the ``auto`` method), and the same pass for any
  sparse matrix.
- :mod:`rigidpts.rank.echelon`: reduced echelon forms mod p, fundamental circuits and the
  components of the column matroid.
- :mod:`rigidpts.rank.pebble`: the (2,3) pebble game (generic rank of planar frameworks).
- :mod:`rigidpts.rank.body_bar`: the (3,3) pebble game (generic rank of plane body-bar
  frameworks: frictional disks).
- :mod:`rigidpts.rank.generic`: :func:`generic_rank`, the one entry point for generic ranks
  (pebble game if planar, random positions mod p otherwise).

Matrix back-ends return a :class:`RankResult`.
"""

from rigidpts.rank.body_bar import BodyBarResult, body_bar_game
from rigidpts.rank.echelon import (
    Echelon,
    echelon_mod_p,
    fundamental_circuits,
    matroid_components,
    sweep_order,
)
from rigidpts.rank.exact import (
    exact_rank,
    integer_matrix,
    integer_matrix_from_geometry,
    rank_mod_p,
    rank_of_integer_matrix,
)
from rigidpts.rank.frontal import rank_mod_p_frontal
from rigidpts.rank.generic import generic_rank, generic_rank_randomized
from rigidpts.rank.incremental import IncrementalRanks, incremental_ranks
from rigidpts.rank.integer import (
    exact_integer_state,
    exact_separations,
    integer_matrix_from_separations,
    random_separations,
)
from rigidpts.rank.numeric import connected_blocks, null_space, numeric_rank
from rigidpts.rank.pebble import PebbleResult, generic_rank_pebble, pebble_game
from rigidpts.rank.primes import kernel_primes, random_primes
from rigidpts.rank.result import RankResult

__all__ = [
    "RankResult",
    "numeric_rank",
    "null_space",
    "connected_blocks",
    "exact_rank",
    "exact_integer_state",
    "exact_separations",
    "random_separations",
    "integer_matrix",
    "integer_matrix_from_geometry",
    "integer_matrix_from_separations",
    "rank_mod_p",
    "rank_of_integer_matrix",
    "rank_mod_p_frontal",
    "random_primes",
    "kernel_primes",
    "pebble_game",
    "body_bar_game",
    "BodyBarResult",
    "generic_rank_pebble",
    "PebbleResult",
    "generic_rank",
    "generic_rank_randomized",
    "incremental_ranks",
    "IncrementalRanks",
    "Echelon",
    "echelon_mod_p",
    "fundamental_circuits",
    "matroid_components",
    "sweep_order",
]
