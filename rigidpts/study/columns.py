"""The study tables' columns and their Parquet (Arrow) schema, fixed per table.

Every measurement row has :data:`COMMON_COLUMNS` and then its measurement's own columns
(:data:`rigidpts.study.measurements.MEASUREMENTS`); the ``packing`` table has
:data:`PACKING_COLUMNS`. The store (:mod:`rigidpts.study.store`) writes and reads every
file with :func:`schema`, and the manifest's check (:mod:`rigidpts.study.manifest`) holds
an unlisted file against it.
"""

from __future__ import annotations

from typing import Any

__all__ = ["COMMON_COLUMNS", "PACKING_COLUMNS", "ADDED_COLUMNS", "schema", "table_columns",
           "earlier_names", "with_added_columns"]

COMMON_COLUMNS = (
    ("task_id", "str"), ("packing_id", "str"), ("measurement", "str"), ("n", "int"),
    ("seed", "int"), ("large_fraction", "float"), ("dphi", "float"), ("frame", "int"),
    ("phi", "float"), ("pressure", "float"), ("z", "float"), ("dz", "float"),
    ("box_max", "float"), ("center_index", "int"), ("center_x", "float"),
    ("center_y", "float"), ("size", "float"), ("method", "str"), ("seconds", "float"),
    ("task_seconds", "float"), ("error", "float"), ("rigidpts_version", "str"),
    ("friction", "float"), ("pressure_target", "float"))
"""Columns of every measurement row, before the measurement's own. ``friction`` is the
Coulomb coefficient mu (0 for frictionless packings) and ``pressure_target`` the pressure a
frictional packing was compressed to (NaN for packings made at a dphi, whose ``dphi`` is NaN
in turn for frictional ones)."""

PACKING_COLUMNS = (
    ("task_id", "str"), ("packing_id", "str"), ("n", "int"), ("seed", "int"),
    ("large_fraction", "float"), ("dphi", "float"), ("frame", "int"), ("phi_J", "float"),
    ("phi_J_error", "float"), ("phi", "float"), ("pressure", "float"), ("z", "float"),
    ("z_iso", "float"), ("dz", "float"), ("n_contacts", "int"), ("rattlers", "int"),
    ("residual", "float"), ("converged", "bool"), ("jammed", "bool"), ("fire_steps", "int"),
    ("box_x", "float"), ("box_y", "float"), ("file", "str"), ("method", "str"),
    ("seconds", "float"), ("jamming_seconds", "float"), ("error", "float"),
    ("rigidpts_version", "str"), ("friction", "float"), ("pressure_target", "float"))
"""Columns of the ``packing`` table; ``error`` is the force-balance residual, ``fire_steps``
the minimiser's steps (LAMMPS's for frictional packings, ``method = "lammps"``)."""

ADDED_COLUMNS: dict[str, float] = {"friction": 0.0, "pressure_target": float("nan")}
"""Columns added to every table after stores were first written, with the value each holds
in every file written before them: those stores hold frictionless packings made at a dphi
(``friction = 0``, no target pressure). :func:`rigidpts.study.store.upgrade_tables` writes
them into such files; :func:`rigidpts.study.store.read_table` fills them on reading
(:func:`with_added_columns`)."""


def earlier_names(kind: str) -> list[str]:
    """The column names of table ``kind`` in files written before :data:`ADDED_COLUMNS`.

    Examples
    --------
    >>> earlier_names("packing")[-1], len(earlier_names("nullity")) + 2 == len(
    ...     table_columns("nullity"))
    ('rigidpts_version', True)
    """
    return [c for c, _ in table_columns(kind) if c not in ADDED_COLUMNS]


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


def with_added_columns(table: Any, sch: Any) -> Any:
    """``table`` with schema ``sch``: a file written before :data:`ADDED_COLUMNS` (exactly
    the table's earlier columns) gets them with the value they hold there; any other
    difference from ``sch`` is a ``ValueError``.

    Examples
    --------
    >>> import pyarrow as pa
    >>> sch = schema("packing")
    >>> old = pa.table({c: pa.nulls(1, sch.field(c).type) for c in earlier_names("packing")})
    >>> new = with_added_columns(old, sch)
    >>> new.schema.equals(sch), new["friction"].to_pylist()
    (True, [0.0])
    """
    import pyarrow as pa

    names = table.schema.names
    kind = table.schema.metadata.get(b"kind", b"").decode() if table.schema.metadata else ""
    missing = [c for c in sch.names if c not in names]
    if missing and set(missing) <= set(ADDED_COLUMNS) and \
            names == [c for c in sch.names if c not in missing]:
        for c in missing:
            table = table.append_column(c, pa.array([ADDED_COLUMNS[c]] * table.num_rows,
                                                    sch.field(c).type))
        table = table.select(sch.names)
    if not table.schema.remove_metadata().equals(sch.remove_metadata()):
        raise ValueError(f"its columns are not those of the {kind or 'its'} table")
    return table
