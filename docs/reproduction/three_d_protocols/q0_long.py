"""Whole-system C (q0) at N = 512, compress, dphi = 0.06 and 0.1, with a 30 s budget per
region instead of the study's 1 s (which left 2 of 40 chains reliable).

Usage: ``python q0_long.py STORE`` with STORE the store of ``three_d_protocols.toml``;
writes ``q0_N512_long.csv`` beside this script (committed). Two worker processes.
"""
import sys
from multiprocessing import Pool
from pathlib import Path

import numpy as np
import pandas as pd

from rigidpts.network import ContactNetwork
from rigidpts.packing.io import load_packings
from rigidpts.scaling import data as D
from rigidpts.study.measurements import measure_correlation

PARAMS = {"method": "auto", "chains": 4, "step": 0.05, "seconds": 30.0, "target_se": 0.002,
          "steps": None}
COLUMNS = ("nullity", "C", "C_se", "C_ess", "reliable", "converged", "samples",
           "setup_seconds", "seconds")


def one(job: tuple) -> dict:
    path, frame, seed, dphi = job
    packing = load_packings(path)[int(frame)]
    network = ContactNetwork.from_packing(packing)
    whole = float(np.max(packing.box))
    row = measure_correlation(network, [whole], packing.box / 2, PARAMS, seed)[0]
    return {"seed": seed, "dphi": dphi, **{k: row[k] for k in COLUMNS}}


if __name__ == "__main__":
    store = Path(sys.argv[1])
    _, tables = D.load_tables(store)
    pk = tables["packing"]
    pk = pk[(pk.n == 512) & (pk.protocol == "compress") & pk.dphi.isin([0.06, 0.1])]
    jobs = [(str(store / r.file), r.frame, int(r.seed), float(r.dphi)) for r in pk.itertuples()]
    with Pool(2) as pool:
        rows = pool.map(one, jobs, chunksize=1)
    df = pd.DataFrame(rows).sort_values(["dphi", "seed"])
    df.to_csv(Path(__file__).with_name("q0_N512_long.csv"), index=False)
    for dphi, g in df.groupby("dphi"):
        print(f"dphi = {dphi}: q0 = {g.C.mean():.4f} +- {g.C.std(ddof=1) / len(g) ** 0.5:.4f}, "
              f"{int(g.reliable.sum())}/{len(g)} reliable, {g.seconds.max():.1f} s at most")
