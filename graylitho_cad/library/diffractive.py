"""Diffractive and prismatic elements: Fresnel lenses, axicons, blazed gratings and spiral phase
plates (heights of the relief, µm; one wave is λ / (n − 1))."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Literal

import numpy as np
from pydantic import Field

from ..errors import ShapeError
from .form import ColumnForm, half_size, rect
from .lenses import (
    _CHECK,
    Angle,
    Index,
    _revolved_solid,
    _Values,
    _wave_problem,
    wave_height,
)
from .mesh import TriMesh
from .node import Shape
from .profiles import (
    extruded_mesh,
    piecewise_nodes,
    polar_mesh,
    revolved_mesh,
    segments_for,
)
from .registry import Length, Params, shape
from .solids import Size2, _prism_xz

if TYPE_CHECKING:
    from build123d import Part


# --- Fresnel lens --------------------------------------------------------------------------------

def foldable() -> list[str]:
    """The shapes a Fresnel lens folds: rotationally symmetric sags (those registered with a
    ``sag``)."""
    from .registry import REGISTRY

    return [name for name, spec in REGISTRY.items() if spec.sag is not None]


def lens_sag(node: Shape):
    """(half-aperture a, sag s(r) from the vertex) of a rotationally symmetric lens shape."""
    sag = node.spec.sag
    if sag is None:
        raise ShapeError(f"a Fresnel lens folds a {', '.join(foldable())}, not a {node.type}")
    return sag(node.params)


def fresnel_zones(sag, half: float, zone: float) -> np.ndarray:
    """Radii where s(r) = m · zone, m = 1, 2, ... inside the aperture (bisection), µm."""
    top = float(sag(np.array(half)))
    m = np.arange(1, math.ceil(top / zone - 1e-12))
    target = m * zone
    lo, hi = np.zeros_like(target), np.full_like(target, half)
    for _ in range(80):
        mid = (lo + hi) / 2
        below = sag(mid) < target
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return (lo + hi) / 2


def fresnel_height(sag, zone: float):
    """Folded relief zone − mod(s(r), zone): full height at the vertex, zones of one height."""
    return lambda r: zone - np.mod(sag(np.abs(np.asarray(r, np.float64))), zone)


def _check_fresnel(p: Params) -> str | None:
    problem = _wave_problem(p, "zone_height")
    if problem:
        return problem
    if p.lens.spec.sag is None:
        return f"lens: a Fresnel lens folds a {', '.join(foldable())}, not a {p.lens.type}"
    half, sag = lens_sag(p.lens)
    s = sag(np.linspace(0.0, half, _CHECK))
    if np.any(np.diff(s) < -1e-12):
        return "lens: its sag must rise from the vertex to the rim to be folded into zones"
    zone = _zone(p)
    if s[-1] / zone > 10_000:
        return (f"the lens's sag {s[-1]:.4g} µm makes over 10,000 zones of {zone:.4g} µm; use a "
                f"larger zone_height or a shallower lens")
    return None


def _zone(p) -> float:
    return wave_height(height=p.zone_height, wavelength=p.wavelength,
                       refractive_index=p.refractive_index)


def fresnel_mesh(*, lens: Shape, zone_height: float | None = None,
                 wavelength: float | None = None, refractive_index: float | None = None,
                 tolerance: float) -> TriMesh:
    """Closed mesh of the folded lens: each zone meshed on its own between vertical walls."""
    zone = wave_height(height=zone_height, wavelength=wavelength,
                       refractive_index=refractive_index)
    half, sag = lens_sag(lens)
    breaks = [0.0, *fresnel_zones(sag, half, zone), half]
    r, z = piecewise_nodes(fresnel_height(sag, zone), breaks, tolerance / 2, cluster_end=True)
    return revolved_mesh(r, z, segments_for(r, z, tolerance))


def _fresnel_extent(p):
    half = lens_sag(p.lens)[0]
    return half, half


def _fresnel_columns(p, u, v):
    half, sag = lens_sag(p.lens)
    zone = _zone(p)
    r = np.hypot(u, v)
    return np.where(r <= half, fresnel_height(sag, zone)(np.minimum(r, half)), np.nan)


def _radius(p) -> tuple[float, float]:
    return p.radius, p.radius


@shape(check=_check_fresnel, mesher=fresnel_mesh, lens=True,
       form=ColumnForm(_fresnel_extent, _zone, _fresnel_columns, round=True))
def fresnel(*, lens: Shape, zone_height: Length | None = None, wavelength: Length | None = None,
            refractive_index: Index | None = None) -> Part:
    """Fresnel lens: the sag s(r) of a lens folded into zones, zone − mod(s(r), zone), between
    vertical walls where s(r) is a whole number of zones (full height at the vertex).

    lens : shape
        The lens folded (lens, asphere or axicon, with its type); its aperture is the Fresnel
        lens's.
    zone_height : float, > 0
        Height of a zone, µm; or give wavelength and refractive_index.
    wavelength : float, > 0
        Design wavelength λ, µm; with refractive_index a zone is one wave, λ / (n − 1).
    refractive_index : float, > 1
        Refractive index n of the element at the wavelength.
    """
    from build123d import Compound

    zone = wave_height(height=zone_height, wavelength=wavelength,
                       refractive_index=refractive_index)
    half, sag = lens_sag(lens)
    breaks = [0.0, *fresnel_zones(sag, half, zone), half]
    height = fresnel_height(sag, zone)
    return Compound([_revolved_solid(height, breaks[k + 1], start=breaks[k])
                     for k in range(len(breaks) - 1)])


# --- axicon --------------------------------------------------------------------------------------

def axicon_angle(p) -> float:
    """Base angle α of the cone, degrees: given, or from the deflection β of the thin element,
    sin β = (n − 1) tan α."""
    if p.angle is not None:
        return p.angle
    return math.degrees(math.atan(math.sin(math.radians(p.deflection)) /
                                  (p.refractive_index - 1)))


def _check_axicon(p: Params) -> str | None:
    if (p.angle is None) == (p.deflection is None):
        return "give exactly one of angle or deflection (with refractive_index)"
    if p.deflection is not None and p.refractive_index is None:
        return "deflection needs refractive_index"
    if p.angle is not None and p.refractive_index is not None:
        return "refractive_index goes with deflection, not with angle"
    return None


def _axicon_top(p) -> float:
    return p.radius * math.tan(math.radians(axicon_angle(p)))


def _axicon_columns(p, u, v):
    r = np.hypot(u, v)
    slope = math.tan(math.radians(axicon_angle(p)))
    return np.where(r <= p.radius, slope * (p.radius - r), np.nan)


def _axicon_sag(p):
    slope = math.tan(math.radians(axicon_angle(p)))
    return p.radius, lambda r: slope * np.asarray(r, np.float64)


@shape(check=_check_axicon, lens=True, sag=_axicon_sag,
       form=ColumnForm(_radius, _axicon_top, _axicon_columns, round=True))
def axicon(*, radius: Length, angle: Angle | None = None, deflection: Angle | None = None,
           refractive_index: Index | None = None) -> Part:
    """Axicon: a cone of base angle α, height radius · tan α; given α, or the deflection β of
    a plane wave through the thin element, sin β = (n − 1) tan α.

    radius : float, > 0
        Radius of the footprint, µm.
    angle : float, degrees, > 0 and < 90
        Base angle α between the cone's surface and its base.
    deflection : float, degrees, > 0 and < 90
        Deflection β of the transmitted rays towards the axis, with refractive_index.
    refractive_index : float, > 1
        Refractive index n of the element.
    """
    from build123d import Cone

    from .solids import _bottom

    return Cone(radius, 0.0, _axicon_top(_Values(radius=radius, angle=angle,
                                                 deflection=deflection,
                                                 refractive_index=refractive_index)),
                align=_bottom())


# --- blazed grating ------------------------------------------------------------------------------

Direction = Literal["+x", "-x", "+y", "-y"]
_TURN = {"+x": 0, "+y": 90, "-x": 180, "-y": 270}


def _depth(p) -> float:
    return wave_height(height=p.depth, wavelength=p.wavelength,
                       refractive_index=p.refractive_index, order=p.order)


def _check_grating(p: Params) -> str | None:
    problem = _wave_problem(p, "depth")
    if problem:
        return problem.replace("one wave is", "order · λ / (n − 1) is")
    if p.depth is not None and p.order != 1:
        return "order goes with wavelength and refractive_index, not with depth"
    length = p.size[0] if p.direction in ("+x", "-x") else p.size[1]
    if length / p.period > 100_000:
        return f"{length / p.period:.3g} periods is more than 100,000; use a larger period"
    return None


def grating_profile(length: float, period: float, depth: float,
                    steps: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (u, z) of the sawtooth over u in [0, length]: depth · frac(u / period), or
    depth · floor(steps · frac(u / period)) / steps; a wall is two nodes at one u."""
    us, zs = [], []
    starts = np.arange(0.0, length, period)
    for start in starts:
        stop = min(start + period, length)
        if steps is None:
            us += [start, stop]
            zs += [0.0, depth * (stop - start) / period]
            continue
        for k in range(steps):
            a = start + k * period / steps
            if a >= length:
                break
            b = min(start + (k + 1) * period / steps, length)
            us += [a, b]
            zs += [depth * k / steps] * 2
    return np.array(us), np.array(zs)


def _grating_top(p) -> float:
    length = p.size[0] if p.direction in ("+x", "-x") else p.size[1]
    return float(grating_profile(min(length, p.period), p.period, _depth(p), p.steps)[1].max())


def _turned(mesh: TriMesh, degrees: int) -> TriMesh:
    c, s = round(math.cos(math.radians(degrees))), round(math.sin(math.radians(degrees)))
    v = mesh.vertices
    return TriMesh(np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1],
                                    v[:, 2]]), mesh.triangles)


def blazed_grating_mesh(*, size, period: float, depth: float | None = None,
                        wavelength: float | None = None, refractive_index: float | None = None,
                        order: int = 1, steps: int | None = None, direction: str = "+x",
                        tolerance: float) -> TriMesh:
    """Closed mesh of the grating: the exact sawtooth (or staircase) profile, extruded."""
    along, across = (size[0], size[1]) if direction in ("+x", "-x") else (size[1], size[0])
    u, z = grating_profile(along, period, wave_height(
        height=depth, wavelength=wavelength, refractive_index=refractive_index, order=order),
        steps)
    return _turned(extruded_mesh(u - along / 2, z, across), _TURN[direction])


def _grating_columns(p, u, v):
    """depth · frac(t / period) (or its staircase), t from the edge opposite ``direction``."""
    sx, sy = p.size
    along, half = (u, sx / 2) if p.direction[1] == "x" else (v, sy / 2)
    t = along + half if p.direction[0] == "+" else half - along
    depth = _depth(p)
    rest = np.mod(t, p.period)
    level = rest / p.period
    if p.steps is not None:
        level = np.floor(p.steps * level) / p.steps
    # On a tooth's back wall the column holds the wall up to the previous tooth's top.
    wall = (rest == 0) & (t > 0)
    level = np.where(wall, 1.0 if p.steps is None else (p.steps - 1) / p.steps, level)
    return np.where(rect(u, v, sx / 2, sy / 2), depth * level, np.nan)


@shape(check=_check_grating, mesher=blazed_grating_mesh,
       form=ColumnForm(half_size, _grating_top, _grating_columns))
def blazed_grating(*, size: Size2, period: Length, depth: Length | None = None,
                   wavelength: Length | None = None, refractive_index: Index | None = None,
                   order: Annotated[int, Field(ge=1)] = 1,
                   steps: Annotated[int, Field(ge=2)] | None = None,
                   direction: Direction = "+x") -> Part:
    """Blazed grating: a sawtooth depth · frac(u / period) rising towards `direction` from the
    footprint's opposite edge, with vertical walls; with steps, an N-level staircase
    depth · floor(N frac(u / period)) / N.

    size : [sx, sy], > 0
        Footprint, µm.
    period : float, > 0
        Grating period, µm.
    depth : float, > 0
        Height of one tooth, µm; or give wavelength and refractive_index (and order).
    wavelength : float, > 0
        Design wavelength λ, µm: the depth is order · λ / (n − 1).
    refractive_index : float, > 1
        Refractive index n of the element at the wavelength.
    order : int, >= 1
        Diffraction order blazed for, with wavelength and refractive_index.
    steps : int, >= 2
        Levels per period of a staircase grating (the top step at depth · (N − 1) / N);
        default a continuous sawtooth.
    direction : +x | -x | +y | -y
        The grating vector: the ramps rise towards it and order +1 leaves that way.
    """
    from build123d import Compound, Location

    along, across = (size[0], size[1]) if direction in ("+x", "-x") else (size[1], size[0])
    u, z = grating_profile(along, period, wave_height(
        height=depth, wavelength=wavelength, refractive_index=refractive_index, order=order),
        steps)
    teeth = []
    per_tooth = 2 if steps is None else 2 * steps
    for k in range(0, len(u), per_tooth):
        tu, tz = u[k:k + per_tooth] - along / 2, z[k:k + per_tooth]
        top = [(float(a), float(b)) for a, b in zip(tu, tz)][::-1]
        profile = [(float(tu[0]), 0.0), (float(tu[-1]), 0.0)] + top
        if profile[-1][1] == 0.0:  # the first level of a staircase lies on the bottom
            profile = profile[:-1]
        teeth.append(_prism_xz(_clean(profile), across))
    return Location((0, 0, 0), (0, 0, 1), _TURN[direction]) * Compound(teeth)


def _clean(profile: list[tuple[float, float]]) -> list[tuple[float, float]]:
    from .solids import _drop_repeats

    return _drop_repeats(profile)


# --- spiral phase plate --------------------------------------------------------------------------

def _check_spiral(p: Params) -> str | None:
    if p.charge == 0:
        return "charge must not be 0"
    return _wave_problem(p, "height")


def _plate_height(p) -> float:
    return wave_height(height=p.height, wavelength=p.wavelength,
                       refractive_index=p.refractive_index)


def spiral_height(theta: np.ndarray, *, charge: int, height: float) -> np.ndarray:
    """height · frac(charge · θ / 2π), θ counter-clockwise from +x."""
    return height * np.mod(charge * np.asarray(theta, np.float64) / (2 * np.pi), 1.0)


def spiral_phase_plate_mesh(*, radius: float, charge: int, height: float | None = None,
                            wavelength: float | None = None,
                            refractive_index: float | None = None,
                            tolerance: float) -> TriMesh:
    """Closed mesh of the plate on rays: the height is linear in θ on each sector, constant
    along each ray. Between rays Δθ apart a flat triangle errs by at most b Δθ / 4 near the
    axis (b = H |charge| / 2π, the height per radian) and its rim chord by r Δθ² / 8; rings a
    ratio 1.5 apart keep the triangles across them within b Δθ / 16."""
    h = wave_height(height=height, wavelength=wavelength, refractive_index=refractive_index)
    sectors = abs(charge)
    b = h * sectors / (2 * np.pi)
    step = min(2 * tolerance / b, math.sqrt(4 * tolerance / radius), 2 * np.pi / 16)
    per = max(2, math.ceil(2 * np.pi / sectors / step))
    angle_parts: list[np.ndarray] = []
    height_parts: list[np.ndarray] = []
    for s in range(sectors):
        t = np.linspace(0.0, 1.0, per + 1)
        angle_parts.append(2 * np.pi * (s + t) / sectors)
        height_parts.append(h * (t if charge > 0 else 1.0 - t))
    angles, heights = np.concatenate(angle_parts), np.concatenate(height_parts)
    if len(angles) > 2_000_000:
        raise ShapeError(f"the plate needs over 2,000,000 rays within tolerance={tolerance:g} "
                         f"µm; use a coarser tolerance")
    # Each sector's last ray and the next one's first share an angle: a radial wall (the last
    # ray, at 2π, walls with the first, at 0, across the turn).
    inner = min(radius, tolerance)
    rings = [0.0, *np.geomspace(inner, radius, max(2, math.ceil(
        math.log(radius / inner) / math.log(1.5)) + 1))]
    return polar_mesh(np.array(rings), angles, heights)


def _spiral_columns(p, u, v):
    height = _plate_height(p)
    ramp = spiral_height(np.arctan2(v, u), charge=p.charge, height=height)
    # On a radial wall (and on the axis, where the ramps meet) the column holds the wall.
    ramp = np.where(ramp == 0, height, ramp)
    return np.where(u * u + v * v <= p.radius * p.radius, ramp, np.nan)


@shape(check=_check_spiral, mesher=spiral_phase_plate_mesh,
       form=ColumnForm(_radius, _plate_height, _spiral_columns, round=True))
def spiral_phase_plate(*, radius: Length, charge: int = 1, height: Length | None = None,
                       wavelength: Length | None = None,
                       refractive_index: Index | None = None) -> Part:
    """Spiral phase plate: height · frac(charge · θ / 2π) over a disk, θ counter-clockwise from
    +x; |charge| ramps of one height each, rising counter-clockwise (clockwise for a negative
    charge), with radial walls between them.

    radius : float, > 0
        Radius of the footprint, µm.
    charge : int, not 0
        Topological charge m: the phase winds m waves a turn.
    height : float, > 0
        Height of one ramp, µm; or give wavelength and refractive_index (one wave,
        λ / (n − 1)).
    wavelength : float, > 0
        Design wavelength λ, µm.
    refractive_index : float, > 1
        Refractive index n of the element at the wavelength.
    """
    from build123d import Compound

    h = wave_height(height=height, wavelength=wavelength, refractive_index=refractive_index)
    sectors = abs(charge)
    return Compound([_spiral_sector(radius, h, 2 * np.pi * s / sectors,
                                    2 * np.pi * (s + 1) / sectors, rising=charge > 0)
                     for s in range(sectors)])


def _spiral_sector(radius: float, height: float, start: float, stop: float, *, rising: bool):
    """One ramp of the plate: a helicoid top ruled between the axis and a helix on the rim."""
    from build123d import Edge, Face, Shell, Solid, Wire

    n = 33
    t = np.linspace(0.0, 1.0, n)
    theta = start + (stop - start) * t
    z = height * (t if rising else 1 - t)
    rim = Edge.make_spline([(radius * math.cos(a), radius * math.sin(a), float(b))
                            for a, b in zip(theta, z)])
    axis = Edge.make_line((0, 0, float(z[0])), (0, 0, float(z[-1])))
    top = Face.make_surface_from_curves(axis, rim)
    floor = Edge.make_spline([(radius * math.cos(a), radius * math.sin(a), 0.0) for a in theta])
    p0 = (radius * math.cos(start), radius * math.sin(start))
    p1 = (radius * math.cos(stop), radius * math.sin(stop))
    faces = [top, Face.make_surface_from_curves(floor, rim),
             Face(Wire([floor, Edge.make_line((*p1, 0), (0, 0, 0)),
                        Edge.make_line((0, 0, 0), (*p0, 0))]))]
    for (x, y), zz in ((p0, float(z[0])), (p1, float(z[-1]))):
        if zz > 1e-12:
            faces.append(Face(Wire.make_polygon([(0, 0, 0), (x, y, 0), (x, y, zz), (0, 0, zz)],
                                                close=True)))
    return Solid(Shell(faces))
