"""The study tables' columns and their Parquet (Arrow) schema, fixed per table.

Every measurement row has :data:`COMMON_COLUMNS` and then its measurement's own columns
(:data:`rigidpts.study.measurements.MEASUREMENTS`); the ``packing`` table has
:data:`PACKING_COLUMNS`. The store (:mod:`rigidpts.study.store`) writes and reads every
file with :func:`schema`, and the manifest's check (:mod:`rigidpts.study.manifest`) holds
an unlisted file against it.
"""

from __future__ import annotations

from typing import Any

__all__ = ["COMMON_COLUMNS", "PACKING_COLUMNS", "schema", "table_columns"]

COMMON_COLUMNS = (
    ("task_id", "str"), ("packing_id", "str"), ("measurement", "str"), ("n", "int"),
    ("seed", "int"), ("large_fraction", "float"), ("dphi", "float"), ("frame", "int"),
    ("phi", "float"), ("pressure", "float"), ("z", "float"), ("dz", "float"),
    ("box_max", "float"), ("center_index", "int"), ("center_x", "float"),
    ("center_y", "float"), ("size", "float"), ("method", "str"), ("seconds", "float"),
    ("task_seconds", "float"), ("error", "float"), ("rigidpts_version", "str"))
"""Columns of every measurement row, before the measurement's own."""

PACKING_COLUMNS = (
    ("task_id", "str"), ("packing_id", "str"), ("n", "int"), ("seed", "int"),
    ("large_fraction", "float"), ("dphi", "float"), ("frame", "int"), ("phi_J", "float"),
    ("phi_J_error", "float"), ("phi", "float"), ("pressure", "float"), ("z", "float"),
    ("z_iso", "float"), ("dz", "float"), ("n_contacts", "int"), ("rattlers", "int"),
    ("residual", "float"), ("converged", "bool"), ("jammed", "bool"), ("fire_steps", "int"),
    ("box_x", "float"), ("box_y", "float"), ("file", "str"), ("method", "str"),
    ("seconds", "float"), ("jamming_seconds", "float"), ("error", "float"),
    ("rigidpts_version", "str"))
"""Columns of the ``packing`` table; ``error`` is the force-balance residual."""


def table_columns(kind: str) -> tuple[tuple[str, str], ...]:
    """(name, type) of every column of table ``kind`` (``"packing"`` or a measurement).

    Examples
    --------
    >>> [c for c, _ in table_columns("nullity")][-3:]
    ['R0_exact_at_system', 'R0_nominal_exact', 'R0_nominal_exact_at_system']
    """
    if kind == "packing":
        return PACKING_COLUMNS
    from rigidpts.study.measurements import MEASUREMENTS

    if kind not in MEASUREMENTS:
        raise ValueError(f"unknown table {kind!r}")
    return COMMON_COLUMNS + MEASUREMENTS[kind].columns


def schema(kind: str, metadata: dict[str, str] | None = None) -> Any:
    """The pyarrow schema of table ``kind``."""
    import pyarrow as pa

    types = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "str": pa.string()}
    return pa.schema([(c, types[t]) for c, t in table_columns(kind)], metadata=metadata)
