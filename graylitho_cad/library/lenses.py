"""Lenses: aspheric and cylindrical, their sag profiles and the parameters the other micro-optical
elements share (one wave of height, angles, refractive indices).

Each is declared once with a build123d builder (a revolved or extruded B-spline profile, for
export and custom booleans) and a mesher that places the nodes of the closed-form profile within
the tolerance (:mod:`graylitho_cad.library.profiles`), which the scene uses.

Heights are those of the relief: a lens's vertex is its top and its rim stands on z = 0, so the
height is h(r) = s(a) − s(r), s the sag from the vertex and a the half-aperture.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
from pydantic import Field

from .form import ColumnForm, half_size, rect
from .mesh import TriMesh
from .profiles import (
    chord_nodes,
    conic_sag,
    extruded_mesh,
    revolved_mesh,
    segments_for,
)
from .registry import Length, Params, shape
from .solids import Size2, lens_radius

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


def _asphere_columns(p, u, v):
    half = p.diameter / 2
    r = np.hypot(u, v)
    return np.where(r <= half, profile_height(p, half)(np.minimum(r, half)), np.nan)


@shape(check=_check_asphere, mesher=asphere_mesh, lens=True,
       sag=lambda p: (p.diameter / 2, _sag_fn(p)),
       form=ColumnForm(lambda p: (p.diameter / 2, p.diameter / 2),
                       lambda p: _top(p, p.diameter / 2), _asphere_columns, round=True))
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


def _cylindrical_columns(p, u, v):
    width, length = p.size
    half = width / 2
    height = profile_height(p, half)(np.minimum(np.abs(u), half))
    return np.where(rect(u, v, half, length / 2), height, np.nan)


@shape(check=_check_cylindrical, mesher=cylindrical_lens_mesh, lens=True,
       form=ColumnForm(half_size, lambda p: _top(p, p.size[0] / 2), _cylindrical_columns))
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
