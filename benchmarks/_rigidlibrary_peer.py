"""Run RigidLibrary's (3,3) pebble game and rigid cluster decomposition as a benchmark peer.

This is our own driver (no RigidLibrary code is in it). RigidLibrary (S. Henkes et al., the
frictional pebble game of Henkes, Quint, Fily & Schwarz, PRL 116, 028301 (2016)) is GPL-3
code: it is imported at run time from its own checkout and its own environment, never
copied into rigidpts. Run this file under the peer's python, not rigidpts' venv:

    /tmp/rigidlib/venv/bin/python benchmarks/_rigidlibrary_peer.py IN.json OUT.json \
        [--src PATH]

The RigidLibrary source directory is ``--src``, else the environment variable
``RIGIDLIBRARY_SRC``, else ``/tmp/rigidlib/src``.

Setting up the peer environment
-------------------------------
Fetch the repository ``github:silkehenkes/RigidLibrary`` (the version measured was commit
ca1b63ad, 2025-10-31) and extract its tree (``DataAnnulus/3/Adjacency_list.txt`` is missing
from the published history; exclude it when archiving). Make a separate virtual environment
with Python 3.11 and numpy, scipy and matplotlib (pandas is needed only by the run scripts,
which are not used here). The code is already Python 3; a few changes are needed for
NumPy 2 and for the half-finished refactor of its configuration classes:

* in the legacy square reader and its wall-contact routine, comparisons of a Python list of
  contact ends with an integer must compare a NumPy array instead (NumPy 2 refuses
  ``nonzero`` on the scalar ``False`` such a comparison gives);
* in the cluster search, a cluster label stored as a float must be turned into an int
  before it indexes the list of cluster sizes;
* the annulus, lattice and simulation configuration constructors must pass their parameter
  dictionary (not a string, and to the right base class) to the base constructor, and one
  attribute test must read ``self.isPosdata``;
* the square wall-contact routine must keep the contact ends as lists when it appends.

None of these changes the game or the cluster search. The game and the search are recursive
depth-first searches, so this driver raises the recursion limit and runs in a thread with a
large stack; RigidLibrary prints a lot, and its output is discarded.

Input (JSON)
------------
``{"mode": "network", "n": N, "i": [...], "j": [...], "sliding": [...], "repeat": 3,
"max_seconds": 120}``: N bodies (particles), contacts ``(i[k], j[k])`` 0-based, each once,
and their sliding flags (1 bond for a sliding contact, 2 for a sticking one). The contacts
are set directly on a RigidLibrary square-cell configuration object (no file reader, no
force rule: the flags given are the ones played), so both codes see the same multigraph.

``{"mode": "dataset", "folder": "DataAnnulus/10", "contacts": "Adjacency_list.txt",
"frame": 1, "mu": 0.3, "repeat": 3}``: an experimental annulus frame, loaded exactly as
RigidLibrary's own annulus run script does: its annulus configuration reader (positions
and contacts of the frame, sliding iff ``|ft|/fn > mu``) followed by its boundary routine,
which adds the inner and the outer ring as two extra bodies (a non-sliding contact from
every edge particle to its ring, one sliding contact between the rings). The played
multigraph is dumped (``contact_i``, ``contact_j``, ``fullmobi``, ``n_bodies`` including
the rings) so the other code can play the identical one.

Output (JSON)
-------------
``free_pebbles`` (RigidLibrary's free pebbles after the game: ``3 n_bodies`` minus the
independent bonds, so the three global motions and three per isolated body are included),
``redundant`` (bonds that could not be covered), ``rank`` (``3 n_bodies - free_pebbles``),
``bond_i``/``bond_j`` (the bond list in the order played: every contact once, then a second
bond for every sticking contact), ``bond_label`` (final cluster label of every bond, -1 if
none), ``clusters`` (per distinct final label, the sorted particle indices of its bonds),
``clusters_rigid_marked`` (per label, the particles the search marked rigid), the raw
``cluster_entries`` RigidLibrary returns (it appends a further, partial entry whenever a
search runs into an already labelled cluster), and the best ``pebble_seconds``,
``cluster_seconds``, ``setup_seconds`` of the repeats done (``repeat`` runs, fewer if
``max_seconds`` is exceeded), each run on a fresh game object.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import threading
import time

import numpy as np

DEFAULT_SRC = "/tmp/rigidlib/src"

# Parameters of RigidLibrary's annulus run script, plus the keys its base class reads.
ANNULUS_PARAMS = {"mu": 0.3, "datatype": "experiment_annulus", "R1": 1548, "R2": 2995,
                  "mid_x": 3134, "mid_y": 3028, "texture": 30, "density": 1060.0,
                  "stiffness": 6490.0, "rconversion": 2.7e-4, "height": 3.1e-3,
                  "width": 20e-3, "experiment": True, "periodic": False,
                  "periodicx": False, "periodicy": False}
SQUARE_PARAMS = {"mu": 0.3, "datatype": "experiment_square", "experiment": True,
                 "periodic": False, "periodicx": False, "periodicy": False,
                 "density": 1060.0, "stiffness": 6490.0, "pixel_convert": 2.7e-4,
                 "thickness": 3.1e-3, "width": 0.02, "folder": "./"}


def _quiet():
    return contextlib.redirect_stdout(io.StringIO())


def _import_peer(src):
    if not os.path.isfile(os.path.join(src, "Pebbles.py")):
        raise SystemExit(f"RigidLibrary not found: no Pebbles.py in {src} (set --src or "
                         "RIGIDLIBRARY_SRC)")
    sys.path.insert(0, src)
    with _quiet():
        import Configuration
        import Pebbles
    return Configuration, Pebbles


def network_conf(CF, d):
    """A square-cell configuration object holding the given contacts and sliding flags."""
    n = int(d["n"])
    i = np.asarray(d["i"], dtype=int)
    j = np.asarray(d["j"], dtype=int)
    sliding = np.asarray(d["sliding"], dtype=bool)
    if not (len(i) == len(j) == len(sliding)):
        raise ValueError("i, j and sliding differ in length")
    if len(i) and (min(i.min(), j.min()) < 0 or max(i.max(), j.max()) >= n or
                   np.any(i == j)):
        raise ValueError("contact ends out of range, or a self-contact")
    with _quiet():
        conf = CF.ConfigurationExpSquare(dict(SQUARE_PARAMS))
    conf.N = n
    conf.id = np.arange(1, n + 1, dtype=float)
    conf.x = np.zeros(n)
    conf.y = np.zeros(n)
    conf.rad = np.ones(n)
    conf.boundary = np.zeros(n)
    # RigidLibrary's readers store a contact as (larger index, smaller index)
    conf.I = np.maximum(i, j)
    conf.J = np.minimum(i, j)
    conf.ncon = len(i)
    conf.fnor = np.ones(len(i))
    conf.ftan = np.zeros(len(i))
    conf.fullmobi = sliding.astype(int)
    return conf, {"n_particles": n}


def dataset_conf(CF, src, d):
    """An experimental annulus frame through RigidLibrary's own reader and boundary rule."""
    folder = os.path.join(src, d["folder"]).rstrip("/") + "/"
    params = dict(ANNULUS_PARAMS)
    params["folder"] = folder
    params["mu"] = float(d.get("mu", 0.3))
    with _quiet():
        conf = CF.ConfigurationExpAnnulus(params)
        conf.ReadData(d.get("positions", "particle_positions.txt"),
                      d.get("contacts", "Adjacency_list.txt"), int(d.get("frame", 1)), True)
        n_particles = int(conf.N)
        n_edge = int(np.sum(np.asarray(conf.boundary) != 0))
        n_pp = int(conf.ncon)
        conf.AddBoundaryContacts(True)
    return conf, {"n_particles": n_particles, "n_ring_bodies": int(conf.N) - n_particles,
                  "n_edge_particles": n_edge, "n_contacts_particle_particle": n_pp}


def run_once(PB, conf):
    with _quiet():
        t0 = time.perf_counter()
        peb = PB.Pebbles(conf, 3, 3, "nothing", False)
        t1 = time.perf_counter()
        peb.play_game()
        t2 = time.perf_counter()
        _, sizes, sizes_bonds, labels, _ = peb.rigid_cluster()
        t3 = time.perf_counter()
    entries = {"particles": [int(s) for s in sizes], "bonds": [int(s) for s in sizes_bonds],
               "labels": [int(s) for s in labels]}
    return peb, entries, (t1 - t0, t2 - t1, t3 - t2)


def summarise(peb, conf, entries):
    n = int(conf.N)
    bi = np.asarray(peb.Ifull, dtype=int)
    bj = np.asarray(peb.Jfull, dtype=int)
    lab = np.asarray(peb.cluster).astype(int)
    labels = sorted(set(lab[lab >= 0].tolist()))
    clusters = [sorted(set(bi[lab == c].tolist()) | set(bj[lab == c].tolist()))
                for c in labels]
    marked = {c: [] for c in labels}
    for p, plist in enumerate(peb.pcluster):
        for c in sorted(set(int(v) for v in plist)):
            marked.setdefault(c, []).append(p)
    free = int(peb.freepeb)
    return {
        "n_bodies": n, "n_contacts": int(conf.ncon),
        "n_sliding": int(np.sum(np.asarray(conf.fullmobi)[:conf.ncon] == 1)),
        "n_bonds": int(peb.ncon2),
        "free_pebbles": free, "redundant": int(peb.fail), "rank": 3 * n - free,
        "independent_bonds": int(np.sum(np.asarray(peb.ptr) == 0)),
        "contact_i": np.asarray(conf.I, dtype=int).tolist(),
        "contact_j": np.asarray(conf.J, dtype=int).tolist(),
        "fullmobi": np.asarray(conf.fullmobi, dtype=int).tolist(),
        "bond_i": bi.tolist(), "bond_j": bj.tolist(), "bond_label": lab.tolist(),
        "cluster_labels": labels, "clusters": clusters,
        "clusters_rigid_marked": [marked[c] for c in labels],
        "cluster_entries": entries,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("input")
    ap.add_argument("output")
    ap.add_argument("--src", default=os.environ.get("RIGIDLIBRARY_SRC", DEFAULT_SRC),
                    help="RigidLibrary source directory (env RIGIDLIBRARY_SRC)")
    args = ap.parse_args(argv)
    with open(args.input) as fh:
        d = json.load(fh)
    CF, PB = _import_peer(args.src)
    mode = d.get("mode", "network")
    if mode == "network":
        conf, extra = network_conf(CF, d)
    elif mode == "dataset":
        conf, extra = dataset_conf(CF, args.src, d)
    else:
        raise ValueError(f"unknown mode {mode!r}")
    repeat = max(1, int(d.get("repeat", 1)))
    budget = float(d.get("max_seconds", float("inf")))
    runs, first, spent = [], None, 0.0
    for _ in range(repeat):
        peb, entries, t = run_once(PB, conf)
        runs.append(t)
        spent += sum(t)
        res = summarise(peb, conf, entries)
        if first is None:
            first = res
        elif (res["free_pebbles"], res["redundant"], res["clusters"]) != \
                (first["free_pebbles"], first["redundant"], first["clusters"]):
            raise RuntimeError("RigidLibrary gave different results on a repeat")
        if spent > budget:
            break
    out = dict(first)
    out.update(extra)
    out.update({"mode": mode, "source": args.src, "repeats_done": len(runs),
                "setup_seconds": min(r[0] for r in runs),
                "pebble_seconds": min(r[1] for r in runs),
                "cluster_seconds": min(r[2] for r in runs),
                "all_seconds": [list(r) for r in runs],
                "python": sys.version.split()[0], "numpy": np.__version__})
    with open(args.output, "w") as fh:
        json.dump(out, fh)


if __name__ == "__main__":
    sys.setrecursionlimit(1_000_000)
    threading.stack_size(512 * 1024 * 1024)
    failed = []

    def _target():
        try:
            main()
        except BaseException as exc:  # reported by the thread, exit code set below
            failed.append(exc)
            raise

    worker = threading.Thread(target=_target)
    worker.start()
    worker.join()
    sys.exit(1 if failed else 0)
