"""Micro-optical elements: aspheric and cylindrical lenses, Fresnel lenses, blazed gratings,
axicons, spiral phase plates and diffusers.

Each is declared once with a build123d builder (a revolved or extruded B-spline profile, for
export and custom booleans) and a mesher that places the nodes of the closed-form profile within
the tolerance (:mod:`graylitho_cad.library.profiles`), which the scene uses.

Heights are those of the relief: a lens's vertex is its top and its rim stands on z = 0, so the
height is h(r) = s(a) − s(r), s the sag from the vertex and a the half-aperture.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import Field

from ..errors import ShapeError
from .mesh import TriMesh, heightfield
from .node import Shape
from .profiles import (
    chord_nodes,
    conic_sag,
    extruded_mesh,
    piecewise_nodes,
    polar_mesh,
    revolved_mesh,
    segments_for,
)
from .registry import Length, Length0, Params, shape
from .solids import Size2, _prism_xz, lens_radius
from .surfaces import spline_block

if TYPE_CHECKING:
    from build123d import Part

#: Polynomial coefficients [a_2, a_3, ...] of r⁴, r⁶, ..., µm^(1 − 2i).
Coefficients = tuple[float, ...]
#: Curvature 1/R, 1/µm (0 is flat; negative curves the other way).
Curvature = Annotated[float, Field(allow_inf_nan=False)]
#: Conic constant k (0 sphere, −1 paraboloid, < −1 hyperboloid, > 0 oblate ellipsoid).
Conic = Annotated[float, Field(allow_inf_nan=False)]
#: Refractive index of an element, > 1.
Index = Annotated[float, Field(gt=1, allow_inf_nan=False)]
#: An angle in degrees, strictly between 0 and 90.
Angle = Annotated[float, Field(gt=0, lt=90)]
#: Samples of a profile checked for a height below the rim or an undefined sag.
_CHECK = 2001


# --- sag profiles --------------------------------------------------------------------------------

def curvature_of(p: Params | _Values) -> float:
    """1/R of a profile given by ``radius_of_curvature`` or ``curvature`` (or a circular ``sag``
    over the aperture ``width``)."""
    if getattr(p, "sag", None) is not None:
        return 1.0 / lens_radius(p.size[0], p.sag)
    return 1.0 / p.radius_of_curvature if p.radius_of_curvature is not None else p.curvature


def _sag_fn(p: Params | _Values):
    c, k, coefficients = curvature_of(p), p.conic, tuple(p.coefficients)
    return lambda r: conic_sag(r, curvature=c, conic=k, coefficients=coefficients)


def _profile_problem(p: Params, half: float, what: str) -> str | None:
    """Why the profile of ``p`` cannot be a relief over [0, half], or None."""
    given = [name for name in ("radius_of_curvature", "curvature", "sag")
             if getattr(p, name, None) is not None]
    if len(given) != 1:
        names = " or ".join(n for n in ("sag", "radius_of_curvature", "curvature")
                            if n in type(p).model_fields)
        return f"give exactly one of {names}" + (f" (got {', '.join(given)})" if given else "")
    if getattr(p, "sag", None) is not None:
        if p.sag > half:
            return f"sag={p.sag:g} must be <= {what}/2={half:g}"
        if p.conic or p.coefficients:
            return "sag gives a circular profile: use radius_of_curvature or curvature with " \
                   "conic and coefficients"
        return None
    c, k = curvature_of(p), p.conic
    if (1 + k) * c * c * half * half > 1:
        limit = 1 / (abs(c) * math.sqrt(1 + k))
        return (f"the conic sag is undefined beyond r={limit:.4g} µm, inside {what}/2={half:g} "
                f"µm (1 − (1 + k) c² r² < 0): use a smaller {what}, curvature or conic")
    r = np.linspace(0.0, half, _CHECK)
    height = profile_height(p, half)(r)
    if height[0] <= 0:
        return (f"the profile's vertex is not above its rim (height {height[0]:.4g} µm at r = 0): "
                f"a convex element needs a positive curvature")
    low = int(np.argmin(height))
    if height[low] < -1e-9 * max(1.0, height[0]):
        return (f"the surface dips {-height[low]:.4g} µm below its rim at r={r[low]:.4g} µm; a "
                f"relief cannot go below z = 0")
    return None


def profile_height(p: Params | _Values, half: float):
    """h(r) = s(half) − s(r), µm: the relief of a sag profile whose rim stands on z = 0."""
    sag = _sag_fn(p)
    rim = float(sag(np.array(half)))
    return lambda r: rim - sag(np.abs(np.asarray(r, np.float64)))


def _top(p: Params, half: float) -> float:
    return float(np.max(profile_height(p, half)(np.linspace(0.0, half, _CHECK))))


def _revolved_solid(height, radius: float, *, start: float = 0.0) -> Part:
    """build123d solid of revolution under ``height`` over [start, radius] (a B-spline
    profile; the height just inside each end)."""
    from build123d import Axis, Edge, Face, Solid, Wire

    eps = 1e-12 * max(radius, 1.0)
    r = start + (radius - start) * np.sin(np.linspace(0.0, 1.0, 65) * np.pi / 2)
    z = height(np.clip(r, start + eps, radius - eps))
    edges = [Edge.make_spline([(float(a), 0.0, float(b)) for a, b in zip(r, z)])]
    if z[-1] > 1e-9:
        edges.append(Edge.make_line((radius, 0, float(z[-1])), (radius, 0, 0)))
    edges.append(Edge.make_line((radius, 0, 0), (start, 0, 0)))
    if z[0] > 1e-9:
        edges.append(Edge.make_line((start, 0, 0), (start, 0, float(z[0]))))
    return Solid.revolve(Face(Wire(edges)), 360, Axis.Z)


def _extruded_solid(height, width: float, length: float) -> Part:
    """build123d solid of the profile ``height`` over x in [−width/2, width/2] along y."""
    from build123d import Edge, Face, Solid, Wire

    half = width / 2
    x = half * np.sin(np.linspace(-1.0, 1.0, 129) * np.pi / 2)
    z = height(x)
    y0 = -length / 2
    edges = [Edge.make_spline([(float(a), y0, float(b)) for a, b in zip(x, z)])]
    if z[-1] > 1e-9:
        edges.append(Edge.make_line((half, y0, float(z[-1])), (half, y0, 0)))
    edges.append(Edge.make_line((half, y0, 0), (-half, y0, 0)))
    if z[0] > 1e-9:
        edges.append(Edge.make_line((-half, y0, 0), (-half, y0, float(z[0]))))
    return Solid.extrude(Face(Wire(edges)), (0, length, 0))


# --- asphere -------------------------------------------------------------------------------------

def _check_asphere(p: Params) -> str | None:
    return _profile_problem(p, p.diameter / 2, "diameter")


def asphere_mesh(*, diameter: float, radius_of_curvature: float | None = None,
                 curvature: float | None = None, conic: float = 0.0,
                 coefficients: Coefficients = (), tolerance: float) -> TriMesh:
    """Closed mesh of the asphere: profile nodes within half the tolerance of the sag, and as
    many segments a turn as keep the chords of its circles within the other half."""
    p = _Values(diameter=diameter, radius_of_curvature=radius_of_curvature,
                curvature=curvature, conic=conic, coefficients=coefficients)
    half = diameter / 2
    r, z = chord_nodes(profile_height(p, half), 0.0, half, tolerance / 2, cluster_end=True)
    return revolved_mesh(r, z, segments_for(r, z, tolerance))


@shape(check=_check_asphere, mesher=asphere_mesh,
       top=lambda p: _top(p, p.diameter / 2))
def asphere(*, diameter: Length, radius_of_curvature: Length | None = None,
            curvature: Curvature | None = None, conic: Conic = 0.0,
            coefficients: Coefficients = ()) -> Part:
    """Aspheric plano-convex lens: sag s(r) = c r² / (1 + sqrt(1 − (1 + k) c² r²)) + Σ a_i r^(2i)
    from the vertex, relief s(a) − s(r) over r <= a = diameter/2 (the rim on z = 0).

    diameter : float, > 0
        Diameter of the footprint, µm.
    radius_of_curvature : float, > 0
        Vertex radius R = 1/c, µm; or give ``curvature``.
    curvature : float
        Vertex curvature c, 1/µm, instead of ``radius_of_curvature``.
    conic : float
        Conic constant k: 0 sphere, −1 paraboloid, < −1 hyperboloid, > 0 oblate ellipsoid.
    coefficients : list of float
        [a_2, a_3, ...] of r⁴, r⁶, ... (µm^(1 − 2i), r in µm, sag in µm); default none.
    """
    p = _Values(diameter=diameter, radius_of_curvature=radius_of_curvature,
                curvature=curvature, conic=conic, coefficients=coefficients)
    return _revolved_solid(profile_height(p, diameter / 2), diameter / 2)


# --- cylindrical lens ----------------------------------------------------------------------------

def _check_cylindrical(p: Params) -> str | None:
    return _profile_problem(p, p.size[0] / 2, "width")


def cylindrical_lens_mesh(*, size, sag: float | None = None,
                          radius_of_curvature: float | None = None,
                          curvature: float | None = None, conic: float = 0.0,
                          coefficients: Coefficients = (), tolerance: float) -> TriMesh:
    """Closed mesh of the cylindrical lens: profile nodes within the tolerance, two along y."""
    p = _Values(size=size, sag=sag, radius_of_curvature=radius_of_curvature,
                curvature=curvature, conic=conic, coefficients=coefficients)
    half = size[0] / 2
    height = profile_height(p, half)
    r, z = chord_nodes(height, 0.0, half, tolerance, cluster_end=True)
    x = np.concatenate([-r[:0:-1], r])
    return extruded_mesh(x, np.concatenate([z[:0:-1], z]), size[1])


@shape(check=_check_cylindrical, mesher=cylindrical_lens_mesh,
       top=lambda p: _top(p, p.size[0] / 2))
def cylindrical_lens(*, size: Size2, sag: Length | None = None,
                     radius_of_curvature: Length | None = None,
                     curvature: Curvature | None = None, conic: Conic = 0.0,
                     coefficients: Coefficients = ()) -> Part:
    """Cylindrical lens: the sag of a circular or aspheric profile across x (the rim on z = 0),
    constant along y.

    size : [width, length], > 0
        Aperture across the profile (x) and length along y, µm.
    sag : float, > 0 and <= width/2
        Height of a circular profile, µm; or give ``radius_of_curvature`` or ``curvature``.
    radius_of_curvature : float, > 0
        Vertex radius R = 1/c, µm.
    curvature : float
        Vertex curvature c, 1/µm.
    conic : float
        Conic constant k of the profile (with radius_of_curvature or curvature).
    coefficients : list of float
        [a_2, a_3, ...] of x⁴, x⁶, ... (µm^(1 − 2i)); default none.
    """
    p = _Values(size=size, sag=sag, radius_of_curvature=radius_of_curvature,
                curvature=curvature, conic=conic, coefficients=coefficients)
    return _extruded_solid(profile_height(p, size[0] / 2), size[0], size[1])


class _Values:
    """Parameters as attributes, for the helpers shared by builders, meshers and checks."""

    def __init__(self, **values: Any) -> None:
        self.__dict__.update(values)

    if TYPE_CHECKING:
        def __getattr__(self, name: str) -> Any: ...


# --- one wave of height --------------------------------------------------------------------------

def wave_height(*, height: float | None, wavelength: float | None,
                refractive_index: float | None, order: int = 1) -> float:
    """The height given, or ``order`` waves: order · λ / (n − 1), µm."""
    if height is not None:
        return height
    assert wavelength is not None and refractive_index is not None, "the check asks for both"
    return order * wavelength / (refractive_index - 1)


def _wave_problem(p: Params, name: str) -> str | None:
    given = getattr(p, name) is not None
    optical = [p.wavelength is not None, p.refractive_index is not None]
    if given and any(optical):
        return f"give {name} or wavelength and refractive_index, not both"
    if not given and not all(optical):
        return f"give {name}, or wavelength and refractive_index (one wave is λ / (n − 1))"
    return None


# --- Fresnel lens --------------------------------------------------------------------------------

#: Shapes a Fresnel lens folds: rotationally symmetric sags.
FOLDABLE = ("lens", "asphere", "axicon")


def lens_sag(node: Shape):
    """(half-aperture a, sag s(r) from the vertex) of a rotationally symmetric lens shape."""
    p = node.params
    if node.type == "lens":
        radius = lens_radius(p.diameter, p.sag)
        return p.diameter / 2, lambda r: radius - np.sqrt(np.clip(radius * radius - r * r, 0,
                                                                   None))
    if node.type == "asphere":
        return p.diameter / 2, _sag_fn(p)
    if node.type == "axicon":
        slope = math.tan(math.radians(axicon_angle(p)))
        return p.radius, lambda r: slope * np.asarray(r, np.float64)
    raise ShapeError(f"a Fresnel lens folds a {', '.join(FOLDABLE)}, not a {node.type}")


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
    if p.lens.type not in FOLDABLE:
        return f"lens: a Fresnel lens folds a {', '.join(FOLDABLE)}, not a {p.lens.type}"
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


@shape(check=_check_fresnel, mesher=fresnel_mesh, top=_zone)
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


@shape(check=_check_axicon, top=_axicon_top)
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


@shape(check=_check_grating, mesher=blazed_grating_mesh, top=_grating_top)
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


@shape(check=_check_spiral, mesher=spiral_phase_plate_mesh, top=_plate_height)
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


# --- diffuser ------------------------------------------------------------------------------------

#: Cosine modes of a diffuser's random surface.
DIFFUSER_MODES = 256


def diffuser_modes(*, seed: int, correlation_length: float,
                   count: int = DIFFUSER_MODES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(kx, ky, phase) of the diffuser's cosines, from the seed alone.

    Wave vectors are Gaussian with standard deviation √2 / ℓ per component, so that the
    surface's autocorrelation is exp(−d² / ℓ²); phases uniform in [0, 2π). The numbers come
    from PCG64's raw 64-bit stream (stable across numpy versions and machines) through
    Box-Muller, not from numpy's distribution methods.
    """
    raw = np.random.PCG64(seed).random_raw(3 * count)
    u = (raw >> np.uint64(11)).astype(np.float64) * 2.0 ** -53
    u1, u2, u3 = u[:count], u[count:2 * count], u[2 * count:]
    radius = np.sqrt(-2.0 * np.log1p(-u1)) * math.sqrt(2.0) / correlation_length
    return radius * np.cos(2 * np.pi * u2), radius * np.sin(2 * np.pi * u2), 2 * np.pi * u3


def diffuser_height(x: np.ndarray, y: np.ndarray, *, rms: float, correlation_length: float,
                    seed: int, offset: float | None = None,
                    modes: int = DIFFUSER_MODES) -> np.ndarray:
    """offset + rms · √(2 / M) Σ cos(kx_i x + ky_i y + φ_i), x and y from the footprint's
    centre, µm."""
    kx, ky, phase = diffuser_modes(seed=seed, correlation_length=correlation_length,
                                   count=modes)
    x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
    out = np.zeros(x.shape)
    flat_x, flat_y, flat = x.ravel(), y.ravel(), out.reshape(-1)
    chunk = max(1, 4_000_000 // len(kx))
    for i in range(0, flat.size, chunk):
        arg = flat_x[i:i + chunk, None] * kx + flat_y[i:i + chunk, None] * ky + phase
        flat[i:i + chunk] = np.cos(arg).sum(axis=1)
    return _diffuser_offset(rms, offset) + rms * math.sqrt(2 / len(kx)) * out


def _diffuser_offset(rms: float, offset: float | None) -> float:
    return 4 * rms if offset is None else offset


def _diffuser_grid(size, correlation_length: float, step: float):
    sx, sy = size
    xs = np.linspace(-sx / 2, sx / 2, max(2, math.ceil(sx / step) + 1))
    ys = np.linspace(-sy / 2, sy / 2, max(2, math.ceil(sy / step) + 1))
    return xs, ys


def _diffuser_curvature(rms: float, correlation_length: float, seed: int, size,
                        modes: int) -> float:
    """Largest second derivative of the surface, 1/µm, sampled every ℓ / 8 (times 1.25)."""
    kx, ky, phase = diffuser_modes(seed=seed, correlation_length=correlation_length,
                                   count=modes)
    xs, ys = _diffuser_grid(size, correlation_length, correlation_length / 8)
    x, y = (a.ravel() for a in np.meshgrid(xs, ys, indexing="ij"))
    worst = 0.0
    for i in range(0, len(x), 8192):
        c = np.cos(x[i:i + 8192, None] * kx + y[i:i + 8192, None] * ky + phase)
        hxx, hyy, hxy = (c * kx * kx).sum(1), (c * ky * ky).sum(1), (c * kx * ky).sum(1)
        eig = np.abs((hxx + hyy) / 2) + np.sqrt(((hxx - hyy) / 2) ** 2 + hxy ** 2)
        worst = max(worst, float(eig.max()))
    return 1.25 * rms * math.sqrt(2 / len(kx)) * worst


def _check_diffuser(p: Params) -> str | None:
    if p.size[0] * p.size[1] / p.correlation_length ** 2 > 4e6:
        return (f"a {p.size[0]:g} x {p.size[1]:g} µm diffuser of correlation_length="
                f"{p.correlation_length:g} µm holds over 4·10⁶ correlation cells; use a larger "
                f"correlation_length or tile a smaller one with array")
    xs, ys = _diffuser_grid(p.size, p.correlation_length, p.correlation_length / 8)
    h = diffuser_height(xs[:, None], ys[None, :], rms=p.rms,
                        correlation_length=p.correlation_length, seed=p.seed, offset=p.offset,
                        modes=p.modes)
    if h.min() < 0:
        return (f"the surface dips {-h.min():.3g} µm below z = 0 with offset="
                f"{_diffuser_offset(p.rms, p.offset):g} µm; raise offset")
    return None


def _diffuser_top(p) -> float:
    xs, ys = _diffuser_grid(p.size, p.correlation_length, p.correlation_length / 16)
    h = diffuser_height(xs[:, None], ys[None, :], rms=p.rms,
                        correlation_length=p.correlation_length, seed=p.seed, offset=p.offset,
                        modes=p.modes)
    return float(h.max())


def diffuser_mesh(*, size, rms: float, correlation_length: float, seed: int = 0,
                  offset: float | None = None, modes: int = DIFFUSER_MODES,
                  tolerance: float) -> TriMesh:
    """Closed mesh of the diffuser on a square grid: a cell split along its diagonal errs by at
    most κ h² / 4 (κ the largest second derivative), h the largest step within the
    tolerance."""
    kappa = _diffuser_curvature(rms, correlation_length, seed, size, modes)
    step = min(math.sqrt(4 * tolerance / kappa), correlation_length / 4)
    xs, ys = _diffuser_grid(size, correlation_length, step)
    if len(xs) * len(ys) > 10_000_000:
        raise ShapeError(f"the diffuser needs {len(xs) * len(ys):.3g} grid nodes within "
                         f"tolerance={tolerance:g} µm; use a coarser tolerance or a smaller one")
    heights = diffuser_height(xs[:, None], ys[None, :], rms=rms,
                              correlation_length=correlation_length, seed=seed, offset=offset,
                              modes=modes)
    return heightfield(xs, ys, heights)


@shape(check=_check_diffuser, mesher=diffuser_mesh, top=_diffuser_top)
def diffuser(*, size: Size2, rms: Length, correlation_length: Length,
             seed: Annotated[int, Field(ge=0)] = 0, offset: Length0 | None = None,
             modes: Annotated[int, Field(ge=1, le=4096)] = DIFFUSER_MODES) -> Part:
    """Diffuser: a seeded random surface, offset + rms · √(2 / M) Σ cos(k_i · (x, y) + φ_i) over
    M cosines, Gaussian autocorrelation exp(−d² / ℓ²); the same seed gives the same surface
    on every machine.

    size : [sx, sy], > 0
        Footprint, µm.
    rms : float, > 0
        RMS height about the mean, µm.
    correlation_length : float, > 0
        ℓ, µm: the distance at which the autocorrelation falls to 1/e.
    seed : int, >= 0
        Seed of the random surface.
    offset : float, >= 0
        Mean height, µm; default 4 · rms. The surface must stay above z = 0.
    modes : int, >= 1 and <= 4096
        Number M of cosines; more look more random and cost more to mesh.
    """
    xs, ys = _diffuser_grid(size, correlation_length, correlation_length / 6)
    heights = diffuser_height(xs[:, None], ys[None, :], rms=rms,
                              correlation_length=correlation_length, seed=seed, offset=offset,
                              modes=modes)
    return spline_block(xs, ys, heights)




# --- free-form surface ---------------------------------------------------------------------------

#: Variables of a surface expression: x, y from the footprint's centre (µm), r = √(x² + y²) and
#: θ = atan2(y, x) (radians).
SURFACE_VARIABLES = ("x", "y", "r", "theta")
#: Grid nodes of the sampling that estimates a surface's curvature.
_SURFACE_PROBE = 401


def _surface_fn(p):
    from .expression import parse

    given = p.height if p.height is not None else p.phase
    scale = 1.0 if p.height is not None else p.wavelength / (p.refractive_index - 1)
    if callable(given):  # a Python function of x and y (µm, numpy arrays), from the API
        def height(x, y):
            x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
            try:
                values = given(x, y)
            except Exception as error:  # the caller's function: any failure is its own
                raise ShapeError(f"the function {_name(given)} failed: {error}") from None
            return scale * np.broadcast_to(np.asarray(values, np.float64), x.shape)
        return height
    f = parse(given, variables=SURFACE_VARIABLES)

    def height(x, y):
        x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
        return scale * np.broadcast_to(f(x=x, y=y, r=np.hypot(x, y), theta=np.arctan2(y, x)),
                                       x.shape)
    return height


def _name(function) -> str:
    return getattr(function, "__qualname__", None) or repr(function)


#: A surface expression (text), or in Python a function of x and y (µm arrays) to heights.
Expression = str | Callable[..., Any]


def _surface_grid(size, n: int):
    sx, sy = size
    return np.linspace(-sx / 2, sx / 2, n), np.linspace(-sy / 2, sy / 2, n)


def _check_surface(p: Params) -> str | None:
    if (p.height is None) == (p.phase is None):
        return "give exactly one of height or phase"
    if p.phase is not None and (p.wavelength is None or p.refractive_index is None):
        return "phase (in waves) needs wavelength and refractive_index"
    if p.height is not None and (p.wavelength is not None or p.refractive_index is not None):
        return "wavelength and refractive_index go with phase, not with height"
    name = "height" if p.height is not None else "phase"
    try:
        fn = _surface_fn(p)
    except ShapeError as error:
        return f"{name}: {error}"
    xs, ys = _surface_grid(p.size, _SURFACE_PROBE)
    h = fn(xs[:, None], ys[None, :])
    bad = ~np.isfinite(h)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        return (f"{name}: the expression is not a finite number at x={xs[i]:.4g}, "
                f"y={ys[j]:.4g} µm")
    if h.min() < 0:
        i, j = np.unravel_index(int(np.argmin(h)), h.shape)
        return (f"{name}: the surface dips to {h[i, j]:.4g} µm at x={xs[i]:.4g}, y={ys[j]:.4g} "
                f"µm, below z = 0; add a constant")
    return None


def _surface_top(p) -> float:
    xs, ys = _surface_grid(p.size, _SURFACE_PROBE)
    return float(_surface_fn(p)(xs[:, None], ys[None, :]).max())


def surface_mesh(*, size, height: str | None = None, phase: str | None = None,
                 wavelength: float | None = None, refractive_index: float | None = None,
                 tolerance: float) -> TriMesh:
    """Closed mesh of the surface on a square grid: the step keeps κ h² / 4 within the
    tolerance, κ the largest second difference on a probe grid (times 1.5)."""
    fn = _surface_fn(_Values(height=height, phase=phase, wavelength=wavelength,
                             refractive_index=refractive_index))
    xs, ys = _surface_grid(size, _SURFACE_PROBE)
    h = fn(xs[:, None], ys[None, :])
    dx, dy = xs[1] - xs[0], ys[1] - ys[0]
    curvature = max(float(np.abs(np.diff(h, 2, axis=0)).max(initial=0.0)) / dx ** 2,
                    float(np.abs(np.diff(h, 2, axis=1)).max(initial=0.0)) / dy ** 2, 1e-12)
    step = math.sqrt(4 * tolerance / (1.5 * curvature))
    n = [max(2, math.ceil(s / step) + 1) for s in size]
    if n[0] * n[1] > 10_000_000:
        raise ShapeError(f"the surface needs {n[0] * n[1]:.3g} grid nodes within tolerance="
                         f"{tolerance:g} µm; use a coarser tolerance or a smoother surface")
    gx = np.linspace(-size[0] / 2, size[0] / 2, n[0])
    gy = np.linspace(-size[1] / 2, size[1] / 2, n[1])
    return heightfield(gx, gy, fn(gx[:, None], gy[None, :]))


@shape(check=_check_surface, mesher=surface_mesh, top=_surface_top)
def surface(*, size: Size2, height: Expression | None = None, phase: Expression | None = None,
            wavelength: Length | None = None, refractive_index: Index | None = None) -> Part:
    """Free-form surface over a rectangle: the height (µm), or a phase in waves turned into
    height λ / (n − 1) per wave, given as an expression in x, y (µm from the footprint's centre),
    r and theta (radians counter-clockwise from +x).

    size : [sx, sy], > 0
        Footprint, µm.
    height : text
        Expression of the height, µm: numbers, + - * / **, parentheses, comparisons, sin cos
        tan exp log sqrt abs min max where(c, a, b), pi, x y r theta; >= 0 over the footprint.
        In Python also a function of x and y (numpy arrays, µm) returning heights.
    phase : text
        Expression of the phase in waves instead of height, with wavelength and
        refractive_index.
    wavelength : float, > 0
        Design wavelength λ, µm, of a phase.
    refractive_index : float, > 1
        Refractive index n of the element at the wavelength, of a phase.
    """
    fn = _surface_fn(_Values(height=height, phase=phase, wavelength=wavelength,
                             refractive_index=refractive_index))
    xs, ys = _surface_grid(size, 65)
    return spline_block(xs, ys, fn(xs[:, None], ys[None, :]))


__all__ = ["asphere", "axicon", "blazed_grating", "cylindrical_lens", "diffuser", "fresnel",
           "spiral_phase_plate", "surface"]
