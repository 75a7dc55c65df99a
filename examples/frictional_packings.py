"""Frictional disk packings from LAMMPS: what the protocol costs and what it leaves.

For each ``(N, mu, P)`` of the grid one packing
(:func:`rigidpts.generate.lammps.generate_frictional`, the ``lammps`` extra): wall time and
LAMMPS steps, the pressure reached, ``z`` of the non-rattlers and the rattler fraction, the
sliding fraction, the force and torque residual LAMMPS leaves, the relative size of the
polish and the residual after it, and the whole-system nullity (exact, frontal pass) against
the nominal count ``2 n_stick + n_slide - 3 N' - 3``.

Writes ``frictional_packings.json`` and ``.md`` to ``--out`` (default
docs/reproduction/friction/) and prints the markdown table.

    python examples/frictional_packings.py [--n 64 256] [--mu 0.1 1] [--pressure 1e-2 1e-3]
        [--seed 1] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from rigidpts.generate.lammps import generate_frictional
from rigidpts.network import ContactNetwork
from rigidpts.nullity import nullity
from rigidpts.system import build_system

COLUMNS = ("n", "mu", "P_target", "P", "seconds", "steps", "z", "rattlers", "sliding",
           "lammps_force_residual", "lammps_torque_residual", "polished", "polish", "residual",
           "dn_nominal", "dn")


def measure(n: int, mu: float, pressure: float, seed: int) -> dict:
    """One packing of the grid and its row of the table."""
    p = generate_frictional(n, mu, pressure, seed=seed)
    net = ContactNetwork(p)
    m = p.metadata
    whole = build_system(net, float(p.box.max()), p.box / 2)
    sliding = net.grains.sliding(net)
    return {
        "n": n, "mu": mu, "P_target": pressure, "P": net.pressure, "seed": seed,
        "seconds": m["seconds"], "steps": m["steps"], "z": net.z,
        "rattlers": float(np.mean(net.rattler)),
        "sliding": float(np.mean(sliding)) if net.n_contacts else 0.0,
        "lammps_force_residual": m["lammps_force_residual"],
        "lammps_torque_residual": m["lammps_torque_residual"],
        "polished": m["polished"], "polish": m["polish"], "residual": net.residual,
        "dn_nominal": whole.nominal_nullity, "dn": nullity(whole, "auto").nullity,
    }


def markdown(rows: list[dict]) -> str:
    """The table, numbers as the docs show them."""
    def cell(value: object) -> str:
        if isinstance(value, bool):
            return "yes" if value else "no"
        if isinstance(value, float):
            return f"{value:.3g}"
        return str(value)

    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(cell(r[c]) for c in COLUMNS) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[64, 256])
    ap.add_argument("--mu", type=float, nargs="+", default=[0.1, 1.0])
    ap.add_argument("--pressure", type=float, nargs="+", default=[1e-2, 1e-3])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).resolve().parents[1] / "docs" / "reproduction"
                    / "friction")
    args = ap.parse_args(argv)
    rows = [measure(n, mu, P, args.seed) for n in args.n for mu in args.mu
            for P in args.pressure]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "frictional_packings.json").write_text(json.dumps(rows, indent=1) + "\n")
    text = markdown(rows)
    (args.out / "frictional_packings.md").write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
