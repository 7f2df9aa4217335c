"""Typed constructors of the registered shapes (generated: do not edit; regenerate
with ``python -m graylitho_cad.design.shape_api > graylitho_cad/shapes.pyi``)."""

from collections.abc import Callable, Sequence
from os import PathLike
from typing import Literal, TypedDict

from graylitho_cad.library.node import Shape

__all__ = ['array', 'asphere', 'axicon', 'blazed_grating', 'cone', 'cube', 'cylinder',
    'cylindrical_lens', 'difference', 'diffuser', 'elliptical_lens', 'fresnel', 'heightmap',
    'hemisphere', 'intersection', 'lens', 'lens_array', 'mesh', 'pyramid', 'ramp', 'sinusoid',
    'spiral_phase_plate', 'stairs', 'step', 'surface', 'union']

def __dir__() -> list[str]: ...


class _LensSpec(TypedDict):
    diameter: float | str
    sag: float | str


def array(
    *,
    of: Shape,
    pitch: float | str | tuple[float | str, float | str],
    count: int | tuple[int, int],
    packing: Literal['square', 'hex'] = 'square',
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Any shape tiled on a grid whose bounding box of centres is centred on `at`.

    Validated as ``Shape.of('array', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    of : shape
        The tile; its own `at` offsets it from each grid point.
    pitch : length > 0 or [length > 0, length > 0], µm
        µm.
    count : integer >= 1 or [integer >= 1, integer >= 1]
        Tiles along x and y.
    packing : square | hex, default 'square'
        hex shifts odd rows (counted from −y) by +px/2.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def asphere(
    *,
    diameter: float | str,
    radius_of_curvature: float | str | None = None,
    curvature: float | None = None,
    conic: float = 0.0,
    coefficients: Sequence[float] = ...,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Aspheric plano-convex lens: sag s(r) = c r² / (1 + sqrt(1 − (1 + k) c² r²)) + Σ a_i
    r^(2i) from the vertex, relief s(a) − s(r) over r <= a = diameter/2 (the rim on z = 0).

    Validated as ``Shape.of('asphere', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    diameter : length > 0, µm
        Diameter of the footprint, µm.
    radius_of_curvature : length > 0 or null, µm, default None
        Vertex radius R = 1/c, µm; or give ``curvature``.
    curvature : number or null, default None
        Vertex curvature c, 1/µm, instead of ``radius_of_curvature``.
    conic : number, default 0.0
        Conic constant k: 0 sphere, −1 paraboloid, < −1 hyperboloid, > 0 oblate ellipsoid.
    coefficients : list of number, default ()
        [a_2, a_3, ...] of r⁴, r⁶, ... (µm^(1 − 2i), r in µm, sag in µm); default none.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def axicon(
    *,
    radius: float | str,
    angle: float | None = None,
    deflection: float | None = None,
    refractive_index: float | None = None,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Axicon: a cone of base angle α, height radius · tan α; given α, or the deflection β of a
    plane wave through the thin element, sin β = (n − 1) tan α.

    Validated as ``Shape.of('axicon', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    radius : length > 0, µm
        Radius of the footprint, µm.
    angle : number > 0 or null, default None
        Base angle α between the cone's surface and its base.
    deflection : number > 0 or null, default None
        Deflection β of the transmitted rays towards the axis, with refractive_index.
    refractive_index : number > 1 or null, default None
        Refractive index n of the element.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def blazed_grating(
    *,
    size: tuple[float | str, float | str],
    period: float | str,
    depth: float | str | None = None,
    wavelength: float | str | None = None,
    refractive_index: float | None = None,
    order: int = 1,
    steps: int | None = None,
    direction: Literal['+x', '-x', '+y', '-y'] = '+x',
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Blazed grating: a sawtooth depth · frac(u / period) rising towards `direction` from the
    footprint's opposite edge, with vertical walls; with steps, an N-level staircase depth ·
    floor(N frac(u / period)) / N.

    Validated as ``Shape.of('blazed_grating', ...)`` validates it; lengths are µm, or
    strings with their unit (``"250 nm"``).

    Parameters
    ----------
    size : [length > 0, length > 0], µm
        Footprint, µm.
    period : length > 0, µm
        Grating period, µm.
    depth : length > 0 or null, µm, default None
        Height of one tooth, µm; or give wavelength and refractive_index (and order).
    wavelength : length > 0 or null, µm, default None
        Design wavelength λ, µm: the depth is order · λ / (n − 1).
    refractive_index : number > 1 or null, default None
        Refractive index n of the element at the wavelength.
    order : integer >= 1, default 1
        Diffraction order blazed for, with wavelength and refractive_index.
    steps : integer >= 2 or null, default None
        Levels per period of a staircase grating (the top step at depth · (N − 1) / N);
        default a continuous sawtooth.
    direction : +x | -x | +y | -y, default '+x'
        The grating vector: the ramps rise towards it and order +1 leaves that way.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def cone(
    *,
    radius: float | str,
    height: float | str,
    top_radius: float | str = 0.0,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Right circular cone, or frustum when top_radius > 0: linear from height at top_radius to
    0 at radius.

    Validated as ``Shape.of('cone', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    radius : length > 0, µm
        Base radius, µm.
    height : length > 0, µm
        µm.
    top_radius : length >= 0, µm, default 0.0
        Radius of the flat top, µm; 0 makes a sharp tip.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def cube(
    *,
    size: float | str | tuple[float | str, float | str, float | str],
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Rectangular block: sz over the sx by sy footprint.

    Validated as ``Shape.of('cube', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    size : length > 0 or [length > 0, length > 0, length > 0], µm
        Side lengths, µm (one number makes a cube).
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def cylinder(
    *,
    radius: float | str,
    height: float | str,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Right circular cylinder: flat top at height for r <= radius.

    Validated as ``Shape.of('cylinder', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    radius : length > 0, µm
        µm.
    height : length > 0, µm
        µm.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def cylindrical_lens(
    *,
    size: tuple[float | str, float | str],
    sag: float | str | None = None,
    radius_of_curvature: float | str | None = None,
    curvature: float | None = None,
    conic: float = 0.0,
    coefficients: Sequence[float] = ...,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Cylindrical lens: the sag of a circular or aspheric profile across x (the rim on z = 0),
    constant along y.

    Validated as ``Shape.of('cylindrical_lens', ...)`` validates it; lengths are µm, or
    strings with their unit (``"250 nm"``).

    Parameters
    ----------
    size : [length > 0, length > 0], µm
        Aperture across the profile (x) and length along y, µm.
    sag : length > 0 or null, µm, default None
        Height of a circular profile, µm; or give ``radius_of_curvature`` or ``curvature``.
    radius_of_curvature : length > 0 or null, µm, default None
        Vertex radius R = 1/c, µm.
    curvature : number or null, default None
        Vertex curvature c, 1/µm.
    conic : number, default 0.0
        Conic constant k of the profile (with radius_of_curvature or curvature).
    coefficients : list of number, default ()
        [a_2, a_3, ...] of x⁴, x⁶, ... (µm^(1 − 2i)); default none.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def difference(
    *,
    base: Shape,
    minus: Sequence[Shape],
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """The base with every shape of `minus` cut away.

    Validated as ``Shape.of('difference', ...)`` validates it; lengths are µm, or strings
    with their unit (``"250 nm"``).

    Parameters
    ----------
    base : shape
        What is cut, placed in the difference's own frame.
    minus : list of shape
        What is cut away from it, in the same frame.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def diffuser(
    *,
    size: tuple[float | str, float | str],
    rms: float | str,
    correlation_length: float | str,
    seed: int = 0,
    offset: float | str | None = None,
    modes: int = 256,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Diffuser: a seeded random surface, offset + rms · √(2 / M) Σ cos(k_i · (x, y) + φ_i)
    over M cosines, Gaussian autocorrelation exp(−d² / ℓ²); the same seed gives the same
    surface on every machine.

    Validated as ``Shape.of('diffuser', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    size : [length > 0, length > 0], µm
        Footprint, µm.
    rms : length > 0, µm
        RMS height about the mean, µm.
    correlation_length : length > 0, µm
        ℓ, µm: the distance at which the autocorrelation falls to 1/e.
    seed : integer >= 0, default 0
        Seed of the random surface.
    offset : length >= 0 or null, µm, default None
        Mean height, µm; default 4 · rms. The surface must stay above z = 0.
    modes : integer >= 1, default 256
        Number M of cosines; more look more random and cost more to mesh.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def elliptical_lens(
    *,
    size: tuple[float | str, float | str],
    sag: float | str,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Elliptical microlens: a spherical cap of diameter sx and that sag, stretched along y to
    sy (an anamorphic lens: vertex radii R along x and R (sy/sx)² along y).

    Validated as ``Shape.of('elliptical_lens', ...)`` validates it; lengths are µm, or
    strings with their unit (``"250 nm"``).

    Parameters
    ----------
    size : [length > 0, length > 0], µm
        Diameters of the elliptical footprint along x and y, µm.
    sag : length > 0, µm
        Height of the vertex, µm.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def fresnel(
    *,
    lens: Shape,
    zone_height: float | str | None = None,
    wavelength: float | str | None = None,
    refractive_index: float | None = None,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Fresnel lens: the sag s(r) of a lens folded into zones, zone − mod(s(r), zone), between
    vertical walls where s(r) is a whole number of zones (full height at the vertex).

    Validated as ``Shape.of('fresnel', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    lens : shape
        The lens folded (lens, asphere or axicon, with its type); its aperture is the
        Fresnel lens's.
    zone_height : length > 0 or null, µm, default None
        Height of a zone, µm; or give wavelength and refractive_index.
    wavelength : length > 0 or null, µm, default None
        Design wavelength λ, µm; with refractive_index a zone is one wave, λ / (n − 1).
    refractive_index : number > 1 or null, default None
        Refractive index n of the element at the wavelength.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def heightmap(
    *,
    file: str | PathLike[str],
    pixel: float | str,
    height: float | str,
    sha256: str | None = None,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """A height map image (8 or 16-bit, or a float TIFF) as a solid over its footprint.

    Validated as ``Shape.of('heightmap', ...)`` validates it; lengths are µm, or strings
    with their unit (``"250 nm"``).

    Parameters
    ----------
    file : file
        One channel, row 0 at the top (the design seen from above); values >= 0. Relative to
        the recipe file.
    pixel : length > 0, µm
        Side of one image pixel, µm; the footprint is cols·pixel by rows·pixel.
    height : length > 0, µm
        Height of the image's largest value, µm; a value v stands at height·v / max (0 at
        0).
    sha256 : text or null, default None
        The file's sha256; filled in when omitted, an error when the file differs.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def hemisphere(
    *,
    radius: float | str,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Half ball on its flat face: sqrt(radius² − r²).

    Validated as ``Shape.of('hemisphere', ...)`` validates it; lengths are µm, or strings
    with their unit (``"250 nm"``).

    Parameters
    ----------
    radius : length > 0, µm
        µm; the height is the radius.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def intersection(
    *,
    shapes: Sequence[Shape],
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """What all the shapes share.

    Validated as ``Shape.of('intersection', ...)`` validates it; lengths are µm, or strings
    with their unit (``"250 nm"``).

    Parameters
    ----------
    shapes : list of shape
        The members, placed in the intersection's own frame.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def lens(
    *,
    diameter: float | str,
    sag: float | str,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Plano-convex microlens: a spherical cap of that diameter and sag (0 < sag <=
    diameter/2).

    Validated as ``Shape.of('lens', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    diameter : length > 0, µm
        Diameter of the footprint, µm.
    sag : length > 0, µm
        Height of the cap, µm.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def lens_array(
    *,
    lens: _LensSpec | Shape,
    pitch: float | str | tuple[float | str, float | str],
    count: int | tuple[int, int],
    packing: Literal['square', 'hex'] = 'square',
    jitter: float | str = 0.0,
    seed: int = 0,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Microlens array: lenses on a grid whose bounding box of centres is centred on `at`.

    Validated as ``Shape.of('lens_array', ...)`` validates it; lengths are µm, or strings
    with their unit (``"250 nm"``).

    Parameters
    ----------
    lens : {diameter, sag} or shape
        A spherical lens, µm (0 < sag <= diameter/2), or any lens shape with its type (lens,
        asphere, cylindrical_lens, fresnel, axicon); its own `at` offsets it from each grid
        point. Lenses wider than the pitch are clipped to their cell: the relief is the
        highest lens at each point, which for equal lenses is the one whose centre is
        nearest (100 % fill factor, square or hexagonal cells).
    pitch : length > 0 or [length > 0, length > 0], µm
        Centre-to-centre spacing, µm.
    count : integer >= 1 or [integer >= 1, integer >= 1]
        Lenses along x and y.
    packing : square | hex, default 'square'
        hex shifts odd rows (counted from −y) by +px/2.
    jitter : length >= 0, µm, default 0.0
        Each lens moved from its grid point by up to this distance, uniformly over a disk,
        µm; 0 keeps the grid.
    seed : integer >= 0, default 0
        Seed of the jitter: the same seed moves the lenses the same way on every machine.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def mesh(
    *,
    file: str | PathLike[str],
    scale: float = 1.0,
    sha256: str | None = None,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """A closed triangle mesh from an STL, OBJ, PLY or 3MF file (read by trimesh).

    Validated as ``Shape.of('mesh', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    file : file
        The mesh; relative to the recipe file. It must be closed (watertight).
    scale : number > 0, default 1.0
        µm per file unit (an STL drawn in mm needs 1000).
    sha256 : text or null, default None
        The file's sha256; filled in when omitted, an error when the file differs.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def pyramid(
    *,
    base: float | str,
    height: float | str,
    top: float | str = 0.0,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Square pyramid, or truncated pyramid when top > 0: linear in max(|dx|, |dy|).

    Validated as ``Shape.of('pyramid', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    base : length > 0, µm
        Side of the square base, µm.
    height : length > 0, µm
        µm.
    top : length >= 0, µm, default 0.0
        Side of the flat square top, µm; 0 makes a sharp tip.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def ramp(
    *,
    size: tuple[float | str, float | str],
    height: float | str,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Wedge rising linearly along +x from 0 to height.

    Validated as ``Shape.of('ramp', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    size : [length > 0, length > 0], µm
        Length along x and width along y, µm.
    height : length > 0, µm
        Height at the +x end, µm.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def sinusoid(
    *,
    size: tuple[float | str, float | str],
    period: tuple[float | str | None, float | str | None],
    amplitude: float | str,
    offset: float | str | None = None,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Sinusoidal surface: offset + amplitude·sin(2πu/px)·sin(2πv/py) over the footprint.

    Validated as ``Shape.of('sinusoid', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    size : [length > 0, length > 0], µm
        Footprint, µm.
    period : [length > 0 or null, length > 0 or null], µm
        Periods along x and y, µm; null drops that factor.
    amplitude : length > 0, µm
        µm.
    offset : length or null, µm, default None
        Mean height, µm; defaults to the amplitude, so the surface just touches z = 0.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def spiral_phase_plate(
    *,
    radius: float | str,
    charge: int = 1,
    height: float | str | None = None,
    wavelength: float | str | None = None,
    refractive_index: float | None = None,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Spiral phase plate: height · frac(charge · θ / 2π) over a disk, θ counter-clockwise from
    +x; |charge| ramps of one height each, rising counter-clockwise (clockwise for a
    negative charge), with radial walls between them.

    Validated as ``Shape.of('spiral_phase_plate', ...)`` validates it; lengths are µm, or
    strings with their unit (``"250 nm"``).

    Parameters
    ----------
    radius : length > 0, µm
        Radius of the footprint, µm.
    charge : integer, default 1
        Topological charge m: the phase winds m waves a turn.
    height : length > 0 or null, µm, default None
        Height of one ramp, µm; or give wavelength and refractive_index (one wave, λ / (n −
        1)).
    wavelength : length > 0 or null, µm, default None
        Design wavelength λ, µm.
    refractive_index : number > 1 or null, default None
        Refractive index n of the element at the wavelength.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def stairs(
    *,
    size: tuple[float | str, float | str],
    steps: int | None = None,
    height: float | str | None = None,
    levels: Sequence[float | str] | None = None,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Staircase rising along +x: step k of n (from −x) at height·(k+1)/n, or at levels[k].

    Validated as ``Shape.of('stairs', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    size : [length > 0, length > 0], µm
        Length along x (split into equal steps) and width along y, µm.
    steps : integer >= 1 or null, default None
        Number of steps, with ``height``.
    height : length > 0 or null, µm, default None
        Height of the last step, µm.
    levels : list of length > 0 or null, µm, default None
        Height of each step instead of steps and height, µm.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def step(
    *,
    file: str | PathLike[str],
    scale: float = 1.0,
    sha256: str | None = None,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """The solids of a STEP file (build123d's ``import_step``; cadquery models export to STEP).

    Validated as ``Shape.of('step', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    file : file
        The STEP file; relative to the recipe file. Its length unit is honoured: a part
        drawn in mm comes in at 1000 µm per mm (build123d's ``export_step`` writes mm unless
        given ``unit=Unit.MC``).
    scale : number > 0, default 1.0
        Extra factor on the converted lengths.
    sha256 : text or null, default None
        The file's sha256; filled in when omitted, an error when the file differs.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def surface(
    *,
    size: tuple[float | str, float | str],
    height: str | Callable[..., object] | None = None,
    phase: str | Callable[..., object] | None = None,
    wavelength: float | str | None = None,
    refractive_index: float | None = None,
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Free-form surface over a rectangle: the height (µm), or a phase in waves turned into
    height λ / (n − 1) per wave, given as an expression in x, y (µm from the footprint's
    centre), r and theta (radians counter-clockwise from +x).

    Validated as ``Shape.of('surface', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    size : [length > 0, length > 0], µm
        Footprint, µm.
    height : text or callable or null, default None
        Expression of the height, µm: numbers, + - * / **, parentheses, comparisons, sin cos
        tan exp log sqrt abs min max where(c, a, b), pi, x y r theta; >= 0 over the
        footprint. In Python also a function of x and y (numpy arrays, µm) returning
        heights.
    phase : text or callable or null, default None
        Expression of the phase in waves instead of height, with wavelength and
        refractive_index.
    wavelength : length > 0 or null, µm, default None
        Design wavelength λ, µm, of a phase.
    refractive_index : number > 1 or null, default None
        Refractive index n of the element at the wavelength, of a phase.
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """


def union(
    *,
    shapes: Sequence[Shape],
    at: tuple[float | str, float | str] = ...,
    rotate: float = 0.0,
    z: float | str = 0.0,
) -> Shape:
    """Union of the shapes.

    Validated as ``Shape.of('union', ...)`` validates it; lengths are µm, or strings with
    their unit (``"250 nm"``).

    Parameters
    ----------
    shapes : list of shape
        The members, placed in the union's own frame (its `at`, `rotate` and `z`).
    at : (length, length), µm, default (0.0, 0.0)
        [x, y], centre of the footprint (for union, difference and intersection the origin
        of the group's own frame).
    rotate : number, degrees, default 0.0
        Turn about the vertical axis through at, counter-clockwise seen from above.
    z : length >= 0, µm, default 0.0
        Elevation of the base.

    Returns
    -------
    Shape

    Raises
    ------
    ShapeError
        A parameter out of its bounds, of the wrong type, missing or unknown (the message
        names it and the rule).
    """
