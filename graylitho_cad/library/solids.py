"""Solid primitives built with build123d: footprint centred on the origin, base on z = 0.

build123d is imported inside each builder, so that listing or validating shapes stays fast.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated

import numpy as np
from pydantic import BeforeValidator, Field

from .form import ColumnForm, half_size, rect, segments
from .registry import Length, Length0, Params, shape

if TYPE_CHECKING:
    from build123d import Part


def _triple(value: object) -> object:
    return (value, value, value) if isinstance(value, (int, float, str)) else value


#: A cube's size: one side for all three, or [sx, sy, sz], µm.
Size3 = Annotated[tuple[Length, Length, Length], BeforeValidator(_triple)]
#: A footprint [sx, sy], µm.
Size2 = tuple[Length, Length]

_BOTTOM = None  # build123d alignment (CENTER, CENTER, MIN), made on first use


def _bottom():
    global _BOTTOM
    if _BOTTOM is None:
        from build123d import Align

        _BOTTOM = (Align.CENTER, Align.CENTER, Align.MIN)
    return _BOTTOM


def _prism_xz(profile: list[tuple[float, float]], width: float) -> Part:
    """Extrude a closed (x, z) profile along y over [-width/2, width/2]."""
    from build123d import Face, Solid, Wire

    wire = Wire.make_polygon([(x, -width / 2, z) for x, z in profile], close=True)
    return Solid.extrude(Face(wire), (0, width, 0))


def _cube_top(p, u, v):
    sx, sy, sz = p.size
    return np.where(rect(u, v, sx / 2, sy / 2), sz, np.nan)


@shape(form=ColumnForm(half_size, lambda p: p.size[2], _cube_top))
def cube(*, size: Size3) -> Part:
    """Rectangular block: sz over the sx by sy footprint.

    size : float or [sx, sy, sz], > 0
        Side lengths, µm (one number makes a cube).
    """
    from build123d import Box

    sx, sy, sz = size
    return Box(sx, sy, sz, align=_bottom())


def _round(p) -> tuple[float, float]:
    return p.radius, p.radius


def _cylinder_top(p, u, v):
    return np.where(np.hypot(u, v) <= p.radius, p.height, np.nan)


def _circle_triangles(p, tolerance: float) -> float:
    return 4 * segments(p.radius, tolerance)


@shape(form=ColumnForm(_round, lambda p: p.height, _cylinder_top, round=True),
       triangles=_circle_triangles)
def cylinder(*, radius: Length, height: Length) -> Part:
    """Right circular cylinder: flat top at height for r <= radius.

    radius : float, > 0
        µm.
    height : float, > 0
        µm.
    """
    from build123d import Cylinder

    return Cylinder(radius, height, align=_bottom())


def _check_cone(p: Params) -> str | None:
    if p.top_radius >= p.radius:
        return f"top_radius={p.top_radius:g} must be < radius={p.radius:g}"
    return None


def _cone_top(p, u, v):
    r = np.hypot(u, v)
    slope = p.height * (p.radius - r) / (p.radius - p.top_radius)
    return np.where(r <= p.radius, np.where(r <= p.top_radius, p.height, slope), np.nan)


@shape(check=_check_cone, form=ColumnForm(_round, lambda p: p.height, _cone_top, round=True),
       triangles=_circle_triangles)
def cone(*, radius: Length, height: Length, top_radius: Length0 = 0.0) -> Part:
    """Right circular cone, or frustum when top_radius > 0: linear from height at top_radius to 0
    at radius.

    radius : float, > 0
        Base radius, µm.
    height : float, > 0
        µm.
    top_radius : float, >= 0 and < radius
        Radius of the flat top, µm; 0 makes a sharp tip.
    """
    from build123d import Cone

    return Cone(radius, top_radius, height, align=_bottom())


def _check_pyramid(p: Params) -> str | None:
    if p.top >= p.base:
        return f"top={p.top:g} must be < base={p.base:g}"
    return None


def _pyramid_top(p, u, v):
    m = np.maximum(np.abs(u), np.abs(v))
    a, t = p.base / 2, p.top / 2
    slope = p.height * (a - m) / (a - t)
    return np.where(m <= a, np.where(m <= t, p.height, slope), np.nan)


@shape(check=_check_pyramid,
       form=ColumnForm(lambda p: (p.base / 2, p.base / 2), lambda p: p.height, _pyramid_top))
def pyramid(*, base: Length, height: Length, top: Length0 = 0.0) -> Part:
    """Square pyramid, or truncated pyramid when top > 0: linear in max(|dx|, |dy|).

    base : float, > 0
        Side of the square base, µm.
    height : float, > 0
        µm.
    top : float, >= 0 and < base
        Side of the flat square top, µm; 0 makes a sharp tip.
    """
    from build123d import Solid, Vertex, Wire

    def square(side: float, z: float) -> Wire:
        a = side / 2
        return Wire.make_polygon([(-a, -a, z), (a, -a, z), (a, a, z), (-a, a, z)], close=True)

    tip = square(top, height) if top > 0 else Vertex(0, 0, height)
    return Solid.make_loft([square(base, 0.0), tip], ruled=True)


def _hemisphere_top(p, u, v):
    r2 = u * u + v * v
    return np.where(r2 <= p.radius * p.radius,
                    np.sqrt(np.maximum(p.radius * p.radius - r2, 0.0)), np.nan)


@shape(form=ColumnForm(_round, lambda p: p.radius, _hemisphere_top, round=True),
       triangles=lambda p, tolerance: segments(p.radius, tolerance) ** 2)
def hemisphere(*, radius: Length) -> Part:
    """Half ball on its flat face: sqrt(radius² − r²).

    radius : float, > 0
        µm; the height is the radius.
    """
    from build123d import Sphere

    return Sphere(radius, arc_size1=0, arc_size2=90, align=_bottom())


def _check_lens(p: Params) -> str | None:
    if p.sag > p.diameter / 2:
        return f"sag={p.sag:g} must be <= diameter/2={p.diameter / 2:g}"
    return None


def lens_radius(diameter: float, sag: float) -> float:
    """Radius of curvature, µm, of a spherical cap of the given diameter and sag."""
    a = diameter / 2
    return (a * a + sag * sag) / (2 * sag)


def _lens_top(p, u, v):
    radius = lens_radius(p.diameter, p.sag)
    a = p.diameter / 2
    r2 = u * u + v * v
    cap = np.sqrt(np.maximum(radius * radius - r2, 0.0)) - (radius - p.sag)
    return np.where(r2 <= a * a, np.maximum(cap, 0.0), np.nan)


def lens_triangles(p, tolerance: float) -> float:
    """About how many triangles the mesh of a spherical lens (diameter, sag) has."""
    return segments(lens_radius(p.diameter, p.sag), tolerance) ** 2


def _lens_sag(p):
    radius = lens_radius(p.diameter, p.sag)
    return p.diameter / 2, lambda r: radius - np.sqrt(np.clip(radius * radius - r * r, 0, None))


@shape(check=_check_lens, lens=True, sag=_lens_sag,
       form=ColumnForm(lambda p: (p.diameter / 2, p.diameter / 2), lambda p: p.sag, _lens_top,
                       round=True),
       triangles=lens_triangles)
def lens(*, diameter: Length, sag: Length) -> Part:
    """Plano-convex microlens: a spherical cap of that diameter and sag (0 < sag <= diameter/2).

    diameter : float, > 0
        Diameter of the footprint, µm.
    sag : float, > 0 and <= diameter/2
        Height of the cap, µm.
    """
    from build123d import Sphere

    radius = lens_radius(diameter, sag)
    start = math.degrees(math.asin((radius - sag) / radius))
    return Sphere(radius, arc_size1=start, arc_size2=90, align=_bottom())


def _ramp_top(p, u, v):
    length, width = p.size
    return np.where(rect(u, v, length / 2, width / 2), p.height * (u + length / 2) / length,
                    np.nan)


@shape(form=ColumnForm(half_size, lambda p: p.height, _ramp_top))
def ramp(*, size: Size2, height: Length) -> Part:
    """Wedge rising linearly along +x from 0 to height.

    size : [length, width], > 0
        Length along x and width along y, µm.
    height : float, > 0
        Height at the +x end, µm.
    """
    length, width = size
    return _prism_xz([(-length / 2, 0), (length / 2, 0), (length / 2, height)], width)


def _check_stairs(p: Params) -> str | None:
    if p.levels is not None:
        if p.steps is not None or p.height is not None:
            return "give either levels or steps and height, not both"
        return None if p.levels else "levels must list at least one height"
    if p.steps is None or p.height is None:
        return "give steps and height (or levels)"
    return None


def stair_levels(*, steps: int | None, height: float | None,
                 levels: tuple[float, ...] | None) -> tuple[float, ...]:
    """Height of each step from −x, µm: height·(k+1)/steps, or the given levels."""
    if levels is not None:
        return tuple(levels)
    assert steps is not None and height is not None, "the check asks for steps and height"
    return tuple(height * (k + 1) / steps for k in range(steps))


#: Most steps of a staircase (its kernel build grows with the square of the steps: 2000 take
#: about 10 s).
MAX_STEPS = 2000


def _stairs_top(p, u, v):
    length, width = p.size
    tops = np.array(stair_levels(steps=p.steps, height=p.height, levels=p.levels))
    tread = length / len(tops)
    k = np.clip(np.floor((u + length / 2) / tread), 0, len(tops) - 1).astype(np.int64)
    return np.where(rect(u, v, length / 2, width / 2), tops[k], np.nan)


def _step_count(p) -> int:
    return len(p.levels) if p.levels else p.steps


def _stairs_limit(p) -> str | None:
    steps = _step_count(p)
    if steps > MAX_STEPS:
        return (f"{steps:,} steps are more than the {MAX_STEPS:,} a staircase may have; use "
                f"fewer steps (or a ramp)")
    return None


@shape(check=_check_stairs,
       form=ColumnForm(half_size, lambda p: max(p.levels) if p.levels else p.height,
                       _stairs_top),
       triangles=lambda p, tolerance: 12.0 * _step_count(p), limit=_stairs_limit)
def stairs(*, size: Size2, steps: Annotated[int, Field(ge=1)] | None = None,
           height: Length | None = None, levels: tuple[Length, ...] | None = None) -> Part:
    """Staircase rising along +x: step k of n (from −x) at height·(k+1)/n, or at levels[k].

    size : [length, width], > 0
        Length along x (split into equal steps) and width along y, µm.
    steps : int, >= 1
        Number of steps, with ``height``.
    height : float, > 0
        Height of the last step, µm.
    levels : list of float, > 0
        Height of each step instead of steps and height, µm.
    """
    length, width = size
    tops = stair_levels(steps=steps, height=height, levels=levels)
    tread = length / len(tops)
    x0 = -length / 2
    profile = [(x0, 0.0), (length / 2, 0.0)]
    for k in reversed(range(len(tops))):
        profile += [(x0 + (k + 1) * tread, tops[k]), (x0 + k * tread, tops[k])]
    return _prism_xz(_drop_repeats(profile), width)


def _drop_repeats(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Remove consecutive duplicates and collinear middle points (equal neighbouring steps)."""
    out: list[tuple[float, float]] = []
    for point in points:
        if out and math.isclose(out[-1][0], point[0]) and math.isclose(out[-1][1], point[1]):
            continue
        out.append(point)
    changed = True
    while changed and len(out) > 3:
        changed = False
        for i in range(len(out)):
            a, b, c = out[i - 1], out[i], out[(i + 1) % len(out)]
            if abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])) < 1e-12:
                del out[i]
                changed = True
                break
    return out
