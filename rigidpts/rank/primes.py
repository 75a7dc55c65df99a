"""The primes of the exact rank computations, chosen in one place.

Every exact rank in rigidpts is a rank over ``F_p`` of an integer matrix, for a prime ``p``
drawn uniformly at random. A rank mod ``p`` never exceeds the rank over ``Q`` and equals it
unless ``p`` divides a fixed non-zero minor, so the failure probability falls with the size
of ``p``. Two sizes are used, each the largest its arithmetic allows:

- :data:`FLINT_BITS` = 63: python-flint's ``nmod_mat`` takes any word-size modulus (below
  ``2**64``); 63-bit primes keep the arithmetic in one machine word with headroom.
  Used by :mod:`rigidpts.rank.exact` (dense blocks) and
  :func:`rigidpts.rank.generic_rank_randomized`.
- :data:`KERNEL_BITS` = 50: the numba kernels (:mod:`rigidpts.rank.frontal`, the banded
  echelon forms of :mod:`rigidpts.rank.echelon`) reduce ``a * b mod p`` with a
  floating-point quotient, which is exact only for ``p < 2**50``
  (:func:`rigidpts.rank.frontal.mulmod`).

The probability bounds that go with each use are stated next to it (``docs/rank.md``).
"""

from __future__ import annotations

import random

import flint

__all__ = [
    "FLINT_BITS",
    "KERNEL_BITS",
    "KERNEL_PRIME_LIMIT",
    "DEFAULT_SEED",
    "random_primes",
    "kernel_primes",
    "check_prime",
]

FLINT_BITS = 63
"""Bits of the primes for python-flint's ``nmod_mat`` (word-size moduli)."""
KERNEL_BITS = 50
"""Bits of the primes for the numba kernels (exact float-quotient ``mulmod`` below 2^50)."""
KERNEL_PRIME_LIMIT = 2**50
"""Every prime used by a numba kernel is below this."""
DEFAULT_SEED = 1_729
"""Seed used when ``seed=None``, so that exact ranks are reproducible."""


def random_primes(count: int = 2, seed: int | None = None, bits: int = FLINT_BITS) -> list[int]:
    """``count`` distinct primes drawn uniformly from ``[2**(bits-1), 2**bits)``.

    Rejection sampling: random odd ``bits``-bit numbers are tested with flint's
    ``is_prime`` (a proof for numbers below ``2**64``) until ``count`` primes are found,
    so each accepted prime is uniform among the primes of the range.

    Examples
    --------
    >>> ps = random_primes(2, seed=0)
    >>> len(ps), all(2**62 <= p < 2**63 for p in ps), ps == random_primes(2, seed=0)
    (2, True, True)
    """
    if not 3 <= bits <= 64:
        raise ValueError(f"bits must be in [3, 64] (a word-size modulus), got {bits}")
    rng = random.Random(DEFAULT_SEED if seed is None else seed)
    out: list[int] = []
    while len(out) < count:
        cand = rng.getrandbits(bits - 1) | (1 << (bits - 1)) | 1
        if cand not in out and flint.fmpz(cand).is_prime():
            out.append(cand)
    return out


def kernel_primes(seed: int | None = None) -> tuple[int, int]:
    """Two distinct reproducible primes in ``[2^49, 2^50)`` for the numba kernels: one for
    the echelon forms, one for independent rank checks.

    Examples
    --------
    >>> p, q = kernel_primes()
    >>> p != q and all(2**49 <= x < 2**50 for x in (p, q))
    True
    """
    p, q = random_primes(2, seed, bits=KERNEL_BITS)
    return p, q


def check_prime(p: int, limit: int = 2**64, what: str = "modulus") -> int:
    """``int(p)`` if it is a prime below ``limit``, else ``ValueError``.

    Examples
    --------
    >>> check_prime(1_000_003)
    1000003
    >>> check_prime(2**50 + 1, limit=2**50, what="kernel prime")
    Traceback (most recent call last):
    ...
    ValueError: kernel prime must be a prime below 2**50, got 1125899906842625
    """
    p = int(p)
    if not 2 <= p < limit or not flint.fmpz(p).is_prime():
        raise ValueError(f"{what} must be a prime below 2**{limit.bit_length() - 1}, got {p}")
    return p
