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


def check_raster_budget(shapes, *, step: float, tolerance: float, exact: bool = True) -> None:
    """Refuse arrays whose instances fall on so many distinct sub-sample phases (of the grid of
    samples ``step`` µm apart) that rendering each phase once is too much work.

    The work is that of the path that will run: an array the scene evaluates from its
    closed-form columns (``exact``, see :class:`~graylitho_cad.geometry.scene.Scene`) costs
    the samples of one member's footprint per phase, bounded by :data:`MAX_SAMPLES`; a meshed
    array costs one member's triangles per phase, bounded by :data:`MAX_RASTER_TRIANGLES`.
    """
    for shape in shapes:
        for array, columns in _arrays(shape, exact):
            if columns:
                work = _phases(array, step) * _member_samples(array, step)
                if work > MAX_SAMPLES:
                    raise ShapeError(f"{_label(array)}: its instances fall on so many sub-pixel "
                                     f"positions that evaluating them means about {work:.3g} "
                                     f"samples, more than {MAX_SAMPLES:.3g}; use a pitch that "
                                     f"is a multiple of the pixel or fewer instances")
                continue
            work = _phases(array, step) * _instance_triangles(array, tolerance)
            if work > MAX_RASTER_TRIANGLES:
                raise ShapeError(f"{_label(array)}: its instances fall on so many sub-pixel "
                                 f"positions that rasterizing them means about {work:.3g} "
                                 f"triangles, more than {MAX_RASTER_TRIANGLES:.3g}; use a pitch "
                                 f"that is a multiple of the pixel, fewer instances or a "
                                 f"coarser tolerance")


def _arrays(shape, exact: bool):
    """(array, exact) for the arrays of a shape tree: whether the scene evaluates it from its
    closed-form columns (``exact``: it may, as at the top of a scene that evaluates them)."""
    from ..library import columns

    spec = shape.spec
    analytic = exact and columns.supported(shape)
    if spec.kind == "array":
        yield shape, analytic
    if not analytic:
        for child in spec.members_of(shape.params):
            yield from _arrays(child, exact and spec.op == "union")


def _member_samples(array, step: float) -> float:
    """Samples ``step`` µm apart in the footprint box of one member of ``array``."""
    from ..library import columns

    x0, y0, x1, y1 = columns.box(array.spec.members_of(array.params)[0])
    return (math.floor((x1 - x0) / step) + 2) * (math.floor((y1 - y0) / step) + 2)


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
    member = array.spec.members_of(array.params)[0]
    return max(estimated_triangles(member, tolerance), 12.0)


def shape_top(shape) -> float | None:
    """The highest z of a shape from its parameters alone, µm (None when it depends on a
    boolean's result)."""
    own = _own_top(shape)
    return None if own is None else shape.z + own


def _own_top(shape) -> float | None:
    spec = shape.spec
    if spec.top is not None:
        return spec.top(shape.params)
    if spec.kind == "array":
        return shape_top(spec.members_of(shape.params)[0])
    if spec.op == "union":
        tops = [shape_top(s) for s in spec.members_of(shape.params)]
        return None if None in tops else max(cast("list[float]", tops))
    return None


def _walk(shape, tolerance: float, exact: bool = True) -> int:
    """Check a shape tree's lengths and meshes; return how many instances it places.

    ``exact``: the scene may evaluate this shape from its closed-form columns (false inside a
    boolean or array that is meshed); a shape evaluated so is never meshed by the CAD kernel.
    """
    from ..library import columns

    for key, value in (("at", shape.at[0]), ("at", shape.at[1]), ("z", shape.z)):
        _check_length(value, shape, key, positive=False)
    spec = shape.spec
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
    if spec.members is None:
        return 1
    # Members of an exact shape, and of a union, are exact as far as they go (see Scene).
    inner_exact = analytic or (exact and spec.op == "union")
    placed = sum(_walk(s, tolerance, inner_exact) for s in spec.members_of(shape.params))
    if spec.kind == "array":
        return shape.params.count[0] * shape.params.count[1] * placed
    return placed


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


def estimated_triangles(shape, tolerance: float) -> float:
    """About how many triangles the mesh of one solid has (0 for arrays and booleans, and for
    solids too simple to count), as its shape type estimates it."""
    triangles = shape.spec.triangles
    return 0.0 if triangles is None else triangles(shape.params, tolerance)


def _check_triangles(shape, tolerance: float, *, meshed: bool = True) -> None:
    """Refuse a solid whose mesh would be too large (``meshed``: it will be meshed at all; a
    shape evaluated from its closed form has no mesh to bound), or that asks for more work
    than its own type allows (its ``limit``)."""
    spec = shape.spec
    if spec.limit is not None:
        problem = spec.limit(shape.params)
        if problem:
            raise ShapeError(f"{_label(shape)}: {problem}")
    if not meshed:
        return
    count = estimated_triangles(shape, tolerance)
    kernel = spec.mesher is None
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
