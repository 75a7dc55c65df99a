"""From store tables to ensemble arrays: R0 per sweep and per packing, gamma, dz, C(R).

Everything here works on pandas DataFrames with the columns of
:mod:`rigidpts.study.store` and returns DataFrames or ``(packings, points)`` arrays for
:mod:`rigidpts.scaling.fits`. A *packing* is one trajectory (one N, one seed); its states
at the study's dphis are the *points*. Averages over centres are taken first (they belong
to one geometry), then geometry averages over packings.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["load_tables", "events_on_grid", "sweep_lengths", "per_packing", "pivot", "gamma_slopes",
           "packing_observable", "correlation_points", "few_packings", "counting_model", "KEYS",
           "MIN_ROW_FRACTION", "markdown_table"]

KEYS = ["n", "seed", "dphi"]
"""A packing state: system size, trajectory seed, distance to jamming."""


def table_dim(table: Any) -> int:
    """The dimension of a table's rows: its ``dim`` column, 2 where there is none."""
    if "dim" not in table or not len(table):
        return 2
    dims = set(table["dim"].unique())
    if len(dims) != 1:
        raise ValueError(f"a table mixes dimensions {sorted(dims)}")
    return int(dims.pop())


def load_tables(out: str | Path, protocol: str | None = None) -> tuple[Any, dict[str, Any]]:
    """The study spec of a store and its tables as DataFrames (this study's tasks only).

    Every table gains ``protocol`` (of its trajectory) and the measurement tables
    ``events`` (the rows are entry sizes, ``sizes = "events"``) and, when the packing table
    is there, ``dphi_realised = phi - phi_J`` (``phi_J`` of the row's own trajectory); the
    correlation table gains ``bias``, the measure sampled (``"flat"``, ``"tilt:1"``, ...).
    Every table gains ``dim``, the study's dimension.
    ``protocol`` keeps the tasks of that preparation only (default: every protocol; the
    analysis takes the study's first). Tables with no rows are left out of the dict.
    """
    from rigidpts.errors import ParameterError
    from rigidpts.study.runner import load_study, table_of
    from rigidpts.study.store import read_frame
    from rigidpts.study.tasks import expand

    spec = load_study(out)
    if protocol is not None and protocol not in spec.protocols:
        raise ParameterError(f"protocol {protocol!r} is not in this study (it has "
                             f"{', '.join(spec.protocols)})")
    packs, meas = expand(spec)
    # a frictional (LAMMPS) trajectory's preparation is "lammps" (spec.protocols says so)
    proto = {t.id: t.inputs.get("protocol", "lammps") for t in packs}
    keep = {t.id for t in packs if protocol is None or proto[t.id] == protocol}
    events = {t.id for t in meas if t.inputs["sizes"] == "events"}
    bias = {t.id: t.inputs["params"].get("bias", "flat") for t in meas
            if t.inputs["measurement"] == "correlation"}
    ids: dict[str, set[str]] = {}
    for t in packs + meas:
        if (t.depends or t.id) in keep:
            ids.setdefault(table_of(t), set()).add(t.id)
    tables = {}
    for kind, want in ids.items():
        df = read_frame(out, kind, want)
        if len(df):
            df["protocol"] = df["packing_id"].map(proto)
            if kind != "packing":
                df["events"] = df["task_id"].isin(events)
            if kind == "correlation":
                df["bias"] = df["task_id"].map(bias)
            tables[kind] = df
    for df in tables.values():
        df["dim"] = spec.dim  # of the study, not stored per row: the schema is fixed
    if "packing" in tables:
        phi_j = tables["packing"].groupby("packing_id")["phi_J"].first()
        for kind, df in tables.items():
            if kind != "packing":
                df["dphi_realised"] = df["phi"] - df["packing_id"].map(phi_j)
    return spec, tables


def events_on_grid(nullity: Any, step: float = 1.0) -> Any:
    """Rows of ``sizes = "events"`` sweeps as the rows of a grid sweep (other rows as they
    are): the multiples of ``step`` below the box, then the whole system.

    Exact, not an interpolation: the square of side ``R`` holds the grains whose entry size
    is below ``R``, which is the region of the last event below ``R``; below the first event
    the square is empty (every count 0).

    Examples
    --------
    >>> import pandas as pd
    >>> ev = pd.DataFrame({"n": 30, "seed": 1, "dphi": 0.01, "center_index": 0,
    ...     "box_max": 4.5, "events": True, "size": [0.7, 2.0, 2.6, 4.5],
    ...     "whole": [False, False, False, True], "wraps": False,
    ...     "nullity": [0, 0, 1, 5], "nominal_nullity": [-2, -3, -1, 4]})
    >>> g = events_on_grid(ev)
    >>> g["size"].tolist(), g["nullity"].tolist(), g["nominal_nullity"].tolist()
    ([1.0, 2.0, 3.0, 4.0, 4.5], [0, 0, 1, 1, 5], [-2, -2, -1, -1, 4])
    >>> events_on_grid(ev, step=0.5)["nominal_nullity"].tolist()[:2]   # R = 0.5: empty
    [0, -2]
    """
    import pandas as pd

    if "events" not in nullity.columns or not nullity["events"].any():
        return nullity
    counts = [c for c in ("n_contacts", "n_grains", "n_interior", "nominal_nullity",
                          "nullity") if c in nullity.columns]
    keys = [*KEYS, "center_index"]
    parts = [nullity[~nullity["events"]]]
    for _, sw in nullity[nullity["events"]].groupby(keys, sort=False):
        sw = sw.sort_values("size")
        part = sw[~sw["whole"]]
        box = float(sw["box_max"].iloc[0])
        grid = step * np.arange(1, int(np.ceil(box / step - 1e-12)))
        grid = grid[grid < box]
        # the last event strictly below R: the square of side R holds exactly those grains
        k = np.searchsorted(part["size"].to_numpy(), grid, side="left") - 1
        rows = part.iloc[np.maximum(k, 0)].reset_index(drop=True)
        rows["size"] = grid
        empty = k < 0
        if empty.any():
            rows.loc[rows.index[empty], counts] = 0
            rows.loc[rows.index[empty], "wraps"] = False
        parts.append(rows)
        parts.append(sw[sw["whole"]])
    out = pd.concat(parts, ignore_index=True)
    out["events"] = False
    return out


def sweep_lengths(nullity: Any) -> Any:
    """``R0`` and ``R0_nominal`` of every sweep (one packing state, one centre).

    ``R0`` is the smallest size with ``dn > 0``; a sweep where it never turns positive gets
    the system size ``max(L)`` and ``saturated``. ``at_system`` says that ``R0`` is set by
    the system size: saturated, or the region at ``R0`` already wraps around the periodic
    box (the paper's ``R0 = L``, left out of the fit); likewise ``*_nominal``. When the table
    has the exact thresholds of the entry-event pass (``R0_exact``, the nullity
    measurement's schema 2), ``R0`` is that float; ``R0_grid``, ``at_system_grid`` and
    ``saturated_grid`` are always the values from the rows' own sizes (likewise
    ``*_nominal_grid``).

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"n": 30, "seed": 1, "dphi": 0.01, "center_index": 0,
    ...     "pressure": 1e-3, "box_max": 5.5, "size": [1.0, 2.0, 3.0, 5.5],
    ...     "whole": [False, False, False, True], "wraps": [False, False, True, True],
    ...     "nullity": [0, 1, 2, 9],
    ...     "nominal_nullity": [-5, -2, -1, 6]})
    >>> r = sweep_lengths(df).iloc[0]
    >>> float(r.R0), float(r.R0_nominal), bool(r.at_system), bool(r.at_system_nominal)
    (2.0, 5.5, False, True)
    """
    keys = [*KEYS, "center_index"]
    first_of = {c: (c, "first") for c in ("pressure", "box_max", "dphi_realised")
                if c in nullity.columns}
    out = nullity.groupby(keys, sort=True).agg(**first_of)
    for col, suffix in (("nullity", ""), ("nominal_nullity", "_nominal")):
        hits = nullity[nullity[col] > 0].sort_values("size")
        first = hits.groupby(keys)[["size", "wraps"]].first().reindex(out.index)
        out["saturated" + suffix] = first["size"].isna()
        out["R0" + suffix] = first["size"].fillna(out["box_max"])
        # the first region with dn > 0 already reaches round the box: R0 is set by L
        out["at_system" + suffix] = out["saturated" + suffix] | \
            first["wraps"].fillna(True).astype(bool)
        for c in ("R0", "at_system", "saturated"):  # the rows' own values, kept
            out[c + suffix + "_grid"] = out[c + suffix]
        exact_col = "R0" + suffix + "_exact"
        if exact_col in nullity.columns:
            exact = nullity.groupby(keys)[[exact_col, exact_col + "_at_system"]].first()
            exact = exact.reindex(out.index)
            ok = exact[exact_col].notna()
            out.loc[ok, "R0" + suffix] = exact.loc[ok, exact_col]
            out.loc[ok, "at_system" + suffix] = \
                exact.loc[ok, exact_col + "_at_system"].astype(bool)
            out.loc[ok, "saturated" + suffix] = exact.loc[ok, exact_col] >= \
                out.loc[ok, "box_max"]
    return out.reset_index()


def per_packing(lengths: Any) -> Any:
    """Centre averages per packing state: ``R0``, ``R0_nominal``, the fractions of sweeps at
    the system size, and the pressure."""
    agg = {c: "mean" for c in lengths.columns
           if c.startswith(("R0", "at_system", "saturated"))}
    agg |= {"pressure": "first", "box_max": "first", "center_index": "count"}
    if "dphi_realised" in lengths.columns:
        agg["dphi_realised"] = "first"
    out = lengths.groupby(KEYS, sort=True).agg(agg).reset_index()
    return out.rename(columns={"center_index": "centers"})


def pivot(df: Any, n: int, column: str, dphis: list[float] | None = None
          ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """``(seeds, dphis, values[seed, dphi])`` of one column at system size ``n``.

    Missing states are NaN.

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"n": 30, "seed": [1, 1, 2], "dphi": [0.01, 0.1, 0.1],
    ...                    "R0": [4.0, 2.0, 3.0]})
    >>> seeds, d, v = pivot(df, 30, "R0")
    >>> seeds.tolist(), d.tolist(), v.tolist()
    ([1, 2], [0.01, 0.1], [[4.0, 2.0], [nan, 3.0]])
    """
    sub = df[df["n"] == n]
    table = sub.pivot_table(index="seed", columns="dphi", values=column, aggfunc="mean")
    if dphis is not None:
        table = table.reindex(columns=dphis)
    return (table.index.to_numpy(np.int64), table.columns.to_numpy(float),
            table.to_numpy(float))


def packing_observable(packing: Any, n: int, column: str) -> tuple[NDArray, NDArray, NDArray]:
    """``(dphis, P[seed, dphi], column[seed, dphi])`` from the packing table; states that
    unjammed (``jammed = False``) are NaN."""
    jammed = packing[packing["jammed"]]
    _, d, P = pivot(jammed, n, "pressure")
    _, _, Y = pivot(jammed, n, column, list(d))
    return d, P, Y


def gamma_slopes(nullity: Any, n: int, r_min: float = 2.0,
                 r_max: float | None = None) -> dict[str, Any]:
    """Net correction ``gamma(R) = dn - dn_nom`` and its slope in ``R^(d-1)`` per packing.

    ``gamma`` is a surface term, so in 2D the slope is in ``R`` and in 3D (a ``dim``
    column of 3, as :func:`load_tables` gives) in the face area ``R^2``.

    Per packing state, ``gamma`` is averaged over centres at each size below the box; the
    slope is the least-squares slope over the sizes ``r_min <= R <= r_max`` (no upper
    limit if ``r_max`` is None) common to every packing
    of this ``n`` at which no region wraps around the periodic box (near ``R = L`` the
    counts change form and ``gamma`` drops). On a common grid the slope of the average is
    the average of the slopes, so the geometry average of the slopes is the slope of
    ``<gamma>_g``.

    Returns a dict with ``dphis``, ``sizes``, ``gamma[seed, dphi, size]``,
    ``slope[seed, dphi]`` and ``P[seed, dphi]``.
    """
    sub = nullity[(nullity["n"] == n) & ~nullity["whole"]].copy()
    sub["gamma"] = sub["nullity"] - sub["nominal_nullity"]
    g = sub.groupby([*KEYS, "size"], sort=True).agg(gamma=("gamma", "mean"),
                                                   pressure=("pressure", "first"),
                                                   wraps=("wraps", "max"))
    g = g.reset_index()
    per_size = g.groupby("size").agg(seeds=("seed", "nunique"), wraps=("wraps", "max"))
    n_seeds = g["seed"].nunique()
    sizes = np.array(sorted(s for s, r in per_size.iterrows()
                            if r["seeds"] == n_seeds and not r["wraps"] and s >= r_min
                            and (r_max is None or s <= r_max)))
    seeds = np.array(sorted(g["seed"].unique()))
    dphis = np.array(sorted(g["dphi"].unique()))
    gamma = np.full((len(seeds), len(dphis), len(sizes)), np.nan)
    P = np.full((len(seeds), len(dphis)), np.nan)
    si = {s: k for k, s in enumerate(seeds)}
    di = {d: k for k, d in enumerate(dphis)}
    ri = {r: k for k, r in enumerate(sizes)}
    for rec in g.itertuples(index=False):
        P[si[rec.seed], di[rec.dphi]] = rec.pressure
        if rec.size in ri:
            gamma[si[rec.seed], di[rec.dphi], ri[rec.size]] = rec.gamma
    slope = np.full(P.shape, np.nan)
    if len(sizes) >= 2:
        surface = sizes ** (table_dim(nullity) - 1)
        x = surface - surface.mean()
        w = x / np.sum(x * x)
        full = np.all(np.isfinite(gamma), axis=2)
        slope[full] = np.einsum("sdk,k->sd", np.nan_to_num(gamma), w)[full]
    return {"seeds": seeds, "dphis": dphis, "sizes": sizes, "gamma": gamma, "slope": slope,
            "P": P}


MIN_ROW_FRACTION = 0.5
"""A (dphi, size) point of C(R) averaged over fewer than this fraction of the packings
sampled at its dphi (or fewer than :data:`~rigidpts.scaling.fits.MIN_PACKINGS`) is *few
packings*: e.g. the largest regions that do not wrap exist only in the packings with the
largest boxes, a selection rather than a sample."""


def correlation_points(corr: Any, n: int) -> dict[str, Any]:
    """Centre-averaged ``C``, ``eta_bar2`` per (seed, dphi, size) of one system size,
    leaving out the regions whose sampling failed its reliability checks.

    Returns ``dphis``, ``sizes``, ``P[seed, dphi]``, ``C`` and ``eta_bar2`` of shape
    ``(seed, dphi, size)``, and ``whole``: the last size is the whole system (the q0
    point; its size is the mean box side). A region with ``reliable = False`` and a
    finite ``C`` (a sampled region whose R-hat or effective sample size failed) enters
    no average: ``unreliable[seed, dphi, size]`` counts them (NaN ``C`` where every centre
    of a point failed), ``n_unreliable`` is their total and ``n_sampled`` the regions with
    a finite ``C``. Without a ``reliable`` column every region counts as reliable.

    Examples
    --------
    >>> import pandas as pd
    >>> rows = pd.DataFrame({"n": 30, "seed": [1, 1, 2, 2], "dphi": 0.01, "size": 3.0,
    ...     "box_max": 6.0, "pressure": 1e-3, "center_index": [0, 1, 0, 1],
    ...     "C": [0.9, 0.5, 0.8, 0.7], "eta_bar2": 0.1,
    ...     "reliable": [True, False, False, False]})
    >>> c = correlation_points(rows, 30)
    >>> c["C"][:, 0, 0].tolist(), c["unreliable"][:, 0, 0].tolist(), c["n_unreliable"]
    ([0.9, nan], [1, 2], 3)
    """
    sub = corr[corr["n"] == n].copy()
    # the whole system's size differs from packing to packing: one point, at the mean L
    whole = sub["size"] >= sub["box_max"]
    sub["key"] = np.where(whole, np.inf, sub["size"])
    sampled = np.isfinite(sub["C"].to_numpy(float))
    bad = sampled & ~sub["reliable"].fillna(False).astype(bool).to_numpy() \
        if "reliable" in sub.columns else np.zeros(len(sub), bool)
    sub["unreliable"] = bad.astype(int)
    sub.loc[bad, ["C", "eta_bar2"]] = np.nan
    g = sub.groupby([*KEYS, "key"], sort=True).agg(
        C=("C", "mean"), eta_bar2=("eta_bar2", "mean"), pressure=("pressure", "first"),
        size=("size", "mean"), unreliable=("unreliable", "sum")).reset_index()
    seeds = np.array(sorted(g["seed"].unique()))
    dphis = np.array(sorted(g["dphi"].unique()))
    keys = np.array(sorted(g["key"].unique()))
    sizes = keys.copy()
    if len(keys) and np.isinf(keys[-1]):
        sizes[-1] = float(g.loc[np.isinf(g["key"]), "size"].mean())
    shape = (len(seeds), len(dphis), len(sizes))
    C, E = np.full(shape, np.nan), np.full(shape, np.nan)
    U = np.zeros(shape, np.int64)
    P = np.full(shape[:2], np.nan)
    si = {s: k for k, s in enumerate(seeds)}
    di = {d: k for k, d in enumerate(dphis)}
    ri = {r: k for k, r in enumerate(keys)}
    for rec in g.itertuples(index=False):
        k = (si[rec.seed], di[rec.dphi], ri[rec.key])
        C[k], E[k], U[k] = rec.C, rec.eta_bar2, rec.unreliable
        P[k[:2]] = rec.pressure
    whole = bool(len(keys) and np.isinf(keys[-1]))
    return {"seeds": seeds, "dphis": dphis, "sizes": sizes, "keys": keys, "P": P, "C": C,
            "eta_bar2": E, "whole": whole, "unreliable": U, "n_unreliable": int(bad.sum()),
            "n_sampled": int(sampled.sum())}


def few_packings(C: NDArray, fraction: float = MIN_ROW_FRACTION,
                 minimum: int | None = None) -> NDArray[np.bool_]:
    """``(dphi, size)`` points of ``C[seed, dphi, size]`` averaged over fewer than
    ``fraction`` of the packings with any value at that dphi, or fewer than ``minimum``
    (default :data:`~rigidpts.scaling.fits.MIN_PACKINGS`) packings; points with no
    packing are not marked.

    Examples
    --------
    >>> C = np.ones((10, 1, 3)); C[2:, 0, 1] = np.nan; C[4:, 0, 2] = np.nan
    >>> few_packings(C).tolist()   # 10, 2 and 4 of the 10 packings
    [[False, True, True]]
    >>> few_packings(C, minimum=1).tolist()
    [[False, True, True]]
    >>> few_packings(C, fraction=0.3, minimum=1).tolist()
    [[False, True, False]]
    """
    from rigidpts.scaling.fits import MIN_PACKINGS

    minimum = MIN_PACKINGS if minimum is None else minimum
    C = np.asarray(C, float)
    have = np.isfinite(C).sum(axis=0)                       # (dphi, size)
    at_dphi = np.isfinite(C).any(axis=2).sum(axis=0)        # (dphi,)
    return (have > 0) & ((have < fraction * at_dphi[:, None]) | (have < minimum))


def counting_model(nullity: Any, n: int) -> Any:
    """The counting model ``C = (1 + rank/n)/2 = 1 - dn/(2n)`` (true rank) and its nominal
    form ``(1 + d m/n)/2`` capped at 1, geometry averaged per (dphi, size); the whole
    system is one point (``key = inf``, ``size`` the mean box side)."""
    sub = nullity[(nullity["n"] == n) & (nullity["n_contacts"] > 0)].copy()
    sub["C_model"] = 1.0 - sub["nullity"] / (2.0 * sub["n_contacts"])
    d = table_dim(nullity)  # nominal rank: d rows per constraint grain
    sub["C_model_nominal"] = np.minimum(1.0, 0.5 * (1 + d * sub["n_grains"]
                                                    / sub["n_contacts"]))
    sub["key"] = np.where(sub["whole"], np.inf, sub["size"])  # as in correlation_points
    per = sub.groupby([*KEYS, "key"]).agg(C_model=("C_model", "mean"),
                                          C_model_nominal=("C_model_nominal", "mean"),
                                          size=("size", "mean"))
    return per.groupby(["dphi", "key"]).mean().reset_index()


def markdown_table(df: Any, cols: list[str]) -> str:
    """The columns ``cols`` of a DataFrame as a Markdown table (floats to 4 digits).

    Examples
    --------
    >>> import pandas as pd
    >>> print(markdown_table(pd.DataFrame({"n": [30], "R0": [2.345678]}), ["n", "R0"]))
    | n | R0 |
    |---|---|
    | 30 | 2.346 |
    """
    def cell(v: Any) -> str:
        if isinstance(v, float | np.floating):
            return f"{v:.4g}"
        return str(v)

    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in df[cols].values]
    return "\n".join(lines)
