"""The flat script API of ``import rigidpts``: every name resolves to its home, the import
itself is light, and a script through it computes what the deep imports compute."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import rigidpts

# what the issue asks ``import rigidpts`` to offer, and where each name is defined
DEEP = {
    "generate_packing": "rigidpts.generate.jamming",
    "generate_trajectory": "rigidpts.generate.jamming",
    "load_packing": "rigidpts.packing.io",
    "load_packings": "rigidpts.packing.io",
    "save_packing": "rigidpts.packing.io",
    "Packing": "rigidpts.packing.model",
    "ContactNetwork": "rigidpts.network",
    "build_system": "rigidpts.system",
    "sweep_nullity": "rigidpts.nullity",
    "RegionAnalysis": "rigidpts.analysis",
    "sweep_terms": "rigidpts.analysis",
    "draw_packing": "rigidpts.plotting",
    "Sampler": "rigidpts.sampling",
    "correlate": "rigidpts.sampling",
}
MODULES = ("data", "errors")
HEAVY = ("matplotlib", "numba", "llvmlite", "dask", "distributed", "rigidpts.sampling",
         "rigidpts.study", "rigidpts.plotting", "rigidpts.generate", "rigidpts.scaling",
         "rigidpts.cli")


def fresh_python(code: str) -> str:
    """Run ``code`` in a new interpreter (nothing imported yet); return its stdout."""
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_all_lists_the_script_names():
    assert set(DEEP) | set(MODULES) <= set(rigidpts.__all__)
    assert set(rigidpts.__all__) == set(rigidpts._HOMES) | set(MODULES) | {"__version__"}
    assert len(rigidpts.__all__) == len(set(rigidpts.__all__))
    assert set(rigidpts.__all__) <= set(dir(rigidpts))


@pytest.mark.parametrize("name", rigidpts.__all__)
def test_every_name_in_all_resolves(name):
    assert getattr(rigidpts, name) is not None


@pytest.mark.parametrize(("name", "home"), DEEP.items())
def test_flat_names_are_the_deep_objects(name, home):
    import importlib

    assert getattr(rigidpts, name) is getattr(importlib.import_module(home), name)


def test_modules_and_subpackages():
    import rigidpts.data
    import rigidpts.errors
    import rigidpts.nullity

    assert rigidpts.data is sys.modules["rigidpts.data"]
    assert rigidpts.errors.RigidptsError is sys.modules["rigidpts.errors"].RigidptsError
    assert rigidpts.nullity.sweep_nullity is rigidpts.sweep_nullity
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        rigidpts.no_such_name  # noqa: B018
    assert not hasattr(rigidpts, "_private_thing")


def test_import_rigidpts_is_light():
    """``import rigidpts`` loads no heavy module; the core names load no plotting, sampler,
    study runner or dask either."""
    out = json.loads(fresh_python("""
        import json, sys
        import rigidpts
        bare = sorted(sys.modules)
        rigidpts.Packing, rigidpts.ContactNetwork, rigidpts.load_packing, rigidpts.data
        core = sorted(sys.modules)
        rigidpts.build_system, rigidpts.sweep_nullity, rigidpts.RegionAnalysis
        analysis = sorted(sys.modules)
        print(json.dumps({"bare": bare, "core": core, "analysis": analysis}))
    """))

    def loaded(mods, prefix):
        return [m for m in mods if m == prefix or m.startswith(prefix + ".")]

    for heavy in HEAVY:
        assert not loaded(out["bare"], heavy), heavy
        assert not loaded(out["core"], heavy), heavy
    assert not loaded(out["bare"], "numpy") and not loaded(out["bare"], "scipy")
    assert [m for m in out["bare"] if m.startswith("rigidpts")] == ["rigidpts"]
    for heavy in ("matplotlib", "dask", "distributed", "rigidpts.sampling", "rigidpts.study",
                  "rigidpts.plotting", "rigidpts.generate"):
        assert not loaded(out["analysis"], heavy), heavy


def test_doctest_namespace(doctest_namespace):
    import rigidpts.data

    assert doctest_namespace["np"] is np and doctest_namespace["rigidpts"] is rigidpts
    assert doctest_namespace["Packing"] is rigidpts.Packing
    assert doctest_namespace["ContactNetwork"] is rigidpts.ContactNetwork
    for name in ("overlapping_packing", "overlapping_network", "jammed_packing",
                 "triangular_crystal", "k4_packing"):
        assert doctest_namespace[name] is getattr(rigidpts.data, name)


SCRIPT = """
    import json
    import numpy as np
    import rigidpts

    packing = rigidpts.generate_packing(64, 0.01, seed=3)
    network = rigidpts.ContactNetwork.from_packing(packing)
    L = float(packing.box.max())
    sizes = [*np.arange(1.0, np.ceil(L)), L]
    center = packing.box / 2
    sweep = rigidpts.sweep_nullity(network, sizes, center)
    size = min(sweep.R0 + 2.0, sizes[-2])
    a = rigidpts.RegionAnalysis(network, size, center)
    print(json.dumps({
        "positions": packing.positions.tolist(), "n_contacts": network.n_contacts,
        "sizes": sizes, "nullity": sweep.nullities.tolist(),
        "nominal": sweep.nominal_nullities.tolist(), "R0": sweep.R0,
        "R0_nominal": sweep.R0_nominal, "size": size, "a_nullity": a.nullity,
        "a_nominal": a.nominal_nullity, "terms": a.terms,
    }))
"""


def test_script_through_the_flat_api_matches_the_deep_imports():
    flat = json.loads(fresh_python(SCRIPT))

    from rigidpts.analysis.accounting import RegionAnalysis
    from rigidpts.generate.jamming import generate_packing
    from rigidpts.network import ContactNetwork
    from rigidpts.nullity import sweep_nullity

    packing = generate_packing(64, 0.01, seed=3)
    network = ContactNetwork.from_packing(packing)
    sweep = sweep_nullity(network, flat["sizes"], packing.box / 2)
    a = RegionAnalysis(network, flat["size"], packing.box / 2)

    assert np.array_equal(packing.positions, flat["positions"])   # same packing, bit for bit
    assert network.n_contacts == flat["n_contacts"]
    assert sweep.nullities.tolist() == flat["nullity"]
    assert sweep.nominal_nullities.tolist() == flat["nominal"]
    assert (sweep.R0, sweep.R0_nominal) == (flat["R0"], flat["R0_nominal"])
    assert (a.nullity, a.nominal_nullity, a.terms) == (flat["a_nullity"], flat["a_nominal"],
                                                       flat["terms"])
    # and the physics the numbers must obey: rank A <= 2m, so dn >= n - 2m and R0 <= R0_nom;
    # the terms add up to the correction; the analysis agrees with the sweep at its size
    assert np.all(np.array(flat["nullity"]) >= np.array(flat["nominal"]))
    assert flat["R0"] <= flat["R0_nominal"]
    assert flat["a_nullity"] - flat["a_nominal"] == sum(flat["terms"].values())
    k = flat["sizes"].index(flat["size"])
    assert (flat["nullity"][k], flat["nominal"][k]) == (flat["a_nullity"], flat["a_nominal"])
