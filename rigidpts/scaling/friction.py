"""R0 against pressure and friction from a frictional study store, with q0 and C(R).

A study with ``friction = [...]`` and ``pressure = [...]`` in ``[packings]`` (frictional disks
from LAMMPS, :mod:`rigidpts.study.spec`) has one trajectory per (N, seed, mu), its states the
target pressures. Its report is this module's, not the frictionless scaling analysis of
:mod:`rigidpts.scaling.report` (which is keyed by dphi: a frictional packing has no phi_J).

Per packing state (:func:`friction_states`):

- ``R0`` and ``R0_nominal`` averaged over the centres: the exact thresholds of the nullity
  measurement (``R0_exact``; the first grid size with ``dn > 0`` for a numeric sweep), with
  the fraction of the sweeps whose length is set by the system size (``at_system``); the
  nominal count is the frictional one, ``2 n_stick + n_slide - 3 m``;
- ``q0``, the whole system's ``C`` (centre average), with its sampling standard error.

Only the flat measure's correlation rows enter (a study's ``bias = [...]`` rows are other
ensembles).

Per (mu, N) (:func:`friction_fits`) ``nu`` is minus the slope of ``ln <R0>_g`` against
``ln <P>_g``
over the target pressures, ``<.>_g`` the mean over the packings (the geometries) at each
one, as in :func:`~rigidpts.scaling.fits.exponent_fit`, leaving out a
pressure where more than ``max_saturated`` (the baseline's 0.5) of the sweeps have ``R0``
set by ``L``; its interval is the bootstrap over packings of
:func:`~rigidpts.scaling.fits.exponent_fit`, and none with fewer than
:data:`~rigidpts.scaling.fits.MIN_PACKINGS` packings (the reason is given). ``nu_nominal``
likewise from ``R0_nominal``.

Per (mu, N, P) (:func:`friction_table`) the averages over packings, with ``q0_se`` the
standard error of the mean over packings (their spread holds the sampling noise; one
packing: its sampling error, and ``q0_se_kind`` says which). :func:`correlation_table` gives
``<C(R)>`` per (mu, N, P, R) the same way.

Examples
--------
>>> import pandas as pd
>>> states = pd.DataFrame({"friction": 1.0, "n": 64, "seed": [1, 1, 2, 2],
...     "pressure_target": [0.01, 0.001] * 2, "pressure": [0.01, 0.001] * 2,
...     "R0": [2.0, 6.0, 3.0, 7.0], "R0_nominal": [3.0, 8.0, 3.0, 8.0],
...     "at_system": 0.0, "at_system_nominal": 0.0, "q0": [0.8, 0.95, 0.82, 0.97],
...     "z": 4.0, "q0_se": 0.001})
>>> fit = friction_fits(states, n_boot=50)[0]
>>> fit["friction"], fit["n"], round(fit["nu"], 3), fit["nu_ci"], fit["packings"]
(1.0, 64, 0.415, None, 2)
>>> friction_table(states)[["pressure_target", "q0", "q0_se"]].values.round(3).tolist()
[[0.001, 0.96, 0.01], [0.01, 0.81, 0.01]]
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from rigidpts.scaling.choices import BASELINE
from rigidpts.scaling.data import markdown_table, per_packing, sweep_lengths
from rigidpts.scaling.fits import exponent_fit

__all__ = ["friction_states", "friction_fits", "friction_table", "correlation_table",
           "friction_markdown", "friction_json", "friction_figure", "write_friction_report"]

STATE = ["friction", "n", "seed", "pressure_target"]
"""A frictional packing state: mu, system size, seed, target pressure."""


def _tables(out: str | Path) -> tuple[Any, dict[str, Any]]:
    from rigidpts.scaling.data import load_tables
    from rigidpts.study.runner import load_study

    spec = load_study(out)
    if not spec.frictional:
        raise ValueError(f"{out} is not a frictional study (no friction in [packings])")
    return load_tables(out)


def _flat(corr: Any) -> Any:
    """The correlation rows of the flat measure (a study's biased measures are other
    ensembles: not averaged with it), or None."""
    if corr is None:
        return None
    corr = corr[corr["bias"] == "flat"] if "bias" in corr else corr
    return corr if len(corr) else None


def _lengths(null: Any) -> Any:
    """Centre-averaged R0 per state: the frictionless readers with the target pressure as
    the state key, one mu at a time (the trajectories of one seed at two mu share their
    (N, seed, pressure) keys)."""
    import pandas as pd

    parts = []
    for mu, sub in null.groupby("friction"):
        avg = per_packing(sweep_lengths(sub.assign(dphi=sub["pressure_target"])))
        parts.append(avg.rename(columns={"dphi": "pressure_target"}).assign(friction=mu))
    return pd.concat(parts, ignore_index=True)


def friction_states(out: str | Path) -> Any:
    """One row per packing state of a frictional study store (module docstring): the
    packing table's ``pressure``, ``z``, ``dz``, ``residual``, and R0, R0_nominal, q0."""
    _, tables = _tables(out)
    pk, null = tables.get("packing"), tables.get("nullity")
    if pk is None:
        raise ValueError(f"{out} has no packings yet")
    states = pk[STATE + ["pressure", "z", "dz", "residual", "n_contacts"]].copy()
    if null is not None:
        r0 = _lengths(null)[STATE + ["R0", "R0_nominal", "at_system", "at_system_nominal",
                                     "centers"]]
        states = states.merge(r0, on=STATE, how="left")
    corr = _flat(tables.get("correlation"))
    if corr is not None:
        whole = corr[corr["size"] >= corr["box_max"]]
        q0 = whole.groupby(STATE).agg(q0=("C", "mean"), q0_se=("C_se", "mean"),
                                      q0_reliable=("reliable", "all")).reset_index()
        states = states.merge(q0, on=STATE, how="left")
    return states.sort_values(STATE).reset_index(drop=True)


def friction_fits(states: Any, *, n_boot: int = 1000, seed: int = 0,
                  max_saturated: float = BASELINE.max_saturated) -> list[dict[str, Any]]:
    """``nu`` and ``nu_nominal`` per (mu, N) with their bootstrap intervals (module
    docstring); ``left_out`` names the target pressures the saturation rule left out."""
    out = []
    for (mu, n), g in states.groupby(["friction", "n"]):
        row: dict[str, Any] = {"friction": float(mu), "n": int(n),
                               "packings": int(g["seed"].nunique())}
        for col, name in (("R0", "nu"), ("R0_nominal", "nu_nominal")):
            if col not in g:
                row[name] = None
                continue
            sat = "at_system" + col[2:]
            P = g.pivot_table(index="seed", columns="pressure_target", values="pressure")
            Y = g.pivot_table(index="seed", columns="pressure_target", values=col)
            frac = g.groupby("pressure_target")[sat].mean().reindex(P.columns)
            include = (frac <= max_saturated).to_numpy()
            fit = exponent_fit(P.to_numpy(float), Y.reindex(columns=P.columns).to_numpy(float),
                               include, n_boot=n_boot, seed=seed)
            finite = math.isfinite(fit.value)
            row[name] = float(fit.value) if finite else None
            row[name + "_ci"] = (None if not finite or not np.all(np.isfinite(fit.ci))
                                 else [float(fit.ci[0]), float(fit.ci[1])])
            row[name + "_ci_reason"] = fit.ci_reason
            row[name + "_points"] = int(fit.n_points)
            row[name + "_left_out"] = [float(p) for p in P.columns[~fit.points]]
        out.append(row)
    return out


def _mean_se(values: Any, own_se: Any) -> tuple[float, float, str]:
    """Mean over packings and its standard error: the spread over packings (it holds the
    sampling noise) from two packings on, else the one packing's own sampling error."""
    v = np.asarray(values, float)
    keep = np.isfinite(v)
    v, se = v[keep], np.asarray(own_se, float)[keep]
    if len(v) == 0:
        return math.nan, math.nan, ""
    if len(v) == 1:
        return float(v[0]), float(se[0]), "sampling"
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(len(v))), "packings"


def friction_table(states: Any) -> Any:
    """Per (mu, N, target pressure): packings, ``<P>_g``, ``<R0>_g``, ``<R0_nominal>_g``,
    the fraction of sweeps with R0 set by L, ``<z>``, and q0 with its standard error."""
    import pandas as pd

    rows = []
    for (mu, n, P), g in states.groupby(["friction", "n", "pressure_target"]):
        row = {"friction": mu, "n": n, "pressure_target": P, "packings": len(g),
               "pressure": float(g["pressure"].mean()), "z": g["z"].mean()}
        for col in ("R0", "R0_nominal"):
            if col in g:
                row[col] = float(g[col].mean())
                row["at_system" + col[2:]] = float(g["at_system" + col[2:]].mean())
        if "q0" in g:
            row["q0"], row["q0_se"], row["q0_se_kind"] = _mean_se(g["q0"], g["q0_se"])
        rows.append(row)
    return pd.DataFrame(rows)


def correlation_table(out: str | Path) -> Any:
    """``<C(R)>`` per (mu, N, target pressure, R): centre averages per packing first, then
    the mean over packings with its standard error (as for q0 in :func:`friction_table`)."""
    import pandas as pd

    _, tables = _tables(out)
    corr = _flat(tables.get("correlation"))
    if corr is None:
        return pd.DataFrame()
    per = corr.groupby(STATE + ["size"]).agg(C=("C", "mean"), C_se=("C_se", "mean"),
                                             box_max=("box_max", "first")).reset_index()
    rows = []
    for (mu, n, P, R), g in per.groupby(["friction", "n", "pressure_target", "size"]):
        C, se, kind = _mean_se(g["C"], g["C_se"])
        rows.append({"friction": mu, "n": n, "pressure_target": P, "size": R,
                     "whole": bool(R >= g["box_max"].iloc[0]), "packings": len(g),
                     "C": C, "C_se": se, "C_se_kind": kind})
    return pd.DataFrame(rows)


def friction_json(out: str | Path, *, n_boot: int = 1000, seed: int = 0,
                  max_saturated: float = BASELINE.max_saturated) -> dict[str, Any]:
    """The report as plain data: ``study``, ``kind``, ``max_saturated`` (the saturation
    rule), ``fits`` (:func:`friction_fits`),
    ``states`` (:func:`friction_table` rows) and ``correlation``
    (:func:`correlation_table` rows)."""
    from rigidpts.study.runner import load_study

    states = friction_states(out)

    def records(df: Any) -> list[dict[str, Any]]:
        return [{k: (None if isinstance(v, float) and not math.isfinite(v) else
                     v.item() if hasattr(v, "item") else v) for k, v in r.items()}
                for r in df.to_dict("records")]

    return {"study": load_study(out).name, "kind": "frictional R0 against pressure",
            "max_saturated": float(max_saturated),
            "fits": friction_fits(states, n_boot=n_boot, seed=seed,
                                  max_saturated=max_saturated),
            "states": records(friction_table(states)),
            "correlation": records(correlation_table(out))}


def friction_markdown(out: str | Path, *, n_boot: int = 1000, seed: int = 0,
                      max_saturated: float = BASELINE.max_saturated) -> str:
    """The report of a frictional study store as Markdown."""
    rep = friction_json(out, n_boot=n_boot, seed=seed, max_saturated=max_saturated)
    import pandas as pd

    def text(f: dict[str, Any], name: str) -> str:
        v, ci = f.get(name), f.get(name + "_ci")
        if v is None:
            return f"n/a ({f.get(name + '_points', 0)} pressure(s) left to fit)"
        return f"{v:.3f}" + (f" [{ci[0]:.3f}, {ci[1]:.3f}]" if ci else " (no interval)")

    lines = [f"# Frictional study: {rep['study']}", "",
             "nu: minus the slope of ln <R0>_g against ln <P>_g over the target pressures, at"
             f" one mu and N; a pressure with more than {max_saturated:.0%} of its sweeps"
             " at R0 = L left out; interval: bootstrap over packings (95 %).", "",
             "| mu | N | packings | nu | nu_nominal | points | left out |",
             "|---|---|---|---|---|---|---|"]
    reasons = set()
    for f in rep["fits"]:
        lines.append(f"| {f['friction']:g} | {f['n']} | {f['packings']} | "
                     f"{text(f, 'nu')} | {text(f, 'nu_nominal')} | "
                     f"{f.get('nu_points', 0)} | "
                     f"{', '.join(f'{p:g}' for p in f.get('nu_left_out', [])) or '-'} |")
        if f.get("nu_ci_reason"):
            reasons.add(f["nu_ci_reason"])
    lines += [""] + [f"- {r}" for r in sorted(reasons)] + ([""] if reasons else [])
    table = pd.DataFrame(rep["states"])
    cols = [c for c in ("friction", "n", "pressure_target", "packings", "pressure", "z",
                        "R0", "R0_nominal", "at_system", "q0", "q0_se") if c in table]
    lines += ["## Per state", "", "Means over packings (<.>_g) of P, z and R0; q0 is the"
              " mean over packings with its standard error.", "", markdown_table(table, cols), ""]
    corr = pd.DataFrame(rep["correlation"])
    if len(corr):
        lines += ["## C(R)", "", "Mean over packings (centre averages first) with its"
                  " standard error; the tangential force in units of mu (docs/friction.md).",
                  "", markdown_table(corr, ["friction", "n", "pressure_target", "size",
                                            "packings", "C", "C_se"]), ""]
    return "\n".join(lines)


def friction_figure(states: Any, path: str | Path) -> Path:
    """``<R0>_g`` against ``<P>_g`` per mu and N (log-log), the nominal length dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = friction_table(states)
    fig, ax = plt.subplots(figsize=(5, 4))
    for (mu, n), g in table.groupby(["friction", "n"]):
        line, = ax.loglog(g["pressure"], g["R0"], "o-", label=f"mu = {mu:g}, N = {n}")
        if "R0_nominal" in g:
            ax.loglog(g["pressure"], g["R0_nominal"], "--", color=line.get_color())
    ax.set_xlabel("<P>_g")
    ax.set_ylabel("<R0>_g (dashed: nominal)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def write_friction_report(out: str | Path, outdir: str | Path, *, n_boot: int = 1000,
                          seed: int = 0, max_saturated: float = BASELINE.max_saturated
                          ) -> list[Path]:
    """``report.md``, ``friction.json``, ``states.csv`` (:func:`friction_states`) and
    ``R0_pressure.png`` in ``outdir``."""
    import json

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    states = friction_states(out)
    paths = [outdir / "report.md", outdir / "friction.json", outdir / "states.csv"]
    kw = {"n_boot": n_boot, "seed": seed, "max_saturated": max_saturated}
    paths[0].write_text(friction_markdown(out, **kw))
    paths[1].write_text(json.dumps(friction_json(out, **kw), indent=1))
    states.to_csv(paths[2], index=False)
    if "R0" in states:
        paths.append(friction_figure(states, outdir / "R0_pressure.png"))
    return paths
