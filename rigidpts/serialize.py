"""JSON-ready values: the one conversion every JSON rigidpts writes goes through.

The command line (``--json``), the study report (``report.json``) and scripts that dump a
result's ``to_dict()`` all need the same rules, so they live here:

- NumPy scalars become Python scalars, NumPy arrays and tuples become lists;
- a NaN becomes ``null`` and an infinity the string ``"inf"`` or ``"-inf"`` (JSON has no
  non-finite numbers, and ``json.dumps`` would otherwise write the invalid ``NaN``);
- dictionaries and lists are converted recursively; everything else is left as it is.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["to_jsonable"]


def to_jsonable(obj: Any) -> Any:
    """A copy of ``obj`` that :func:`json.dumps` writes as valid JSON.

    Parameters
    ----------
    obj : Any
        A value, or dictionaries / lists / tuples / arrays of values, nested.

    Returns
    -------
    Any
        The same structure with NumPy scalars and arrays made Python scalars and lists,
        NaN made ``None`` and infinities made ``"inf"`` / ``"-inf"``.

    Examples
    --------
    >>> import json
    >>> import numpy as np
    >>> to_jsonable({"R0": np.float64(11.0), "gap": float("nan"), "sizes": np.arange(2),
    ...              "hi": (np.inf, -np.inf), "ok": np.bool_(True)})
    {'R0': 11.0, 'gap': None, 'sizes': [0, 1], 'hi': ['inf', '-inf'], 'ok': True}
    >>> json.dumps(to_jsonable([np.nan, 1]))
    '[null, 1]'
    """
    if isinstance(obj, dict):
        return {k: to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        obj = obj.tolist()
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    return obj
