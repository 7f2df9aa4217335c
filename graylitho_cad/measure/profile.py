"""The expected surface along a line: sampling design maps, and a stylus tip riding on them.

A line ``X0,Y0,X1,Y1`` (µm, design coordinates) is parametrised by the distance u from its start,
0 <= u <= L. Maps on the design grid are sampled bilinearly between pixel centres (values held
constant beyond the outermost centres); gray levels by the nearest pixel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import MeasurementError
from ..units import parse_length


@dataclass(frozen=True)
class Line:
    """A straight line on the design, from (x0, y0) to (x1, y1), µm."""

    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def length(self) -> float:
        return math.hypot(self.x1 - self.x0, self.y1 - self.y0)

    def points(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Design coordinates (x, y), µm, at distances ``u`` along the line."""
        t = np.asarray(u, dtype=np.float64) / self.length
        return self.x0 + t * (self.x1 - self.x0), self.y0 + t * (self.y1 - self.y0)

    def as_list(self) -> list[float]:
        return [self.x0, self.y0, self.x1, self.y1]


def parse_line(text: str, *, option: str = "--line") -> Line:
    """``"X0,Y0,X1,Y1"`` (µm, or with units) -> :class:`Line`; messages name ``option``.

    >>> parse_line("10,5,110,5").length
    100.0
    """
    parts = [p for p in str(text).split(",")]
    if len(parts) != 4:
        raise MeasurementError(f"{option} {text!r} must be four numbers X0,Y0,X1,Y1 (µm)")
    try:
        values = [parse_length(p.strip()) for p in parts]
    except ValueError as error:
        raise MeasurementError(f"{option} {text!r}: {error}") from None
    line = Line(*values)
    if not line.length > 0:
        raise MeasurementError(f"{option} {text!r}: the line has length 0")
    return line


def check_inside(line: Line, width: float, height: float, *, where: str,
                 option: str = "--line") -> None:
    """Refuse a line that leaves the canvas (a typo in a coordinate, mostly)."""
    tol = 1e-9 * max(width, height)
    for x, y in ((line.x0, line.y0), (line.x1, line.y1)):
        if not (-tol <= x <= width + tol and -tol <= y <= height + tol):
            raise MeasurementError(f"{option} {','.join(f'{v:g}' for v in line.as_list())}: the "
                                   f"point ({x:g}, {y:g}) lies outside the {width:g} x "
                                   f"{height:g} µm canvas of {where}")


def _coords(line: Line, u: np.ndarray, pixel: float, rows: int):
    x, y = line.points(u)
    return rows - y / pixel - 0.5, x / pixel - 0.5


def sample_bilinear(image: np.ndarray, pixel: float, line: Line, u: np.ndarray) -> np.ndarray:
    """Bilinear samples of a design-grid map along ``line`` at distances ``u``."""
    from scipy.ndimage import map_coordinates

    r, c = _coords(line, u, pixel, image.shape[0])
    return map_coordinates(np.asarray(image, dtype=np.float64), [r, c], order=1, mode="nearest")


def sample_nearest(image: np.ndarray, pixel: float, line: Line, u: np.ndarray) -> np.ndarray:
    """The value of the pixel each point of the line falls in."""
    rows, cols = image.shape
    x, y = line.points(u)
    r = np.clip(np.floor(rows - y / pixel).astype(np.int64), 0, rows - 1)
    c = np.clip(np.floor(x / pixel).astype(np.int64), 0, cols - 1)
    return image[r, c]


def edge_distance(gray: np.ndarray, pixel: float) -> np.ndarray:
    """Distance, µm, from each pixel centre to the nearest boundary between different levels
    (the canvas edge counts where the level is not 0: outside the canvas is dark)."""
    from scipy.ndimage import distance_transform_edt

    g = np.pad(np.asarray(gray), 1, constant_values=0)
    differs = np.zeros(g.shape, dtype=bool)
    for axis in (0, 1):
        d = np.diff(g, axis=axis) != 0
        lo = [slice(None)] * 2
        hi = [slice(None)] * 2
        lo[axis], hi[axis] = slice(0, -1), slice(1, None)
        differs[tuple(lo)] |= d
        differs[tuple(hi)] |= d
    if not differs.any():
        return np.full(gray.shape, np.inf)
    # Pixel centres next to a change are half a pixel from it.
    dist = (distance_transform_edt(~differs) + 0.5) * pixel
    return dist[1:-1, 1:-1]


#: The tip's profile is sampled at least this many times over its radius.
TIP_SAMPLES = 100


def tip_dilate(z: np.ndarray, step: float, radius: float) -> np.ndarray:
    """The path of a spherical stylus tip's lowest point riding a profile.

    ``z_tip(u) = max over |v| <= R of z(u + v) + sqrt(R² − v²) − R`` on a uniform grid of
    ``step`` µm (values beyond the ends held). Radius 0 returns ``z``.

    The profile is taken as linear between samples. A 1 µm tip entering a 5 µm deep trench
    whose wall is 0.5 µm wide rests on the corner: 0.134 µm (1 − sqrt(1 − 0.5²)) down half a
    micrometre inside, 0.959 µm down 1 µm inside, on the floor beyond:

    >>> z = np.array([0., 0., 0., 0., 0., -5., -5., -5., -5., -5., -5., -5., 0., 0., 0.])
    >>> tip_dilate(z, 0.5, 1.0)[3:8].round(3).tolist()
    [0.0, 0.0, -0.134, -0.959, -5.0]
    """
    z = np.asarray(z, dtype=np.float64)
    if not radius > 0:
        return z.copy()
    # The tip's flanks are steep near |v| = R: sample v finely enough (the profile linearly
    # interpolated in between), then return the original grid.
    m = int(math.ceil(step / (radius / TIP_SAMPLES) - 1e-9))
    if m > 1 and z.size > 1:
        fine = np.interp(np.arange((z.size - 1) * m + 1) / m, np.arange(z.size), z)
        return tip_dilate(fine, step / m, radius)[::m].copy()
    # Beyond the profile's ends the held end value with a lower flank never wins: a tip wider
    # than the profile reaches no farther than its length.
    k = min(int(math.floor(radius / step + 1e-9)), z.size)
    if k == 0:
        return z.copy()
    padded = np.pad(z, k, mode="edge")
    out = np.full(z.shape, -np.inf)
    n = z.size
    for j in range(-k, k + 1):
        v = j * step
        lift = math.sqrt(max(radius * radius - v * v, 0.0)) - radius
        np.maximum(out, padded[k + j:k + j + n] + lift, out=out)
    return out
