"""The package reads as the pipeline: each stage imports only the foundation, the stages before
it and io/; io/ imports only the foundation; nothing imports cli/; no module imports itself back.

Every import is counted, including the ones inside functions.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "graylitho_cad"

#: Foundation first, then the stages in data order; io/ and cli/ stand at the edges.
FOUNDATION = ("units", "errors", "hints", "files", "progress", "processors", "_version")
STAGES = ("library", "design", "geometry", "raster", "exposure", "optics", "machines", "pipeline",
          "measure")
#: The Python API beside the package root (the typed shape constructors): like the root, it may
#: import any stage, and no stage imports it.
FACADES = ("shapes",)


def modules() -> dict[str, Path]:
    """Dotted name (without the package prefix) -> file, for every module of the package."""
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(parts)] = path
    return found


MODULES = modules()


def imports_of(name: str) -> set[tuple[str, str]]:
    """(module imported, name imported from it or '') for every import in the module."""
    path = MODULES[name]
    is_package = path.name == "__init__.py"
    package = name.split(".") if is_package else name.split(".")[:-1]
    package = [p for p in package if p]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("graylitho_cad"):
                    out.add((alias.name.removeprefix("graylitho_cad").lstrip("."), ""))
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                if not (node.module or "").startswith("graylitho_cad"):
                    continue
                base = node.module.removeprefix("graylitho_cad").lstrip(".")
            else:
                up = package[:len(package) - (node.level - 1)] if node.level > 1 else package
                base = ".".join([*up, *([node.module] if node.module else [])])
            for alias in node.names:
                sub = f"{base}.{alias.name}" if base else alias.name
                out.add((sub, "") if sub in MODULES else (base, alias.name))
    return out


def room(name: str) -> str:
    """The room a module stands in: a foundation module's own name, else its subpackage."""
    return name.split(".")[0] if name else ""


def rank(name: str) -> int:
    top = room(name)
    if top in FOUNDATION:
        return 0
    return 1 + STAGES.index(top)


EDGES = {name: imports_of(name) for name in MODULES}


def test_every_module_stands_in_a_known_room():
    rooms = {room(name) for name in MODULES}
    assert rooms <= {"", *FOUNDATION, *STAGES, *FACADES, "io", "cli", "calibrations"}, rooms


def violations(name: str, edges) -> list[str]:
    """Every import of ``edges`` that module ``name`` may not make."""
    here = room(name)
    out = []
    for target, _what in sorted(edges):
        there = room(target)
        if target not in MODULES:
            out.append(f"{name} imports {target}, which is not a module")
        elif there in ("", *FACADES) and here not in ("", *FACADES, "cli"):
            out.append(f"{name} imports the package root" if there == "" else
                       f"{name} imports the Python API {target}")
        elif there == "cli" and here not in ("cli", ""):
            out.append(f"{name} imports the command line {target}")
        elif here in ("", *FACADES, "cli") or there == here:
            continue
        elif here == "io" or here in FOUNDATION:
            if there not in FOUNDATION:
                out.append(f"{name} ({here}) may import only the foundation, not {target}")
        elif there != "io" and rank(there) > rank(here):
            out.append(f"{name} ({here}) imports {target} ({there}), a later stage")
    return out


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_follow_the_pipeline(name):
    assert violations(name, EDGES[name]) == []


def test_planning_a_sweep_neither_rasterizes_nor_writes():
    rooms = {room(target) for target, _ in EDGES["pipeline.plan_sweep"]}
    assert "raster" not in rooms and "io" not in rooms, rooms


def test_no_import_cycle():
    graph = {name: {t for t, _ in EDGES[name] if t != name} for name in MODULES}
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(node: str) -> None:  # Tarjan's strongly connected components
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in graph[node]:
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for name in sorted(graph):
        if name not in index:
            visit(name)
    # A package's __init__ re-exporting its own modules is not a cycle of the code.
    cycles = [c for c in cycles if not all(m == c[0] or m.startswith(c[0] + ".") for m in c)]
    assert cycles == []


def test_the_check_sees_each_kind_of_violation():
    # The walk resolves relative imports: exposure/calibration.py reads the contrast module.
    assert ("exposure.contrast", "") in EDGES["exposure.calibration"]
    assert ("exposure.levels", "gray_dtype") in EDGES["exposure.chip"]
    assert rank("pipeline") > rank("exposure") > rank("raster") > rank("geometry")
    later = violations("exposure.mask", {("pipeline.render_recipe", "render")})
    assert later == ["exposure.mask (exposure) imports pipeline.render_recipe (pipeline), a "
                     "later stage"]
    assert violations("io.tiff", {("exposure.levels", "gray_dtype")}) == [
        "io.tiff (io) may import only the foundation, not exposure.levels"]
    assert violations("design.recipe", {("cli", "main")}) == [
        "design.recipe imports the command line cli"]
    assert violations("units", {("", "__version__")}) == ["units imports the package root"]
    assert violations("design.recipe", {("shapes", "lens")}) == [
        "design.recipe imports the Python API shapes"]
    assert violations("shapes", {("pipeline.render_recipe", "render")}) == []
    assert violations("pipeline.render_recipe", {("exposure.levels", ""), ("io.tiff", "")}) == []
