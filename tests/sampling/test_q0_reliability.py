"""q0 gets the budget it needs (up to Q0_EXTENSION times the per-region seconds), and an
unreliable q0 or region is named in a ReliabilityWarning (API) or a line on stderr (CLI)."""

from __future__ import annotations

import warnings

import pytest

from rigidpts.cli.main import main
from rigidpts.network import ContactNetwork
from rigidpts.packing import save_packing
from rigidpts.sampling import ReliabilityWarning, correlate
from rigidpts.sampling.correlation import Q0_EXTENSION
from tests.conftest import banked_packing


@pytest.fixture(scope="module")
def packing():

    return banked_packing(100, 0.05, seed=3)


def test_unreliable_q0_warns(packing):
    net = ContactNetwork.from_packing(packing)
    with pytest.warns(ReliabilityWarning, match="q0 of packing 0 is not reliable") as rec:
        sweep = correlate(net, [5.0], steps=40, method="chr", seed=1)
    assert not sweep.q0[0]["reliable"]
    assert not sweep.q0[0]["extended"]  # a budget in steps is a contract: never extended
    assert sweep.q0[0]["steps"] * 4 == sweep.q0[0]["samples"]
    assert any("more steps" in str(w.message) for w in rec)


def test_q0_budget_is_extended_until_reliable(packing):
    """chr on the whole 100-grain system (dn = 41) is not reliable in 0.1 s: the run goes
    on, up to 10 x 0.1 s, and stops once reliable (or says it is not)."""
    net = ContactNetwork.from_packing(packing)
    seconds = 0.1
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ReliabilityWarning)
        sweep = correlate(net, [5.0], seconds=seconds, method="chr", seed=1)
    q = sweep.q0[0]
    assert q["extended"]
    assert seconds < q["seconds"] <= Q0_EXTENSION * seconds + 0.5
    named = [w for w in caught if "q0 of packing 0" in str(w.message)]
    assert q["reliable"] != bool(named)  # reliable, or a warning says it is not
    if named:
        assert "extended budget" in str(named[0].message)


def test_cli_prints_the_warning_on_stderr(packing, tmp_path, capsys):
    path = tmp_path / "p.npz"
    save_packing(path, packing)
    assert main(["correlate", str(path), "--sizes", "5", "--steps", "40", "--method", "chr",
                 "--json"]) == 0
    err = capsys.readouterr().err
    assert "rigidpts correlate: warning: q0 of packing 0 is not reliable" in err


def test_kernel_compilation_is_not_a_region_time(packing, monkeypatch):
    """A cold numba cache compiles the walks inside the first region (about 15 s on 2
    cores, the whole system's q0 run coming first): that one-time cost is not reported as
    the region's seconds (it used to be, and a cold ``rigidpts run`` showed q0 at 25 s)."""
    import time

    import rigidpts.sampling.sampler as sampler_module

    compiled: set[tuple] = set()
    real = sampler_module.load_kernels

    def cold_load(method="chr", rounding="dikin", biased=False):
        if (method, rounding, biased) not in compiled:  # as a first call on a cold cache
            compiled.add((method, rounding, biased))
            time.sleep(1.0)
        real(method, rounding, biased)

    monkeypatch.setattr(sampler_module, "load_kernels", cold_load)
    net = ContactNetwork.from_packing(packing)
    sweep = correlate(net, [5.0], steps=100, method="chr", seed=1)
    assert compiled
    assert sweep.q0[0]["seconds"] < 0.9  # 100 steps of 4 chains on 100 grains: ~0.05 s
    assert all(r.seconds < 0.9 for r in sweep.records)
