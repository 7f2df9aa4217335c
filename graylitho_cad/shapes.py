"""One typed constructor per registered shape, keyword-only, each returning a
:class:`~graylitho_cad.library.node.Shape` validated exactly as ``Shape.of(name, ...)`` is.

>>> from graylitho_cad import shapes
>>> lenses = shapes.lens_array(at=(480, 270), pitch=(40.3, 40.3), count=(20, 10),
...                            lens=shapes.lens(diameter=38, sag=6))
>>> lenses.type, lenses.params.count, lenses.params.lens.params.sag
('lens_array', (20, 10), 6.0)

The constructors are made from the registry when the module is imported (``shapes.pyi``,
generated from the same registry, is what type checkers and editors read), so a shape
registered in :mod:`graylitho_cad.library` has its constructor here the same day. Lengths are
µm, or strings with their unit (``"250 nm"``); every constructor also takes ``at``, ``rotate``
and ``z``.
"""

from __future__ import annotations

from .design.shape_api import constructor
from .library import REGISTRY

__all__ = sorted(REGISTRY)

globals().update({name: constructor(REGISTRY[name]) for name in __all__})


def __dir__() -> list[str]:
    return sorted({*__all__, "__doc__", "__file__", "__name__"})
