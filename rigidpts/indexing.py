"""Index arrays and their inverses.

Grain and contact indices are the file's and the network's everywhere; a region or a system
only *selects* them. The inverse of a selection (where does grain ``g`` sit among the
constraint grains, which column is contact ``c``) is needed by every stage that builds a
matrix; it is named once here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["inverse_index"]


def inverse_index(items: ArrayLike, size: int) -> NDArray[np.int64]:
    """``out[items[k]] = k`` for every ``k``; ``-1`` for indices not in ``items``.

    Parameters
    ----------
    items : array_like of int
        Distinct indices in ``[0, size)``.
    size : int
        Length of the result (e.g. the number of grains or of network contacts).

    Examples
    --------
    >>> inverse_index([4, 1], 6).tolist()
    [-1, 1, -1, -1, 0, -1]
    """
    items = np.asarray(items, dtype=np.int64).ravel()
    out = np.full(int(size), -1, dtype=np.int64)
    out[items] = np.arange(len(items), dtype=np.int64)
    return out
