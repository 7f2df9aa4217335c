"""What a shape type knows of itself besides its parameters: its closed form and its work.

A shape type (:class:`~graylitho_cad.library.registry.ShapeType`) is declared once, in its
family's file, with :func:`~graylitho_cad.library.registry.shape`. Besides the builder and the
parameter model made from its signature, the declaration may give:

- ``form``: a :class:`ColumnForm`, the exact top view of the solid (its footprint's half-extent,
  its highest point and its top at any points). The scene then evaluates the shape from its
  column heights, without triangles; without a form the shape is meshed and rasterized;
- ``triangles``: about how many triangles its mesh has at a tolerance (the work the mesher and
  rasterizer do when the shape is meshed), which the budget bounds;
- ``limit``: a bound of its own on its parameters that the budget checks before any work;
- for composites, ``members`` (the shapes it holds), ``positions`` (an array's member centres)
  and ``op`` (how a boolean combines its members).

>>> segments(1.0, 0.5)
13.0
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class ColumnForm:
    """The closed form of one shape type, in its own frame (footprint centred on the origin, base
    on z = 0; µm). Every library solid is z-simple: a vertical line through (u, v) meets it in
    one interval [0, top(u, v)]."""

    #: (params) -> (ax, ay): the footprint lies within |u| <= ax, |v| <= ay.
    extent: Callable[[Any], tuple[float, float]]
    #: (params) -> highest z of the shape.
    height: Callable[[Any], float]
    #: (params, u, v) -> top z at each point, NaN outside the footprint.
    top: Callable[[Any, np.ndarray, np.ndarray], np.ndarray]
    #: Optional (params, dx, dy, cos, sin) -> the top of the shape turned by (cos, sin) on the
    #: grid of columns dx and rows dy (1-D, µm from its centre, unturned frame), NaN outside:
    #: for a shape whose turned top is cheaper on rows and columns than point by point.
    turned_grid: Callable[..., np.ndarray] | None = None
    #: The footprint is a disk of radius extent[0] about the origin (its box does not grow when
    #: the shape turns).
    round: bool = False


def rect(u, v, ax: float, ay: float):
    """Whether points (u, v) lie in the rectangle |u| <= ax, |v| <= ay."""
    return (np.abs(u) <= ax) & (np.abs(v) <= ay)


def half_size(p) -> tuple[float, float]:
    """The half-extent of a footprint given as ``size`` [sx, sy, ...]."""
    return p.size[0] / 2, p.size[1] / 2


def segments(radius: float, tolerance: float) -> float:
    """Segments per full turn of a circle of ``radius`` meshed within ``tolerance``."""
    return max(13.0, math.pi * math.sqrt(radius / (2 * tolerance)))
