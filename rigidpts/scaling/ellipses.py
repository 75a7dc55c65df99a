"""The ellipse phase diagram from a study store: z, whole-system nullity and R0 per state.

The paper's claim (Section on ellipses): hypostatic ellipse packings have exactly as many
contacts as independent constraints, so the point-to-set length is the system size, as long
as ``z < 6``; above, underdetermined forces appear. A study with ``grain_aspect = [...]``
(or its alias ``aspect``) in ``[packings]`` and ``[measure.nullity]`` (sizes ``"all"``, exact
R0) measures it. The tables' column ``aspect`` is the grain aspect ratio (its name is kept).

Per state (one packing at one dphi) :func:`phase_states` gives

- ``z`` (non-rattlers), ``pressure``, the residual;
- ``dn_whole`` and ``dn_nom_whole``: the whole periodic system's true and nominal nullity
  (``n - 3m - 3``);
- ``dn_region_max``: the largest nullity of any square below the box at any centre;
- ``R0`` (exact, smallest over the centres) and ``R0_is_L``: at every centre the length is
  set by the system size, i.e. no square that does not wrap around the box has ``dn > 0``
  (the store's ``R0_exact_at_system``).

:func:`phase_table` aggregates them per (aspect ratio, N, dphi), and :func:`claim_check`
lists every ellipse state (aspect ratio above 1; circles, aspect 1, are the disk reference)
that contradicts "``z < 6`` implies ``dn = 0`` and ``R0 = L``".

Examples
--------
>>> import pandas as pd
>>> states = pd.DataFrame({"aspect": [1.5, 1.5], "n": [64, 64], "dphi": [0.01, 0.1],
...     "packing_id": ["a", "a"],
...     "seed": [1, 1], "z": [5.5, 6.1], "pressure": [0.003, 0.03], "residual": [1e-12] * 2,
...     "dn_whole": [0, 2], "dn_nom_whole": [-20, 1], "dn_region_max": [0, 3],
...     "R0": [7.5, 5.0], "R0_is_L": [True, False], "L": [7.5, 7.3]})
>>> claim_check(states)["exceptions"]
[]
>>> phase_table(states)[["dphi", "frac_dn_positive", "frac_R0_is_L"]].values.tolist()
[[0.01, 0.0, 1.0], [0.1, 1.0, 0.0]]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rigidpts.rank.integer import EQUILIBRIUM_RESIDUAL
from rigidpts.scaling.data import markdown_table

__all__ = ["phase_states", "phase_table", "claim_check", "onset_table", "phase_figure",
           "phase_markdown", "write_phase_report", "Z_HYPOSTATIC"]

Z_HYPOSTATIC = 6.0
"""``2 x 3``: twice the rows per ellipse (two forces and a torque), the isostatic z."""


def _aspects(out: str | Path) -> dict[str, float]:
    from rigidpts.study.runner import load_study
    from rigidpts.study.tasks import expand

    spec = load_study(out)
    if spec.grain_aspect is None:
        raise ValueError(f"{out} is not an ellipse study (no grain_aspect in [packings])")
    return {t.id: t.inputs["ellipse_aspect"] for t in expand(spec)[0]}


def phase_states(out: str | Path) -> Any:
    """One row per packing state of an ellipse study store (see the module docstring)."""

    from rigidpts.scaling.data import load_tables
    from rigidpts.study.runner import load_study

    aspect = _aspects(out)
    _, tables = load_tables(out, load_study(out).protocol)
    pk, null = tables.get("packing"), tables.get("nullity")
    if pk is None or null is None:
        raise ValueError(f"{out} has no packing or nullity rows yet")
    keys = ["packing_id", "dphi"]
    methods = set(null["method"].unique())
    if not methods <= {"auto", "exact"}:
        raise ValueError(f"the phase diagram needs exact nullities and R0 (method auto or"
                         f" exact); this store has {sorted(methods)}")
    whole = null[null["whole"]].groupby(keys).agg(
        dn_whole=("nullity", "max"), dn_nom_whole=("nominal_nullity", "max"),
        dn_whole_min=("nullity", "min"), L=("box_max", "first"))
    if (whole["dn_whole"] != whole["dn_whole_min"]).any():  # every centre sees one system
        raise ValueError("the whole system's nullity differs between centres")
    part = null[~null["whole"]]
    region = part.groupby(keys).agg(dn_region_max=("nullity", "max"))
    r0 = null.groupby(keys + ["center_index"]).agg(R0=("R0_exact", "first"),
                                                  sat=("R0_exact_at_system", "first"))
    r0 = r0.groupby(keys).agg(R0=("R0", "min"), R0_is_L=("sat", "all"))
    states = pk[["packing_id", "n", "seed", "dphi", "z", "pressure", "residual"]].set_index(keys)
    out_df = states.join(whole.drop(columns="dn_whole_min")).join(region).join(r0)
    out_df = out_df.reset_index()
    out_df["dn_region_max"] = out_df["dn_region_max"].fillna(0).astype(int)
    out_df.insert(1, "aspect", out_df["packing_id"].map(aspect))
    out_df = out_df.dropna(subset=["dn_whole"])
    return out_df.sort_values(["aspect", "n", "dphi", "seed"]).reset_index(drop=True)


def phase_table(states: Any) -> Any:
    """Per (aspect, N, dphi): packings, mean z and its spread, the fractions with
    ``dn_whole > 0``, with ``z > 6`` and with ``R0 = L``, and the median R0 / L."""
    s = states.assign(pos=states["dn_whole"] > 0, above=states["z"] > Z_HYPOSTATIC,
                      r0l=states["R0"] / states["L"])
    g = s.groupby(["aspect", "n", "dphi"])
    out = g.agg(packings=("z", "size"), z=("z", "mean"), z_min=("z", "min"),
                z_max=("z", "max"), frac_z_above_6=("above", "mean"),
                frac_dn_positive=("pos", "mean"), dn_whole_max=("dn_whole", "max"),
                frac_R0_is_L=("R0_is_L", "mean"), R0_over_L=("r0l", "median"),
                pressure=("pressure", "mean"), residual_max=("residual", "max"))
    out = out.reset_index()
    out["frac_R0_is_L"] = out["frac_R0_is_L"].astype(float)
    return out


def claim_check(states: Any) -> dict[str, Any]:
    """Counts for "``z < 6`` implies whole-system ``dn = 0`` and ``R0 = L``" over the
    ellipse states (aspect ratio > 1), and every one with ``z < 6`` that contradicts it (a
    list of dicts). ``circle_states`` counts the aspect-1 reference states left out;
    ``whole_dn_is_count`` the states whose whole-system nullity is the counting value
    ``max(0, n - 3N' - 1)`` (3 rows per grain and 3 stress rows, less the 2 translations)."""
    circles = states["aspect"] == 1.0
    states = states[~circles]
    below = states[states["z"] < Z_HYPOSTATIC]
    bad = below[(below["dn_whole"] > 0) | ~below["R0_is_L"].astype(bool)]
    cols = ["aspect", "n", "seed", "dphi", "z", "dn_whole", "dn_region_max", "R0", "L"]
    return {
        "circle_states": int(circles.sum()),
        "states": int(len(states)),
        "packings": int(states["packing_id"].nunique()) if "packing_id" in states else None,
        # not force-balanced to 1e-6 (e.g. out of FIRE steps): kept, counted here
        "not_balanced": int((states["residual"] > EQUILIBRIUM_RESIDUAL).sum()),
        "states_below_6": int(len(below)),
        "below_6_dn_zero": int((below["dn_whole"] == 0).sum()),
        "below_6_R0_is_L": int(below["R0_is_L"].astype(bool).sum()),
        "states_at_6": int((states["z"] == Z_HYPOSTATIC).sum()),
        "at_6_dn_zero": int(((states["z"] == Z_HYPOSTATIC) & (states["dn_whole"] == 0)).sum()),
        "states_above_6": int((states["z"] > Z_HYPOSTATIC).sum()),
        "above_6_dn_positive": int(((states["z"] > Z_HYPOSTATIC)
                                    & (states["dn_whole"] > 0)).sum()),
        # the whole system's counting value: n - 3N' - 3 stress rows + 2 translations
        "whole_dn_is_count": int((states["dn_whole"]
                                  == np.maximum(0, states["dn_nom_whole"] + 2)).sum()),
        "exceptions": [{k: (v.item() if hasattr(v, "item") else v) for k, v in r.items()}
                       for r in bad[cols].to_dict("records")],
    }


def onset_table(states: Any) -> Any:
    """Per (aspect, N): the smallest dphi at which some state has whole-system ``dn > 0``,
    and the smallest at which some square that does not wrap has ``dn > 0``, each with the
    mean z of its states (NaN where it never happens), and the largest dphi measured."""
    import pandas as pd

    rows = []
    for (asp, n), g in states.groupby(["aspect", "n"]):
        row = {"aspect": asp, "n": n, "dphi_max": float(g["dphi"].max())}
        for name, hit in (("whole", g["dn_whole"] > 0),
                          ("square", ~g["R0_is_L"].astype(bool))):
            d = float(g.loc[hit, "dphi"].min()) if hit.any() else float("nan")
            row[f"dphi_{name}_dn_positive"] = d
            row[f"z_{name}_dn_positive"] = (float(g.loc[g["dphi"] == d, "z"].mean())
                                            if hit.any() else float("nan"))
        rows.append(row)
    return pd.DataFrame(rows)


def phase_figure(states: Any, path: str | Path) -> Path:
    """Two panels: z against aspect ratio for every state, coloured by what the nullity
    says (whole-system dn > 0; whole dn = 0 with a non-wrapping square with dn > 0; whole
    dn = 0 and R0 set by L), the line z = 6 drawn; and R0 / L against z - 6."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.5))
    rng = np.random.default_rng(0)
    pos = states["dn_whole"] > 0
    part = ~pos & ~states["R0_is_L"].astype(bool)
    zero = ~pos & ~part
    jitter = rng.uniform(-0.012, 0.012, len(states))
    for sel, colour, label in ((zero, "#2a9d8f", "whole dn = 0, R0 set by L"),
                               (part, "#e9c46a", "whole dn = 0, a non-wrapping square dn > 0"),
                               (pos, "#e76f51", "whole-system dn > 0")):
        a.scatter(states["aspect"][sel] + jitter[sel], states["z"][sel], s=9, c=colour,
                  label=f"{label} ({int(sel.sum())})", alpha=0.7, lw=0)
    a.axhline(Z_HYPOSTATIC, color="k", lw=0.8, ls="--")
    a.set_xlabel("aspect ratio a/b")
    a.set_ylabel("z (non-rattlers)")
    a.legend(fontsize=8, loc="lower right")
    a.set_title("ellipse packings: z against aspect ratio")
    for asp, rows in states.groupby("aspect"):
        b.scatter(rows["z"] - Z_HYPOSTATIC, rows["R0"] / rows["L"], s=9, alpha=0.7, lw=0,
                  label=f"a/b = {asp:g}")
    b.axvline(0.0, color="k", lw=0.8, ls="--")
    b.set_xlabel("z - 6")
    b.set_ylabel("R0 / L (smallest over centres)")
    b.legend(fontsize=7, ncol=2)
    b.set_title("the rigidity length against z")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path



def phase_markdown(states: Any, name: str = "") -> str:
    """The phase-diagram report: the claim's counts, its exceptions and the table."""
    check = claim_check(states)
    table = phase_table(states)
    lines = [f"# Ellipse phase diagram{': ' + name if name else ''}", "",
             f"{check['states']} ellipse states (aspect ratio > 1) of {check['packings']}"
             f" trajectories, and {check['circle_states']} states of circles (aspect 1, the"
             " disk reference).", "",
             f"- z < 6: {check['states_below_6']} states; whole-system dn = 0 in"
             f" {check['below_6_dn_zero']}, R0 set by L (no square that does not wrap"
             f" around the box has dn > 0) in {check['below_6_R0_is_L']}.",
             f"- z = 6 exactly: {check['states_at_6']} states; whole-system dn = 0 in"
             f" {check['at_6_dn_zero']}.",
             f"- z > 6: {check['states_above_6']} states; whole-system dn > 0 in"
             f" {check['above_6_dn_positive']}.",
             f"- whole-system dn equals the count max(0, n - 3N' - 1) in"
             f" {check['whole_dn_is_count']} of {check['states']} states.",
             f"- states not force-balanced to {EQUILIBRIUM_RESIDUAL:g} (kept, exact ranks of"
             f" their stored geometry): {check['not_balanced']}.",
             f"- exceptions to \"z < 6 implies dn = 0 and R0 = L\": {len(check['exceptions'])}",
             ""]
    if check["exceptions"]:
        import pandas as pd

        ex = pd.DataFrame(check["exceptions"])
        lines += [markdown_table(ex, list(ex.columns)), ""]
    onset = onset_table(states)
    lines += ["## Where dn first turns positive", "",
              "The smallest dphi at which some state has whole-system dn > 0, and at which"
              " some square that does not wrap around the box has dn > 0 (nan: never up to"
              " dphi_max), with the mean z of the states at that dphi.", "",
              markdown_table(onset, list(onset.columns)), ""]
    lines += ["## Per aspect ratio, N and dphi", "",
              markdown_table(table, ["aspect", "n", "dphi", "packings", "z", "z_min", "z_max",
                                "frac_z_above_6", "frac_dn_positive", "dn_whole_max",
                                "frac_R0_is_L", "R0_over_L", "residual_max"]), ""]
    return "\n".join(lines)


def write_phase_report(out: str | Path, outdir: str | Path) -> list[Path]:
    """``report.md``, ``phase.json`` (the claim check), ``states.csv``, ``phase_table.csv``
    and ``phase_diagram.png`` for the ellipse study in ``out``."""
    import json

    from rigidpts.study.runner import load_study

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    states = phase_states(out)
    name = load_study(out).name
    paths = [outdir / "report.md", outdir / "phase.json", outdir / "states.csv",
             outdir / "phase_table.csv", outdir / "onset.csv"]
    paths[0].write_text(phase_markdown(states, name))
    paths[1].write_text(json.dumps(claim_check(states), indent=1) + "\n")
    states.to_csv(paths[2], index=False)
    phase_table(states).to_csv(paths[3], index=False)
    onset_table(states).to_csv(paths[4], index=False)
    paths.append(phase_figure(states, outdir / "phase_diagram.png"))
    return paths
