"""Top-view rasterization: the height map is the highest triangle above each sample point.

A z-buffer compiled with numba: every upward-facing triangle of every instance is interpolated
barycentrically at the sample points it covers, keeping the maximum. Downward-facing and vertical
triangles never hold the top of a closed solid and are skipped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .errors import CanvasError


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


@numba.njit(cache=True, nogil=True)
def _zbuffer(vertices, triangles, transforms, x0, y_top, step, out):  # pragma: no cover (jit)
    rows, cols = out.shape
    n_vertices = vertices.shape[0]
    xs = np.empty(n_vertices)
    ys = np.empty(n_vertices)
    zs = np.empty(n_vertices)
    x_end = x0 + cols * step
    y_end = y_top - rows * step
    eps = 1e-9
    for k in range(transforms.shape[0]):
        c, s, tx, ty, tz = (transforms[k, 0], transforms[k, 1], transforms[k, 2],
                            transforms[k, 3], transforms[k, 4])
        xmin = np.inf
        xmax = -np.inf
        ymin = np.inf
        ymax = -np.inf
        for i in range(n_vertices):
            x = c * vertices[i, 0] - s * vertices[i, 1] + tx
            y = s * vertices[i, 0] + c * vertices[i, 1] + ty
            xs[i] = x
            ys[i] = y
            zs[i] = vertices[i, 2] + tz
            xmin = min(xmin, x)
            xmax = max(xmax, x)
            ymin = min(ymin, y)
            ymax = max(ymax, y)
        if xmax < x0 or xmin > x_end or ymax < y_end or ymin > y_top:
            continue
        for t in range(triangles.shape[0]):
            a = triangles[t, 0]
            b = triangles[t, 1]
            d = triangles[t, 2]
            ax, ay, bx, by, dx, dy = xs[a], ys[a], xs[b], ys[b], xs[d], ys[d]
            area = (bx - ax) * (dy - ay) - (dx - ax) * (by - ay)
            if area <= 1e-12 * ((bx - ax) ** 2 + (by - ay) ** 2 + (dx - ax) ** 2
                                + (dy - ay) ** 2):
                continue  # facing down or seen edge-on
            lo_x = min(ax, bx, dx)
            hi_x = max(ax, bx, dx)
            lo_y = min(ay, by, dy)
            hi_y = max(ay, by, dy)
            c0 = max(0, int(np.ceil((lo_x - x0) / step - 0.5 - eps)))
            c1 = min(cols - 1, int(np.floor((hi_x - x0) / step - 0.5 + eps)))
            r0 = max(0, int(np.ceil((y_top - hi_y) / step - 0.5 - eps)))
            r1 = min(rows - 1, int(np.floor((y_top - lo_y) / step - 0.5 + eps)))
            if c0 > c1 or r0 > r1:
                continue
            za, zb, zd = zs[a], zs[b], zs[d]
            inv = 1.0 / area
            for r in range(r0, r1 + 1):
                py = y_top - (r + 0.5) * step
                for col in range(c0, c1 + 1):
                    px = x0 + (col + 0.5) * step
                    wa = ((bx - px) * (dy - py) - (dx - px) * (by - py)) * inv
                    wb = ((dx - px) * (ay - py) - (ax - px) * (dy - py)) * inv
                    wd = 1.0 - wa - wb
                    if wa >= -eps and wb >= -eps and wd >= -eps:
                        z = wa * za + wb * zb + wd * zd
                        if z > out[r, col]:
                            out[r, col] = z


def rasterize(placements, grid: Grid, *, out: np.ndarray | None = None) -> np.ndarray:
    """Height map (rows, cols), µm, of placed meshes over ``grid``: 0 where there is no solid.

    Parameters
    ----------
    placements : iterable of scene.Placement
    grid : Grid
    out : (rows, cols) float64 ndarray, optional
        Heights to raise in place (the maximum is kept).
    """
    if out is None:
        out = np.zeros((grid.rows, grid.cols))
    for placement in placements:
        mesh = placement.mesh
        _zbuffer(mesh.vertices, mesh.triangles, np.ascontiguousarray(placement.transforms),
                 float(grid.x0), float(grid.y_top), float(grid.step), out)
    return out


def block_mean(samples: np.ndarray, n: int) -> np.ndarray:
    """Mean over each n x n block: (rows·n, cols·n) -> (rows, cols)."""
    if n == 1:
        return samples
    rows, cols = samples.shape[0] // n, samples.shape[1] // n
    return samples.reshape(rows, n, cols, n).mean(axis=(1, 3))
