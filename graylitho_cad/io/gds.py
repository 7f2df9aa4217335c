"""GDSII masks: one layer per gray level, each level the exact union of its pixels (gdstk).

The image is written as it is given (row 0 at the top, after any ``mirror``): pixel (r, c) is
the square x in [c p, (c + 1) p], y in [H − (r + 1) p, H − r p] of design µm, origin at the
lower-left corner. Database unit 1 nm, user unit 1 µm. Each level's pixels are cut into row
runs, runs with the same columns in consecutive rows are joined into rectangles, and the
rectangles are united exactly (integer pixel coordinates) by gdstk's boolean, which links holes
to their outer boundary as GDSII has no holes; polygons of more than :data:`MAX_POINTS` vertices
are fractured. The file carries a fixed timestamp, so the same mask gives the same bytes.
"""

from __future__ import annotations

import datetime
import os
import re
from pathlib import Path

import numpy as np

from ..errors import RecipeError
from ..progress import meter
from .atomic import atomic_path

#: Vertices per polygon at most: with the closing point, 4095 points fill a GDSII record whose
#: length must stay below 0x8000 bytes (readers such as KLayout warn beyond it).
MAX_POINTS = 4094
#: GDSII layer numbers are 16-bit signed.
MAX_LAYER = 32767
#: The timestamp written into every file (GDSII requires one; a fixed one keeps files identical).
TIMESTAMP = datetime.datetime(1970, 1, 1)
#: Database unit and user unit, metres.
DATABASE_UNIT, USER_UNIT = 1e-9, 1e-6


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


def level_polygons(rects: np.ndarray, *, rows: int, pixel: float, layer: int = 0) -> list:
    """The gdstk polygons of the union of pixel rectangles [c0, r0, c1, r1] (design µm) of an
    image of ``rows`` rows."""
    import gdstk

    if not len(rects):
        return []
    # Pixel units, y up: the union is exact on the integer grid, then scaled to µm.
    boxes = [gdstk.rectangle((c0, rows - r1), (c1, rows - r0)) for c0, r0, c1, r1 in
             rects.tolist()]
    merged = gdstk.boolean(boxes, [], "or", precision=1e-3, layer=layer, datatype=0)
    for polygon in merged:
        polygon.scale(pixel)
    return merged


def _cell_name(path: Path) -> str:
    name = re.sub(r"[^A-Za-z0-9_?$]", "_", path.stem)[:32]
    return name or "MASK"


def write_gds(path: str | os.PathLike, gray: np.ndarray, *, pixel: float,
              layers: dict[int, int] | None = None, include_zero: bool = False,
              force: bool = False, name: str | None = None) -> dict:
    """Write gray levels as a GDSII file, one layer per level, atomically.

    Parameters
    ----------
    path : path
        Output ``.gds``.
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

    Returns
    -------
    dict
        ``cell``, ``layers`` (level -> layer), ``polygons`` (level -> count), ``datatype``,
        ``database_unit_m`` and ``user_unit_m``.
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
    counts = {}
    levels, rects = level_rectangles(gray)
    with meter("GDSII levels", len(table), unit="level") as progress:
        for level, layer in table.items():
            start, stop = np.searchsorted(levels, [level, level + 1])
            polygons = level_polygons(rects[start:stop], rows=gray.shape[0], pixel=pixel,
                                      layer=layer)
            cell.add(*polygons)
            counts[level] = len(polygons)
            progress.step()
    with atomic_path(path, force=force) as tmp:
        library.write_gds(tmp, max_points=MAX_POINTS, timestamp=TIMESTAMP)
    return {"cell": cell.name, "layers": table, "polygons": counts, "datatype": 0,
            "database_unit_m": DATABASE_UNIT, "user_unit_m": USER_UNIT}
