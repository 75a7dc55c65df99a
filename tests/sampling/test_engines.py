"""The registry of walks: capabilities are what the engines accept, ``auto`` and every check
read them, and a new walk is one class and one registration."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rigidpts.cli.main import main
from rigidpts.data import jammed_network
from rigidpts.errors import ParameterError
from rigidpts.packing.io import save_packing
from rigidpts.sampling import Sampler
from rigidpts.sampling._kernels import FaceBias
from rigidpts.sampling.bias import Bias, BiasTerms
from rigidpts.sampling.billiard import AUTO_BILLIARD_FROM
from rigidpts.sampling.budget import METHODS, WALKS, ReliabilityWarning, check_options
from rigidpts.sampling.correlation import correlate
from rigidpts.sampling.engines import (
    ENGINES,
    check_method,
    engine_for,
    method_rounds,
    methods,
    register_engine,
    unregister_engine,
)
from rigidpts.sampling.hit_and_run import HitAndRun
from rigidpts.sampling.polytope import Rounding, prepare_polytope
from tests.sampling._polytopes import box, simplex

ORDERS = (0, 1, 2)
LINEAR = np.array([1.0, 0.0, 0.0])  # a tilt along f1 on the simplex f1 + f2 + f3 = 1


def face_bias(order):
    if order == 0:
        return None
    return FaceBias(LINEAR.copy(), 0.0 if order == 1 else 2.0, np.full(3, 1 / 3))


def sampler_bias(order):
    """A measure of ``order`` on the simplex as explicit terms (none: flat)."""
    if order == 0:
        return None
    return BiasTerms(Bias("tilt", 1.0), LINEAR.copy(), np.full(3, 0.0 if order == 1 else 2.0),
                     np.full(3, 1 / 3), 1.0, 1.0)


@pytest.fixture(scope="module")
def triangle():
    return prepare_polytope(np.ones((1, 3)), [1.0])


@pytest.mark.parametrize("name", list(ENGINES))
@pytest.mark.parametrize("order", ORDERS)
def test_every_engine_takes_exactly_the_measures_it_declares(triangle, name, order):
    cls = ENGINES[name]
    args = (triangle, Rounding.identity(triangle.G), np.zeros(2), [np.random.default_rng(0)])
    if cls.takes(order):
        eng = cls(*args, bias=face_bias(order))
        eng.advance(20, 10)
        assert eng.steps == 20 and np.all(np.isfinite(eng.F))
    else:
        with pytest.raises(ValueError):
            cls(*args, bias=face_bias(order))


@pytest.mark.parametrize("method", WALKS)
@pytest.mark.parametrize("order", ORDERS)
def test_the_sampler_runs_an_engine_of_the_method_that_takes_the_measure(method, order):
    A, b, _, _ = simplex(3)
    takers = [c for c in ENGINES.values() if c.method == method and c.takes(order)]
    if not takers:  # refused at construction, before the polytope is prepared
        with pytest.raises(ParameterError, match=method):
            Sampler.from_arrays(A, b, method=method, bias=sampler_bias(order))
        return
    s = Sampler.from_arrays(A, b, method=method, seed=1, bias=sampler_bias(order))
    assert s._poly is None  # the check above needs no set-up
    r = s.run(steps=200)
    ran = ENGINES[r.method]
    assert ran in takers and ran.method == method and r.requested_method == method
    assert r.to_dict()["method_requested"] == method and r.to_dict()["method"] == ran.name
    assert (r.acceptance is not None) == ran.reports_acceptance


def test_billiard_under_a_linear_bias_is_its_own_engine_hmc():
    assert engine_for("billiard", 50, 0).name == "billiard"
    assert engine_for("billiard", 50, 1).name == "hmc"
    with pytest.raises(ParameterError, match="chr, hit-and-run or random-walk"):
        check_method("billiard", 2)
    A, b, _, _ = box(np.linspace(1.0, 2.0, AUTO_BILLIARD_FROM + 2))  # dn = 8
    tilt = BiasTerms(Bias("tilt", 1.0), np.r_[np.ones(8), np.zeros(8)], np.zeros(16),
                     np.zeros(16), 1.0, 1.0)
    auto = Sampler.from_arrays(A, b, seed=4, bias=tilt).run(steps=300)
    explicit = Sampler.from_arrays(A, b, method="billiard", seed=4, bias=tilt).run(steps=300)
    assert (auto.method, auto.requested_method) == ("hmc", "auto")
    assert (explicit.method, explicit.requested_method) == ("hmc", "billiard")
    assert auto.C.mean == explicit.C.mean and auto.C.se == explicit.C.se  # one engine


def test_auto_follows_the_capabilities_not_the_names():
    # every built-in choice of auto, from the declared auto_from and measures
    for dn in (0, 1, AUTO_BILLIARD_FROM - 1, AUTO_BILLIARD_FROM, 500):
        for order in ORDERS:
            fits = [c for c in ENGINES.values()
                    if c.auto_from is not None and c.auto_from <= dn and c.takes(order)]
            best = max(c.auto_from for c in fits)
            assert engine_for("auto", dn, order) is next(c for c in fits if c.auto_from == best)

    class Mid(HitAndRun):  # flat only, auto from dn = 3: it takes dn 3 .. 5 from chr
        name = method = "mid-dn"
        linear_bias = quadratic_bias = False
        auto_from = 3

    register_engine(Mid)
    try:
        assert engine_for("auto", 2).name == "chr"
        assert engine_for("auto", 4).name == "mid-dn"
        assert engine_for("auto", 4, order=1).name == "chr"  # it takes no bias
        assert engine_for("auto", AUTO_BILLIARD_FROM).name == "billiard"
    finally:
        unregister_engine("mid-dn")
    assert engine_for("auto", 4).name == "chr"


class Lazy(HitAndRun):
    """A dummy walk, declared in one place: hit-and-run's kernel with other capabilities
    (no quadratic bias, no rounding: it starts at f0; records of 5 states at the start) and
    a sampler option it takes (``step``)."""

    name = method = "lazy"
    quadratic_bias = False
    rounds = False
    options = ("step",)

    def __init__(self, poly, rounding, y0, rngs, *, step, **kw):
        super().__init__(poly, rounding, y0, rngs, **kw)
        self.step = step

    @classmethod
    def start_block(cls, dn):
        return 5


def test_a_walk_registered_in_one_place_runs_through_the_sampler():
    assert "lazy" not in methods()
    with pytest.raises(ParameterError, match="unknown method"):
        Sampler.from_arrays(*simplex(3)[:2], method="lazy")
    register_engine(Lazy)
    try:
        assert methods()[-1] == "lazy" and METHODS == methods()[:-1]
        check_options("lazy", 2, 0.3, "dikin", 0.1, "sokal", "C")
        assert not method_rounds("lazy")
        A, b, mean, _ = simplex(3)
        s = Sampler.from_arrays(A, b, method="lazy", seed=3, step=0.3, keep_forces=True)
        r = s.run(steps=20000)
        assert (r.method, r.requested_method) == ("lazy", "lazy")
        assert isinstance(s.engine, Lazy) and s.engine.step == 0.3  # its option, passed on
        assert np.array_equal(s.rounding.T, np.eye(2))  # no rounding: it does not round
        assert r.block_len % 5 == 0  # its starting block (doubled as records merged)
        assert np.all(np.abs(r.forces_mean - mean) < 5 * r.forces_se)  # uniform: E f = 1/3
        with pytest.raises(ParameterError, match="lazy"):  # it declares no quadratic bias
            Sampler.from_arrays(A, b, method="lazy", bias=sampler_bias(2))
    finally:
        unregister_engine("lazy")
    assert "lazy" not in methods()


def test_registration_refuses_bad_engines():
    class Nameless(HitAndRun):
        name = method = "auto"

    class Blind(HitAndRun):
        name = method = "blind"
        flat = linear_bias = quadratic_bias = False

    class Sloppy(HitAndRun):
        name = method = "sloppy"
        rounds = "yes"

    for cls, match in ((HitAndRun, "registered already"), (Nameless, "auto"),
                       (Blind, "no measure"), (Sloppy, "rounds"), (object, "subclass")):
        with pytest.raises(ParameterError, match=match):
            register_engine(cls)
    with pytest.raises(ParameterError, match="no engine"):
        unregister_engine("blind")
    assert list(ENGINES) == ["chr", "hit-and-run", "random-walk", "billiard", "hmc"]


@pytest.fixture(scope="module")
def packing_path(tmp_path_factory):
    net = jammed_network(60, 0.05, seed=1)
    path = tmp_path_factory.mktemp("engines") / "p.npz"
    save_packing(path, net.packing)
    return path, net


def test_cli_and_correlate_name_the_engine_that_ran(packing_path, capsys):
    path, net = packing_path
    assert main(["sample", str(path), "--size", "100", "--steps", "200", "--method",
                 "billiard", "--bias", "tilt:1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["method"], out["method_requested"]) == ("hmc", "billiard")
    assert main(["sample", str(path), "--size", "100", "--steps", "200", "--method",
                 "billiard", "--bias", "gauss:1"]) != 0
    assert "--bias gauss:1" in capsys.readouterr().err
    assert main(["sample", str(path), "--size", "100", "--steps", "200", "--method", "chr",
                 "--step", "0.1"]) != 0  # only random-walk's engine takes the option
    assert "--step applies to --method random-walk only" in capsys.readouterr().err
    whole = net.packing.box.max()
    with pytest.warns(ReliabilityWarning):  # 100 steps: a contract check, not a number
        sweep = correlate(net, [whole], method="billiard", bias="tilt:1", steps=100, q0=False)
    assert sweep.method == "billiard" and {r.method for r in sweep.records} == {"hmc"}
