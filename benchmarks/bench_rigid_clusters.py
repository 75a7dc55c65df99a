"""Rigid clusters of frictional packings: rigidpts' (3,3) pebble game against RigidLibrary's.

The peer is RigidLibrary (Henkes, Quint, Fily & Schwarz, PRL 116, 028301 (2016)), GPL-3
code run from its own checkout and environment by ``benchmarks/_rigidlibrary_peer.py``
(see that file for how to set it up); nothing of it is imported here. Both codes play the
identical multigraph in one run:

- LAMMPS packings from ``--store`` (``n{N}_mu{mu}_P{P}_s{seed}.npz``), at every N present:
  mu = 0.1, 1, 10 at the lowest and the highest P present, seed 1 (else the lowest seed).
  The multigraph is every particle of the packing as a body and the non-rattler contacts,
  2 bars for a sticking and 1 for a sliding contact (the packing's sliding flags); the peer
  gets it in memory (``network`` mode).
- The experimental annulus frames DataAnnulus/10, /5, /7, frame 1, loaded by RigidLibrary's
  own reader and boundary routine (``dataset`` mode, sliding iff ``|ft|/fn > 0.3``, the
  two rings as two extra bodies); the peer dumps the multigraph it played and rigidpts
  plays that.

Bars are given to ``rigidpts.rank.body_bar.body_bar_game`` in the peer's bond order (every
contact once, then the second bar of every sticking contact).

Counts. RigidLibrary reports free pebbles (``3 N_bodies`` minus the independent bonds, the
three global motions included) and failed (redundant) bonds; its rank is
``3 N_bodies - free_pebbles``. Rattlers: ``rigidpts.analysis.rigid_clusters`` drops them,
RigidLibrary keeps them as bodies without bonds. They do not change the rank but each adds
3 free pebbles, so for the packings the benchmark also checks
``free_pebbles = floppy_modes + 3 + 3 n_rattlers`` with ``floppy_modes`` from
``rigid_clusters(network)`` (and that its rank and clusters are the game's).

Cluster comparison rule. rigidpts' clusters partition the bodies (maximal sets of mutually
rigid bodies; a body rigid with no other is a cluster of one). RigidLibrary's clusters are
sets of bonds: a label is put on every bond (redundant and double bonds included) between
two particles its search marked rigid, and a later search that runs into a labelled bond
takes over that label and appends another, partial, entry to its size list. So we compare,
per final distinct label, the set of particles at the ends of its bonds with our clusters
of at least 2 bodies, as sets of particle sets. With at most 2 bars between two bodies (one
sticking contact, a hinge) no 2-body cluster exists in either code, so this is the
comparison of all clusters of >= 3 particles; our clusters of one body (rattlers, bodies
hinged or attached by fewer than 3 bars) have no counterpart in RigidLibrary and are left
out. The bond level is compared too: a bar carries our cluster if both its ends are in it
(``rigid_components``), and the two labellings must partition the bars identically. Any
cluster found by only one code is listed with its size and its relation to the other
code's clusters (inside one, containing some, overlapping).

Timing: rigidpts is the wall time of ``body_bar_game(..., components=True)`` (the game plus
the cluster decomposition), best of ``--repeat`` after a warm-up call that compiles the
numba kernels; the game alone (``components=False``) is reported as well. RigidLibrary's
``play_game`` and ``rigid_cluster`` are timed separately, best of ``--peer-repeat`` (fewer
repeats once ``--peer-max-seconds`` is used up), each on a fresh game object. The ratio is
RigidLibrary's game + clusters over ours. The machine note (cores, load average at the
start and at the end) is in the JSON: this machine is shared, so timings are noisy.

    python benchmarks/bench_rigid_clusters.py [--quick] [--peer-python PATH]
        [--rigidlibrary-src DIR] [--store DIR] [--sizes N ...] [--repeat 3]
        [--peer-repeat 3] [--peer-max-seconds 120]

``--quick`` runs two small packings only. Writes benchmarks/results/bench_rigid_clusters.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rigidpts.analysis import rigid_clusters
from rigidpts.network import ContactNetwork
from rigidpts.packing import load_packing
from rigidpts.rank.body_bar import body_bar_game

HERE = Path(__file__).parent
OUT = HERE / "results" / "bench_rigid_clusters.json"
PEER_SCRIPT = HERE / "_rigidlibrary_peer.py"
PEER_PYTHON = "/tmp/rigidlib/venv/bin/python"
PEER_SRC = "/tmp/rigidlib/src"
STORE = "/tmp/friction-store"
MUS = (0.1, 1.0, 10.0)
DATASETS = [("DataAnnulus/10", 1), ("DataAnnulus/5", 1), ("DataAnnulus/7", 1)]
FRESH = 10.0
"""Seconds since its last change before a packing file counts as present."""
NAME = re.compile(r"n(\d+)_mu([0-9.eE+-]+)_P([0-9.eE+-]+)_s(\d+)\.npz$")


def select_packings(store: Path, quick: bool, sizes: list[int] | None = None) -> list[dict]:
    """Per N present: each mu of MUS at the lowest and the highest P, seed 1 if present."""
    found = []
    now = time.time()
    for f in sorted(store.glob("n*_mu*_P*_s*.npz")):
        m = NAME.match(f.name)
        if m and now - f.stat().st_mtime > FRESH:  # a file still being written is skipped
            found.append({"path": f, "N": int(m[1]), "mu": float(m[2]), "P": float(m[3]),
                          "seed": int(m[4])})
    chosen = []
    for n in sorted({d["N"] for d in found if sizes is None or d["N"] in sizes}):
        for mu in MUS:
            here = [d for d in found if d["N"] == n and np.isclose(d["mu"], mu)]
            if not here:
                continue
            ps = sorted({d["P"] for d in here})
            for p in dict.fromkeys([ps[0], ps[-1]]):
                at = [d for d in here if d["P"] == p]
                seeds = sorted(d["seed"] for d in at)
                seed = 1 if 1 in seeds else seeds[0]
                chosen.append(next(d for d in at if d["seed"] == seed))
    if quick:
        n0 = min((d["N"] for d in chosen), default=None)
        chosen = [d for d in chosen if d["N"] == n0 and np.isclose(d["mu"], 1.0)][:2] or \
            chosen[:2]
    return chosen


def bonds(i, j, sliding) -> tuple[np.ndarray, np.ndarray]:
    """The bar list in RigidLibrary's order: every contact, then each sticking one again."""
    i, j, s = (np.asarray(a) for a in (i, j, sliding))
    s = s.astype(bool)
    return (np.concatenate([i, i[~s]]).astype(np.int64),
            np.concatenate([j, j[~s]]).astype(np.int64))


def run_peer(args, payload: dict) -> dict:
    with tempfile.TemporaryDirectory(prefix="rigid_clusters_peer_") as tmp:
        inp, out = Path(tmp) / "in.json", Path(tmp) / "out.json"
        inp.write_text(json.dumps(payload))
        env = dict(os.environ, RIGIDLIBRARY_SRC=args.rigidlibrary_src)
        proc = subprocess.run([args.peer_python, str(PEER_SCRIPT), str(inp), str(out)],
                              env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"RigidLibrary peer failed ({proc.returncode}):\n"
                               f"{proc.stderr[-3000:]}")
        return json.loads(out.read_text())


def time_ours(n: int, u, v, repeat: int) -> tuple[object, list[float], list[float]]:
    full, game = [], []
    res = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = body_bar_game(n, u, v, components=True)
        full.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        body_bar_game(n, u, v)
        game.append(time.perf_counter() - t0)
    return res, full, game


def _relation(s: frozenset, others: set[frozenset]) -> str:
    hits = [o for o in others if o & s]
    if not hits:
        return "no counterpart (disjoint from all)"
    if any(s < o for o in hits):
        return f"inside a larger one ({max(len(o) for o in hits if s < o)} particles)"
    if all(o < s for o in hits):
        return f"contains {len(hits)} smaller ({sorted(len(o) for o in hits)})"
    return f"overlaps {len(hits)} ({sorted(len(o) for o in hits)})"


def compare_clusters(res, peer: dict, u, v) -> dict:
    bc = np.asarray(res.body_clusters)
    sizes = np.bincount(bc)
    ours = {frozenset(np.flatnonzero(bc == c).tolist()) for c in np.flatnonzero(sizes >= 2)}
    theirs = {frozenset(c) for c in peer["clusters"]}
    marked = {frozenset(c) for c in peer["clusters_rigid_marked"]}
    count = np.zeros(peer["n_bodies"], np.int64)
    for c in peer["clusters"]:
        count[c] += 1
    # bond level: the two labellings of the bars must be the same partition
    ours_bar = np.asarray(res.rigid_components)
    peer_bar = np.asarray(peer["bond_label"])
    pairs = set(zip(ours_bar.tolist(), peer_bar.tolist(), strict=True))
    left = [a for a, _ in pairs]
    right = [b for _, b in pairs]
    bond_agree = (len(set(left)) == len(left) == len(set(right))
                  and all((a < 0) == (b < 0) for a, b in pairs))
    mismatch = ([{"code": "rigidpts", "particles": len(s), "relation": _relation(s, theirs),
                  "members": sorted(s)[:20]} for s in sorted(ours - theirs, key=len)] +
                [{"code": "RigidLibrary", "particles": len(s), "relation": _relation(s, ours),
                  "members": sorted(s)[:20]} for s in sorted(theirs - ours, key=len)])
    return {
        "agree": ours == theirs, "bond_partition_agree": bool(bond_agree),
        "ours_clusters_ge2": len(ours), "ours_clusters_size2": int(np.sum(sizes == 2)),
        "ours_singletons": int(np.sum(sizes == 1)), "ours_clusters_all": int(len(sizes)),
        "peer_clusters_distinct": len(theirs), "peer_cluster_entries":
            len(peer["cluster_entries"]["labels"]),
        "peer_particles_in_two_clusters": int(np.sum(count > 1)),
        "peer_marked_equals_bond_ends": marked == theirs,
        "ours_sizes": sorted((len(s) for s in ours), reverse=True),
        "peer_sizes": sorted((len(s) for s in theirs), reverse=True),
        "peer_entry_sizes": peer["cluster_entries"]["particles"],
        "bars_in_clusters_ours": int(np.sum(ours_bar >= 0)),
        "bars_in_clusters_peer": int(np.sum(peer_bar >= 0)),
        "mismatches": mismatch,
    }


def row_common(name: str, kind: str, n: int, u, v, peer: dict, args) -> dict:
    pi, pj = np.asarray(peer["bond_i"]), np.asarray(peer["bond_j"])
    same = (len(pi) == len(u) and np.array_equal(np.minimum(pi, pj), np.minimum(u, v))
            and np.array_equal(np.maximum(pi, pj), np.maximum(u, v)))
    if not same or peer["n_bodies"] != n:
        raise RuntimeError(f"{name}: the peer played a different multigraph")
    res, full, game = time_ours(n, u, v, args.repeat)
    peer_total = peer["pebble_seconds"] + peer["cluster_seconds"]
    ours = min(full)
    return {
        "network": name, "kind": kind, "bodies": n, "bars": int(len(u)),
        "contacts": peer["n_contacts"], "sliding": peer["n_sliding"],
        "rank_ours": res.generic_rank, "rank_peer": peer["rank"],
        "rank_equal": res.generic_rank == peer["rank"],
        "peer_independent_bonds": peer["independent_bonds"],
        "free_pebbles_peer": peer["free_pebbles"], "dof_ours": res.dof,
        "redundant_ours": res.n_redundant, "redundant_peer": peer["redundant"],
        "clusters": compare_clusters(res, peer, u, v),
        "ours_seconds": ours, "ours_seconds_all": full,
        "ours_game_only_seconds": min(game), "ours_game_only_seconds_all": game,
        "peer_pebble_seconds": peer["pebble_seconds"],
        "peer_cluster_seconds": peer["cluster_seconds"],
        "peer_setup_seconds": peer["setup_seconds"], "peer_seconds_all": peer["all_seconds"],
        "peer_repeats": peer["repeats_done"],
        "ratio": peer_total / ours if ours > 0 else float("nan"),
        "ratio_game_only": peer["pebble_seconds"] / min(game) if min(game) > 0 else
            float("nan"),
    }


def run_packing(d: dict, args) -> dict:
    net = ContactNetwork(load_packing(d["path"]))
    rattler = np.asarray(net.rattler)
    keep = ~(rattler[net.i] | rattler[net.j])
    i, j = net.i[keep], net.j[keep]
    sliding = np.asarray(net.grains.sliding(net))[keep]
    n = int(net.packing.n)
    peer = run_peer(args, {"mode": "network", "n": n, "i": i.tolist(), "j": j.tolist(),
                           "sliding": sliding.astype(int).tolist(),
                           "repeat": args.peer_repeat, "max_seconds": args.peer_max_seconds})
    u, v = bonds(i, j, sliding)
    name = f"n{d['N']} mu{d['mu']:g} P{d['P']:g} s{d['seed']}"
    row = row_common(name, "lammps", n, u, v, peer, args)
    # rigid_clusters(network) drops the rattlers: same rank, 3 free pebbles fewer each
    rc = rigid_clusters(net)
    n_rat = int(rattler.sum())
    ours_bc = body_bar_game(n, u, v, components=True).body_clusters
    multi = {frozenset(np.flatnonzero(ours_bc == c).tolist())
             for c in np.flatnonzero(np.bincount(ours_bc) >= 2)}
    gc = np.asarray(rc.grain_cluster)
    rc_sets = {frozenset(np.flatnonzero(gc == c).tolist())
               for c in range(rc.n_clusters) if rc.sizes[c] >= 2}
    row.update({
        "file": d["path"].name, "N": d["N"], "mu": d["mu"], "P": d["P"], "seed": d["seed"],
        "n_rattlers": n_rat, "contacts_with_rattlers": int(np.sum(~keep)),
        "rigid_clusters": {
            "n_bodies": rc.n_bodies, "n_bars": rc.n_bars, "generic_rank": rc.generic_rank,
            "floppy_modes": rc.floppy_modes, "redundant_bars": rc.redundant_bars,
            "n_clusters": rc.n_clusters,
            "rank_equals_game": rc.generic_rank == row["rank_ours"],
            "free_pebbles_predicted": rc.floppy_modes + 3 + 3 * n_rat,
            "free_pebbles_match": rc.floppy_modes + 3 + 3 * n_rat == peer["free_pebbles"],
            "clusters_equal_game": rc_sets == multi,
        },
    })
    return row


def run_dataset(folder: str, frame: int, args) -> dict:
    peer = run_peer(args, {"mode": "dataset", "folder": folder, "frame": frame, "mu": 0.3,
                           "repeat": args.peer_repeat, "max_seconds": args.peer_max_seconds})
    ci, cj = np.asarray(peer["contact_i"]), np.asarray(peer["contact_j"])
    fm = np.asarray(peer["fullmobi"])[:len(ci)]
    u, v = bonds(ci, cj, fm == 1)
    row = row_common(f"{folder} f{frame}", "experiment", peer["n_bodies"], u, v, peer, args)
    row.update({"folder": folder, "frame": frame, "mu": 0.3,
                "n_particles": peer["n_particles"], "n_ring_bodies": peer["n_ring_bodies"],
                "n_edge_particles": peer["n_edge_particles"],
                "contacts_particle_particle": peer["n_contacts_particle_particle"]})
    return row


def _plain(o):
    """JSON for numpy scalars (and anything else as text)."""
    return o.item() if hasattr(o, "item") else str(o)


def warm_up() -> None:
    """Compile (or load) the numba kernels outside the timings."""
    body_bar_game(4, [0, 0, 0, 0, 1, 1, 2], [1, 1, 2, 2, 2, 2, 3], components=True)
    body_bar_game(4, [0, 0, 0, 0, 1, 1, 2], [1, 1, 2, 2, 2, 2, 3])


def fmt_row(r: dict) -> str:
    c = r["clusters"]
    agree = "yes" if c["agree"] and c["bond_partition_agree"] else "NO"
    return (f"| {r['network']} | {r['bodies']} | {r['bars']} | {r['rank_ours']} |"
            f" {r['rank_peer']} | {'yes' if r['rank_equal'] else 'NO'} |"
            f" {r['redundant_ours']} / {r['redundant_peer']} |"
            f" {c['ours_clusters_ge2']} / {c['peer_clusters_distinct']}"
            f" ({c['peer_cluster_entries']}) | {agree} | {r['ours_seconds']:.4f} |"
            f" {r['peer_pebble_seconds']:.3f} | {r['peer_cluster_seconds']:.3f} |"
            f" {r['ratio']:.0f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two small packings only")
    ap.add_argument("--peer-python", default=PEER_PYTHON,
                    help="python of RigidLibrary's own environment")
    ap.add_argument("--rigidlibrary-src", default=os.environ.get("RIGIDLIBRARY_SRC", PEER_SRC),
                    help="RigidLibrary source directory (env RIGIDLIBRARY_SRC)")
    ap.add_argument("--store", default=STORE, help="directory of the LAMMPS packings")
    ap.add_argument("--sizes", type=int, nargs="*", default=None,
                    help="only these N (default: every N present)")
    ap.add_argument("--repeat", type=int, default=3, help="best of, rigidpts")
    ap.add_argument("--peer-repeat", type=int, default=3, help="best of, RigidLibrary")
    ap.add_argument("--peer-max-seconds", type=float, default=120.0,
                    help="stop repeating the peer once this many seconds are spent")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    if not (os.path.isfile(args.peer_python) and os.access(args.peer_python, os.X_OK)):
        sys.exit(f"error: RigidLibrary's python {args.peer_python!r} is missing or not"
                 " executable; set up its environment (see benchmarks/_rigidlibrary_peer.py)"
                 " and pass --peer-python")
    if not os.path.isfile(os.path.join(args.rigidlibrary_src, "Pebbles.py")):
        sys.exit(f"error: no RigidLibrary checkout at {args.rigidlibrary_src!r}"
                 " (pass --rigidlibrary-src or set RIGIDLIBRARY_SRC)")
    packings = select_packings(Path(args.store), args.quick, args.sizes)
    datasets = [] if args.quick else DATASETS
    if not packings and not datasets:
        sys.exit(f"error: no packings in {args.store}")
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    warm_up()
    peer_version = subprocess.run([args.peer_python, "-c", "import sys, numpy;"
                                   " print(sys.version.split()[0], numpy.__version__)"],
                                  capture_output=True, text=True).stdout.split()
    rows = []
    print("# rigid clusters: rigidpts body_bar_game vs RigidLibrary Pebbles(conf, 3, 3)")
    print(f"# {os.cpu_count()} cores, load average {load0[0]:.2f} {load0[1]:.2f}"
          f" {load0[2]:.2f}; best of {args.repeat} (ours) / {args.peer_repeat} (peer)\n")
    head = ("| network | bodies | bars | rank ours | rank peer | equal | redundant ours/peer |"
            " clusters>=3 ours/peer (entries) | clusters agree | ours s | peer game s |"
            " peer clusters s | ratio |")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for d in packings:
        rows.append(run_packing(d, args))
        print(fmt_row(rows[-1]), flush=True)
    for folder, frame in datasets:
        rows.append(run_dataset(folder, frame, args))
        print(fmt_row(rows[-1]), flush=True)
    load1 = os.getloadavg()
    print()
    for r in rows:
        c = r["clusters"]
        notes = []
        if r["kind"] == "lammps":
            rc = r["rigid_clusters"]
            notes.append(f"{r['n_rattlers']} rattlers: free pebbles {r['free_pebbles_peer']}"
                         f" = floppy {rc['floppy_modes']} + 3 + 3*{r['n_rattlers']}:"
                         f" {rc['free_pebbles_match']}; rigid_clusters same rank/clusters:"
                         f" {rc['rank_equals_game'] and rc['clusters_equal_game']}")
        if c["peer_cluster_entries"] != c["peer_clusters_distinct"]:
            notes.append(f"peer lists {c['peer_cluster_entries']} entries for"
                         f" {c['peer_clusters_distinct']} final labels (partial duplicates)")
        for m in c["mismatches"]:
            notes.append(f"only {m['code']}: {m['particles']} particles, {m['relation']}")
        if notes:
            print(f"- {r['network']}: " + "; ".join(notes))
    results = {
        "machine": {"cpu_count": os.cpu_count(), "loadavg_start": list(load0),
                    "loadavg_end": list(load1), "platform": platform.platform(),
                    "python": platform.python_version(), "numpy": np.__version__,
                    "peer_python": peer_version[:1], "peer_numpy": peer_version[1:2],
                    "note": "shared machine: a background job used about 2 cores during"
                            " the run, so the timings are noisy"},
        "settings": {"quick": args.quick, "repeat": args.repeat,
                     "peer_repeat": args.peer_repeat,
                     "peer_max_seconds": args.peer_max_seconds, "store": args.store,
                     "sizes": args.sizes,
                     "peer_python": args.peer_python,
                     "rigidlibrary_src": args.rigidlibrary_src,
                     "mus": list(MUS), "datasets": [f"{a} frame {b}" for a, b in datasets]},
        "comparison_rule": "rigidpts clusters of >= 2 bodies (none has 2: at most 2 bars"
                           " per pair) vs RigidLibrary's final distinct labels, each as the"
                           " set of particles at the ends of its bonds; equal as sets of"
                           " sets, and the bar labellings the same partition",
        "total_seconds": time.perf_counter() - t0,
        "rows": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1, default=_plain))
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
