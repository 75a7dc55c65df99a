"""Rank back-ends for the force-balance matrix ``A(R)``.

- :mod:`rigidpts.rank.numeric`: floating-point SVD / pivoted QR rank and null space.
- :mod:`rigidpts.rank.exact`: the exact rank of the stored configuration (integer matrix,
  rank modulo random 63-bit primes, or fraction-free over the integers).
- :mod:`rigidpts.rank.pebble`: the (2,3) pebble game (generic rank of planar frameworks).
- :mod:`rigidpts.rank.generic`: randomized generic rank for periodic frameworks.
- :mod:`rigidpts.rank.frontal` / :mod:`rigidpts.rank.incremental`: one exact frontal pass
  over F_p for every size of a nested sweep (the ``auto`` method).

Matrix back-ends return a :class:`RankResult`.
"""

from rigidpts.rank.exact import (
    exact_integer_state,
    exact_rank,
    integer_matrix,
    integer_matrix_from_geometry,
    random_primes,
    rank_mod_p,
    rank_of_integer_matrix,
)
from rigidpts.rank.generic import generic_rank_randomized
from rigidpts.rank.incremental import IncrementalRanks, incremental_ranks
from rigidpts.rank.numeric import connected_blocks, null_space, numeric_rank
from rigidpts.rank.pebble import PebbleResult, generic_rank_pebble, pebble_game
from rigidpts.rank.result import RankResult

__all__ = [
    "RankResult",
    "numeric_rank",
    "null_space",
    "connected_blocks",
    "exact_rank",
    "exact_integer_state",
    "integer_matrix",
    "integer_matrix_from_geometry",
    "rank_mod_p",
    "rank_of_integer_matrix",
    "random_primes",
    "pebble_game",
    "generic_rank_pebble",
    "PebbleResult",
    "generic_rank_randomized",
    "incremental_ranks",
    "IncrementalRanks",
]
