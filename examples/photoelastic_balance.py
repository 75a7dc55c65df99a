"""Can the measured photoelastic contact networks carry a balanced load at all?

The frictional force network ensemble of a sub-region needs a load ``b(R)`` that some
network inside the Coulomb cones balances. The measured forces do not balance (residuals of
2 to 67 mean forces per frame, ``examples/photoelastic_data.py``), so the ensemble of a
sub-region is taken about the *balanced network nearest to the measurement*
(:func:`rigidpts.sampling.balance.balance_forces`) -- if there is one. Per frame of the RigidLibrary
datasets (annulus frames and the square cell, walls fixed, rattlers removed) and for
``mu = 0.3, 1, 10``:

- the *load-bearing* contacts (:func:`rigidpts.sampling.balance.load_bearing`): those that carry
  force in at least one balanced network inside the cones (one LP);
- the free grains whose measured contacts leave more than 180 degrees of directions free
  (one-sided: no compressive normal forces balance them) and more than ``180 + 2 atan(mu)``
  (no forces in the cones do either);
- the same after adding every pair of grains within ``GAP`` of touching that the
  measurement did not list (a contact the detection may have missed, with zero measured
  force);
- the smallest extra in-plane force per free grain (friction with the base plate, or what a
  missed contact would carry) that lets the listed contacts carry the measured total load in
  balance (:func:`rigidpts.sampling.balance.minimum_base_force`), over the mean measured
  normal force;
- at the data's ``mu = 0.3``: the nearest balanced network, its change ``|f* - f_m| /
  |f_m|``, iterations and seconds.

Writes ``balance.json`` and ``balance.md`` to ``--out`` (default
docs/reproduction/friction/photoelastic/). The data are not shipped with rigidpts: ``git
clone https://github.com/silkehenkes/RigidLibrary`` and pass the checkout as ``--data``.

    python examples/photoelastic_balance.py --data RigidLibrary [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from rigidpts.network import ContactNetwork
from rigidpts.packing import ContactForces, Packing
from rigidpts.packing.io_photoelastic import read_contact_list
from rigidpts.sampling.balance import balance_forces, load_bearing, minimum_base_force

ANNULI = ("DataAnnulus/5", "DataAnnulus/6", "DataAnnulus/7", "DataAnnulus/8",
          "DataAnnulus/10")
MUS = (0.3, 1.0, 10.0)
GAP = 0.05
"""Pairs closer than ``(1 + GAP) (r_i + r_j)`` count as possible missed contacts."""


def one_sided(net: ContactNetwork, mu: float) -> tuple[int, int, int]:
    """Free grains, those with a free arc of contact directions above 180 degrees, and
    above ``180 + 2 atan(mu)``."""
    free = np.flatnonzero(~net.fixed & ~net.rattler)
    half = beyond = 0
    for g in free:
        at_i, at_j = net.i == g, net.j == g
        v = np.vstack([net.normal[at_i], -net.normal[at_j]])
        ang = np.sort(np.arctan2(v[:, 1], v[:, 0]))
        arc = float(np.max(np.diff(np.concatenate([ang, [ang[0] + 2 * np.pi]]))))
        half += arc > np.pi
        beyond += arc > np.pi + 2 * np.arctan(mu)
    return len(free), int(half), int(beyond)


def with_missed_contacts(p: Packing, gap: float) -> tuple[Packing, int]:
    """``p`` with every unlisted pair within ``gap`` of touching added (zero force)."""
    t = p.contact_forces
    listed = set(zip(np.minimum(t.i, t.j).tolist(), np.maximum(t.i, t.j).tolist(),
                     strict=True))
    fixed = set() if t.fixed is None else set(t.fixed.tolist())
    pairs = cKDTree(p.positions).query_pairs(2.0 * (1 + gap) * float(p.radii.max()))
    add = [(a, b) for a, b in sorted(pairs) if (a, b) not in listed and a not in fixed
           and b not in fixed and np.linalg.norm(p.positions[a] - p.positions[b])
           < (1 + gap) * (p.radii[a] + p.radii[b])]
    if not add:
        return p, 0
    a = np.array(add, dtype=np.int64)
    zeros = np.zeros(len(a))
    table = ContactForces(np.concatenate([t.i, a[:, 0]]), np.concatenate([t.j, a[:, 1]]),
                          np.concatenate([t.fn, zeros]), np.concatenate([t.ft, zeros]),
                          np.concatenate([t.mu, np.full(len(a), float(t.mu[0]))]),
                          sliding=np.concatenate([t.sliding, zeros.astype(bool)]),
                          fixed=t.fixed)
    return Packing(p.positions, p.radii, p.box, p.k, p.metadata, grain_model=p.grain_model,
                   contact_forces=table), len(a)


def frame(read, name: str) -> dict:
    """Every measurement of one frame (``read(mu)`` reads it at that mu)."""
    row: dict = {"dataset": name, "mu": {}}
    for mu in MUS:
        p = read(mu)
        net = ContactNetwork(p)
        bearing = load_bearing(net)
        free, half, beyond = one_sided(net, mu)
        q, added = with_missed_contacts(p, GAP)
        bearing_q = load_bearing(ContactNetwork(q))
        base = minimum_base_force(net)
        row["mu"][f"{mu:g}"] = {
            "base_force": base.relative, "base_force_seconds": base.seconds,
            "base_force_grains_at_bound": int(np.sum(np.abs(base.base).max(axis=1)
                                                     > 0.5 * base.bound)),
            "contacts": net.n_contacts, "sliding": int(np.sum(net.unknown_counts == 1)),
            "load_bearing": int(bearing.sum()), "free_grains": free,
            "one_sided": half, "one_sided_beyond_cones": beyond,
            "missed_contacts_added": added, "load_bearing_with_missed": int(bearing_q.sum())}
        if mu == MUS[0]:
            t0 = time.perf_counter()
            b = balance_forces(net, tol=1e-9)
            row["balanced"] = {"change": b.change, "residual": b.residual,
                               "iterations": b.iterations, "seconds": time.perf_counter() - t0,
                               "max_fn_over_mean_measured": float(
                                   np.max(b.packing.contact_forces.fn)
                                   / np.mean(p.contact_forces.fn))}
            row["residual_measured"] = net.residual
    return row


def markdown(rows: list[dict]) -> str:
    lines = ["# Do the measured photoelastic contact networks carry a balanced load?", "",
             "Written by `examples/photoelastic_balance.py`. Load-bearing: contacts that carry"
             " force in some network balancing every free grain inside the Coulomb cones."
             f" One-sided: free grains whose contacts leave more than 180 degrees (and more"
             f" than 180 + 2 atan(mu)) free. Missed: unlisted pairs within {GAP:g} of"
             " touching, added with zero force. Base force: the smallest bound F on the"
             " components of an extra force at each free grain's centre that lets the listed"
             " contacts carry the measured total normal load in balance, over the mean"
             " measured normal force (and the free grains whose extra force exceeds F/2).", "",
             "| frame | mu | contacts | sliding | load-bearing | free grains | one-sided |"
             " beyond the cones | missed added | load-bearing with them | base force |"
             " grains above F/2 |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for mu, m in r["mu"].items():
            lines.append(f"| {r['dataset']} | {mu} | {m['contacts']} | {m['sliding']} |"
                         f" {m['load_bearing']} | {m['free_grains']} | {m['one_sided']} |"
                         f" {m['one_sided_beyond_cones']} | {m['missed_contacts_added']} |"
                         f" {m['load_bearing_with_missed']} | {m['base_force']:.3f} |"
                         f" {m['base_force_grains_at_bound']} |")
    lines += ["", "The balanced network nearest to the measurement (mu = 0.3):", "",
              "| frame | measured residual | change | balanced max fn / measured mean |"
              " iterations | seconds |", "|---|---|---|---|---|---|"]
    for r in rows:
        b = r["balanced"]
        lines.append(f"| {r['dataset']} | {r['residual_measured']:.3g} | {b['change']:.6f} |"
                     f" {b['max_fn_over_mean_measured']:.3g} | {b['iterations']} |"
                     f" {b['seconds']:.1f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True, help="a RigidLibrary checkout")
    ap.add_argument("--out", type=Path, default=Path(__file__).parents[1] / "docs" /
                    "reproduction" / "friction" / "photoelastic")
    args = ap.parse_args(argv)
    rows = []
    for name in ANNULI:
        folder = args.data / name
        if (folder / "Adjacency_list.txt").exists():
            rows.append(frame(lambda mu, f=folder: read_contact_list(
                f / "particle_positions.txt", f / "Adjacency_list.txt", mu=mu, frame=1,
                tensile="drop", over_cone="slide"), name))
            print(json.dumps(rows[-1]), flush=True)
    square = args.data / "DataPrajima"
    if (square / "Adjacency_list.txt").exists():
        rows.append(frame(lambda mu: read_contact_list(
            square / "particle_positions.txt", square / "Adjacency_list.txt", mu=mu,
            frame=100, cell="square", directions="mean", tensile="drop",
            over_cone="slide"), "DataPrajima"))
        print(json.dumps(rows[-1]), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "balance.json").write_text(json.dumps(rows, indent=1))
    (args.out / "balance.md").write_text(markdown(rows))
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
