"""Depths of a calibration chip's squares and response cells, read from a height map of it.

The chip mask (``CHIP.tif``) and its manifests (``CHIP.csv``, ``CHIP.response.csv``) say where
each square and cell is. The height map is taken in chip coordinates: its origin (µm, where
its lower-left corner lies on the chip) from the file when it states one (x y z text, Gwyddion),
else ``origin`` (a TIFF's default is (0, 0)). It is levelled (offset and tilts) on the
unexposed resist: the chip's gray-0 pixels farther than ``margin`` from any lit pixel. The depth
of a square or cell is the mean of minus the levelled height over its central region: a square
of side ``size / 2`` (away from its edges and from the level label in its top-left corner),
and never closer than ``margin`` to its edges.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import MeasurementError, excerpt
from ..io.table import read_records

#: Default distance from edges, µm, of the regions read (beyond a point spread's reach).
MARGIN = 5.0


@dataclass(frozen=True)
class ChipDepths:
    """The measured depth (µm, NaN when the map does not cover it) of each square and cell."""

    square_gray: np.ndarray
    square_depth: np.ndarray
    cell_gray: np.ndarray
    cell_coverage: np.ndarray
    cell_depth: np.ndarray
    levelled_on: int  # pixels of unexposed resist the map was levelled on


def read_manifest(path: str | os.PathLike, columns: tuple[str, ...]) -> list[dict]:
    """The rows of a chip manifest (CSV with a header naming at least ``columns``)."""
    from ..files import read_input_text

    path = Path(path)
    text = read_input_text(path, what="chip manifest")
    _, header, records = read_records(text, source=str(path))
    missing = [c for c in columns if c not in header]
    if missing:
        raise MeasurementError(f"{path}: not a chip manifest (no column {missing[0]!r}; "
                               f"expected {','.join(columns)})")
    rows = []
    for line, row in records:
        try:
            values = {k: float(row[k]) for k in columns}
        except (TypeError, ValueError):
            raise MeasurementError(f"{path} line {line}: {','.join(columns)} must be "
                                   f"numbers") from None
        bad = next((k for k, v in values.items() if not math.isfinite(v)), None)
        if bad is not None:
            raise MeasurementError(f"{path} line {line}: {bad} {excerpt(row[bad])} must be a "
                                   f"finite number")
        if "gray" in values and not (values["gray"] == int(values["gray"])
                                     and 0 <= values["gray"] <= 65535):
            raise MeasurementError(f"{path} line {line}: gray {excerpt(row['gray'])} must be "
                                   f"a whole gray level in 0..65535")
        rows.append(values)
    return rows


def _central(height_map, x: float, y: float, size: float, margin: float) -> np.ndarray:
    half = min(size / 4, size / 2 - margin)
    if half <= 0:
        raise MeasurementError(f"a {size:g} µm square leaves nothing {margin:g} µm from its "
                               f"edges; lower --margin")
    p = height_map.pixel
    n = max(int(np.floor(2 * half / p)), 1)
    offsets = (np.arange(n) - (n - 1) / 2) * p
    xx, yy = np.meshgrid(x + offsets, y + offsets)
    return height_map.sample(xx.ravel(), yy.ravel())


def chip_depths(height_map, chip_image: np.ndarray, chip_pixel: float, squares: list[dict],
                cells: list[dict], *, margin: float = MARGIN, where: str = "height map"
                ) -> ChipDepths:
    """Read the depths (see the module doc).

    Parameters
    ----------
    height_map : HeightMap
        The measured map (µm), in chip coordinates.
    chip_image : (rows, cols) ndarray
        The chip mask, row 0 at the top.
    chip_pixel : float
        The chip's pixel, µm.
    squares, cells : lists of dict
        Manifest rows (``gray``, ``x_um``, ``y_um``, ``size_um``, and for cells ``coverage``).
    margin : float, >= 0
        Distance from edges, µm.
    """
    from scipy.ndimage import binary_dilation

    rows, cols = chip_image.shape
    k = max(int(np.ceil(margin / chip_pixel)), 1)
    lit = binary_dilation(chip_image > 0, structure=np.ones((2 * k + 1, 2 * k + 1), dtype=bool))
    r, c = np.nonzero(~lit)
    x = (c + 0.5) * chip_pixel
    y = (rows - r - 0.5) * chip_pixel
    z = height_map.sample(x, y)
    ok = np.isfinite(z)
    if ok.sum() < 10:
        raise MeasurementError(f"{where}: fewer than 10 points of unexposed resist (gray 0, "
                               f"{margin:g} µm from the squares) fall on the map, so it cannot "
                               f"be levelled; scan the gaps between the squares too")
    a = np.column_stack([np.ones(ok.sum()), x[ok], y[ok]])
    plane, *_ = np.linalg.lstsq(a, z[ok], rcond=None)

    def depth_at(row: dict) -> float:
        zs = _central(height_map, row["x_um"], row["y_um"], row["size_um"], margin)
        good = np.isfinite(zs)
        if good.sum() < max(4, zs.size // 2):
            return float("nan")
        level = plane[0] + plane[1] * row["x_um"] + plane[2] * row["y_um"]
        return float(level - np.mean(zs[good]))

    return ChipDepths(
        square_gray=np.array([s["gray"] for s in squares], dtype=np.float64),
        square_depth=np.array([depth_at(s) for s in squares]),
        cell_gray=np.array([s["gray"] for s in cells], dtype=np.float64),
        cell_coverage=np.array([s["coverage"] for s in cells], dtype=np.float64),
        cell_depth=np.array([depth_at(s) for s in cells]),
        levelled_on=int(ok.sum()))
