"""Calibration chips: squares of single gray levels, an orientation mark and a manifest.

Expose the chip, measure the developed depth of each square with a profilometer, fill in the
manifest's ``depth_um`` column and give it to ``graylitho calibrate``.

Layout
------
The squares sit on a grid of cells ``size`` wide with ``gap`` between cells and a border of
at least ``gap`` around the grid, which is centred on the canvas. The first
cell (top-left, as the image is seen) holds the orientation mark, and the squares fill the other
cells in reading order: left to right, top to bottom, square 1 first. The mark is an L at gray
``g_max``: a long arm along the top of the cell (the full cell width) and a short arm down its left
side (half the cell height), each ``size / 8`` wide. Its arms differ, so every rotation and mirror
image of the chip can be told apart, and it covers well under half of its cell, so it cannot be
taken for a square.

With ``labels=True`` each square carries its gray level in the 5 x 7 label font
(:mod:`graylitho_cad.design.labels`), drawn at gray 0 (no light: the digits stand as resist)
inside the square's top-left corner: dots ``label_stroke`` pixels square (size / 50, at least 1),
the text's top-left corner two dots in from the square's, so the middle of the square stays
flat for the profilometer.

Response cells
--------------
With ``response`` levels, the cells after the squares hold, for each level g, three fine
patterns of g on gray 0, tiled by 2 x 2 pixels: one pixel of every 2 x 2 at g (coverage 1/4),
two on a diagonal (a checkerboard, 1/2) and three (3/4). Finer than any point spread, a pattern
of coverage c gives a flat exposure of c · e(g) (light adds up; e(0) = 0), so the square whose
depth it develops has e(h) = c · e(g): from their depths the machine's gray response e(g) is
fitted (:func:`~graylitho_cad.exposure.calibration.response_fit.fit_response`). They are listed in a
second
manifest, ``CHIP.response.csv`` (:data:`RESPONSE_COLUMNS`).

Pixels follow the SPEC convention: pixel (row r, col c) samples x = (c + 0.5) p,
y = H − (r + 0.5) p, row 0 at the top. Sizes and gaps must be whole numbers of pixels, so every
square covers whole pixels and the manifest's centres are exact.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import CalibrationError, CanvasError
from ..levels import gray_dtype

#: The canvas tried first, µm (a Smart Print UV field); grown when the squares do not fit.
DEFAULT_CANVAS = (960.0, 540.0)

#: Manifest columns, in order.
MANIFEST_COLUMNS = ("id", "gray", "x_um", "y_um", "size_um", "depth_um")

#: Response-manifest columns, in order.
RESPONSE_COLUMNS = ("id", "gray", "coverage", "x_um", "y_um", "size_um", "depth_um")

ORDERS = ("ascending", "descending", "shuffled")

#: The pixels of a response cell at its level, by how many of each 2 x 2 are lit, as a test of
#: (row % 2, column % 2).
COVERAGE_PIXELS = {
    1: lambda r, c: (r == 0) & (c == 0),
    2: lambda r, c: r == c,
    3: lambda r, c: (r == 0) | (c == 0),
}


@dataclass(frozen=True)
class ChipSquare:
    """One square of the chip: its id (1..N), gray level and centre (µm, y up)."""

    id: int
    gray: int
    x: float
    y: float
    size: float


@dataclass(frozen=True)
class ResponseCell:
    """One response cell: its id, gray level, the fraction of its pixels at that level (the
    others at 0) and its centre (µm, y up)."""

    id: int
    gray: int
    coverage: float
    x: float
    y: float
    size: float


@dataclass(frozen=True)
class Chip:
    """A calibration chip: the mask image, its squares and its geometry.

    Attributes
    ----------
    image : (rows, cols) ndarray of uint8 or uint16
        The mask; background gray 0, row 0 at the top.
    squares : list of ChipSquare
        In id order.
    pixel : float
        Pixel size, µm.
    canvas : (float, float)
        Width and height, µm.
    mark : (float, float, float, float)
        Bounding box of the orientation mark, (x0, y0, x1, y1) in µm.
    g_max : int
        Gray level of the mark.
    """

    image: np.ndarray
    squares: list[ChipSquare]
    pixel: float
    canvas: tuple[float, float]
    mark: tuple[float, float, float, float]
    g_max: int = 255
    grid: tuple[int, int] = field(default=(0, 0))  # columns, rows
    label_stroke: int = 0  # pixels a dot of the level labels; 0 without labels
    cells: list[ResponseCell] = field(default_factory=list)  # response cells, in id order

    def manifest_rows(self) -> list[dict]:
        """The manifest as dicts with the keys :data:`MANIFEST_COLUMNS` (depth_um empty)."""
        return [{"id": s.id, "gray": s.gray, "x_um": s.x, "y_um": s.y, "size_um": s.size,
                 "depth_um": ""} for s in self.squares]


    def response_rows(self) -> list[dict]:
        """The response manifest as dicts with the keys :data:`RESPONSE_COLUMNS`."""
        return [{"id": c.id, "gray": c.gray, "coverage": c.coverage, "x_um": c.x, "y_um": c.y,
                 "size_um": c.size, "depth_um": ""} for c in self.cells]


def default_levels(count: int, lo: int = 1, hi: int = 150) -> list[int]:
    """``count`` evenly spaced integer levels from ``lo`` to ``hi`` (rounded halves up).

    >>> default_levels(5)
    [1, 38, 76, 113, 150]
    """
    if count < 1:
        raise CalibrationError(f"chip: count={count} must be >= 1")
    if count == 1:
        return [int(lo)]
    values = np.floor(np.linspace(lo, hi, count) + 0.5).astype(int).tolist()
    if len(set(values)) != count:
        raise CalibrationError(f"chip: count={count} distinct levels do not fit in {lo}..{hi}")
    return values


def _whole_pixels(name: str, value: float, pixel: float) -> int:
    n = value / pixel
    if not value > 0 and name != "gap":
        raise CanvasError(f"chip: {name}={value:g} must be > 0")
    if not value >= 0:
        raise CanvasError(f"chip: {name}={value:g} must be >= 0")
    if abs(n - round(n)) > 1e-9 * max(1.0, abs(n)):
        raise CanvasError(f"chip: {name}={value:g} µm is not a whole number of pixels "
                          f"(pixel={pixel:g} µm)")
    return int(round(n))


#: Most pixels of a chip's mask (one frame of a machine is a few million).
MAX_CHIP_PIXELS = 500_000_000


def _check_chip_size(cols: int, rows: int, itemsize: int) -> None:
    """Refuse, before the image is made, a chip of more than :data:`MAX_CHIP_PIXELS`."""
    if cols * rows > MAX_CHIP_PIXELS:
        need = cols * rows * itemsize
        size = f"{need / 2**40:.3g} TiB" if need >= 2**40 else f"{need / 2**30:.3g} GiB"
        raise CanvasError(f"chip: the {cols:,} x {rows:,} px chip would take {size} of memory, "
                          f"more than the {MAX_CHIP_PIXELS:,} px a chip may have; give a "
                          f"smaller canvas or a coarser pixel")


def make_chip(*, count: int | None = None, levels: list[int] | None = None, size: float = 100.0,
              gap: float = 20.0, pixel: float = 0.5,
              canvas: tuple[float, float] | None = None, order: str = "ascending",
              seed: int = 0, g_max: int = 255, labels: bool = False,
              response: list[int] | None = None) -> Chip:
    """Lay out a calibration chip.

    Parameters
    ----------
    count : int, >= 1, optional
        Number of squares, 50 by default (or ``len(levels)``).
    levels : list of int in 1..g_max, optional
        Gray level of each square, distinct; by default ``count`` evenly spaced levels 1..150
        (1..g_max with response cells, which are read against the squares).
    size : float, > 0
        Side of each square, µm; a whole number of pixels.
    gap : float, >= 0
        Space between squares and around the grid, µm; a whole number of pixels.
    pixel : float, > 0
        Pixel size, µm.
    canvas : (float, float), optional
        Canvas width and height, µm, which must hold the grid. By default 960 x 540 µm if the
        squares fit in it, otherwise the smallest grid-shaped canvas that holds them (no smaller
        than 960 x 540 µm).
    order : {'ascending', 'descending', 'shuffled'}
        Order of the levels in reading order; ``shuffled`` uses ``seed``.
    seed : int
        Seed of the shuffle (numpy ``default_rng``).
    g_max : int
        Largest gray level of the machine; the mark's level. 255 gives an 8-bit image.
    labels : bool
        Print each square's gray level inside it, at gray 0 (see the module doc).
    response : list of int in 1..g_max, optional
        Gray levels of the response cells, distinct: for each, three cells after the squares
        where 1, 2 and 3 pixels of every 2 x 2 are at that level and the others at 0 (coverage
        1/4, 1/2, 3/4, listed in CHIP.response.csv); none by default.

    Raises
    ------
    CalibrationError
        For bad counts, levels, sizes or orders.
    CanvasError
        For sizes that are not whole pixels, or a canvas too small for the squares.
    """
    if not pixel > 0:
        raise CanvasError(f"chip: pixel={pixel:g} must be > 0")
    dtype = gray_dtype(g_max)
    levels = _ordered(_checked_levels(count, levels, g_max, wide=bool(response)), order, seed)
    patterns = _response_patterns(response, g_max)
    s_px = _whole_pixels("size", size, pixel)
    g_px = _whole_pixels("gap", gap, pixel)
    cells = len(levels) + len(patterns) + 1  # the first cell holds the mark
    w_px, h_px, cols = _canvas(cells, s_px, g_px, pixel, canvas, size=size, gap=gap,
                               squares=len(levels) + len(patterns))
    _check_chip_size(w_px, h_px, np.dtype(dtype).itemsize)
    cols = min(cols, cells)
    rows = math.ceil(cells / cols)
    pitch = s_px + g_px
    left = (w_px - (cols * pitch - g_px)) // 2
    top = (h_px - (rows * pitch - g_px)) // 2
    corners = [(top + (cell // cols) * pitch, left + (cell % cols) * pitch)
               for cell in range(cells)]

    image = np.zeros((h_px, w_px), dtype=dtype)
    stroke = max(1, s_px // 50) if labels else 0
    height_um = h_px * pixel
    mark = _draw_mark(image, *corners[0], s_px, g_max, pixel)
    squares: list[ChipSquare] = []
    for cell, gray in enumerate(levels, start=1):
        r0, c0 = corners[cell]
        image[r0:r0 + s_px, c0:c0 + s_px] = gray
        if labels:
            _draw_level(image, gray, r0 + 2 * stroke, c0 + 2 * stroke, stroke, s_px)
        squares.append(ChipSquare(id=cell, gray=gray, x=(c0 + s_px / 2) * pixel,
                                  y=height_um - (r0 + s_px / 2) * pixel, size=s_px * pixel))
    response_cells: list[ResponseCell] = []
    for cell, (gray, lit) in enumerate(patterns, start=len(levels) + 1):
        r0, c0 = corners[cell]
        rr, cc = np.mgrid[r0:r0 + s_px, c0:c0 + s_px]
        block = image[r0:r0 + s_px, c0:c0 + s_px]
        block[COVERAGE_PIXELS[lit](rr % 2, cc % 2)] = gray
        response_cells.append(ResponseCell(id=cell, gray=gray, coverage=lit / 4,
                                           x=(c0 + s_px / 2) * pixel,
                                           y=height_um - (r0 + s_px / 2) * pixel,
                                           size=s_px * pixel))
    return Chip(image=image, squares=squares, pixel=float(pixel),
                canvas=(w_px * pixel, height_um), mark=mark, g_max=int(g_max),
                grid=(cols, rows), label_stroke=stroke, cells=response_cells)


def _checked_levels(count: int | None, levels: list[int] | None, g_max: int, *,
                    wide: bool = False) -> list[int]:
    """The squares' levels: given (distinct, in 1..g_max) or ``count`` default ones (1..150,
    or 1..g_max when ``wide``: response cells are read against the squares)."""
    if levels is None:
        levels = default_levels(50 if count is None else count, 1, g_max if wide else 150)
    else:
        levels = [int(v) for v in levels]
        if count is not None and count != len(levels):
            raise CalibrationError(f"chip: count={count} does not match the {len(levels)} "
                                   f"levels given")
        if not levels:
            raise CalibrationError("chip: levels must not be empty")
        _distinct(levels, "level")
    for v in levels:
        if not 1 <= v <= g_max:
            raise CalibrationError(f"chip: level {v} is outside 1..{g_max} (0 is the background)")
    return levels


def _distinct(levels: list[int], what: str) -> None:
    if len(set(levels)) != len(levels):
        repeated = next(v for v in levels if levels.count(v) > 1)
        raise CalibrationError(f"chip: {what} {repeated} is given twice; {what}s must be "
                               f"distinct")


def _ordered(levels: list[int], order: str, seed: int) -> list[int]:
    if order == "ascending":
        return sorted(levels)
    if order == "descending":
        return sorted(levels, reverse=True)
    if order == "shuffled":
        return [levels[i] for i in np.random.default_rng(seed).permutation(len(levels))]
    raise CalibrationError(f"chip: order={order!r} must be one of {', '.join(ORDERS)}")


def _response_patterns(response: list[int] | None, g_max: int) -> list[tuple[int, int]]:
    """(gray, lit pixels of each 2 x 2) of every response cell, in layout order."""
    if response is None:
        return []
    grays = sorted(int(v) for v in response)
    _distinct(grays, "response level")
    for v in grays:
        if not 1 <= v <= g_max:
            raise CalibrationError(f"chip: response level {v} is outside 1..{g_max}")
    return [(gray, lit) for gray in grays for lit in (1, 2, 3)]


def _canvas(cells: int, s_px: int, g_px: int, pixel: float, canvas, *, size: float, gap: float,
            squares: int) -> tuple[int, int, int]:
    """Canvas width and height in pixels, and the grid's columns, for ``cells`` cells."""
    pitch = s_px + g_px

    def extent(n: int) -> int:  # grid of n cells plus the border, in pixels
        return n * s_px + (n - 1) * g_px + 2 * g_px

    if canvas is not None:
        w_px = _whole_pixels("canvas width", float(canvas[0]), pixel)
        h_px = _whole_pixels("canvas height", float(canvas[1]), pixel)
        cols = max((w_px - g_px) // pitch, 0)
        rows_fit = max((h_px - g_px) // pitch, 0)
        if cols * rows_fit < cells:
            raise CanvasError(
                f"chip: canvas {canvas[0]:g} x {canvas[1]:g} µm holds {cols * rows_fit} cells of "
                f"{size:g} µm with gap {gap:g} µm, but {squares} squares and the mark need "
                f"{cells}; enlarge the canvas or leave it unset to grow it")
        return w_px, h_px, cols
    base_w = _ceil_px(DEFAULT_CANVAS[0], pixel)
    base_h = _ceil_px(DEFAULT_CANVAS[1], pixel)
    cols_fit = max((base_w - g_px) // pitch, 0)
    rows_fit = max((base_h - g_px) // pitch, 0)
    if cols_fit * rows_fit >= cells:
        return base_w, base_h, cols_fit
    best: tuple[int, int, int] | None = None
    for c in range(1, cells + 1):
        r = math.ceil(cells / c)
        w, h = max(base_w, extent(c)), max(base_h, extent(r))
        if best is None or (w * h, w) < (best[0] * best[1], best[0]):
            best = (w, h, c)
    assert best is not None  # cells >= 1: the mark's cell
    return best


def _draw_mark(image: np.ndarray, r0: int, c0: int, s_px: int, g_max: int,
               pixel: float) -> tuple[float, float, float, float]:
    """Draw the L mark in the cell at (r0, c0); its bounding box, µm."""
    arm = max(1, round(s_px / 8))
    image[r0:r0 + arm, c0:c0 + s_px] = g_max              # long arm along the top
    image[r0:r0 + s_px // 2, c0:c0 + arm] = g_max         # short arm down the left
    height_um = image.shape[0] * pixel
    return (c0 * pixel, height_um - (r0 + s_px // 2) * pixel, (c0 + s_px) * pixel,
            height_um - r0 * pixel)


def level_glyphs(text: str) -> np.ndarray:
    """The dots of ``text`` in the label font: (7, 6 n − 1) bool, True where a dot is lit."""
    from ...design.labels import GLYPH_ROWS, GLYPHS

    lines = [".".join(GLYPHS[char][r] for char in text) for r in range(GLYPH_ROWS)]
    return np.array([[dot == "#" for dot in line] for line in lines], dtype=bool)


def _draw_level(image: np.ndarray, gray: int, r0: int, c0: int, stroke: int, side: int) -> None:
    """Draw ``gray`` as gray-0 dots ``stroke`` px square, top-left at (r0, c0)."""
    dots = level_glyphs(str(gray))
    if (dots.shape[1] + 4) * stroke > side or (dots.shape[0] + 4) * stroke > side:
        raise CanvasError(f"chip: the label {gray} ({dots.shape[1]} x 7 dots of {stroke} px, "
                          f"with a 2-dot margin) does not fit in a {side} px square; use "
                          f"larger squares")
    block = np.kron(dots, np.ones((stroke, stroke), dtype=bool))
    window = image[r0:r0 + block.shape[0], c0:c0 + block.shape[1]]
    window[block] = 0


def _ceil_px(value: float, pixel: float) -> int:
    n = value / pixel
    return int(round(n)) if abs(n - round(n)) <= 1e-9 * n else math.ceil(n)


def _format(value) -> str:
    if isinstance(value, float):
        text = f"{value:.6f}".rstrip("0").rstrip(".")
        return text if text not in ("", "-0") else "0"
    return str(value)


def manifest_text(chip: Chip) -> str:
    """The manifest CSV: header :data:`MANIFEST_COLUMNS`, one row a square, ``\\n`` newlines."""
    return _csv(MANIFEST_COLUMNS, chip.manifest_rows())


def response_manifest_text(chip: Chip) -> str:
    """The response manifest CSV: header :data:`RESPONSE_COLUMNS`, one row a response cell."""
    return _csv(RESPONSE_COLUMNS, chip.response_rows())


def _csv(columns: tuple[str, ...], rows: list[dict]) -> str:
    lines = [",".join(columns)]
    for row in rows:
        lines.append(",".join(_format(row[k]) for k in columns))
    return "\n".join(lines) + "\n"


def response_manifest_path(manifest: str | os.PathLike) -> Path:
    """Where the response manifest of a chip whose manifest is ``manifest`` goes:
    ``CHIP.csv`` -> ``CHIP.response.csv``."""
    manifest = Path(manifest)
    return manifest.with_name(f"{manifest.stem}.response{manifest.suffix}")


def chip_family(out_tif: str | os.PathLike, manifest: str | os.PathLike | None = None,
                preview: str | os.PathLike | None = None) -> list[Path]:
    """The files an earlier ``chip`` run may have left under these output names: ``CHIP.tif``
    and ``CHIP_1.tif``, ``CHIP_2.tif``, ... with their manifests, response manifests, sidecars
    and previews, as they stand now; sidecars first, then companions, then masks (the order in
    which an :class:`~graylitho_cad.io.commit.OutputSet` removes them)."""
    import re

    out_tif = Path(out_tif)
    manifest = Path(manifest) if manifest is not None else out_tif.with_suffix(".csv")
    kinds = [out_tif.with_suffix(".json"), manifest, response_manifest_path(manifest),
             *([Path(preview)] if preview else []), out_tif]
    found: list[Path] = []
    for base in kinds:
        stem, suffix = (base.name[:-len(".response.csv")], ".response.csv") \
            if base.name.endswith(".response.csv") else (base.stem, base.suffix)
        numbered = re.compile(rf"^{re.escape(stem)}(?:_[0-9]+)?{re.escape(suffix)}$")
        try:
            names = sorted(os.listdir(base.parent))
        except OSError:
            continue
        for name in names:
            path = base.parent / name
            if numbered.match(name) and path not in found and (path.is_file() or
                                                                path.is_symlink()):
                found.append(path)
    return found


def write_chip_parts(chip: Chip, out, out_tif: Path, manifest: Path) -> None:
    """Write the chip's mask and manifests into the parts of the output set ``out``."""
    from ...io.tiff import write_tiff

    write_tiff(out.part(out_tif), chip.image, pixel=chip.pixel, force=True)
    out.part(manifest).write_bytes(manifest_text(chip).encode("utf-8"))
    if chip.cells:
        out.part(response_manifest_path(manifest)).write_bytes(
            response_manifest_text(chip).encode("utf-8"))


def write_chip(chip: Chip, out_tif: str | os.PathLike, *,
               manifest: str | os.PathLike | None = None, preview=None,
               force: bool = False) -> tuple[Path, Path]:
    """Write the chip mask (TIFF) and its manifest (CSV, by default beside it with ``.csv``),
    with response cells their manifest (:func:`response_manifest_path`), and ``preview(path)``
    (a function that writes the PNG preview) if given, as one committed set.

    Every output is checked before any is written; the files of an earlier run under the same
    names that this one does not write (``CHIP_1.tif``, ...) are removed in the same commit.
    Returns the mask's and the manifest's paths.
    """
    from ...io.atomic import check_outputs_writable
    from ...io.commit import OutputSet

    out_tif = Path(out_tif)
    manifest = Path(manifest) if manifest is not None else out_tif.with_suffix(".csv")
    preview_path = Path(preview[0]) if preview else None
    outputs = [out_tif, manifest, *([response_manifest_path(manifest)] if chip.cells else [])]
    check_outputs_writable([*outputs, *([preview_path] if preview_path else [])], force=force,
                           names="the chip mask and its manifest"
                           + ("s" if chip.cells else "") + (" and the preview" if preview
                                                           else ""))
    keep = {*outputs, preview_path}

    def stale() -> list[Path]:
        return [p for p in chip_family(out_tif, manifest, preview_path) if p not in keep]

    check_outputs_writable(stale(), force=force, names="the files of an earlier chip")
    with OutputSet(out_tif, sidecar=None, others=[*outputs[1:], preview_path], removed=stale,
                   force=force) as out:
        write_chip_parts(chip, out, out_tif, manifest)
        if preview:
            preview[1](out.part(preview_path))
    return out_tif, manifest
