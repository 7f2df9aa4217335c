"""The canvas and its sampling grid: where each pixel of the mask samples the design."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CanvasError


@dataclass(frozen=True)
class Grid:
    """Sample points of a canvas window.

    The window's top-left corner is at (x0, y_top); sample (r, c) lies at
    x = x0 + (c + 0.5)·step, y = y_top − (r + 0.5)·step. Row 0 is the top.
    """

    x0: float
    y_top: float
    step: float
    rows: int
    cols: int


@dataclass(frozen=True)
class Canvas:
    """The design area: x in [0, width], y in [0, height], µm, sampled every ``pixel`` µm.

    >>> Canvas(960, 540, 0.5).shape
    (1080, 1920)
    """

    width: float
    height: float
    pixel: float

    def __post_init__(self) -> None:
        for name in ("width", "height", "pixel"):
            value = getattr(self, name)
            if not value > 0:
                raise CanvasError(f"canvas: {name}={value:g} must be > 0")
        for name, length in (("width", self.width), ("height", self.height)):
            count = length / self.pixel
            if abs(count - round(count)) > 1e-9 * max(count, 1.0):
                raise CanvasError(f"canvas: {name}={length:g} µm is not a whole number of "
                                  f"{self.pixel:g} µm pixels ({count:.6g})")

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the image."""
        return round(self.height / self.pixel), round(self.width / self.pixel)

    def grid(self, *, subsamples: int = 1) -> Grid:
        """Pixel centres (subsamples = 1) or an N x N grid of sub-samples inside each pixel."""
        rows, cols = self.shape
        return Grid(0.0, self.height, self.pixel / subsamples, rows * subsamples,
                    cols * subsamples)

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """x of each column and y of each row of pixel centres, µm."""
        rows, cols = self.shape
        return ((np.arange(cols) + 0.5) * self.pixel,
                self.height - (np.arange(rows) + 0.5) * self.pixel)
