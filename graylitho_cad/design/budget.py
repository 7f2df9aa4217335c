"""Bounds checked before any work: a recipe that would run for hours, exhaust memory or crash the
mesher is refused up front, with what it asks for, the bound, and what to do instead.

What is bounded (module constants, each in the unit it names):

- the loaded YAML: nesting depth and number of values once aliases are expanded
  (:func:`check_structure`);
- the canvas: pixels and antialias samples (:func:`check_canvas_budget`);
- the shapes: instances of arrays and lens arrays, every length and coordinate, the
  tessellation tolerance and the triangles a curved solid would be meshed into, and the analytic
  top of each shape against ``max_depth``, known from its parameters before it is meshed
  (:func:`check_shapes_budget`);
- sweeps: cells (:func:`check_cells`); tiled renders: the tile side (:func:`check_tile`).
"""

from __future__ import annotations

import math
import re
from typing import Any, cast

from ..errors import (
    CanvasError,
    DepthError,
    RecipeError,
    ShapeError,
    SweepError,
    UsageError,
    shorten,
)

#: Deepest nesting of YAML mappings and lists.
MAX_NESTING = 64
#: Most YAML values, counting each use of an alias again.
MAX_VALUES = 500_000
#: Most pixels of a mask (a 4 Gpx mask is 4 GB at 8 bits).
MAX_PIXELS = 4_000_000_000
#: Most samples rasterized (pixels times antialias²).
MAX_SAMPLES = 4_000_000_000
#: Most instances placed by arrays and lens arrays in one recipe.
MAX_INSTANCES = 10_000_000
#: Most triangles one solid may be meshed into (estimated from its size and the tolerance).
MAX_TRIANGLES = 20_000_000
#: Most triangles one solid meshed by the CAD kernel (OCP's BRepMesh) may have: it takes about
#: 10 KB and, beyond 10⁵ triangles, minutes a solid (a 500 µm hemisphere at 0.005 µm is 5·10⁵
#: triangles, 5 GB and 5 minutes; far beyond, it crashes). Shapes with their own mesher (sinusoid,
#: height map, mesh files) are bounded by :data:`MAX_TRIANGLES`.
MAX_KERNEL_TRIANGLES = 250_000
#: Most triangles rasterized for the arrays of a recipe: an array is drawn once per distinct
#: sub-sample phase of its instances, so its work is phases x triangles of one instance.
MAX_RASTER_TRIANGLES = 200_000_000
#: Sub-sample phases closer than this fraction of a sample are one (the rasterizer's quantum).
PHASE_QUANTUM = 1 << 24
#: Most steps of a staircase (its kernel build grows with the square of the steps: 2000 take
#: about 10 s).
MAX_STEPS = 2000
#: Bounds of the tessellation tolerance, µm.
MIN_TOLERANCE, MAX_TOLERANCE = 1e-4, 100.0
#: Smallest positive length of a shape parameter, µm.
MIN_LENGTH = 1e-3
#: Bounds of a pixel given on the command line or read from a file's tags, µm.
MIN_PIXEL, MAX_PIXEL = 1e-3, 1e4
#: Largest length or coordinate, µm (100 m).
MAX_LENGTH = 1e8
#: Shape parameters that are plain factors, not lengths (``scale`` of an import), and their
#: bounds (1/MAX_FACTOR .. MAX_FACTOR).
FACTORS = ("scale",)
MAX_FACTOR = 1e9
#: Shape parameters that are not lengths (curvatures, factors, angles, counts, seeds).
DIMENSIONLESS = frozenset({"curvature", "conic", "coefficients", "refractive_index", "order",
                           "charge", "seed", "modes", "angle", "deflection", "steps"})
#: Most cells of a sweep.
MAX_CELLS = 10_000
#: Largest ``--tile`` side, pixels.
MAX_TILE = 8192


def check_structure(data: Any, source: str) -> None:
    """Refuse YAML nested deeper than :data:`MAX_NESTING`, with more than :data:`MAX_VALUES`
    values once aliases are expanded, or an alias that contains itself (without recursion)."""
    counts: dict[int, int] = {}
    open_ids: set[int] = set()
    stack: list[tuple[Any, int, bool]] = [(data, 1, False)]
    while stack:
        value, depth, done = stack.pop()
        if not isinstance(value, (dict, list, tuple)):
            continue
        key = id(value)
        if done:
            children = value.values() if isinstance(value, dict) else value
            counts[key] = 1 + sum(counts.get(id(c), 1) for c in children)
            open_ids.discard(key)
            if counts[key] > MAX_VALUES:
                raise RecipeError(f"{source}: the YAML holds over {MAX_VALUES:,} values once "
                                  f"its aliases are expanded; write fewer shapes or use an array")
            continue
        if key in open_ids:
            raise RecipeError(f"{source}: a YAML alias refers to a mapping or list that contains "
                              f"it")
        if key in counts:
            continue
        if depth > MAX_NESTING:
            raise RecipeError(f"{source}: the YAML is nested more than {MAX_NESTING} levels deep")
        open_ids.add(key)
        stack.append((value, depth, True))
        children = value.values() if isinstance(value, dict) else value
        stack.extend((child, depth + 1, False) for child in children)


def _g(count: int) -> str:
    """A count of any size as ``%.3g`` (a count beyond a float's range by its power of ten)."""
    try:
        return f"{float(count):.3g}"
    except OverflowError:
        return f"1e+{int(math.log10(count))}"


def _n(count: int) -> str:
    """A count as its digits, or beyond 15 digits as :func:`_g` does."""
    return str(count) if abs(count) < 10 ** 15 else _g(count)


def check_canvas_budget(rows: int, cols: int, antialias: int, where: str) -> None:
    """Refuse a canvas of more than :data:`MAX_PIXELS` pixels or :data:`MAX_SAMPLES` samples."""
    pixels = rows * cols
    if rows < 1 or cols < 1:
        raise CanvasError(f"{where}: the canvas is {_n(cols)} x {_n(rows)} px; it needs at least "
                          f"one pixel (use a smaller pixel)")
    if pixels > MAX_PIXELS:
        raise CanvasError(f"{where}: {_n(cols)} x {_n(rows)} = {_g(pixels)} px is more than the "
                          f"{MAX_PIXELS:.3g} px a mask may have; use a coarser pixel or a "
                          f"smaller canvas")
    if pixels * antialias ** 2 > MAX_SAMPLES:
        raise CanvasError(f"{where}: antialias {antialias} on {_g(pixels)} px is "
                          f"{_g(pixels * antialias ** 2)} samples, more than {MAX_SAMPLES:.3g}; "
                          f"use a smaller antialias, a coarser pixel or a smaller canvas")


def check_pixel(pixel: float, where: str) -> float:
    """Refuse a pixel size outside [:data:`MIN_PIXEL`, :data:`MAX_PIXEL`] µm (0, negative, not a
    number, or so small no file can state it); return it.

    >>> check_pixel(0.5, "pixel")
    0.5
    """
    if not (isinstance(pixel, (int, float)) and MIN_PIXEL <= pixel <= MAX_PIXEL):
        shown = f"{pixel:g}" if isinstance(pixel, (int, float)) else shorten(repr(pixel))
        raise UsageError(f"{where}: a pixel of {shown} µm must lie in {MIN_PIXEL:g}.."
                         f"{MAX_PIXEL:g} µm")
    return float(pixel)


def check_tolerance(tolerance: float, where: str) -> None:
    """Refuse a tessellation tolerance outside [:data:`MIN_TOLERANCE`, :data:`MAX_TOLERANCE`]."""
    if not MIN_TOLERANCE <= tolerance <= MAX_TOLERANCE:
        raise RecipeError(f"{where}: tolerance={tolerance:g} µm must lie in "
                          f"{MIN_TOLERANCE:g}..{MAX_TOLERANCE:g} µm")


def check_tile(tile: int) -> None:
    """Refuse a ``--tile`` side above :data:`MAX_TILE` pixels."""
    if tile > MAX_TILE:
        raise UsageError(f"tile={tile} is larger than {MAX_TILE} px; use a smaller tile "
                         f"(1024 is the default)")


def check_cells(count: int, where: str) -> None:
    """Refuse a sweep of more than :data:`MAX_CELLS` cells."""
    if count > MAX_CELLS:
        raise SweepError(f"{where}: the sweep has {count:.4g} cells, more than {MAX_CELLS:,}; "
                         f"sweep fewer values or split it into several chips")


def check_shapes_budget(shapes, *, max_depth: float, tolerance: float, where: str) -> None:
    """Check every shape before it is built or meshed: lengths and coordinates, instances,
    estimated triangles, and the analytic top of each top-level shape against ``max_depth``."""
    check_tolerance(tolerance, where)
    instances = 0
    for shape in shapes:
        top = shape_top(shape)  # first: a shape too tall is refused for that, whatever its mesh
        if top is not None and math.isfinite(top) and top > max_depth * (1 + 1e-9):
            raise DepthError(f"{_label(shape)}: its top at {top:.4g} µm is above "
                             f"max_depth={max_depth:g} µm, so its depth would be negative")
        instances += _walk(shape, tolerance)
        if instances > MAX_INSTANCES:
            raise ShapeError(f"{_label(shape)}: the recipe places over {MAX_INSTANCES:,} "
                             f"instances; use fewer or coarser arrays")


def check_raster_budget(shapes, *, step: float, tolerance: float) -> None:
    """Refuse arrays whose instances fall on so many distinct sub-sample phases (of the grid of
    samples ``step`` µm apart) that rasterizing each phase's mesh once is too much work."""
    for shape in shapes:
        for array in _arrays(shape):
            work = _phases(array, step) * _instance_triangles(array, tolerance)
            if work > MAX_RASTER_TRIANGLES:
                raise ShapeError(f"{_label(array)}: its instances fall on so many sub-pixel "
                                 f"positions that rasterizing them means about {work:.3g} "
                                 f"triangles, more than {MAX_RASTER_TRIANGLES:.3g}; use a pitch "
                                 f"that is a multiple of the pixel, fewer instances or a "
                                 f"coarser tolerance")


def _arrays(shape):
    """The arrays and lens arrays of a shape tree."""
    if shape.type in ("array", "lens_array"):
        yield shape
    if shape.type == "part":
        return
    for _, value in shape.params:
        for child in value if isinstance(value, (list, tuple)) else [value]:
            if hasattr(child, "params") and hasattr(child, "at"):
                yield from _arrays(child)


def _phases(array, step: float) -> float:
    """How many distinct sub-sample phases the instances of ``array`` take (at most)."""
    p = array.params
    count = p.count[0] * p.count[1]
    if array.rotate % 90:
        return float(count)
    per_axis = []
    for pitch, n in zip(p.pitch, p.count):
        ratio = round((pitch / step) % 1 * PHASE_QUANTUM) % PHASE_QUANTUM
        period = PHASE_QUANTUM // math.gcd(ratio, PHASE_QUANTUM) if ratio else 1
        per_axis.append(min(n, period))
    if p.packing == "hex":
        per_axis[0] = min(p.count[0] * p.count[1], 2 * per_axis[0])
    return float(min(count, per_axis[0] * per_axis[1]))


def _instance_triangles(array, tolerance: float) -> float:
    p = array.params
    if array.type == "lens_array" and hasattr(p.lens, "at"):  # any lens shape
        return max(estimated_triangles(p.lens, tolerance), 12.0)
    if array.type == "lens_array":
        from ..library.solids import lens_radius

        return _segments(lens_radius(p.lens.diameter, p.lens.sag), tolerance) ** 2
    return max(estimated_triangles(p.of, tolerance), 12.0)


def shape_top(shape) -> float | None:
    """The highest z of a shape from its parameters alone, µm (None when it depends on a
    boolean's result)."""
    own = _own_top(shape)
    return None if own is None else shape.z + own


def _own_top(shape) -> float | None:
    p, kind = shape.params, shape.type
    if kind == "cube":
        return p.size[2]
    if kind in ("cylinder", "cone", "pyramid", "ramp"):
        return p.height
    if kind == "hemisphere":
        return p.radius
    if kind == "lens":
        return p.sag
    if kind == "stairs":
        return max(p.levels) if p.levels else p.height
    if kind == "sinusoid":
        return (p.amplitude if p.offset is None else p.offset) + p.amplitude
    if kind == "lens_array":
        return shape_top(p.lens) if hasattr(p.lens, "at") else p.lens.sag
    if kind == "array":
        return shape_top(p.of)
    if kind == "union":
        tops = [shape_top(s) for s in p.shapes]
        return None if None in tops else max(cast("list[float]", tops))
    if kind != "part":
        from ..library import lookup

        spec = lookup(kind)
        if spec.top is not None:
            return spec.top(p)
    return None


def _walk(shape, tolerance: float, exact: bool = True) -> int:
    """Check a shape tree's lengths and meshes; return how many instances it places.

    ``exact``: the scene may evaluate this shape from its closed-form columns (false inside a
    boolean or array that is meshed); a shape evaluated so is never meshed by the CAD kernel.
    """
    from ..library import columns

    for key, value in (("at", shape.at[0]), ("at", shape.at[1]), ("z", shape.z)):
        _check_length(value, shape, key, positive=False)
    if shape.type == "part":
        return 1
    for key, value in shape.params:
        if key in DIMENSIONLESS or (hasattr(value, "params") and hasattr(value, "at")):
            continue
        if key in FACTORS:  # a plain number, not a length: µm does not apply
            for number in _numbers(value):
                if not (math.isfinite(number) and 1 / MAX_FACTOR <= number <= MAX_FACTOR):
                    raise ShapeError(f"{_label(shape)}: {key}={number:.4g} must be a factor "
                                     f"between {1 / MAX_FACTOR:g} and {MAX_FACTOR:g}")
            continue
        for number in _numbers(value):
            _check_length(number, shape, key, positive=True)
    analytic = exact and columns.supported(shape)
    _check_triangles(shape, tolerance, meshed=not analytic)
    # Members of an exact shape, and of a union, are exact as far as they go (see Scene).
    inner_exact = analytic or (exact and shape.type == "union")
    p = shape.params
    if shape.type in ("array", "lens_array"):
        member = p.of if shape.type == "array" else p.lens
        inner = _walk(member, tolerance, inner_exact) if hasattr(member, "at") else 1
        return p.count[0] * p.count[1] * inner
    children = {"union": "shapes", "intersection": "shapes"}.get(shape.type)
    if children:
        return sum(_walk(s, tolerance, inner_exact) for s in getattr(p, children))
    if shape.type == "difference":
        return _walk(p.base, tolerance, inner_exact) + sum(_walk(s, tolerance, inner_exact)
                                                           for s in p.minus)
    return 1


def _numbers(value: Any):
    if isinstance(value, bool) or value is None:
        return
    if isinstance(value, float):
        yield value
    elif isinstance(value, (tuple, list)):
        for item in value:
            if not (hasattr(item, "params") and hasattr(item, "at")):
                yield from _numbers(item)
    elif hasattr(type(value), "model_fields"):  # a nested parameter model (lens of an array)
        for _, item in value:
            yield from _numbers(item)


def _check_length(value: float, shape, key: str, *, positive: bool) -> None:
    if not math.isfinite(value) or abs(value) > MAX_LENGTH:
        raise ShapeError(f"{_label(shape)}: {key}={value:.4g} µm is beyond ±{MAX_LENGTH:g} µm")
    if positive and 0 < value < MIN_LENGTH:
        raise ShapeError(f"{_label(shape)}: {key}={value:.4g} µm is smaller than "
                         f"{MIN_LENGTH:g} µm, the smallest length meshed")


def _segments(radius: float, tolerance: float) -> float:
    """Segments per full turn of a circle of ``radius`` meshed within ``tolerance``."""
    return max(13.0, math.pi * math.sqrt(radius / (2 * tolerance)))


def estimated_triangles(shape, tolerance: float) -> float:
    """About how many triangles the mesh of one solid has (0 for arrays and booleans)."""
    p, kind = shape.params, shape.type
    if kind == "hemisphere":
        return _segments(p.radius, tolerance) ** 2
    if kind == "lens":
        from ..library.solids import lens_radius

        return _segments(lens_radius(p.diameter, p.sag), tolerance) ** 2
    if kind in ("cylinder", "cone"):
        return 4 * _segments(p.radius, tolerance)
    if kind == "stairs":
        return 12.0 * (len(p.levels) if p.levels else p.steps)
    if kind == "sinusoid":
        factors = sum(1 for period in p.period if period)
        step = math.sqrt((4.0 if factors == 2 else 8.0) * tolerance / p.amplitude)
        cells = 2.0
        for length, period in zip(p.size, p.period):
            cells *= (length / (step * period / (2 * math.pi)) + 1) if period else 1
        return cells
    return 0.0


def _check_triangles(shape, tolerance: float, *, meshed: bool = True) -> None:
    """Refuse a solid whose mesh would be too large (``meshed``: it will be meshed at all; a
    shape evaluated from its closed form has no mesh to bound)."""
    from ..library import lookup

    if shape.type == "stairs":
        steps = len(shape.params.levels) if shape.params.levels else shape.params.steps
        if steps > MAX_STEPS:
            raise ShapeError(f"{_label(shape)}: {steps:,} steps are more than the {MAX_STEPS:,} "
                             f"a staircase may have; use fewer steps (or a ramp)")
    if not meshed:
        return
    count = estimated_triangles(shape, tolerance)
    kernel = shape.type != "part" and lookup(shape.type).mesher is None
    limit = MAX_KERNEL_TRIANGLES if kernel else MAX_TRIANGLES
    if count > limit:
        raise ShapeError(triangles_message(_label(shape), count, tolerance, kernel=kernel))


def triangles_message(label: str, count: float, tolerance: float, *, kernel: bool) -> str:
    """The sentence that refuses a solid of about ``count`` triangles."""
    limit = MAX_KERNEL_TRIANGLES if kernel else MAX_TRIANGLES
    by = " the CAD kernel meshes (OCP)" if kernel else ""
    return (f"{label}: meshing it within tolerance={tolerance:g} µm takes about {count:.3g} "
            f"triangles, more than {limit:.3g}{by}; use a coarser tolerance or a smaller shape")


def _label(shape) -> str:
    return shape.where or shape.type


_ADDRESS = re.compile(r"^(?:(?:tcp|tls|ucx|ws|wss|inproc)://)?[A-Za-z0-9_.\-\[\]:]+:\d{1,5}$")


def check_scheduler(address: str) -> None:
    """Refuse, before any work, a ``--scheduler`` that is not an address ``[tcp://]host:port``."""
    if not _ADDRESS.match(address):
        raise UsageError(f"scheduler={shorten(repr(address))} is not a scheduler address; "
                         f"write tcp://host:port (e.g. tcp://127.0.0.1:8786)")
