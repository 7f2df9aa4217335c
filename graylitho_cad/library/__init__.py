"""The shape library: every registered shape, importable without build123d.

>>> sorted(REGISTRY)[:4]
['array', 'asphere', 'axicon', 'blazed_grating']
"""

from . import arrays, booleans, families, imports, optics, solids, surfaces  # noqa: F401  (registers the shapes)
from .build import build_part
from .node import Shape
from .registry import REGISTRY, Length, Length0, ShapeType, lookup, shape

families.load()  # the families added one file each, after those above

__all__ = ["REGISTRY", "Length", "Length0", "Shape", "ShapeType", "build_part", "lookup", "shape"]
