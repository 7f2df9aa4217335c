"""Height-field surfaces. Each is declared once with a build123d builder (a B-spline top face,
for export and custom booleans) and a mesher that triangulates the closed-form surface directly
within the tolerance, which the scene uses: OCP's mesher needs over 15 s for a 250 µm sinusoid at
0.005 µm."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .form import ColumnForm, half_size, rect
from .mesh import TriMesh, heightfield
from .registry import Coordinate, Length, Params, shape
from .solids import Size2

if TYPE_CHECKING:
    from build123d import Part

#: Period [px, py] in µm; null drops that factor.
Period = tuple[Length | None, Length | None]


def sinusoid_height(u: np.ndarray, v: np.ndarray, *, period, amplitude: float,
                    offset: float) -> np.ndarray:
    """offset + amplitude·sin(2πu/px)·sin(2πv/py), u and v from the footprint's −x, −y corner."""
    px, py = period
    u, v = np.asarray(u, np.float64), np.asarray(v, np.float64)
    fu = np.sin(2 * np.pi * u / px) if px else np.ones_like(u)
    fv = np.sin(2 * np.pi * v / py) if py else np.ones_like(v)
    return offset + amplitude * fu * fv


def _offset(p: Params) -> float:
    return p.amplitude if p.offset is None else p.offset


def _check_sinusoid(p: Params) -> str | None:
    if _offset(p) < p.amplitude:
        return (f"offset={_offset(p):g} must be >= amplitude={p.amplitude:g} "
                f"(the surface would dip below z = 0)")
    return None


def _grid(length: float, period: float | None, phase_step: float) -> np.ndarray:
    if not period:
        return np.array([0.0, length])
    step = phase_step * period / (2 * np.pi)
    return np.linspace(0.0, length, max(2, math.ceil(length / step) + 1))


def _phase_step(period, amplitude: float, tolerance: float) -> float:
    """The largest phase step, radians, whose linear interpolation errs by at most
    ``tolerance`` (see :func:`sinusoid_mesh`)."""
    factors = sum(1 for p in period if p)
    return math.sqrt((4.0 if factors == 2 else 8.0) * tolerance / amplitude)


def _sinusoid_triangles(p, tolerance: float) -> float:
    step = _phase_step(p.period, p.amplitude, tolerance)
    cells = 2.0
    for length, period in zip(p.size, p.period):
        cells *= (length / (step * period / (2 * math.pi)) + 1) if period else 1
    return cells


def _sinusoid_top(p, u, v):
    sx, sy = p.size
    z = sinusoid_height(u + sx / 2, v + sy / 2, period=p.period, amplitude=p.amplitude,
                        offset=_offset(p))
    return np.where(rect(u, v, sx / 2, sy / 2), z, np.nan)


def sinusoid_mesh(*, size, period, amplitude: float, offset: float | None = None,
                  tolerance: float) -> TriMesh:
    """Closed mesh of the sinusoid whose top deviates from the surface by at most ``tolerance``.

    On a grid of equal phase steps h (radians of 2πu/px and 2πv/py), split along one diagonal,
    linear interpolation of amplitude·sin·sin errs by at most amplitude·h²/4 (reached at the
    crests, where the surface is a paraboloid of curvature amplitude), and of a single
    amplitude·sin factor by amplitude·h²/8; h is the largest step within ``tolerance``.
    """
    offset = amplitude if offset is None else offset
    sx, sy = size
    step = _phase_step(period, amplitude, tolerance)
    us, vs = _grid(sx, period[0], step), _grid(sy, period[1], step)
    heights = sinusoid_height(us[:, None], vs[None, :], period=period, amplitude=amplitude,
                              offset=offset)
    return heightfield(us - sx / 2, vs - sy / 2, heights)


@shape(check=_check_sinusoid, mesher=sinusoid_mesh,
       form=ColumnForm(half_size, lambda p: _offset(p) + p.amplitude, _sinusoid_top),
       triangles=_sinusoid_triangles)
def sinusoid(*, size: Size2, period: Period, amplitude: Length,
             offset: Coordinate | None = None) -> Part:
    """Sinusoidal surface: offset + amplitude·sin(2πu/px)·sin(2πv/py) over the footprint.

    size : [sx, sy], > 0
        Footprint, µm.
    period : [px, py], > 0 or null
        Periods along x and y, µm; null drops that factor.
    amplitude : float, > 0
        µm.
    offset : float, >= amplitude
        Mean height, µm; defaults to the amplitude, so the surface just touches z = 0.
    """
    offset = amplitude if offset is None else offset
    sx, sy = size
    us, vs = _grid(sx, period[0], 2 * np.pi / 32), _grid(sy, period[1], 2 * np.pi / 32)
    us, vs = np.linspace(0, sx, max(len(us), 4)), np.linspace(0, sy, max(len(vs), 4))
    heights = sinusoid_height(us[:, None], vs[None, :], period=period, amplitude=amplitude,
                              offset=offset)
    return spline_block(us - sx / 2, vs - sy / 2, heights)


def spline_block(xs: np.ndarray, ys: np.ndarray, heights: np.ndarray) -> Part:
    """build123d solid between z = 0 and the B-spline surface through ``heights`` on the grid
    ``xs`` x ``ys`` (evenly spaced, µm)."""
    from build123d import Edge, Face, Shell, Solid, Vector, Wire
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.GeomAPI import GeomAPI_PointsToBSplineSurface
    from OCP.OCP.collections import Array2_double

    grid = Array2_double(1, len(xs), 1, len(ys))
    for i in range(len(xs)):
        for j in range(len(ys)):
            grid.SetValue(i + 1, j + 1, float(heights[i, j]))
    spline = GeomAPI_PointsToBSplineSurface()
    spline.Interpolate(grid, float(xs[0]), float(xs[1] - xs[0]), float(ys[0]),
                       float(ys[1] - ys[0]))
    top = Face(BRepBuilderAPI_MakeFace(spline.Surface(), 1e-7).Face())
    sides = []
    for edge in top.edges():
        a, b = edge.start_point(), edge.end_point()
        a0, b0 = Vector(a.X, a.Y, 0), Vector(b.X, b.Y, 0)
        sides.append(Face(Wire([edge, Edge.make_line(b, b0), Edge.make_line(b0, a0),
                                Edge.make_line(a0, a)])))
    x0, x1, y0, y1 = float(xs[0]), float(xs[-1]), float(ys[0]), float(ys[-1])
    bottom = Face(Wire.make_polygon([(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0)],
                                    close=True))
    return Solid(Shell([top, *sides, bottom]))
