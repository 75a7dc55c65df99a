"""The package's import structure: no cycles between top-level packages, and the pipeline
order (packing -> network -> generate -> region/system/rank -> ... -> cli).

Every module of ``rigidpts`` is parsed with :mod:`ast` (not imported), so imports inside
functions, under ``if TYPE_CHECKING:``, relative imports and
``importlib.import_module("rigidpts....")`` with a literal name all count. A *unit* is a
top-level module or subpackage of ``rigidpts`` (``packing``, ``network``, ``nullity``, ...);
an import from a module of unit ``U`` of anything in unit ``V != U`` is an edge ``U -> V``.
The package root ``rigidpts/__init__.py`` (the lazy flat API, above everything) is not a
unit; no module may import names from it except ``__version__``.

Inside and across the units the files form no cycle either
(:func:`test_no_import_cycles_between_files`): the nodes are the modules, an import of
``pkg.name`` is an edge to that submodule when it is one, and edges to a package's
``__init__`` (a facade above its submodules) are left out, as above.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import networkx as nx
import pytest

import rigidpts

PACKAGE = Path(rigidpts.__file__).resolve().parent
ROOT = "rigidpts"

# the pipeline: what each early stage may import (transitively), and what must stay above
ALLOWED = {
    "errors": set(),
    "grains": {"errors"},
    "packing": {"errors", "grains"},
    "network": {"packing", "errors", "grains"},
}
GENERATE_FORBIDDEN = {"region", "system", "rank", "analysis", "sampling", "study", "scaling",
                      "plotting", "cli"}
# rigidpts.data (example packings for the docs) sits with the generator, below the analysis
DATA_FORBIDDEN = GENERATE_FORBIDDEN | {"nullity"}


@dataclass(frozen=True)
class Edge:
    """One import statement: from unit ``source`` to unit ``target``."""

    source: str
    target: str
    module: str  # the imported module (dotted)
    where: str  # path:line

    def __str__(self) -> str:
        return f"{self.where}: {self.source} -> {self.target} (imports {self.module})"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def unit_of(module: str) -> str:
    """``rigidpts.a.b`` -> ``a``; the root package -> ``rigidpts``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ROOT


def is_module(dotted: str) -> bool:
    rel = Path(*dotted.split(".")[1:]) if "." in dotted else Path()
    return (PACKAGE / rel).with_suffix(".py").is_file() or (PACKAGE / rel / "__init__.py").is_file()


def imported_modules(tree: ast.AST, module: str, is_package: bool) -> list[tuple[str, int, str]]:
    """Every ``(imported module, line, imported name or "")`` of ``rigidpts`` in ``tree``."""
    package = module if is_package else module.rpartition(".")[0]
    found: list[tuple[str, int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno, "") for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                sub = f"{target}.{a.name}"
                found.append((sub, node.lineno, "") if is_module(sub)
                             else (target, node.lineno, a.name))
        elif (isinstance(node, ast.Call) and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and (getattr(node.func, "attr", None) == "import_module"
                   or getattr(node.func, "id", None) == "import_module")):
            found.append((node.args[0].value, node.lineno, ""))
    return [(m, line, name) for m, line, name in found
            if m == ROOT or m.startswith(ROOT + ".")]


def collect() -> tuple[list[Edge], list[str]]:
    """All unit edges of the package, and every import of a name from the package root."""
    edges: list[Edge] = []
    root_imports: list[str] = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = module_name(path)
        source = unit_of(module)
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        where_base = path.relative_to(PACKAGE.parent).as_posix()
        for target, line, name in imported_modules(tree, module, path.name == "__init__.py"):
            where = f"{where_base}:{line}"
            dest = unit_of(target)
            if dest == ROOT:
                if source != ROOT and name != "__version__":
                    root_imports.append(f"{where}: imports {name or 'rigidpts'} from the root")
                continue
            if source != dest:
                edges.append(Edge(source, dest, target, where))
    return edges, root_imports


@pytest.fixture(scope="module")
def structure() -> tuple[list[Edge], nx.DiGraph]:
    edges, _ = collect()
    graph = nx.DiGraph()
    graph.add_nodes_from(unit_of(module_name(p)) for p in PACKAGE.rglob("*.py"))
    graph.remove_node(ROOT)
    for e in edges:
        if e.source != ROOT:  # the flat API's lazy (TYPE_CHECKING) imports are above all
            graph.add_edge(e.source, e.target)
    return edges, graph


def evidence(edges: list[Edge], pairs) -> str:
    return "\n".join(str(e) for a, b in pairs for e in edges if (e.source, e.target) == (a, b))


def test_the_walker_sees_every_kind_of_import():
    src = (
        "import rigidpts.network\n"
        "from rigidpts.packing.model import Packing\n"
        "from . import fire\n"
        "from ..errors import RegionError\n"
        "import numpy as np\n"
        "def f():\n"
        "    from rigidpts.rank.exact import exact_rank\n"
        "    import importlib\n"
        "    return importlib.import_module('rigidpts.sampling')\n"
        "class C:\n"
        "    def g(self):\n"
        "        from rigidpts import __version__, errors\n"
    )
    found = imported_modules(ast.parse(src), "rigidpts.generate.jamming", is_package=False)
    assert {(m, name) for m, _, name in found} == {
        ("rigidpts.network", ""), ("rigidpts.packing.model", "Packing"),
        ("rigidpts.generate.fire", ""), ("rigidpts.errors", "RegionError"),
        ("rigidpts.rank.exact", "exact_rank"), ("rigidpts.sampling", ""),
        ("rigidpts", "__version__"), ("rigidpts.errors", ""),
    }
    assert unit_of("rigidpts.analysis.matroid") == "analysis" and unit_of("rigidpts") == ROOT


def test_every_module_parses_and_has_edges(structure):
    edges, graph = structure
    assert {"packing", "network", "generate", "nullity", "analysis", "cli"} <= set(graph)
    assert edges, "no imports found: the walker is broken"


def test_no_cycles_between_packages(structure):
    edges, graph = structure
    mutual = sorted({tuple(sorted((a, b))) for a, b in graph.edges if graph.has_edge(b, a)})
    assert not mutual, "packages that import each other:\n" + "\n".join(
        evidence(edges, [(a, b), (b, a)]) for a, b in mutual)
    if not nx.is_directed_acyclic_graph(graph):
        cycle = nx.find_cycle(graph)
        pytest.fail("import cycle " + " -> ".join(a for a, _ in cycle) + f" -> {cycle[0][0]}:\n"
                    + evidence(edges, cycle))


def test_nothing_imports_the_root_facade():
    _, root_imports = collect()
    assert not root_imports, "\n".join(root_imports)


@pytest.mark.parametrize("unit", sorted(ALLOWED))
def test_early_stages_import_only_what_is_below_them(structure, unit):
    edges, graph = structure
    bad = [e for e in edges if e.source == unit and e.target not in ALLOWED[unit]]
    reached = nx.descendants(graph, unit) - ALLOWED[unit]
    assert not bad and not reached, (
        f"{unit} may import only {sorted(ALLOWED[unit]) or 'nothing of rigidpts'};"
        f" it reaches {sorted(reached)}:\n" + "\n".join(map(str, bad)))


@pytest.mark.parametrize(("unit", "forbidden"), [("generate", GENERATE_FORBIDDEN),
                                                 ("data", DATA_FORBIDDEN)])
def test_the_generator_sits_below_the_analysis(structure, unit, forbidden):
    edges, graph = structure
    reached = nx.descendants(graph, unit) & forbidden
    paths = [" -> ".join(nx.shortest_path(graph, unit, t)) for t in sorted(reached)]
    assert not reached, (f"{unit} reaches {sorted(reached)}: " + "; ".join(paths) + "\n"
                         + "\n".join(str(e) for e in edges if e.source == unit
                                     and (e.target in forbidden
                                          or reached & (nx.descendants(graph, e.target)
                                                        | {e.target}))))


def test_nothing_imports_the_cli(structure):
    edges, _ = structure
    bad = [e for e in edges if e.target == "cli"]  # the root facade included
    assert not bad, "only the CLI may import rigidpts.cli:\n" + "\n".join(map(str, bad))


PACKAGES = frozenset(module_name(p) for p in PACKAGE.rglob("__init__.py"))


def file_targets(tree: ast.AST, module: str) -> list[tuple[str, int]]:
    """``(imported module, line)`` of every import of another file of ``rigidpts`` in
    ``tree`` (the source of ``module``, not a package): ``from pkg import name`` lands on
    ``pkg.name`` when that is a module; imports of a package's ``__init__`` are left out."""
    return [(target, line) for target, line, _ in imported_modules(tree, module, False)
            if target not in PACKAGES and target != module and is_module(target)]


def file_graph() -> tuple[nx.DiGraph, dict[tuple[str, str], list[str]]]:
    """The import graph between the package's files (every module but the packages'
    ``__init__``), with each edge's ``path:line`` evidence."""
    graph = nx.DiGraph()
    where: dict[tuple[str, str], list[str]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        module = module_name(path)
        if module in PACKAGES:
            continue
        graph.add_node(module)
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        base = path.relative_to(PACKAGE.parent).as_posix()
        for target, line in file_targets(tree, module):
            graph.add_edge(module, target)
            lines = where.setdefault((module, target), [])
            if f"{base}:{line}" not in lines:  # one line may import several names
                lines.append(f"{base}:{line}")
    return graph, where


def import_cycles(graph: nx.DiGraph) -> list[list[str]]:
    """Every set of files that import each other, directly or round a longer circle (the
    strongly connected components with more than one file), sorted."""
    return sorted(sorted(c) for c in nx.strongly_connected_components(graph) if len(c) > 1)


def test_the_file_walker_lands_on_files():
    src = (
        "from rigidpts.sampling import billiard, Sampler\n"  # a submodule; a name of __init__
        "from . import hmc\n"
        "from .polytope import Polytope\n"
        "import rigidpts.generate\n"  # a package: its __init__
        "import rigidpts.study.store\n"
        "def f():\n"
        "    from rigidpts.packing.model import Packing\n"
        "    from rigidpts.sampling.reflection import BIG\n"
    )
    found = file_targets(ast.parse(src), "rigidpts.sampling.reflection")
    assert sorted({m for m, _ in found}) == [
        "rigidpts.packing.model", "rigidpts.sampling.billiard", "rigidpts.sampling.hmc",
        "rigidpts.sampling.polytope", "rigidpts.study.store"]


def test_import_cycles_finds_every_circle():
    graph = nx.DiGraph([("a", "b"), ("b", "a"), ("c", "d"), ("d", "e"), ("e", "c"),
                        ("e", "f"), ("f", "g"), ("a", "g")])
    assert import_cycles(graph) == [["a", "b"], ["c", "d", "e"]]
    assert import_cycles(nx.DiGraph([("a", "b"), ("b", "c"), ("a", "c")])) == []


def test_no_import_cycles_between_files():
    graph, where = file_graph()
    cycles = import_cycles(graph)
    report = []
    for component in cycles:
        edges = sorted(graph.subgraph(component).edges)
        report.append(" <-> ".join(component) + ":\n    " + "\n    ".join(
            f"{a} -> {b} ({', '.join(where[a, b])})" for a, b in edges))
    assert not cycles, f"{len(cycles)} file-level import cycles:\n" + "\n".join(report)
