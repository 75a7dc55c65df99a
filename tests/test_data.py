"""The example data of :mod:`rigidpts.data`: that each construction is what its docstring
says, bit for bit where the docs and tests build it by hand, and that its physics holds
(force balance, contact numbers, nullities predicted by the lattice's wheels and lines)."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import numpy as np
import pytest

from rigidpts import data
from rigidpts.errors import ParameterError
from rigidpts.network import ContactNetwork
from rigidpts.nullity import METHODS, build_system, nullity, sweep_nullity
from rigidpts.packing import Packing

from .analysis._geometry import A as GEOMETRY_SPACING
from .analysis._geometry import triangular_crystal as geometry_crystal
from .analysis._geometry import wheel_glued_by_determined_contacts
from .conftest import dense_random_packing


def same_packing(p: Packing, q: Packing) -> bool:
    return (np.array_equal(p.positions, q.positions) and np.array_equal(p.radii, q.radii)
            and np.array_equal(p.box, q.box) and p.k == q.k)


def complete_wheels(net: ContactNetwork, interior: set[int]) -> int:
    """Grains with exactly six neighbours, pairwise adjacent around them in a 6-cycle (the
    rim), where every spoke and rim bond has an interior end (is a variable contact)."""
    nbrs: dict[int, set[int]] = {g: set() for g in range(net.packing.n)}
    for u, v in zip(net.i.tolist(), net.j.tolist(), strict=True):
        nbrs[u].add(v)
        nbrs[v].add(u)
    count = 0
    for g, nb in nbrs.items():
        rim = [(u, v) for u in nb for v in nb if u < v and v in nbrs[u]]
        variable = [g in interior or x in interior for x in nb]
        variable += [u in interior or v in interior for u, v in rim]
        if len(nb) == 6 and len(rim) == 6 and all(variable):
            count += 1
    return count


# -- overlapping disks: the docstrings' hand-built packings ---------------------------------

# (n, side, radius, seed) of every packing that the package's docstrings build by hand
DOCSTRING_PACKINGS = [(60, 6, 0.6, 4), (60, 6, 0.6, 5), (60, 6, 0.6, 1), (60, 6, 0.6, 0),
                      (60, 6, 0.6, 2), (70, 7, 0.6, 3), (30, 5, 0.6, 0), (50, 6, 0.6, 0),
                      (10, 8, 0.5, 0)]


@pytest.mark.parametrize(("n", "side", "radius", "seed"), DOCSTRING_PACKINGS)
def test_overlapping_packing_is_the_hand_built_one_bit_for_bit(n, side, radius, seed):
    rng = np.random.default_rng(seed)
    by_hand = Packing(rng.uniform(0, side, (n, 2)), np.full(n, radius), [float(side)] * 2)
    assert same_packing(data.overlapping_packing(n, side, radius, seed), by_hand)
    a = data.overlapping_network(n, side, radius, seed)
    b = ContactNetwork.from_packing(by_hand)
    for name in ("i", "j", "shift", "vector", "rattler"):
        assert np.array_equal(getattr(a, name), getattr(b, name))


def test_bidisperse_construction():
    for args in ((80, 7.5, 11), (60, 8.0, 0)):
        assert same_packing(data.overlapping_bidisperse_packing(*args),
                            dense_random_packing(*args))


def test_overlapping_packings_are_dense_but_not_balanced():
    """Random overlaps at density ~1.7: far above isostatic, and no force balance."""
    net = data.overlapping_network(60, 6, seed=4)
    assert net.n_contacts > net.n_contacts_isostatic
    assert net.residual > 0.1


def test_bad_counts_are_refused():
    for call in (lambda: data.overlapping_packing(1, 5.0), lambda: data.overlapping_packing(2.5, 5),
                 lambda: data.triangular_crystal(8, 5), lambda: data.triangular_crystal(2),
                 lambda: data.hexagonal_patch(0), lambda: data.jittered_lattice(7),
                 lambda: data.triangular_crystal(8, spacing=1.2)):
        with pytest.raises(ParameterError):
            call()


# -- the jammed packing ---------------------------------------------------------------------


def test_jammed_packing_is_mechanically_stable():
    p = data.jammed_packing()
    net = data.jammed_network()
    assert p.n == 100
    assert p.phi == pytest.approx(p.metadata["phi_J"] + p.metadata["dphi"], abs=1e-12)
    # force balance on every non-rattler, relative to the mean contact force
    assert net.residual < 1e-9
    assert np.abs(net.net_force[net.rattler]).max() == 0.0   # rattlers carry no force
    # above isostatic and under positive, isotropic-ish pressure
    assert net.n_contacts >= net.n_contacts_isostatic and net.z > net.z_iso
    assert net.pressure > 0 and net.pressure == pytest.approx(p.metadata["pressure"])
    # rigid on the torus with the box deformations: force rows 2N' - 2, stress rows +3, so
    # the whole system's nullity is n - (2N' + 1), by every method
    whole = build_system(net, p.box.max(), (0.0, 0.0))
    expected = net.n_contacts - (2 * net.n_nonrattlers + 1)
    assert expected == net.n_contacts - net.n_contacts_isostatic - 2 > 0
    assert {m: nullity(whole, m).nullity for m in METHODS} == dict.fromkeys(METHODS, expected)


def test_jammed_packing_is_generated_once_and_safe_to_modify(monkeypatch):
    import rigidpts.generate

    calls = []
    real = rigidpts.generate.generate_packing

    def counting(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(rigidpts.generate, "generate_packing", counting)
    p = data.jammed_packing(24, 0.05, 7)
    q = data.jammed_packing(24, 0.05, 7)
    assert calls == [(24, 0.05, 7)]                       # one generation, two handles
    assert p is not q and same_packing(p, q) and p.metadata == q.metadata
    p.metadata["note"] = "changed"
    assert "note" not in data.jammed_packing(24, 0.05, 7).metadata
    data.jammed_packing(24, 0.05, 8)
    assert len(calls) == 2


# -- crystals -------------------------------------------------------------------------------


def test_crystal_reproduces_the_test_geometry_bit_for_bit():
    h = GEOMETRY_SPACING * np.sqrt(3) / 2
    for nx, ny in ((8, 8), (6, 4)):
        mine = data.triangular_crystal(nx, ny, height=h, origin=(0.1, 0.1))
        assert same_packing(mine, geometry_crystal(nx, ny))


@pytest.mark.parametrize(("k", "ny"), [(4, 4), (6, 6), (5, 8), (8, 8)])
def test_crystal_contacts_and_exact_geometry(k, ny):
    p = data.triangular_crystal(k, ny)
    net = ContactNetwork.from_packing(p)
    assert p.n == k * ny and not net.rattler.any()
    assert net.n_contacts == 3 * p.n and np.all(net.degree == 6)
    # the six contact vectors are exactly the lattice vectors (+-a, 0), (+-a/2, +-h)
    a, h = p.metadata["spacing"], p.metadata["height"]
    assert {tuple(v) for v in np.abs(net.vector).tolist()} == {(a, 0.0), (a / 2, h)}
    # every grain in exact force balance (opposite bonds have equal lengths)
    assert net.residual == 0.0
    assert h == pytest.approx(a * np.sqrt(3) / 2, rel=2e-4)   # equilateral to 1e-4


@pytest.mark.parametrize(("k", "ny"), [(4, 4), (6, 6), (8, 8)])
def test_whole_crystal_nullity_is_n_minus_one(k, ny):
    """On the torus the lattice is rigid (force-row rank 2N - 2) and rigid against the
    three box deformations (rank 2N + 1 with the stress rows): dn = 3N - 2N - 1 = N - 1."""
    p = data.triangular_crystal(k, ny)
    net = ContactNetwork.from_packing(p)
    whole = build_system(net, p.box.max(), (0.0, 0.0))
    assert {m: nullity(whole, m).nullity for m in METHODS} == dict.fromkeys(METHODS, p.n - 1)


def test_crystal_windows_have_one_stress_per_complete_wheel():
    """A triangulated window that does not wrap: every self-stress is a combination of
    independent wheel moves, so dn = the number of complete wheels, by every method."""
    p = data.triangular_crystal(8)
    net = ContactNetwork.from_packing(p)
    for frac in ([0.5, 0.5], [0.3, 0.7]):
        center = p.box * frac + [0.013, 0.021]
        sweep = sweep_nullity(net, [2.0, 3.0, 4.0, 5.0], center)
        for rec in sweep.records:
            system = build_system(net, rec.size, center)
            assert not system.wraps
            wheels = complete_wheels(net, set(system.region.interior.tolist()))
            assert rec.nullity == wheels
            assert nullity(system, "generic").nullity == wheels   # wheel stresses are generic
        assert sweep.R0 <= sweep.R0_nominal


def test_wrapped_crystal_window_has_exact_special_stresses():
    """A window that wraps holds closed straight lattice lines: each balances every grain on
    it, a self-stress of the special geometry that a generic embedding destroys. With exact
    coordinates every method that uses the stored geometry sees them."""
    p = data.triangular_crystal(8)
    net = ContactNetwork.from_packing(p)
    system = build_system(net, 6.0, p.box / 2 + [0.013, 0.021])
    assert system.wraps
    dn = {m: nullity(system, m).nullity for m in METHODS}
    assert dn["exact"] == dn["auto"] == dn["numeric"] > dn["generic"]
    assert not nullity(system, "numeric").ambiguous


# -- patches, wheels, bars, jittered lattices, K4 -------------------------------------------


@pytest.mark.parametrize("rings", [1, 2, 3])
def test_hexagonal_patch_counts(rings):
    p = data.hexagonal_patch(rings)
    net = ContactNetwork.from_packing(p)
    assert p.n == 3 * rings**2 + 3 * rings + 1
    assert net.n_contacts == 9 * rings**2 + 3 * rings and not net.rattler.any()
    system = build_system(net, 2 * rings + 2.0, p.box / 2, check=False)
    assert not system.wraps and system.region.n_interior == p.n
    wheels = complete_wheels(net, set(range(p.n)))
    assert wheels == 3 * rings**2 - 3 * rings + 1          # grains at hex distance < rings
    # triangulated hence rigid: rank 2N - 3, so dn = n - 2N + 3 = the number of wheels
    assert {m: nullity(system, m).nullity for m in METHODS} == dict.fromkeys(METHODS, wheels)


def test_glued_wheel_is_the_test_geometry_and_has_one_stress_per_wheel():
    net, info = data.glued_wheel()
    ref, ref_info = wheel_glued_by_determined_contacts()
    assert same_packing(net.packing, ref.packing) and info == ref_info
    assert not net.rattler.any() and net.n_contacts == 42 + 12 + 3
    system = build_system(net, info["size"], info["center"], check=False)
    assert system.region.n_interior == net.packing.n
    wheels = complete_wheels(net, set(range(net.packing.n)))
    assert wheels == 7 + 1
    assert nullity(system, "exact").nullity == wheels and system.nominal_nullity == 5


@pytest.mark.parametrize("k", [2, 3, 4])
def test_torus_bars(k):
    from rigidpts.rank import generic_rank_pebble, generic_rank_randomized

    from .rank.test_pebble import torus_lattice

    i, j, shift = data.triangular_torus_bars(k)
    for x, y in zip((i, j, shift), torus_lattice(k), strict=True):
        assert np.array_equal(x, y)
    n = k * k
    assert len(i) == 3 * n and np.all(np.bincount(np.r_[i, j], minlength=n) == 6)
    # planar Laman count 2n - 3; periodic with fixed lattice 2n - 2; with stress rows 2n + 1
    assert generic_rank_pebble(n, i, j) == 2 * n - 3
    box = [float(k), float(k)]
    assert generic_rank_randomized(i, j, shift, n, box, seed=0) == 2 * n - 2
    assert generic_rank_randomized(i, j, shift, n, box, stress_rows=True, seed=0) == 2 * n + 1


def test_jittered_lattice():
    from .rank.test_exact import jittered_lattice

    p = data.jittered_lattice()
    assert same_packing(p, jittered_lattice().packing)
    # displacements from the lattice sites are N(0, 0.05^2) per axis
    ii, jj = np.meshgrid(np.arange(30), np.arange(30))
    sites = np.c_[(ii + 0.5 * (jj % 2)).ravel(), (jj * np.sqrt(3) / 2).ravel()]
    d = p.positions - sites
    d -= np.round(d / p.box) * p.box
    assert abs(d.std() / 0.05 - 1) < 0.05 and abs(d.mean()) < 5 * 0.05 / np.sqrt(d.size)


def test_k4_has_one_self_stress():
    p = data.k4_packing()
    by_hand = Packing([[0.5, 0.5], [1.25, 0.5], [0.5, 1.25], [1.25, 1.25]], [0.55] * 4,
                      [4.0, 4.0])                       # as the analysis docstrings build it
    assert same_packing(p, by_hand)
    net = ContactNetwork.from_packing(p)
    assert net.n_contacts == 6 and np.all(net.degree == 3)
    system = build_system(net, 2.0, (0.875, 0.875), check=False)
    assert system.region.n_interior == 4 and not system.wraps
    # 6 bars, generic rank 2 * 4 - 3 = 5: one self-stress
    assert {m: nullity(system, m).nullity for m in METHODS} == dict.fromkeys(METHODS, 1)


@pytest.mark.parametrize("ext", ["npz", "gsd"])
def test_example_packings_can_be_saved(tmp_path, ext):
    from rigidpts.data import hexagonal_patch, jammed_packing, k4_packing, triangular_crystal
    from rigidpts.packing import load_packing, save_packing

    for k, p in enumerate([triangular_crystal(4), hexagonal_patch(1), k4_packing(),
                           jammed_packing(40, 0.05, 2)]):
        path = tmp_path / f"p{k}.{ext}"
        save_packing(path, p)
        assert np.array_equal(load_packing(path).positions, p.positions)


# -- the package: one namespace for disks, spheres and ellipses -----------------------------

KINDS = ("disks", "spheres", "ellipses")


def top_level_bindings(tree: ast.Module) -> list[tuple[str, str]]:
    """``(name, kind)`` for every name a module binds at its top level: ``"def"`` (function
    or class), ``"assign"`` or ``"import"``, imports from ``rigidpts.data`` left out (they
    bind the very objects of the doctest namespace)."""
    found = []
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            found.append((node.name, "def"))
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            found += [(n.id, "assign") for t in targets for n in ast.walk(t)
                      if isinstance(n, ast.Name)]
        elif isinstance(node, ast.Import):
            found += [((a.asname or a.name).partition(".")[0], "import") for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not (
                node.module or "").startswith("rigidpts.data"):
            found += [(a.asname or a.name, "import") for a in node.names]
    return found


def public_definitions(tree: ast.Module) -> set[str]:
    """Names a module defines at its top level without a leading underscore: functions,
    classes and UPPER_CASE constants (its public cases)."""
    return {name for name, kind in top_level_bindings(tree) if not name.startswith("_")
            and (kind == "def" or (kind == "assign" and name.isupper()))}


def shadowing_names(tree: ast.Module) -> set[str]:
    """Names a module binds at its top level that are not an import from ``rigidpts.data``:
    in that module's doctests the doctest namespace would replace them."""
    return {name for name, _ in top_level_bindings(tree)}


def test_the_name_walkers_see_definitions_assignments_and_imports():
    tree = ast.parse("import numpy as np\nfrom x import fcc_motif\nfrom rigidpts.data import"
                     " k4_packing\nA, B = 1, 2\nFCC_CELL: float = 1.0\n_P = 3\nlower = 4\n"
                     "def as_ellipses(): pass\ndef _hidden(): pass\nclass K: pass\n")
    assert public_definitions(tree) == {"A", "B", "FCC_CELL", "as_ellipses", "K"}
    assert shadowing_names(tree) == {"np", "fcc_motif", "A", "B", "FCC_CELL", "_P", "lower",
                                     "as_ellipses", "_hidden", "K"}


@pytest.mark.parametrize("kind", KINDS)
def test_every_public_case_is_reachable_from_the_package(kind):
    """Each module's public definitions are its ``__all__``, and each is the very object
    ``rigidpts.data.<name>``: one import gives the 2D, 3D and ellipse cases."""
    module = importlib.import_module(f"rigidpts.data.{kind}")
    tree = ast.parse(Path(module.__file__).read_text(encoding="utf-8"))
    assert set(module.__all__) == public_definitions(tree)
    for name in module.__all__:
        assert name in data.__all__ and getattr(data, name) is getattr(module, name), name


def test_the_package_namespace_is_the_union_of_its_modules(doctest_namespace):
    modules = [importlib.import_module(f"rigidpts.data.{kind}") for kind in KINDS]
    union = [name for m in modules for name in m.__all__]
    assert len(set(union)) == len(union), "a name is defined by two of the data modules"
    assert sorted(data.__all__) == sorted(union)
    callables = [name for name in union if callable(getattr(data, name))]
    assert {"fcc_motif", "tetrahedral_cage", "ellipse_crystal", "as_ellipses"} <= set(callables)
    for name in callables:                               # every case, in every doctest
        assert doctest_namespace[name] is getattr(data, name), name
    package = Path(data.__file__).resolve().parents[1]
    for old in ("data_3d.py", "data_ellipse.py"):                  # one home for every case
        assert not (package / old).exists(), f"rigidpts/{old} still exists beside rigidpts.data"


def test_no_module_of_the_package_shadows_a_data_name():
    """The claim of ``conftest.py``: the doctest namespace overrides a module's globals, so no
    module outside :mod:`rigidpts.data` may bind a name of ``rigidpts.data.__all__`` (other
    than by importing it from there)."""
    package = Path(data.__file__).resolve().parents[1]
    clashes = []
    for path in sorted(package.rglob("*.py")):
        if path.parent.name == "data" and path.parent.parent == package:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        clashes += [f"{path.relative_to(package.parent)}: {name}"
                    for name in sorted(shadowing_names(tree) & set(data.__all__))]
    assert not clashes, "\n".join(clashes)
