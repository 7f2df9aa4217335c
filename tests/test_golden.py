"""Golden outputs: the sha256 of every bundled figure recipe's mask, depth map and GDSII file.

A change of code or of a numeric dependency that moves one byte of these files fails here, so it
is seen and explained instead of shipped silently. When a change is intended, regenerate the
hashes (and say why in the commit) with::

    GRAYLITHO_UPDATE_GOLDEN=1 python3 -P -m pytest tests/test_golden.py

The file records the versions of the numeric dependencies the hashes were made with; a failure
names those that differ now.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from importlib import metadata
from pathlib import Path

import pytest

from graylitho_cad.cli import main

REPO = Path(__file__).resolve().parents[1]
GOLDEN = Path(__file__).with_name("data") / "golden.json"
FIGURES = sorted(p.stem for p in (REPO / "shapes").glob("fig*.yaml"))
#: The distributions whose numbers end up in the files.
NUMERIC = ("numpy", "scipy", "numba", "build123d", "cadquery-ocp-novtk", "cadquery-ocp",
           "manifold3d", "tifffile", "gdstk", "pillow")
UPDATE = os.environ.get("GRAYLITHO_UPDATE_GOLDEN") == "1"


def _versions() -> dict[str, str]:
    found = {}
    for name in NUMERIC:
        with contextlib.suppress(metadata.PackageNotFoundError):
            found[name] = metadata.version(name)
    return found


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _render(name: str, folder: Path) -> dict[str, str]:
    recipe = str(REPO / "shapes" / f"{name}.yaml")
    mask, depth, gds = folder / f"{name}.tif", folder / f"{name}-depth.tif", folder / f"{name}.gds"
    assert main(["render", recipe, "-o", str(mask), "--depth", str(depth), "-q"]) == 0
    assert main(["render", recipe, "-o", str(gds), "-q"]) == 0
    return {"mask": _sha256(mask), "depth": _sha256(depth), "gds": _sha256(gds)}


@pytest.fixture(scope="module")
def golden():
    if UPDATE:
        data = {"versions": _versions(), "files": {}}
        yield data
        GOLDEN.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    else:
        yield json.loads(GOLDEN.read_text(encoding="utf-8"))


def test_every_figure_recipe_has_golden_hashes(golden):
    if not UPDATE:
        assert sorted(golden["files"]) == FIGURES


@pytest.mark.parametrize("name", FIGURES)
def test_figure_outputs_are_byte_identical_to_the_golden_ones(name, golden, tmp_path):
    got = _render(name, tmp_path)
    if UPDATE:
        golden["files"][name] = got
        return
    moved = {kind: sha for kind, sha in got.items() if golden["files"][name][kind] != sha}
    now = _versions()
    changed = {k: f"{golden['versions'].get(k)} -> {now.get(k)}"
               for k in sorted(set(now) | set(golden["versions"]))
               if now.get(k) != golden["versions"].get(k)}
    assert not moved, (
        f"{name}: the bytes of {', '.join(sorted(moved))} moved; dependencies changed since the "
        f"hashes were made: {changed or 'none'}. If the change is intended, regenerate with "
        "GRAYLITHO_UPDATE_GOLDEN=1 python3 -P -m pytest tests/test_golden.py")
