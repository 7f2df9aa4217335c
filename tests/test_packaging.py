"""What pip installs is the whole package: every module, every data file, every command.

The tests run against the installed distribution (``python3 -P -m pytest`` keeps the checkout
off the import path), so a folder left out of the package configuration fails here, and under
``CI`` a test checks that ``graylitho_cad`` really was imported from the installed copy.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

import graylitho_cad

REPO = Path(__file__).resolve().parents[1]
SOURCE = REPO / "graylitho_cad"
INSTALLED = Path(graylitho_cad.__file__).resolve().parent


def _source_files() -> list[str]:
    """Files of the source tree that belong in the package, relative to it (no caches)."""
    return sorted(str(p.relative_to(SOURCE)) for p in SOURCE.rglob("*")
                  if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc")


def _installed_files() -> set[str]:
    """Files of the installed distribution inside graylitho_cad/, from its RECORD."""
    files = metadata.files("graylitho-cad") or []
    return {str(Path(*f.parts[1:])) for f in files
            if f.parts and f.parts[0] == "graylitho_cad" and "__pycache__" not in f.parts}


@pytest.mark.skipif(not os.environ.get("CI"), reason="CI tests the installed package")
def test_the_package_under_test_is_the_installed_one():
    assert not INSTALLED.is_relative_to(REPO), (
        f"graylitho_cad was imported from {INSTALLED}, the checkout; run the tests as "
        "`python3 -P -m pytest` after `pip install .` so that they test what users install")
    assert Path(metadata.distribution("graylitho-cad").locate_file(
        "graylitho_cad")).resolve() == INSTALLED
    # The commands the tests start import the same copy.
    code = "import graylitho_cad; print(graylitho_cad.__file__)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO, timeout=60)
    assert Path(done.stdout.strip()).resolve().parent == INSTALLED, done.stderr


def test_every_file_of_the_source_tree_is_installed():
    if SOURCE.resolve() == INSTALLED:
        # An editable install: the installed package is the source tree itself.
        pytest.skip("editable install: graylitho_cad is the checkout")
    missing = [f for f in _source_files() if not (INSTALLED / f).is_file()]
    assert missing == [], f"left out of the installed package: {missing}"
    recorded = _installed_files()
    assert [f for f in _source_files() if f not in recorded] == []


def test_the_bundled_data_files_are_installed():
    from graylitho_cad.exposure.calibration.calibrations import BUNDLED_DIR as calibrations
    from graylitho_cad.machines.profile import BUNDLED_DIR as profiles

    assert calibrations.is_relative_to(INSTALLED) and profiles.is_relative_to(INSTALLED)
    names = {p.name for p in calibrations.iterdir()}
    assert {"illustrative-thick-positive.csv", "illustrative-thick-positive.yaml",
            "illustrative-thick-positive.meta.yaml", "README.md"} <= names
    assert {"smartprint-uv-x10.yaml", "generic-dmd-1080p.yaml",
            "template-direct-laser-writer.yaml",
            "template-maskless-aligner.yaml"} <= {p.name for p in profiles.iterdir()}


def _modules() -> list[str]:
    """Every module of the installed package but ``__main__`` ones, which run when imported."""
    return sorted(m.name for m in pkgutil.walk_packages(graylitho_cad.__path__, "graylitho_cad.")
                  if not m.name.endswith(".__main__"))


def test_every_module_of_the_source_tree_is_installed_and_imports():
    expected = []
    for path in SOURCE.rglob("*.py"):
        parts = path.relative_to(SOURCE).with_suffix("").parts
        parts = parts[:-1] if parts[-1] == "__init__" else parts
        if parts and "__pycache__" not in parts and parts[-1] != "__main__":
            expected.append(".".join(("graylitho_cad",) + parts))
    installed = _modules()
    assert sorted(m for m in expected if m not in installed) == []
    for name in installed:
        importlib.import_module(name)


def test_every_command_is_installed_and_answers_help():
    from graylitho_cad.cli import build_parser

    script = shutil.which("graylitho", path=str(Path(sys.executable).parent)) or \
        shutil.which("graylitho")
    assert script, "the graylitho command is not installed"
    parser = build_parser()
    commands = next(a for a in parser._actions if a.dest == "command").choices
    source = {p.stem for p in (SOURCE / "cli").glob("*.py")  # the modules with a command
              if "\ndef register(" in p.read_text(encoding="utf-8")}
    assert len(source) >= 12 and source <= set(commands), \
        "a cli module's command is not in the parser"
    for name in commands:
        done = subprocess.run([script, name, "--help"], capture_output=True, text=True,
                              timeout=120)
        assert done.returncode == 0 and "usage: graylitho " + name in done.stdout, (
            name, done.stderr)
