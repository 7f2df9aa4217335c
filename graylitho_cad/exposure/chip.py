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

from ..errors import CalibrationError, CanvasError
from .levels import gray_dtype

#: The canvas tried first, µm (a Smart Print UV field); grown when the squares do not fit.
DEFAULT_CANVAS = (960.0, 540.0)

#: Manifest columns, in order.
MANIFEST_COLUMNS = ("id", "gray", "x_um", "y_um", "size_um", "depth_um")

ORDERS = ("ascending", "descending", "shuffled")


@dataclass(frozen=True)
class ChipSquare:
    """One square of the chip: its id (1..N), gray level and centre (µm, y up)."""

    id: int
    gray: int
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

    def manifest_rows(self) -> list[dict]:
        """The manifest as dicts with the keys :data:`MANIFEST_COLUMNS` (depth_um empty)."""
        return [{"id": s.id, "gray": s.gray, "x_um": s.x, "y_um": s.y, "size_um": s.size,
                 "depth_um": ""} for s in self.squares]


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


def make_chip(*, count: int | None = None, levels: list[int] | None = None, size: float = 100.0,
              gap: float = 20.0, pixel: float = 0.5,
              canvas: tuple[float, float] | None = None, order: str = "ascending",
              seed: int = 0, g_max: int = 255, labels: bool = False) -> Chip:
    """Lay out a calibration chip.

    Parameters
    ----------
    count : int, >= 1, optional
        Number of squares, 50 by default (or ``len(levels)``).
    levels : list of int in 1..g_max, optional
        Gray level of each square, distinct; by default ``count`` evenly spaced levels 1..150.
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
    if levels is None:
        levels = default_levels(50 if count is None else count)
    else:
        levels = [int(v) for v in levels]
        if count is not None and count != len(levels):
            raise CalibrationError(f"chip: count={count} does not match the {len(levels)} "
                                   f"levels given")
        if not levels:
            raise CalibrationError("chip: levels must not be empty")
        if len(set(levels)) != len(levels):
            repeated = next(v for v in levels if levels.count(v) > 1)
            raise CalibrationError(f"chip: level {repeated} is given twice; levels must be "
                                   f"distinct")
    for v in levels:
        if not 1 <= v <= g_max:
            raise CalibrationError(f"chip: level {v} is outside 1..{g_max} (0 is the background)")
    if order == "ascending":
        levels = sorted(levels)
    elif order == "descending":
        levels = sorted(levels, reverse=True)
    elif order == "shuffled":
        levels = [levels[i] for i in np.random.default_rng(seed).permutation(len(levels))]
    else:
        raise CalibrationError(f"chip: order={order!r} must be one of {', '.join(ORDERS)}")

    s_px = _whole_pixels("size", size, pixel)
    g_px = _whole_pixels("gap", gap, pixel)
    cells = len(levels) + 1  # the first cell holds the mark
    pitch = s_px + g_px

    def extent(n: int) -> int:  # grid of n cells plus the border, in pixels
        return n * s_px + (n - 1) * g_px + 2 * g_px

    if canvas is None:
        base_w = _ceil_px(DEFAULT_CANVAS[0], pixel)
        base_h = _ceil_px(DEFAULT_CANVAS[1], pixel)
        cols_fit = max((base_w - g_px) // pitch, 0)
        rows_fit = max((base_h - g_px) // pitch, 0)
        if cols_fit * rows_fit >= cells:
            w_px, h_px = base_w, base_h
            cols = cols_fit
        else:
            best: tuple[int, int, int] | None = None
            for c in range(1, cells + 1):
                r = math.ceil(cells / c)
                w, h = max(base_w, extent(c)), max(base_h, extent(r))
                if best is None or (w * h, w) < (best[0] * best[1], best[0]):
                    best = (w, h, c)
            assert best is not None  # cells >= 1: the mark's cell
            w_px, h_px, cols = best
    else:
        w_px = _whole_pixels("canvas width", float(canvas[0]), pixel)
        h_px = _whole_pixels("canvas height", float(canvas[1]), pixel)
        cols = max((w_px - g_px) // pitch, 0)
        rows_fit = max((h_px - g_px) // pitch, 0)
        if cols * rows_fit < cells:
            raise CanvasError(
                f"chip: canvas {canvas[0]:g} x {canvas[1]:g} µm holds {cols * rows_fit} cells of "
                f"{size:g} µm with gap {gap:g} µm, but {len(levels)} squares and the mark need "
                f"{cells}; enlarge the canvas or leave it unset to grow it")
    cols = min(cols, cells)
    rows = math.ceil(cells / cols)
    grid_w, grid_h = extent(cols) - 2 * g_px, extent(rows) - 2 * g_px
    left = (w_px - grid_w) // 2
    top = (h_px - grid_h) // 2

    image = np.zeros((h_px, w_px), dtype=dtype)
    stroke = max(1, s_px // 50) if labels else 0
    width_um, height_um = w_px * pixel, h_px * pixel
    squares: list[ChipSquare] = []
    for cell in range(cells):
        r0 = top + (cell // cols) * pitch
        c0 = left + (cell % cols) * pitch
        if cell == 0:
            arm = max(1, round(s_px / 8))
            image[r0:r0 + arm, c0:c0 + s_px] = g_max              # long arm along the top
            image[r0:r0 + s_px // 2, c0:c0 + arm] = g_max         # short arm down the left
            mark = (c0 * pixel, height_um - (r0 + s_px // 2) * pixel,
                    (c0 + s_px) * pixel, height_um - r0 * pixel)
            continue
        gray = levels[cell - 1]
        image[r0:r0 + s_px, c0:c0 + s_px] = gray
        if labels:
            _draw_level(image, gray, r0 + 2 * stroke, c0 + 2 * stroke, stroke, s_px)
        squares.append(ChipSquare(id=cell, gray=gray, x=(c0 + s_px / 2) * pixel,
                                  y=height_um - (r0 + s_px / 2) * pixel, size=s_px * pixel))
    return Chip(image=image, squares=squares, pixel=float(pixel), canvas=(width_um, height_um),
                mark=mark, g_max=int(g_max), grid=(cols, rows), label_stroke=stroke)


def level_glyphs(text: str) -> np.ndarray:
    """The dots of ``text`` in the label font: (7, 6 n − 1) bool, True where a dot is lit."""
    from ..design.labels import GLYPH_ROWS, GLYPHS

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
    lines = [",".join(MANIFEST_COLUMNS)]
    for row in chip.manifest_rows():
        lines.append(",".join(_format(row[k]) for k in MANIFEST_COLUMNS))
    return "\n".join(lines) + "\n"


def write_chip(chip: Chip, out_tif: str | os.PathLike, *,
               manifest: str | os.PathLike | None = None,
               force: bool = False) -> tuple[Path, Path]:
    """Write the chip mask (TIFF) and its manifest (CSV, by default beside it with ``.csv``).

    Both outputs are checked before either is written, and each is written atomically.
    Returns the two paths.
    """
    from ..io.atomic import check_outputs_writable, write_bytes
    from ..io.tiff import write_tiff

    out_tif = Path(out_tif)
    manifest = Path(manifest) if manifest is not None else out_tif.with_suffix(".csv")
    check_outputs_writable([out_tif, manifest], force=force, names="the chip mask and its "
                                                                   "manifest")
    write_tiff(out_tif, chip.image, pixel=chip.pixel, force=force)
    write_bytes(manifest, manifest_text(chip).encode("utf-8"), force=force)
    return out_tif, manifest
