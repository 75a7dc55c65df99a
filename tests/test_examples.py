"""The analysis scripts of examples/: their functions on exact cases."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).parents[1] / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_nu_vs_n_collects_per_size_values_and_fits_the_drift(tmp_path):
    nv = load("nu_vs_n")
    N = [120, 300, 900, 3600]
    quantities = [{"name": f"nu[N={n}]", "value": 0.40 + 0.01 * math.log(n),
                   "ci_low": 0.39 + 0.01 * math.log(n), "ci_high": 0.41 + 0.01 * math.log(n),
                   "n_points": 10} for n in N]
    quantities += [{"name": "nu", "value": 0.4, "ci_low": 0.3, "ci_high": 0.5, "n_points": 3},
                   {"name": "nu[N=60]", "value": None, "ci_low": None, "ci_high": None,
                    "n_points": 0}]
    path = tmp_path / "report.json"
    path.write_text(json.dumps({"quantities": quantities,
                                "choices": {"protocol": "decompress"}}))
    rows = nv.collect([path])
    assert [r["N"] for r in rows] == N and {r["protocol"] for r in rows} == {"decompress"}
    d = nv.drift(rows)
    assert d["slope"] == pytest.approx(0.01) and d["slope_ci"][0] < 0.01 < d["slope_ci"][1]
    assert d["N_half"] == pytest.approx(math.exp(10.0))  # 0.40 + 0.01 ln N = 1/2


def test_rank_tolerance_bisection_is_the_grid_threshold():
    rt = load("rank_tolerance")
    from rigidpts.data import jammed_network
    from rigidpts.nullity import sweep_nullity

    for dphi in (0.003, 0.05):
        net = jammed_network(120, dphi, seed=4)
        sweep = sweep_nullity(net, "all", net.packing.box / 2, "exact")
        below = [r for r in sweep.records[:-1] if r.nullity > 0]
        expected = below[0].size if below else float(net.packing.box.max())
        for method in ("exact", "numeric"):
            r0, at, calls = rt.grid_r0(net, method, None)
            assert r0 == expected and calls <= math.ceil(math.log2(len(sweep.records))) + 1
            assert at == (not below or below[0].wraps)
    assert np.isfinite(expected)


def _tail_table(n, dphi, bias, sizes, y, se, q0=0.9):
    import pandas as pd

    rows = [{"n": n, "dphi": dphi, "pressure": 0.01, "size": float(R), "whole": False,
             "packings": 8, "C": q0 + v, "C_se": s, "eta_bar2": 0.1, "eta_bar2_se": 0.01,
             "connected": v, "connected_se": s}
            for R, v, s in zip(sizes, y, se, strict=True)]
    rows.append({"n": n, "dphi": dphi, "pressure": 0.01, "size": 40.0, "whole": True,
                 "packings": 8, "C": q0, "C_se": 1e-3, "eta_bar2": 0.1, "eta_bar2_se": 0.01,
                 "connected": 0.0, "connected_se": 0.0})
    df = pd.DataFrame(rows)
    if bias != "flat":
        df["bias"] = bias
    return df


def test_biased_tails_tells_a_power_law_from_a_length(tmp_path):
    import pandas as pd

    bt = load("biased_tails")
    rng = np.random.default_rng(3)
    R = np.arange(2.0, 34.0, 2.0)
    se = np.full(R.size, 2e-4)
    power = 0.05 * R**-0.8 + rng.normal(0, 2e-4, R.size)
    length = 0.05 * np.exp(-((R / 6.0) ** 0.9)) + rng.normal(0, 2e-4, R.size)
    plateau = np.where(R < 8, 0.0, 0.05 * R**-0.8)  # below R0 = 8: C = 1, se 0: left out
    _tail_table(900, 0.01, "flat", R, power, se).to_csv(tmp_path / "correlation_N900.csv",
                                                        index=False)
    _tail_table(900, 0.01, "tilt:4", R, length, se).to_csv(
        tmp_path / "correlation_N900_tilt4.csv", index=False)
    _tail_table(900, 0.01, "gauss:1", R, plateau, np.where(R < 8, 0.0, 2e-4)).to_csv(
        tmp_path / "correlation_N900_gauss1.csv", index=False)
    pd.DataFrame({"n": [900, 900], "seed": [1, 2], "dphi": [0.01, 0.01],
                  "R0": [1.5, 2.5]}).to_csv(tmp_path / "r0_per_packing.csv", index=False)
    corr, r0 = bt.load(tmp_path)
    rows = {r["bias"]: r for r in bt.analyse(corr, r0, n_boot=60)}
    assert rows["flat"]["length"] is False and rows["flat"]["delta_aic"] < 0
    assert abs(rows["flat"]["a"] - 0.8) < 4 * rows["flat"]["a_se"]
    assert rows["tilt:4"]["length"] is True
    lo, hi = rows["tilt:4"]["xi_ci"]
    assert lo < 6.0 < hi
    assert rows["gauss:1"]["points"] == int(np.sum(R >= 8))  # the se = 0 plateau is dropped
    assert rows["flat"]["R0"] == 2.0 and rows["flat"]["q0"] == 0.9
    assert rows["tilt:4"]["inside"] is True and rows["flat"]["inside"] is False  # 6 < L/2
    text = bt.markdown(list(rows.values()))
    assert text.count("\n") == 2 + 3 and "| 900 | 0.01 | tilt:4 | tail |" in text
    inner = {r["bias"]: r for r in bt.analyse(corr, r0, n_boot=20, window="inner")}
    assert inner["flat"]["r_max"] <= 20.0 and inner["flat"]["points"] == int(np.sum(R <= 20))


def test_corrections_to_scaling_reads_a_report_table(tmp_path, monkeypatch):
    import pandas as pd

    cs = load("corrections_to_scaling")
    rng = np.random.default_rng(3)
    rows = []
    for seed in range(1, 13):
        g = math.exp(rng.normal(0, 0.02))
        for dphi in (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1):
            P = 0.35 * dphi * g
            rows.append({"n": 100, "seed": seed, "dphi": dphi, "pressure": P,
                         "R0": 1.5 * P**-0.45 * math.exp(rng.normal(0, 0.01)),
                         "at_system": 0.0})
    pd.DataFrame(rows).to_csv(tmp_path / "r0_per_packing.csv", index=False)
    monkeypatch.setattr(cs, "TABLES", {"synthetic": (tmp_path, (100,))})
    assert cs.main(["--n-boot", "30", "--out", str(tmp_path / "out")]) == 0
    (r,) = json.loads((tmp_path / "out" / "corrections.json").read_text())["synthetic"]
    assert r["all"]["nu"] == pytest.approx(0.45, abs=0.01)
    assert r["censored"]["n_censored"] == 0 and len(r["local"]) == 3
    assert (tmp_path / "out" / "nu_eff.png").stat().st_size > 1000
    assert "| synthetic | 100 |" in (tmp_path / "out" / "corrections.md").read_text()


def test_q0_unbiased_summarises_paired_differences():
    q0 = load("q0_unbiased")
    rows = [{"dphi": 0.01, "dn": 10, "C_short": 0.93 + d, "C_long": 0.93, "se_short": 3e-4,
             "se_long": 4e-4, "extended": k == 0, "reliable_short": True}
            for k, d in enumerate((1e-3, 3e-3))]
    rows.append({"dphi": 0.001, "dn": 0, "C_short": 1.0, "C_long": 1.0, "se_short": 0.0,
                 "se_long": 0.0, "extended": False, "reliable_short": True})  # exact: left out
    (s,) = q0.summarise(rows)
    assert s["packings"] == 2 and s["mean_difference"] == pytest.approx(2e-3)
    assert s["se_difference"] == pytest.approx(1e-3)          # sd 1.41e-3 over sqrt(2)
    assert s["max_abs_z"] == pytest.approx(3e-3 / 5e-4) and s["extended"] == 1


def test_connected_correlation_reads_the_per_packing_tables(tmp_path):
    """A synthetic ensemble built as q0_p + (1 - q0_p) exp(-R/R0): the example finds
    the collapse in h against R/R0, the jump at L paired, and writes its three files."""
    import pandas as pd

    cc = load("connected_correlation")
    rng = np.random.default_rng(5)
    corr, r0 = [], []
    L = 20.0
    for seed in range(8):
        for dphi in (0.005, 0.01, 0.02, 0.05):
            P, R0 = 0.3 * dphi, 0.5 * dphi**-0.5
            q0 = 0.6 + 3 * dphi + 0.02 * rng.standard_normal()
            r0.append({"n": 64, "seed": seed, "dphi": dphi, "R0": R0, "at_system": 0.0,
                       "pressure": P, "box_max": L})
            for R in [*range(1, 18), L]:
                C = q0 if R == L else q0 + (1 - q0) * math.exp(-R / R0)
                C += 0.003 * rng.standard_normal()
                corr.append({"n": 64, "seed": seed, "dphi": dphi, "pressure": P,
                             "size": float(R), "box_max": L, "center_index": 0, "C": C,
                             "C_se": 0.003, "eta_bar2": 0.1 * (1 - C) * R, "eta_bar2_se": 0.01,
                             "reliable": True})
    out = tmp_path / "out"
    out.mkdir()
    pd.DataFrame(corr).to_csv(out / cc.CORR, index=False)
    pd.DataFrame(r0).to_csv(out / cc.R0S, index=False)
    assert cc.main(["--n-boot", "20", "--out", str(out)]) == 0
    (r,) = json.loads((out / "connected.json").read_text())
    scores = {s["variant"]: s["chi2"] for s in r["connected"]["collapse"]}
    assert scores["h vs R/R0"] < scores["C vs R/R0"] / 5 and scores["h vs R/R0"] < 5
    for row in r["connected"]["whole_vs_largest"]:
        assert row["R_1"] == 17.0 and row["jump"] == pytest.approx(row["q0"] - row["C_R1"])
    assert len(r["windows"]) == 8
    assert (out / "connected.png").stat().st_size > 1000
    assert "## N = 64 (8 packings)" in (out / "connected.md").read_text()


def test_force_distribution_gives_normalised_densities(tmp_path, monkeypatch):
    """Small whole systems, two contacts each: the umbrella P(x), the plain one and the
    packings' own are densities (each integrates to 1 over the bins), and the tail fit
    reports its exponent or why not."""
    fd = load("force_distribution")
    monkeypatch.setattr(fd, "SYSTEMS", {2: 40, 3: 32})
    monkeypatch.setattr(fd, "LAMBDAS", np.array([0.0, 2.0, 4.0]))
    out = tmp_path / "fd"
    assert fd.main(["--packings", "2", "--contacts", "2", "--steps", "400",
                    "--out", str(out)]) == 0
    data = json.loads((out / "force_distribution.json").read_text())
    width = np.diff(fd.EDGES)
    for s in data["summaries"]:
        for key in ("P", "plain", "own"):
            assert float(np.sum(np.array(s[key]) * width)) == pytest.approx(1.0, abs=1e-9), key
        assert s["packings"] == 2 and s["pairs"] == 4
        assert "a" in s["tail"] and (s["tail"]["reason"] or s["tail"]["a"] > 0)
    assert (out / "force_distribution.png").stat().st_size > 1000


def test_frictional_ensemble_reads_normal_and_tangential_forces_from_unknowns():
    fe = load("frictional_ensemble")
    from rigidpts.network import ContactNetwork
    from tests.conftest import banked_packing
    from tests.grains.frictional_cases import jammed_frictional

    net = ContactNetwork(jammed_frictional(banked_packing(64, 1e-2, 1), seed=5, n_sliding=12))
    contacts = np.arange(net.n_contacts)
    fn, ft = fe.forces_of(net, net.unknown_forces, contacts)
    stick = net.unknown_counts == 2
    assert np.array_equal(fn, net.grains.force(net))
    assert np.array_equal(ft, net.grains.tangential_force(net)[stick])
    two = np.stack([net.unknown_forces, 2 * net.unknown_forces])  # a leading axis is kept
    fn2, ft2 = fe.forces_of(net, two, contacts)
    assert np.array_equal(fn2[1], 2 * fn) and np.array_equal(ft2[1], 2 * ft)
