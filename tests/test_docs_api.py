"""The Python API reference (docs/reference/api.md) lists every public class and function.

Public is what a package's ``__all__`` exports: the package root, the shape library, the
pipeline and optics. The reference lists each where it is defined; the shape constructors have
their own page, generated from the registry as the documentation builds.
"""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ["graylitho_cad", "graylitho_cad.library", "graylitho_cad.pipeline",
            "graylitho_cad.optics"]


def listed() -> set[str]:
    text = (ROOT / "docs" / "reference" / "api.md").read_text(encoding="utf-8")
    return set(re.findall(r"^   (graylitho_cad[\w.]+)$", text, re.M))


@pytest.mark.parametrize("package", PACKAGES)
def test_every_public_class_and_function_is_in_the_reference(package):
    module = importlib.import_module(package)
    names = listed()
    missing = []
    for name in module.__all__:
        obj = getattr(module, name)
        if not (inspect.isclass(obj) or inspect.isfunction(obj)):
            continue  # data (REGISTRY, MODEL, __version__) and type aliases are described in text
        if f"{obj.__module__}.{obj.__qualname__}" not in names:
            missing.append(f"{package}.{name}")
    assert not missing, f"not in docs/reference/api.md: {missing}"


def test_every_listed_name_imports():
    for name in listed():
        module, _, attr = name.rpartition(".")
        assert hasattr(importlib.import_module(module), attr), name
