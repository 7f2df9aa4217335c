"""Shape families added one file each: every module in this folder is imported, in the order of
its name, after the library's own families, so the shapes it declares register.

A family module declares its shapes with :func:`~graylitho_cad.library.registry.shape` and
everything the package needs to know of them in that declaration (see
:mod:`~graylitho_cad.library.form` and ``CONTRIBUTING.md``, "Adding a shape").
"""

from __future__ import annotations

import importlib
import pkgutil


def load() -> list[str]:
    """Import every family module of this folder (sorted by name); return their names."""
    names = sorted(info.name for info in pkgutil.iter_modules(__path__)
                   if not info.name.startswith("_"))
    for name in names:
        importlib.import_module(f"{__name__}.{name}")
    return names
