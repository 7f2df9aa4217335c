"""Halftone binary masks: a chrome photomask whose sub-resolution openings give the local exposure.

A mask aligner passes light or not: a gray level's exposure e(g) becomes the open *area fraction*
of the mask around it, on a grid finer than the aligner resolves, and the aligner's blur (its
point spread) averages the openings back into a local exposure. Two methods:

- ``dots``: the image is cut into square cells of side ``cell`` (from its top-left corner, a
  whole number of design pixels). A cell whose mean exposure f is at most 1/2 is chrome with one
  centred square opening of area f times the cell's; a brighter cell is open with one centred
  chrome island of area (1 − f) times the cell's (so every fill from 0 to 1 can be written), each
  side a whole number of address units. A square narrower than ``min_feature``, or a band of
  chrome or of open area between squares narrower than it, cannot be written: the cell takes the
  nearest writable side (by area) and is counted as clipped.
- ``diffusion``: the image is cut into square elements of side ``min_feature`` (rounded up to the
  address grid), each fully open or chrome, chosen by Floyd-Steinberg error diffusion of the
  elements' mean exposure (serpentine, as :mod:`graylitho_cad.exposure.halftone.dither`): every
  opening
  and every chrome line is at least one element wide.

The binary mask is on the mask shop's address grid, ``address`` (a whole fraction of the design
pixel); True is open (light passes). All lengths here are on the wafer (design µm); a projection
aligner's reduction is applied by the caller when it writes the file. The predicted exposure is
the open fraction of each design pixel (the exact area average of the binary mask), blurred by
the aligner's point spread.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from ...errors import RecipeError

METHODS = ("dots", "diffusion")
#: Relative tolerance for lengths that must be whole multiples of one another.
TOLERANCE = 1e-9
#: Address-grid pixels a halftone mask may have at most.
MAX_PIXELS = 2_000_000_000


def _whole(length: float, unit: float, what: str) -> int:
    n = round(length / unit)
    if n < 1 or abs(n * unit - length) > TOLERANCE * max(length, unit):
        raise RecipeError(f"{what}")
    return n


@dataclass(frozen=True)
class HalftoneSpec:
    """How to halftone: ``method`` (dots or diffusion), the ``cell`` of a dot (µm, on the
    wafer), the smallest opening and chrome line ``min_feature`` (µm) and the ``address`` grid
    of the binary mask (µm; by default a quarter of the design pixel)."""

    method: str
    min_feature: float
    cell: float | None = None
    address: float | None = None

    def __post_init__(self):
        if self.method not in METHODS:
            raise RecipeError(f"halftone method={self.method!r} must be {' or '.join(METHODS)}")
        if not self.min_feature > 0:
            raise RecipeError(f"min_feature={self.min_feature:g} µm must be > 0")
        if self.method == "dots" and self.cell is None:
            raise RecipeError("halftone dots need cell= (the side of each dot's cell, e.g. "
                              "2um)")
        if self.cell is not None and not self.cell > 0:
            raise RecipeError(f"cell={self.cell:g} µm must be > 0")

    def grid(self, pixel: float) -> tuple[float, int, int, int]:
        """(address µm, address units per design pixel, per cell or element, per minimum
        feature) on a design grid of ``pixel`` µm, each checked."""
        address = self.address or pixel / 4
        per_pixel = _whole(pixel, address, f"address={address:g} µm must divide the design "
                                           f"pixel {pixel:g} µm a whole number of times")
        feature = max(1, math.ceil(self.min_feature / address - TOLERANCE))
        if self.method == "dots":
            cell = cast(float, self.cell)  # the dots method requires a cell
            pixels = _whole(cell, pixel, f"cell={cell:g} µm must be a whole number "
                                         f"of design pixels ({pixel:g} µm)")
            per_cell = pixels * per_pixel  # below 2 features a cell is closed or open
        else:
            per_cell = feature
        return address, per_pixel, per_cell, feature

    def describe(self, pixel: float) -> dict:
        address, per_pixel, per_cell, feature = self.grid(pixel)
        out = {"method": self.method, "min_feature_um": self.min_feature,
               "address_um": address, "min_feature_on_grid_um": feature * address}
        if self.method == "dots":
            out.update(cell_um=per_cell * address,
                       shape="one centred square per cell: an opening in chrome where the "
                             "cell's exposure is at most 1/2, a chrome island in an open cell "
                             "above",
                       cells="from the image's top-left corner")
        else:
            out.update(element_um=per_cell * address,
                       scheme="Floyd-Steinberg error diffusion in exposure, serpentine")
        return out


def block_mean(image: np.ndarray, n: int) -> np.ndarray:
    """Mean of each n x n block (from the top-left; partial blocks at the right and bottom edges
    averaged over their part)."""
    rows, cols = image.shape
    pr, pc = -rows % n, -cols % n
    if image.dtype == np.bool_:  # counts, exact as integers: summed in bytes, then wider
        padded = np.pad(image.view(np.uint8), ((0, pr), (0, pc)))
        sums = padded.reshape(rows + pr, (cols + pc) // n, n).sum(axis=2, dtype=np.int64)
        sums = sums.reshape((rows + pr) // n, n, (cols + pc) // n).sum(axis=1)
    else:
        padded = np.pad(np.asarray(image, dtype=np.float64), ((0, pr), (0, pc)))
        sums = padded.reshape((rows + pr) // n, n, (cols + pc) // n, n).sum(axis=(1, 3))
    rcount = np.minimum(n, rows - np.arange(0, rows + pr, n))
    ccount = np.minimum(n, cols - np.arange(0, cols + pc, n))
    return sums / np.outer(rcount, ccount)


def _upsample(image: np.ndarray, n: int) -> np.ndarray:
    return np.repeat(np.repeat(image, n, axis=0), n, axis=1)


@dataclass(frozen=True)
class Halftone:
    """A halftoned mask: ``binary`` (True = open) on the ``address`` grid (µm), ``per_pixel``
    address units to a design pixel, and what was done (``stats``)."""

    binary: np.ndarray
    address: float
    per_pixel: int
    stats: dict
    known_fill: np.ndarray | None = field(default=None, repr=False, compare=False)

    def fill(self) -> np.ndarray:
        """Open fraction of each design pixel (the exposure the mask lets through, before blur)."""
        if self.known_fill is not None:
            return self.known_fill
        return block_mean(self.binary, self.per_pixel)


def dot_sides(fill: np.ndarray, per_cell: int, feature: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each cell's square (address units), whether it is a chrome island in an open cell rather
    than an opening in a chrome one, and whether min-feature rules clipped it.

    A cell of fill f <= 1/2 is chrome with a centred opening of side near ``per_cell`` √f; one
    of f > 1/2 is open with a centred chrome island of side near ``per_cell`` √(1 − f). A side
    is 0 (no opening: closed; no island: fully open) or from ``feature`` to
    ``per_cell - feature``, so that the chrome (or open) band between two squares is at least
    ``feature``; where a cell meets a neighbour of the other kind, its own margin is the whole
    band, so there the side goes up to ``per_cell - 2 feature`` only. Of the sides allowed, the
    one whose area is nearest the fill's.

    >>> sides, island, clipped = dot_sides(np.array([[0.0, 0.01, 0.25]]), 10, 2)
    >>> sides.tolist(), island.tolist(), clipped.tolist()
    ([[0, 0, 5]], [[False, False, False]], [[False, True, False]])
    >>> sides, island, clipped = dot_sides(np.array([[0.75, 0.99, 1.0]]), 10, 2)
    >>> sides.tolist(), island.tolist(), clipped.tolist()
    ([[5, 0, 0]], [[True, True, True]], [[False, True, False]])
    """
    fill = np.clip(np.asarray(fill, dtype=np.float64), 0.0, 1.0)
    island = fill > 0.5
    share = np.where(island, 1.0 - fill, fill)  # of the cell the square takes
    area = share * per_cell ** 2
    ideal = np.rint(per_cell * np.sqrt(share)).astype(np.int64)
    kind = np.pad(island, 1, mode="edge")
    centre = kind[1:-1, 1:-1]
    beside = ((kind[:-2, 1:-1] != centre) | (kind[2:, 1:-1] != centre)
              | (kind[1:-1, :-2] != centre) | (kind[1:-1, 2:] != centre))
    high = np.where(beside, per_cell - 2 * feature, per_cell - feature)
    square = np.clip(ideal, feature, np.maximum(feature, high))
    square = np.where(high >= feature, square, 0)
    sides = np.where(np.abs(square.astype(np.float64) ** 2 - area) < area, square, 0)
    return sides, island, sides != ideal


def halftone(exposure: np.ndarray, *, pixel: float, spec: HalftoneSpec) -> Halftone:
    """Halftone the exposure of each design pixel (0..1, row 0 at the top) into a binary mask.

    >>> ht = halftone(np.full((8, 8), 0.25), pixel=0.5, spec=HalftoneSpec("dots", 0.25, 2.0))
    >>> ht.binary.shape, float(ht.binary.mean())
    ((32, 32), 0.25)
    """
    address, per_pixel, per_cell, feature = spec.grid(pixel)
    exposure = np.clip(np.asarray(exposure, dtype=np.float64), 0.0, 1.0)
    rows, cols = exposure.shape
    shape = (rows * per_pixel, cols * per_pixel)
    if shape[0] * shape[1] > MAX_PIXELS:
        raise RecipeError(f"the halftone mask would be {shape[1]} x {shape[0]} address units of "
                          f"{address:g} µm, more than {MAX_PIXELS:,}; give a coarser address")
    stats: dict = {}
    if spec.method == "dots":
        cell_px = per_cell // per_pixel
        want = block_mean(exposure, cell_px)
        sides, island, clipped = dot_sides(want, per_cell, feature)
        offset = (per_cell - sides) // 2
        # A square cut by the image's right or bottom edge must stay a feature wide.
        for axis, size in ((0, shape[0]), (1, shape[1])):
            room = np.expand_dims(size - np.arange(want.shape[axis]) * per_cell, 1 - axis)
            cut = np.minimum(offset + sides, room) - offset
            narrow = (sides > 0) & (cut < np.minimum(sides, feature))
            clipped |= narrow
            sides = np.where(narrow, 0, sides)
            offset = (per_cell - sides) // 2
        local = np.arange(want.shape[0] * per_cell) % per_cell
        row_in = (local[:, None] >= np.repeat(offset, per_cell, axis=0)) & \
                 (local[:, None] < np.repeat(offset + sides, per_cell, axis=0))
        local = np.arange(want.shape[1] * per_cell) % per_cell
        col_in = (local[None, :] >= np.repeat(offset, per_cell, axis=1)) & \
                 (local[None, :] < np.repeat(offset + sides, per_cell, axis=1))
        inside = np.repeat(row_in, per_cell, axis=1) & np.repeat(col_in, per_cell, axis=0)
        binary = (inside != _upsample(island, per_cell))[:shape[0], :shape[1]]
        square = sides.astype(np.float64) ** 2 / per_cell ** 2
        got = np.where(island, 1.0 - square, square)
        stats.update(cells=int(want.size), cells_lit=int((want > 0).sum()),
                     islands=int(island.sum()), clipped_cells=int(clipped.sum()),
                     clipped_closed=int((clipped & ~island & (sides == 0)).sum()),
                     clipped_opened=int((clipped & island & (sides == 0)).sum()),
                     fill_error_rms=round(float(np.sqrt(np.mean((got - want) ** 2))), 6),
                     fill_error_max=round(float(np.abs(got - want).max(initial=0.0)), 6))
    else:
        from .dither import _diffuse
        from .kernels import element_means, pixel_fill

        want = element_means(np.ascontiguousarray(exposure, np.float32), per_pixel, per_cell,
                             *shape)
        index = _diffuse(want, want <= 0, np.array([0.0, 1.0]), True)
        binary = _upsample(index.astype(bool), per_cell)[:shape[0], :shape[1]]
        known = pixel_fill(index, per_cell, per_pixel, *shape)
        stats.update(elements=int(want.size), elements_open=int(index.sum()),
                     clipped_cells=0)
        stats["open_fraction"] = round(np.count_nonzero(binary) / binary.size, 6)
        return Halftone(np.ascontiguousarray(binary), address, per_pixel, stats, known)
    stats["open_fraction"] = round(np.count_nonzero(binary) / binary.size, 6)
    return Halftone(np.ascontiguousarray(binary), address, per_pixel, stats)
