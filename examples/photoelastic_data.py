"""Photoelastic experiments as frictional packings: counts, rigid clusters, and the peer's.

Reads the experimental datasets shipped with RigidLibrary (Henkes et al.; annular shear
cell frames, a square cell, a planar shear cell) with
:mod:`rigidpts.packing.io_photoelastic` and reports, per frame:

- **ours**: walls as fixed grains (one ground body), rattlers removed (fewer than two
  contacts), contacts at or beyond the Coulomb cone ``|ft| >= mu fn`` sliding; contacts,
  sliding contacts, floppy modes ``3 N_bodies - rank - 3``, redundant bars, rigid clusters
  of two grains or more and the largest, the ground cluster, the reader's counts (tensile
  and over-cone contacts, disagreeing readings, wall forces cut to the cone) and the
  force-balance residual of the measured forces;
- **the peer's rules, from our reading** (annuli only): the framework RigidLibrary builds,
  every particle a body (no rattler removal), the two rings two more bodies joined by one
  bar, each flagged particle two bars to its ring, a contact sliding when ``|ft| > mu fn``;
  its free pebbles ``3 N_bodies - rank`` and redundant bars by our (3,3) pebble game, beside
  the numbers RigidLibrary itself reported for the frame
  (``docs/reproduction/friction/photoelastic/rigidlibrary_reported.json``, from running it in
  its own environment).

The data are not shipped with rigidpts: ``git clone https://github.com/silkehenkes/
RigidLibrary`` and pass the checkout as ``--data``. Writes ``photoelastic.json`` and
``photoelastic.md`` to ``--out`` (default docs/reproduction/friction/photoelastic/).

    python examples/photoelastic_data.py --data RigidLibrary [--mu 0.3] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from rigidpts.analysis import rigid_clusters
from rigidpts.network import ContactNetwork
from rigidpts.packing.io_photoelastic import read_adjacency_matrices, read_contact_list
from rigidpts.rank.body_bar import body_bar_game

ANNULI = ("DataAnnulus/4", "DataAnnulus/5", "DataAnnulus/6", "DataAnnulus/7", "DataAnnulus/8",
          "DataAnnulus/9", "DataAnnulus/10")
SHEAR = "Example_Shear/23/forward"
PEER = Path(__file__).resolve().parents[1] / "docs" / "reproduction" / "friction" \
    / "photoelastic" / "rigidlibrary_reported.json"


def ours(p, read_seconds: float) -> dict:
    """Our counts of one packing (walls fixed, rattlers removed)."""
    net = ContactNetwork(p)
    rc = rigid_clusters(net)
    sliding = net.grains.sliding(net)
    walls = net.fixed[net.i] | net.fixed[net.j]
    big = rc.sizes[rc.sizes >= 2]
    keys = ("one_sided_contacts", "direction_disagreement", "dropped_tensile", "over_cone",
            "wall_contacts", "wall_forces_measured", "wall_forces_tensile",
            "wall_forces_cut_to_cone", "annulus_fit_rms")
    return {
        "particles": p.metadata["n_particles"], "bodies": rc.n_bodies,
        "rattlers": int(np.count_nonzero(net.rattler[:p.metadata["n_particles"]])),
        "contacts": int(np.count_nonzero(~walls)), "wall_contacts_kept": int(walls.sum()),
        "sliding": int(np.count_nonzero(sliding & ~walls)),
        "floppy_modes": rc.floppy_modes, "redundant_bars": rc.redundant_bars,
        "clusters": int(len(big)), "largest": int(big[0]) if len(big) else 0,
        "ground_cluster": int(rc.sizes[rc.ground_cluster]) if rc.ground_cluster >= 0 else 0,
        "residual": net.residual, "read_seconds": read_seconds, "game_seconds": rc.seconds,
        **{k: p.metadata[k] for k in keys if k in p.metadata},
    }


def peer_rules(p) -> dict:
    """The annulus framework RigidLibrary plays, built from our reading: free pebbles and
    redundant bars by our game."""
    t = p.contact_forces
    n = p.metadata["n_particles"]
    walls = t.j >= n  # our mirror grains: grain i touches its ring
    pp = ~walls
    slide = t.sliding[pp]  # |ft| >= mu fn as read: the peer's |ft| > mu fn but at equality
    per = np.where(slide, 1, 2)
    m = p.metadata
    center = np.array([m["annulus_center_x"] - m["origin_x"], m["annulus_center_y"]
                       - m["origin_y"]])
    mid = 0.5 * (m["annulus_radius_inner"] + m["annulus_radius_outer"])
    grain = t.i[walls]
    outer = np.linalg.norm(p.positions[grain] - center, axis=1) > mid
    ring = np.where(outer, n + 1, n)  # bodies n (inner ring) and n + 1 (outer ring)
    # contacts (1 or 2 bars), two bars from each flagged grain to its ring, one ring-ring bar
    u = np.concatenate([np.repeat(t.i[pp], per), np.repeat(grain, 2), [n]])
    v = np.concatenate([np.repeat(t.j[pp], per), np.repeat(ring, 2), [n + 1]])
    game = body_bar_game(n + 2, u, v)
    # the same without our rattlers: what rattler removal alone changes
    rattler = np.append(ContactNetwork(p).rattler[:n], [False, False])
    kept = ~rattler[u] & ~rattler[v]
    bare = body_bar_game(n + 2, u[kept], v[kept])
    return {"bodies": n + 2, "bonds": int(len(u)), "sliding": int(slide.sum()) + 1,
            "free_pebbles": 3 * (n + 2) - game.generic_rank,
            "redundant": int(len(u) - game.generic_rank), "game_seconds": game.seconds,
            "free_pebbles_without_rattlers": 3 * int((~rattler).sum()) - bare.generic_rank}


def _peer_record(records: list[dict], dataset: str, frame: int) -> dict | None:
    for r in records:
        if r["dataset"] == dataset and r["frame"] == frame \
                and r["contacts_file"].endswith("/Adjacency_list.txt"):
            return r
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, required=True, help="a RigidLibrary checkout")
    ap.add_argument("--mu", type=float, default=0.3)
    ap.add_argument("--out", type=Path, default=PEER.parent)
    args = ap.parse_args(argv)
    peer = json.loads(PEER.read_text())["records"] if PEER.exists() else []
    rows = []
    for name in ANNULI:
        folder = args.data / name
        if not (folder / "Adjacency_list.txt").exists():
            continue
        t0 = time.perf_counter()
        p = read_contact_list(folder / "particle_positions.txt", folder / "Adjacency_list.txt",
                              mu=args.mu, frame=1, tensile="drop", over_cone="slide")
        row = {"dataset": name, "frame": 1, **ours(p, time.perf_counter() - t0)}
        if p.metadata["dropped_tensile"] == 0:  # the peer keeps fn < 0 contacts
            row["peer_rules"] = peer_rules(p)
        rec = _peer_record(peer, name, 1)
        if rec is not None:
            row["peer"] = {k: rec.get(k) for k in ("n_bonds", "n_sliding", "floppy_modes",
                                                   "redundant_bonds", "recount_n_distinct_labels",
                                                   "largest_cluster_particles",
                                                   "pebble_seconds", "cluster_seconds")}
        rows.append(row)
        print(name, json.dumps({k: row[k] for k in ("contacts", "sliding", "floppy_modes",
                                                    "redundant_bars", "largest")}), flush=True)
    square = args.data / "DataPrajima"
    if (square / "Adjacency_list.txt").exists():
        t0 = time.perf_counter()
        p = read_contact_list(square / "particle_positions.txt", square / "Adjacency_list.txt",
                              mu=args.mu, frame=100, cell="square", directions="mean",
                              tensile="drop", over_cone="slide")
        row = {"dataset": "DataPrajima", "frame": 100, **ours(p, time.perf_counter() - t0)}
        rec = _peer_record(peer, "DataPrajima", 100)
        if rec is not None:
            row["peer"] = {k: rec.get(k) for k in ("n_bonds", "n_sliding", "floppy_modes",
                                                   "redundant_bonds", "largest_cluster_particles")}
        rows.append(row)
    shear = args.data / SHEAR
    for path in sorted(shear.glob("*_ParticleData.dlm")):
        stem = str(path)[: -len("ParticleData.dlm")]
        t0 = time.perf_counter()
        p = read_adjacency_matrices(path, stem + "NormWeightedAdjacencyMatrix.dlm",
                                    stem + "TanWeightedAdjacencyMatrix.dlm", mu=args.mu,
                                    tensile="drop", over_cone="slide")
        frame = int(path.name[3:8])
        row = {"dataset": SHEAR, "frame": frame, **ours(p, time.perf_counter() - t0)}
        rec = _peer_record(peer, SHEAR, frame)
        if rec is not None:
            row["peer"] = {k: rec.get(k) for k in ("n_bonds", "n_sliding", "floppy_modes",
                                                   "redundant_bonds", "largest_cluster_particles")}
        rows.append(row)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "photoelastic.json").write_text(json.dumps(rows, indent=1) + "\n")
    text = markdown(rows)
    (args.out / "photoelastic.md").write_text(text)
    print(text, end="")
    return 0


def markdown(rows: list[dict]) -> str:
    """Our counts, and the peer's rules against the peer's own numbers."""
    lines = ["| dataset | frame | particles | rattlers | contacts | sliding | walls | floppy"
             " | redundant | clusters >= 2 | largest | ground | residual | game (s) |",
             "|" + "---|" * 14]
    for r in rows:
        lines.append(
            f"| {r['dataset']} | {r['frame']} | {r['particles']} | {r['rattlers']} |"
            f" {r['contacts']} | {r['sliding']} | {r['wall_contacts_kept']} |"
            f" {r['floppy_modes']} | {r['redundant_bars']} | {r['clusters']} | {r['largest']}"
            f" | {r['ground_cluster']} | {r['residual']:.3g} | {r['game_seconds']:.3f} |")
    lines += ["", "| dataset | frame | bonds (ours / peer) | sliding | free pebbles |"
              " redundant | free pebbles, rattlers out | peer game + clusters (s) |",
              "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "peer_rules" not in r or "peer" not in r:
            continue
        a, b = r["peer_rules"], r["peer"]
        lines.append(
            f"| {r['dataset']} | {r['frame']} | {a['bonds']} / {b['n_bonds']} |"
            f" {a['sliding']} / {b['n_sliding']} | {a['free_pebbles']} / {b['floppy_modes']} |"
            f" {a['redundant']} / {b['redundant_bonds']} | {a['free_pebbles_without_rattlers']} |"
            f" {b['pebble_seconds']:.2f} + {b['cluster_seconds']:.2f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
