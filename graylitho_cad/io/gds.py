"""GDSII masks: one layer per gray level, each level the exact union of its pixels (gdstk).

The image is written as it is given (row 0 at the top, after any ``mirror``): pixel (r, c) is
the square x in [c p, (c + 1) p], y in [H − (r + 1) p, H − r p] of design µm, origin at the
lower-left corner. Database unit 1 nm, user unit 1 µm. Each level's pixels are cut into row
runs, runs with the same columns in consecutive rows are joined into rectangles, and the
rectangles are united exactly (integer pixel coordinates) by gdstk's boolean, which links holes
to their outer boundary as GDSII has no holes. A polygon of more vertices than the writer takes
(:class:`WriterRules`: GDSII's own limit :data:`GDS_MAX_VERTICES` unless a machine profile states
a lower one) is fractured along pixel grid lines (:func:`fracture`), still exactly on the pixel
grid, and the sidecar lists what was split. The polygons are those of a union, so none crosses
itself. The file carries a fixed timestamp, so the same mask gives the same bytes.
"""

from __future__ import annotations

import datetime
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import RecipeError
from ..progress import meter
from .atomic import atomic_path

#: Vertices per polygon at most in GDSII: an XY record holds 8191 points, the closing one
#: included (KLayout reads them all, warning that a record beyond 0x8000 bytes is read unsigned).
GDS_MAX_VERTICES = 8190
#: The fewest vertices a polygon limit may allow (a rectangle has 4).
MIN_VERTICES = 4
#: GDSII layer numbers are 16-bit signed.
MAX_LAYER = 32767
#: The timestamp written into every file (GDSII requires one; a fixed one keeps files identical).
TIMESTAMP = datetime.datetime(1970, 1, 1)
#: Database unit and user unit, metres.
DATABASE_UNIT, USER_UNIT = 1e-9, 1e-6
#: Rectangles united at once. A level of more is united in bands: each run of this many
#: rectangles (consecutive in row order, so a band of rows) first, then the bands' polygons.
#: The union is the same region, exactly; Clipper's joining of touching edges grows faster than
#: their number (the frame round fig5's 64 lenses, 2,569 rectangles: 0.67 s at once, 0.02 s in
#: bands of 256).
UNION_BATCH = 256


def layer_map(gray: np.ndarray, *, layers: dict[int, int] | None = None,
              include_zero: bool = False) -> dict[int, int]:
    """Gray level -> GDSII layer of each level present in ``gray`` (layer = level unless
    ``layers`` maps it); level 0 (no light) only with ``include_zero``."""
    levels = [int(v) for v in np.unique(gray) if include_zero or v != 0]
    out = {}
    for level in levels:
        layer = int(layers.get(level, level)) if layers else level
        if not 0 <= layer <= MAX_LAYER:
            raise RecipeError(f"gray level {level} would go to GDSII layer {layer}, outside "
                              f"0..{MAX_LAYER}; give a layer map")
        out[level] = layer
    return out


def describe_layers(gray: np.ndarray, *, layers: dict[int, int] | None = None,
                    include_zero: bool = False) -> dict:
    """What a sidecar records of a GDSII mask: the layer of each gray level and the units."""
    table = layer_map(gray, layers=layers, include_zero=include_zero)
    return {"layers": {str(level): layer for level, layer in table.items()}, "datatype": 0,
            "database_unit_um": DATABASE_UNIT / USER_UNIT, "user_unit_um": 1.0,
            "level_0": "written" if include_zero else "not written (no light)",
            "origin": "lower-left corner of the image, x right, y up, µm"}


def level_rectangles(gray: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rectangles covering each gray level's pixels exactly, without overlap.

    Returns ``(levels, rects)``: the level of each rectangle and an (n, 4) int array of
    [c0, r0, c1, r1] (columns c0..c1-1, rows r0..r1-1), sorted by level, then row, then column.
    They are the row runs of equal level, with runs of the same columns and level in
    consecutive rows joined.

    >>> levels, rects = level_rectangles(np.array([[1, 1, 0], [1, 1, 1]], np.uint8))
    >>> levels.tolist(), rects.tolist()
    ([0, 1, 1], [[2, 0, 3, 1], [0, 0, 2, 1], [0, 1, 3, 2]])
    """
    gray = np.asarray(gray)
    rows, cols = gray.shape
    change = np.ones((rows, cols), bool)
    change[:, 1:] = gray[:, 1:] != gray[:, :-1]
    r, c0 = np.nonzero(change)  # run starts, row-major
    c1 = np.append(c0[1:], cols)
    c1[np.append(r[1:] != r[:-1], True)] = cols  # a row's last run ends at the right edge
    level = gray[r, c0]
    order = np.lexsort((r, c1, c0, level))
    r, c0, c1, level = r[order], c0[order], c1[order], level[order]
    new = np.ones(len(r), bool)
    new[1:] = ((c0[1:] != c0[:-1]) | (c1[1:] != c1[:-1]) | (r[1:] != r[:-1] + 1) |
               (level[1:] != level[:-1]))
    first = np.nonzero(new)[0]
    last = np.append(first[1:] - 1, len(r) - 1)
    rects = np.column_stack([c0[first], r[first], c1[first], r[last] + 1]).astype(np.int64)
    levels = level[first]
    order = np.lexsort((rects[:, 0], rects[:, 1], levels))
    return levels[order], rects[order]


@dataclass(frozen=True)
class WriterRules:
    """What a vector mask writer (or the machine reading its file) takes.

    Attributes
    ----------
    max_vertices : int, >= 4, optional
        Vertices per polygon at most (None: the format's own limit, GDSII
        :data:`GDS_MAX_VERTICES`; DXF none). GDSII never takes more than its own limit.
    simple : bool
        Cut every polygon with a hole (GDSII links a hole to its boundary by a keyhole, a
        polygon touching itself) or a self-touching vertex into simple pieces.
    layer_names : str
        DXF layer name of each level, a pattern with ``{level}`` (the gray level) and
        ``{layer}`` (its GDSII layer number).
    """

    max_vertices: int | None = None
    simple: bool = False
    layer_names: str = "{level}"

    def __post_init__(self):
        if self.max_vertices is not None and (isinstance(self.max_vertices, bool) or int(
                self.max_vertices) != self.max_vertices or self.max_vertices < MIN_VERTICES):
            raise RecipeError(f"max_vertices={self.max_vertices!r} must be a whole number >= "
                              f"{MIN_VERTICES}")

    def limit(self, fmt: str) -> int | None:
        """Vertices per polygon at most in format ``fmt`` (``gds`` or ``dxf``)."""
        if fmt == "gds":
            return min(self.max_vertices or GDS_MAX_VERTICES, GDS_MAX_VERTICES)
        return self.max_vertices


def touches_itself(points: np.ndarray) -> bool:
    """Whether a polygon's vertex list passes through one point twice (a keyhole linking a
    hole, or two parts touching at a corner)."""
    points = np.asarray(points).tolist()
    return len(set(map(tuple, points))) < len(points)


def _touching(polygons: list) -> np.ndarray:
    """:func:`touches_itself` of every polygon, at once: a vertex that repeats within its
    polygon, found by sorting all vertices by (polygon, x, y)."""
    if not polygons:
        return np.zeros(0, bool)
    points = [p.points for p in polygons]
    owner = np.repeat(np.arange(len(points)), [len(p) for p in points])
    every = np.concatenate(points)
    order = np.lexsort((every[:, 1], every[:, 0], owner))
    owner, every = owner[order], every[order]
    same = (owner[1:] == owner[:-1]) & (every[1:, 0] == every[:-1, 0]) & \
        (every[1:, 1] == every[:-1, 1])
    out = np.zeros(len(points), bool)
    out[owner[1:][same]] = True
    return out


def fracture(polygon, *, max_vertices: int | None, simple: bool = False) -> list:
    """Pieces of a gdstk polygon on the integer pixel grid, each of at most ``max_vertices``
    vertices (and, with ``simple``, none touching itself), cut along grid lines.

    A polygon that needs cutting is split across its longer side at the grid line nearest the
    middle of its bounding box, and each half again until it fits; the pieces tile the polygon
    exactly (the cuts are on integer coordinates, intersected exactly), without overlap.

    >>> import gdstk
    >>> ring = gdstk.boolean(gdstk.rectangle((0, 0), (4, 4)), gdstk.rectangle((1, 1), (3, 3)),
    ...                      "not", precision=1e-3)[0]
    >>> [len(p.points) for p in fracture(ring, max_vertices=None, simple=True)]
    [8, 8]
    """
    import gdstk

    points = polygon.points
    if (max_vertices is None or len(points) <= max_vertices) and not (
            simple and touches_itself(points)):
        return [polygon]
    (x0, y0), (x1, y1) = np.rint(polygon.bounding_box()).astype(np.int64).tolist()
    if x1 - x0 >= y1 - y0:
        cut = (x0 + x1) // 2
        boxes = [gdstk.rectangle((x0, y0), (cut, y1)), gdstk.rectangle((cut, y0), (x1, y1))]
    else:
        cut = (y0 + y1) // 2
        boxes = [gdstk.rectangle((x0, y0), (x1, cut)), gdstk.rectangle((x0, cut), (x1, y1))]
    pieces = []
    for box in boxes:
        for part in gdstk.boolean(polygon, box, "and", precision=1e-3, layer=polygon.layer,
                                  datatype=polygon.datatype):
            pieces += fracture(part, max_vertices=max_vertices, simple=simple)
    return pieces


def alone(rects: np.ndarray) -> np.ndarray:
    """Which of one level's rectangles [c0, r0, c1, r1] (from :func:`level_rectangles`) touch
    no other, not even at a corner: each such rectangle is a polygon of the union by itself.

    Two of them can touch only across a row line (one's r1 the other's r0): side by side in a
    row they would be one run. The rectangles ending on a line are disjoint runs of one row, so
    a rectangle starting on it touches one iff the last of them to begin at or before its right
    end reaches its left end; and the same the other way.

    >>> alone(np.array([[0, 0, 2, 1], [2, 1, 3, 2], [5, 0, 6, 2]])).tolist()
    [False, False, True]
    """
    rects = np.asarray(rects, np.int64).reshape(-1, 4)
    c0, r0, c1, r1 = rects.T
    width = int(c1.max(initial=0)) + 2
    out = np.ones(len(rects), bool)
    for end, start in ((r1, r0), (r0, r1)):  # rectangles ending on a line; those beginning on it
        key = end * width + c0
        order = np.argsort(key, kind="stable")
        last = np.searchsorted(key[order], start * width + c1, side="right") - 1
        hit = last >= 0
        candidate = order[np.maximum(last, 0)]
        hit &= (end[candidate] == start) & (c1[candidate] >= c0)
        out &= ~hit
    return out


def level_polygons(rects: np.ndarray, *, rows: int, pixel: float, layer: int = 0,
                   max_vertices: int | None = None, simple: bool = False,
                   splits: list | None = None) -> list:
    """The gdstk polygons of the union of pixel rectangles [c0, r0, c1, r1] (design µm) of an
    image of ``rows`` rows, each polygon of more than ``max_vertices`` vertices (or, with
    ``simple``, touching itself) fractured along pixel grid lines. Each polygon split is
    appended to ``splits`` as ``{vertices, pieces, bbox_um}``.

    The polygons of rectangles that touch others come first, as gdstk's boolean gives them,
    then each rectangle that touches none (:func:`alone`), in the order of ``rects``, with its
    vertices as the boolean gives a rectangle (top right first, counter-clockwise)."""
    import gdstk

    if not len(rects):
        return []
    rects = np.asarray(rects, np.int64)
    single = alone(rects)
    # Pixel units, y up: the union is exact on the integer grid, then scaled to µm.
    boxes = [gdstk.rectangle((c0, rows - r1), (c1, rows - r0)) for c0, r0, c1, r1 in
             rects[~single].tolist()]
    if len(boxes) > UNION_BATCH:  # bands of rows first, each united alone
        boxes = [part for start in range(0, len(boxes), UNION_BATCH) for part in
                 gdstk.boolean(boxes[start:start + UNION_BATCH], [], "or", precision=1e-3)]
    merged = gdstk.boolean(boxes, [], "or", precision=1e-3, layer=layer, datatype=0)
    out = []
    touching = _touching(merged) if simple else np.zeros(len(merged), bool)
    for polygon, touches in zip(merged, touching.tolist()):
        if not touches and (max_vertices is None or len(polygon.points) <= max_vertices):
            out.append(polygon)  # as fracture() returns it
            continue
        pieces = fracture(polygon, max_vertices=max_vertices, simple=simple)
        if len(pieces) > 1 and splits is not None:
            (x0, y0), (x1, y1) = polygon.bounding_box()
            splits.append({"vertices": len(polygon.points), "pieces": len(pieces),
                           "bbox_um": [x0 * pixel, y0 * pixel, x1 * pixel, y1 * pixel]})
        out += pieces
    for polygon in out:
        polygon.scale(pixel)
    c0, r0, c1, r1 = rects[single].T.astype(np.float64)
    x0, x1, y0, y1 = c0 * pixel, c1 * pixel, (rows - r1) * pixel, (rows - r0) * pixel
    corners = np.stack([np.stack([x1, y1], 1), np.stack([x0, y1], 1), np.stack([x0, y0], 1),
                        np.stack([x1, y0], 1)], 1)  # (n, 4, 2), as the boolean orders them
    out += [gdstk.Polygon(points, layer=layer, datatype=0) for points in corners]
    return out


def _cell_name(path: Path) -> str:
    name = re.sub(r"[^A-Za-z0-9_?$]", "_", path.stem)[:32]
    return name or "MASK"


def write_gds(path: str | os.PathLike, gray: np.ndarray, *, pixel: float,
              layers: dict[int, int] | None = None, include_zero: bool = False,
              force: bool = False, name: str | None = None,
              rules: WriterRules | None = None) -> dict:
    """Write gray levels as a GDSII file, one layer per level, atomically.

    Parameters
    ----------
    path : path
        Output ``.gds`` (or ``.oas``: OASIS, the same cell and polygons).
    gray : (rows, cols) ndarray of unsigned integers
        The mask as written (row 0 at the top).
    pixel : float, > 0
        Pixel size, µm.
    layers : dict, optional
        Gray level -> layer; levels not in it go to the layer of their own number.
    include_zero : bool
        Also write level 0 (no light) as polygons.
    force : bool
        Overwrite an existing file.
    name : str, optional
        Name of the top cell (from ``path`` by default; give it when ``path`` is a temporary).
    rules : WriterRules, optional
        Vertices per polygon at most (GDSII's :data:`GDS_MAX_VERTICES` by default) and whether
        polygons with holes are cut into simple ones.

    Returns
    -------
    dict
        ``cell``, ``layers`` (level -> layer), ``polygons`` (level -> count), ``datatype``,
        ``database_unit_m``, ``user_unit_m``, ``max_vertices`` and ``split`` (each polygon
        fractured: ``level``, ``vertices``, ``pieces``, ``bbox_um``).
    """
    import gdstk

    gray = np.asarray(gray)
    if gray.ndim != 2 or gray.dtype.kind != "u":
        raise TypeError(f"write_gds takes a 2-D unsigned integer array, not {gray.ndim}-D "
                        f"{gray.dtype}")
    table = layer_map(gray, layers=layers, include_zero=include_zero)
    path = Path(path)
    library = gdstk.Library("graylitho-cad", unit=USER_UNIT, precision=DATABASE_UNIT)
    cell = library.new_cell(_cell_name(Path(name) if name else path))
    rules = rules or WriterRules()
    limit = rules.limit("gds")
    counts, split = {}, []
    levels, rects = level_rectangles(gray)
    with meter("GDSII levels", len(table), unit="level") as progress:
        for level, layer in table.items():
            start, stop = np.searchsorted(levels, [level, level + 1])
            splits: list = []
            polygons = level_polygons(rects[start:stop], rows=gray.shape[0], pixel=pixel,
                                      layer=layer, max_vertices=limit, simple=rules.simple,
                                      splits=splits)
            cell.add(*polygons)
            counts[level] = len(polygons)
            split += [{"level": level, **s} for s in splits]
            progress.step()
    with atomic_path(path, force=force) as tmp:
        if path.suffix.lower() == ".oas":  # OASIS: the same cells and polygons
            library.write_oas(tmp)
        else:
            library.write_gds(tmp, max_points=GDS_MAX_VERTICES, timestamp=TIMESTAMP)
    return {"cell": cell.name, "layers": table, "polygons": counts, "datatype": 0,
            "database_unit_m": DATABASE_UNIT, "user_unit_m": USER_UNIT,
            "max_vertices": limit, "split": split}


def describe_split(info: dict) -> dict:
    """What a sidecar records of the fracturing a vector writer did (``info`` from
    :func:`write_gds` or :func:`~graylitho_cad.io.dxf.write_dxf`)."""
    split = info.get("split", [])
    return {"max_vertices": info.get("max_vertices"),
            "polygons": {str(k): v for k, v in info["polygons"].items()},
            "split": {"polygons": len(split), "pieces": sum(s["pieces"] for s in split),
                      "along": "pixel grid lines", "each": split}}
