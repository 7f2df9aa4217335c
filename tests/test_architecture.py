"""The package's import graph: no cycle between modules, none between subpackages, and the stages
in the order the package docstring states.

The graph is read from the source, so every import counts: at module level, inside functions and
under ``TYPE_CHECKING``. ``from P import x`` is an import of the module ``P.x`` when ``x`` is a
module, else of ``P`` itself. The top-level modules (``errors``, ``units``, ...) are nodes of their
own; the package root (``graylitho_cad/__init__.py``) is the facade over everything, which may
import anything and which nothing inside the package imports.

Each check prints what it finds with the file and line of each import, e.g.::

    graylitho_cad/raster/tiles.py:12: raster.tiles imports library.columns, but raster/ may
    import only design, geometry, io and the foundation
"""

from __future__ import annotations

import ast
import re
from collections import deque
from pathlib import Path

import pytest

ROOT = "graylitho_cad"
PACKAGE = Path(__file__).resolve().parent.parent / ROOT

#: The top-level modules every stage shares; they import only each other.
FOUNDATION = ("_version", "errors", "files", "hints", "processors", "progress", "units")
#: The Python API beside the package root (the typed shape constructors): like the root, it may
#: import any stage, and nothing inside the package imports it.
FACADES = ("shapes",)

#: Which subpackage may import which (besides itself and the foundation), in the order the
#: package docstring states: each imports only stages before it, so no two import each other.
MAY_IMPORT: dict[str, set[str]] = {
    "io": set(),
    "library": {"io"},
    "design": {"io", "library"},
    "geometry": {"io", "library", "design"},
    # The rasterizer takes heights or triangles, never a shape's CAD form (library/).
    "raster": {"io", "design", "geometry"},
    "exposure": {"io", "library", "design", "geometry", "raster"},
    "optics": {"io", "library", "design", "geometry", "raster", "exposure"},
    "machines": {"io", "library", "design", "geometry", "raster", "exposure", "optics"},
    "pipeline": {"io", "library", "design", "geometry", "raster", "exposure", "optics",
                 "machines"},
    "measure": {"io", "library", "design", "geometry", "raster", "exposure", "optics",
                "machines", "pipeline"},
    "cli": {"io", "library", "design", "geometry", "raster", "exposure", "optics", "machines",
            "pipeline", "measure"},
}

#: Imports allowed against MAY_IMPORT, each with the reason; delete an entry once its import
#: is gone.
EXCEPTIONS: dict[tuple[str, str], str] = {}

#: One graph: importing module -> {imported module: "file:line" of the first such import}.
Graph = dict[str, dict[str, str]]


def module_names(package: Path, root: str = ROOT) -> dict[str, Path]:
    """Dotted name -> file of every module under ``package`` (a package is its ``__init__``)."""
    found = {}
    for path in sorted(package.rglob("*.py")):
        parts = [root, *path.relative_to(package).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(parts)] = path
    return found


def import_graph(package: Path, root: str = ROOT) -> Graph:
    """The import graph of the package at ``package`` (named ``root``), read from its AST."""
    modules = module_names(package, root)
    graph: Graph = {}
    for name, path in modules.items():
        here = name if path.name == "__init__.py" else name.rpartition(".")[0]
        where = path.relative_to(package.parent).as_posix()
        edges: dict[str, str] = {}
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    up = here.split(".")[:len(here.split(".")) - (node.level - 1)]
                    base = ".".join([*up, *([node.module] if node.module else [])])
                else:
                    base = node.module or ""
                targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                           for alias in node.names]
            else:
                continue
            for target in targets:
                if (target == root or target.startswith(root + ".")) and target != name:
                    edges.setdefault(target, f"{where}:{node.lineno}")
        graph[name] = edges
    return graph


def short(name: str) -> str:
    return name.removeprefix(ROOT + ".")


def find_cycles(graph: Graph) -> list[str]:
    """One cycle of each strongly connected set of nodes, as ``a -> b (file:line) -> a (...)``."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def visit(node: str) -> None:  # Tarjan's strongly connected components
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph.get(node, {})):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(component)

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return [_cycle_text(graph, component) for component in components]


def _cycle_text(graph: Graph, component: set[str]) -> str:
    """The shortest cycle through the first node of a strongly connected component."""
    start = min(component)
    came_from: dict[str, str] = {}
    queue = deque([start])
    while queue:
        node = queue.popleft()
        for nxt in sorted(graph.get(node, {})):
            if nxt == start:
                path = [node]
                while path[-1] != start:
                    path.append(came_from[path[-1]])
                path.reverse()
                steps = [f"{short(b)} ({graph[a][b]})" for a, b in zip(path, [*path[1:], start])]
                return " -> ".join([short(start), *steps])
            if nxt in component and nxt not in came_from and nxt != start:
                came_from[nxt] = node
                queue.append(nxt)
    raise AssertionError(f"no cycle through {start}")  # a component of 2+ nodes has one


def children_graph(graph: Graph, package: str) -> Graph:
    """The graph between the children (modules and subpackages) of ``package``: an import of a
    module under one child from a module under another is an edge between the two children."""
    def child(name: str) -> str | None:
        if not name.startswith(package + "."):
            return None
        return package + "." + name[len(package) + 1:].split(".")[0]

    out: Graph = {}
    for source, edges in graph.items():
        here = child(source)
        if here is None:
            continue
        out.setdefault(here, {})
        for target, where in edges.items():
            there = child(target)
            if there is not None and there != here:
                out[here].setdefault(there, where)
    return out


def packages(graph: Graph) -> list[str]:
    """Every package of the graph: each dotted prefix of a module's name."""
    parts = [name.split(".") for name in graph]
    return sorted({".".join(p[:n]) for p in parts for n in range(1, len(p))})


def stage(name: str) -> str:
    """The stage a module stands in: its subpackage, or a top-level module's own name."""
    return short(name).split(".")[0]


def stage_violations(graph: Graph, may_import: dict[str, set[str]] = MAY_IMPORT,
                     foundation: tuple[str, ...] = FOUNDATION,
                     exceptions: dict[tuple[str, str], str] = EXCEPTIONS) -> list[str]:
    """Every import the stage order forbids, as ``file:line: what, and the rule``."""
    out = []
    for source, edges in sorted(graph.items()):
        if source == ROOT or stage(source) in FACADES:
            continue  # the facades import what they offer
        here = stage(source)
        for target, where in sorted(edges.items()):
            there = stage(target)
            if target == ROOT:
                out.append(f"{where}: {short(source)} imports the package root {ROOT}, which "
                           f"only a user imports; import the module that holds the name")
            elif there in FACADES:
                out.append(f"{where}: {short(source)} imports the Python API {short(target)}, "
                           f"which only a user imports; import the module that holds the name")
            elif there == here or (short(source), short(target)) in exceptions:
                continue
            elif here in foundation:
                if there not in foundation:
                    out.append(f"{where}: {short(source)} imports {short(target)}, but a "
                               f"top-level module may import only the foundation")
            elif here not in may_import:
                out.append(f"{where}: {short(source)} stands in no stage: add {here} to "
                           f"MAY_IMPORT (or FOUNDATION) in {Path(__file__).name}")
            elif there not in foundation and there not in may_import[here]:
                names = [*sorted(may_import[here]), "the foundation"]
                allowed = " and ".join([", ".join(names[:-1]), names[-1]] if names[:-1] else names)
                out.append(f"{where}: {short(source)} imports {short(target)}, but {here}/ may "
                           f"import only {allowed}")
    return out


GRAPH = import_graph(PACKAGE)


def test_no_module_cycle():
    cycles = find_cycles(GRAPH)
    assert not cycles, "modules importing each other:\n" + "\n".join(cycles)


@pytest.mark.parametrize("package", packages(GRAPH))
def test_no_cycle_between_the_parts_of_a_package(package):
    cycles = find_cycles(children_graph(GRAPH, package))
    assert not cycles, f"parts of {package} importing each other:\n" + "\n".join(cycles)


def test_imports_follow_the_stage_order():
    problems = stage_violations(GRAPH)
    assert not problems, "\n".join(problems)


def test_every_import_names_a_module_of_the_package():
    missing = [f"{where}: {short(source)} imports {target}, which is no module"
               for source, edges in GRAPH.items() for target, where in edges.items()
               if target not in GRAPH]
    assert not missing, "\n".join(missing)


def test_the_package_docstring_states_the_same_order():
    import graylitho_cad

    doc = graylitho_cad.__doc__ or ""
    chain = doc.split("::", 1)[1].split("\n\n", 2)[1]
    order = re.findall(r"(\w+)/ \(", chain)
    assert order == list(MAY_IMPORT), (order, list(MAY_IMPORT))
    for position, name in enumerate(order):
        assert MAY_IMPORT[name] <= set(order[:position]), name
    shared = re.search(r"the\s+modules\s+every\s+stage\s+shares:\s+([\w,\s]+)\)", doc)
    assert shared and set(shared[1].replace(",", " ").split()) == set(FOUNDATION), shared
    assert "never a shape's CAD form" in doc  # the rule of raster/ above


def test_the_parts_of_exposure_follow_the_order_its_docstring_states():
    from graylitho_cad import exposure

    order = re.findall(r"(\w+)/ \(", (exposure.__doc__ or "").split("::", 1)[1])
    assert order == ["calibration", "psf", "forward", "halftone", "correction"], order
    rank = {f"{ROOT}.exposure.{name}": position for position, name in enumerate(order)}
    parts = children_graph(GRAPH, f"{ROOT}.exposure")
    later = [f"{where}: {short(source)} imports {short(target)}, a part after it"
             for source, edges in parts.items() if source in rank
             for target, where in edges.items() if rank.get(target, -1) > rank[source]]
    assert not later, "\n".join(later)


def test_planning_a_sweep_neither_rasterizes_nor_writes():
    stages = {stage(target) for target in GRAPH[f"{ROOT}.pipeline.plan_sweep"]}
    assert "raster" not in stages and "io" not in stages, stages


# The checks themselves, on small graphs and a small package written here.

def test_a_cycle_is_found_and_shown_with_its_lines():
    graph = {"graylitho_cad.a": {"graylitho_cad.b": "a.py:3"},
             "graylitho_cad.b": {"graylitho_cad.c": "b.py:5"},
             "graylitho_cad.c": {"graylitho_cad.a": "c.py:7", "graylitho_cad.d": "c.py:8"},
             "graylitho_cad.d": {}}
    assert find_cycles(graph) == ["a -> b (a.py:3) -> c (b.py:5) -> a (c.py:7)"]
    del graph["graylitho_cad.c"]["graylitho_cad.a"]
    assert find_cycles(graph) == []


def test_a_cycle_between_subpackages_without_one_between_modules():
    graph = {"graylitho_cad.x.a": {"graylitho_cad.y.b": "x/a.py:1"},
             "graylitho_cad.y.b": {},
             "graylitho_cad.y.c": {"graylitho_cad.x.d": "y/c.py:2"},
             "graylitho_cad.x.d": {}}
    assert find_cycles(graph) == []
    assert find_cycles(children_graph(graph, "graylitho_cad")) == [
        "x -> y (x/a.py:1) -> x (y/c.py:2)"]
    assert packages(graph) == ["graylitho_cad", "graylitho_cad.x", "graylitho_cad.y"]


def test_each_kind_of_stage_violation_is_named():
    graph = {
        "graylitho_cad.io.tiff": {"graylitho_cad.exposure.levels": "io/tiff.py:4"},
        "graylitho_cad.raster.tiles": {"graylitho_cad.library.columns": "raster/tiles.py:2",
                                       "graylitho_cad.design.canvas": "raster/tiles.py:3",
                                       "graylitho_cad.errors": "raster/tiles.py:1"},
        "graylitho_cad.units": {"graylitho_cad": "units.py:6",
                                "graylitho_cad.errors": "units.py:5"},
        "graylitho_cad.errors": {"graylitho_cad.io.atomic": "errors.py:8"},
        "graylitho_cad.wafers.die": {"graylitho_cad.errors": "wafers/die.py:1"},
        "graylitho_cad": {"graylitho_cad.cli": "__init__.py:1"},
    }
    assert stage_violations(graph) == [
        "errors.py:8: errors imports io.atomic, but a top-level module may import only the "
        "foundation",
        "io/tiff.py:4: io.tiff imports exposure.levels, but io/ may import only the foundation",
        "raster/tiles.py:2: raster.tiles imports library.columns, but raster/ may import only "
        "design, geometry, io and the foundation",
        "units.py:6: units imports the package root graylitho_cad, which only a user imports; "
        "import the module that holds the name",
        "wafers/die.py:1: wafers.die stands in no stage: add wafers to MAY_IMPORT (or "
        "FOUNDATION) in test_architecture.py",
    ]


def test_the_reader_counts_every_kind_of_import(tmp_path):
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    files = {
        "__init__.py": "from .sub import run\n",
        "errors.py": "",
        "sub/__init__.py": "NAME = 1\n",
        "sub/a.py": ("from __future__ import annotations\n"
                     "from typing import TYPE_CHECKING\n"
                     "from .. import errors\n"              # a module: that module
                     "from . import NAME\n"                 # a name: the package
                     "import pkg.sub.b\n"
                     "if TYPE_CHECKING:\n"
                     "    from .c import Thing\n"
                     "def run():\n"
                     "    from ..sub import d\n"
                     "    import numpy\n"),
        "sub/b.py": "from .a import run\n",
        "sub/c.py": "",
        "sub/d.py": "",
    }
    for name, text in files.items():
        (package / name).write_text(text)
    graph = import_graph(package, "pkg")
    assert graph["pkg.sub.a"] == {"pkg.errors": "pkg/sub/a.py:3", "pkg.sub": "pkg/sub/a.py:4",
                                  "pkg.sub.b": "pkg/sub/a.py:5", "pkg.sub.c": "pkg/sub/a.py:7",
                                  "pkg.sub.d": "pkg/sub/a.py:9"}
    assert graph["pkg"] == {"pkg.sub": "pkg/__init__.py:1"}
    assert [c.replace("pkg.", "") for c in find_cycles(graph)] == [
        "sub.a -> sub.b (pkg/sub/a.py:5) -> sub.a (pkg/sub/b.py:1)"]
