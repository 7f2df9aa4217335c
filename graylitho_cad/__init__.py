"""graylitho-cad: parametric 3D microstructures to calibrated grayscale lithography masks.

One subpackage a stage; each imports only the stages before it in this chain (and the
modules every stage shares: errors, units, files, hints, progress, processors, _version)::

    io/ (files) -> library/ (shapes) -> design/ (recipe) -> geometry/ (scene)
      -> raster/ (height map) -> exposure/ (depth, gray) -> optics/ (focus, orders)
      -> machines/ (profiles, fields) -> pipeline/ (render, write) -> measure/ (compare)
      -> cli/ (the command line over all of them)

io/ reads and writes the file formats, so every stage may use it; raster/ takes heights or
triangles, never a shape's CAD form. This module is the facade over them all: nothing inside
the package imports it.

>>> from graylitho_cad import Recipe, render, shapes
>>> recipe = Recipe.create(size=(20, 10), pixel=1, max_depth=5, polarity="mold",
...                        shapes=[shapes.cube(size=[4, 4, 5], at=(10, 5))])
>>> render(recipe).mask[5, 8:12].tolist()
[255, 255, 255, 255]
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ._version import __version__

if TYPE_CHECKING:
    # What type checkers and editors see; at run time the names load lazily (``__getattr__``).
    from . import shapes
    from .design.recipe import Recipe, load_recipe
    from .library import Shape
    from .pipeline.halftone_outputs import render_halftone as render_halftone
    from .pipeline.machine_outputs import render_fields as render_fields
    from .pipeline.render_recipe import Rendering, render, write_outputs
    from .pipeline.wafer import render_wafer as render_wafer

__all__ = ["Recipe", "Rendering", "Shape", "load_recipe", "render", "render_fields",
           "render_halftone", "render_wafer", "shapes", "write_outputs", "__version__"]

#: The other kinds of render, importable from here like the names of ``__all__``:
#: ``render_halftone`` (a binary photomask), ``render_fields`` (for a machine, in exposure
#: fields), ``render_wafer`` (a wafer of dies).
KINDS = {"render_halftone": "halftone_outputs", "render_fields": "machine_outputs",
         "render_wafer": "wafer"}


def __dir__() -> list[str]:
    # The public names, for dir(), completion and notebooks (they load lazily).
    return sorted(set(__all__) | set(KINDS) | {"__doc__", "__file__", "__name__", "__path__"})


def __getattr__(name: str) -> Any:
    # Lazy, so that ``graylitho --help`` does not import numba or pydantic.
    if name in ("Recipe", "load_recipe"):
        from .design import recipe

        return getattr(recipe, name)
    if name == "Shape":
        from .library import Shape

        return Shape
    if name == "shapes":  # a submodule: imported by name ("from . import" asks here again)
        import importlib

        return importlib.import_module(f"{__name__}.shapes")
    if name in ("render", "Rendering", "write_outputs"):
        from .pipeline import render_recipe

        return getattr(render_recipe, name)
    if name in KINDS:
        import importlib

        return getattr(importlib.import_module(f".pipeline.{KINDS[name]}", __name__), name)
    raise AttributeError(f"module 'graylitho_cad' has no attribute {name!r}")
