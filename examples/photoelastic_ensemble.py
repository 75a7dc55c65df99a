"""The frictional force network ensemble of measured photoelastic sub-regions, with the
extra forces per grain that the measured networks need (base friction, missed contacts).

For every frame of the RigidLibrary datasets (annulus frames and the square cell, walls
fixed, rattlers removed, the data's ``mu = 0.3``):

1. ``F*``, the smallest extra force per free grain (max norm of its components) that lets
   the listed contacts carry the measured load in balance
   (:func:`rigidpts.sampling.balance.minimum_base_force`);
2. for ``cap = 2 F*`` and ``4 F*``: the reference, the network balanced with extra forces of
   at most ``cap`` that is nearest to the measurement in L1
   (:func:`rigidpts.sampling.base_forces.nearest_with_base`), and its change;
3. squares of ``SIZES`` mean diameters at ``CENTRES`` seeded random grain centres (walls in
   a square are fixed grains; a square with no contact or a single network is skipped,
   with the reason in the JSON): the uniform ensemble with the extra forces
   (:func:`rigidpts.sampling.base_forces.measured_region`, ``SECONDS`` each), ``C`` against
   the measured forces and against the reference, with standard errors;
4. ``P(fn)`` of the ensemble of the largest squares against the measured normal forces of
   the same contacts: the tail ``fn / <fn> >= 1`` fitted by maximum likelihood
   (exponential, Gaussian, stretched; :func:`rigidpts.scaling.force_tails.fit_force_tail`),
   the ensemble's sample weighted by its effective size (C's ESS per square times its
   contacts: correlated networks are not counted as independent).

Writes ``ensemble.json`` and ``ensemble.md`` to ``--out`` (default
docs/reproduction/friction/photoelastic/). The data are not shipped with rigidpts: ``git
clone https://github.com/silkehenkes/RigidLibrary`` and pass the checkout as ``--data``.

    python examples/photoelastic_ensemble.py --data RigidLibrary [--out DIR] [--seconds S]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from rigidpts.errors import ParameterError, RegionError
from rigidpts.network import ContactNetwork
from rigidpts.packing.io_photoelastic import read_contact_list
from rigidpts.sampling.balance import minimum_base_force
from rigidpts.sampling.base_forces import measured_region, nearest_with_base
from rigidpts.scaling.force_tails import fit_force_tail

FRAMES = ("DataAnnulus/5", "DataAnnulus/6", "DataAnnulus/7", "DataAnnulus/8",
          "DataAnnulus/10", "DataPrajima")
MU = 0.3
CAPS = (2.0, 4.0)
SIZES = (4.0, 8.0, 12.0)
CENTRES = 2
SECONDS = 2.0


def read(data: Path, name: str):
    folder = data / name
    if name == "DataPrajima":
        return read_contact_list(folder / "particle_positions.txt", folder / "Adjacency_list.txt",
                                 mu=MU, frame=100, cell="square", directions="mean",
                                 tensile="drop", over_cone="slide")
    return read_contact_list(folder / "particle_positions.txt", folder / "Adjacency_list.txt",
                             mu=MU, frame=1, tensile="drop", over_cone="slide")


def tail(forces: np.ndarray, ess: float | None = None) -> dict:
    """The tail fit of normalised forces (``ess``: the effective number of networks the
    sample holds, times its contacts per network); the walks' round-off below zero is 0."""
    if forces.min() < -1e-9:
        raise ValueError(f"a normal force of {forces.min():.3g} mean forces")
    fit = fit_force_tail(np.maximum(forces, 0.0), 1.0, ess=ess)
    best = fit.fits[fit.best]
    return {"best": fit.best, "beta": best.beta, "n_tail": fit.n_tail,
            "delta_aic": {k: float(v) for k, v in fit.delta_aic.items()}}


def frame(p, name: str, seconds: float) -> dict:
    net = ContactNetwork(p)
    unit = float(np.mean(net.force))
    diameter = 2.0 * float(np.mean(p.radii))
    base = minimum_base_force(net)
    row = {"dataset": name, "contacts": net.n_contacts, "F_star": base.relative, "caps": {}}
    free = np.flatnonzero(~net.rattler & ~net.fixed)
    centres = p.positions[np.random.default_rng(0).choice(free, 8 * CENTRES, replace=False)]
    for factor in CAPS:
        t0 = time.perf_counter()
        ref = nearest_with_base(net, factor * base.bound)
        out = {"cap": factor * base.relative, "change": ref.change,
               "reference_seconds": time.perf_counter() - t0, "regions": []}
        fn_ens, fn_meas, ess = [], [], 0.0
        for size in SIZES:
            done = 0
            for k, c in enumerate(centres):
                if done == CENTRES:
                    break
                try:
                    r = measured_region(net, ref, size * diameter, c, seconds=seconds,
                                        seed=k)
                except (RegionError, ParameterError) as exc:  # no contact, or a wrap
                    out["regions"].append({"size": size, "centre": k, "skipped": str(exc)[:120]})
                    continue
                done += 1
                out["regions"].append({
                    "size": size, "centre": k, "contacts": r.n_contacts, "free": r.n_free,
                    "dimension": r.dimension, "tight": r.tight, "C": r.C, "C_se": r.C_se,
                    "C_reference": r.C_reference, "C_reference_se": r.C_reference_se,
                    "reliable": r.reliable, "seconds": r.seconds})
                if size == SIZES[-1]:
                    fn_ens.append(r.fn_samples.ravel() / np.mean(r.fn_samples))
                    fn_meas.append(r.fn_measured / np.mean(r.fn_measured))
                    # C's effective sample size stands for the networks' (one per record)
                    ess += min(r.C_ess, r.fn_samples.shape[0]) * r.n_contacts
        if fn_ens:
            out["tail_ensemble"] = tail(np.concatenate(fn_ens), ess)
            try:
                out["tail_measured"] = tail(np.concatenate(fn_meas))
            except ParameterError as exc:  # fewer than 20 measured forces in the tail
                out["tail_measured"] = {"skipped": str(exc)}
        row["caps"][f"{factor:g}"] = out
    row["unit"], row["diameter"] = unit, diameter
    return row


def markdown(rows: list[dict]) -> str:
    lines = ["# The ensemble of measured photoelastic sub-regions with extra forces", "",
             "Written by `examples/photoelastic_ensemble.py` (mu = 0.3). F*: the smallest"
             " extra force per free grain (per component, mean measured normal forces) that"
             " closes the frame; cap: the bound of the ensemble's extra forces; change: the"
             " reference's L1 distance to the measurement over its L1 norm (Coulomb metric)."
             " C: overlap of the ensemble with the measured forces; C_ref: with the"
             " reference (mean +- SE; the square's size in mean diameters).", "",
             "| frame | F* | cap | change | size | contacts | dim | C | C_ref | reliable |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for out in r["caps"].values():
            for g in out["regions"]:
                if "skipped" in g:
                    continue
                lines.append(
                    f"| {r['dataset']} | {r['F_star']:.3f} | {out['cap']:.3f} |"
                    f" {out['change']:.3f} | {g['size']:g} | {g['contacts']} |"
                    f" {g['dimension']} | {g['C']:.4f} +- {g['C_se']:.4f} |"
                    f" {g['C_reference']:.4f} +- {g['C_reference_se']:.4f} |"
                    f" {g['reliable']} |")
    lines += ["", f"Tails of P(fn / <fn>) >= 1 in the largest squares ({SIZES[-1]:g} diameters):"
              " the model of least AIC and its beta (stretched exp(-(x/theta)^beta)).", "",
              "| frame | cap | ensemble | measured |", "|---|---|---|---|"]

    def text(t: dict) -> str:
        if not t or "skipped" in t:
            return "n/a"
        return f"{t['best']} (beta {t['beta']:.2f}, {t['n_tail']} in the tail)"

    for r in rows:
        for out in r["caps"].values():
            lines.append(f"| {r['dataset']} | {out['cap']:.3f} |"
                         f" {text(out.get('tail_ensemble', {}))} |"
                         f" {text(out.get('tail_measured', {}))} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True, help="a RigidLibrary checkout")
    ap.add_argument("--out", type=Path, default=Path(__file__).parents[1] / "docs" /
                    "reproduction" / "friction" / "photoelastic")
    ap.add_argument("--seconds", type=float, default=SECONDS)
    args = ap.parse_args(argv)
    rows = []
    for name in FRAMES:
        if (args.data / name / "Adjacency_list.txt").exists():
            rows.append(frame(read(args.data, name), name, args.seconds))
            print(json.dumps(rows[-1])[:400], flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "ensemble.json").write_text(json.dumps(rows, indent=1))
    (args.out / "ensemble.md").write_text(markdown(rows))
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
