"""Top-view rasterization: the height map is the highest triangle above each sample point.

A z-buffer compiled with numba: every upward-facing triangle of every instance is interpolated
barycentrically at the sample points it covers, keeping the maximum. Downward-facing and vertical
triangles never hold the top of a closed solid and are skipped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ..design.canvas import Grid

#: Sub-pixel phases closer than 1/PHASE_QUANTUM of a sample are one phase.
PHASE_QUANTUM = 1 << 24
#: Patches of instanced meshes are kept for reuse across windows up to this many bytes.
PATCH_CACHE_BYTES = 256 << 20


@dataclass(frozen=True)
class Window:
    """Rows r0..r0+rows-1 and columns c0..c0+cols-1 of a grid."""

    r0: int
    c0: int
    rows: int
    cols: int


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _patch(vertices, triangles, c, s, tz, f, g, step, i0, j0, rows, cols, out, r0,
           c0):  # pragma: no cover (jit)
    """Z-buffer of one mesh, turned by (c, s) and lifted by tz, into local samples.

    Local sample (i, j) lies at x = (j + 0.5 − f)·step, y = −(i + 0.5 − g)·step; samples
    i0..i0+rows-1, j0..j0+cols-1 are raised in ``out[r0 + i − i0, c0 + j − j0]``. Vertices are
    mapped into sample space, where sample (i, j) is the lattice point (j, i), so each value
    depends only on (i, j), never on the window: any split of the canvas gives the same numbers.
    """
    n = vertices.shape[0]
    pts = np.empty((n, 3))  # (j, i, z) side by side: one cache line per vertex
    inv = 1.0 / step
    for k in range(n):
        pts[k, 0] = (c * vertices[k, 0] - s * vertices[k, 1]) * inv - 0.5 + f
        pts[k, 1] = g - 0.5 - (s * vertices[k, 0] + c * vertices[k, 1]) * inv
        pts[k, 2] = vertices[k, 2] + tz
    eps = 1e-9
    j_last = j0 + cols - 1
    i_last = i0 + rows - 1
    for t in range(triangles.shape[0]):
        a = triangles[t, 0]
        b = triangles[t, 1]
        d = triangles[t, 2]
        # Reject by the column range first: most small triangles cover no sample at all.
        ax, bx, dx = pts[a, 0], pts[b, 0], pts[d, 0]
        j_lo = max(j0, int(np.ceil(min(ax, bx, dx) - eps)))
        j_hi = min(j_last, int(np.floor(max(ax, bx, dx) + eps)))
        if j_lo > j_hi:
            continue
        ay, by, dy = pts[a, 1], pts[b, 1], pts[d, 1]
        i_lo = max(i0, int(np.ceil(min(ay, by, dy) - eps)))
        i_hi = min(i_last, int(np.floor(max(ay, by, dy) + eps)))
        if i_lo > i_hi:
            continue
        # Counter-clockwise seen from above is clockwise in (j, i), whose i axis points down.
        area = (dx - ax) * (by - ay) - (bx - ax) * (dy - ay)
        if area <= 0.0:
            continue  # facing down or seen edge-on: never the top of a closed solid
        if area <= 1e-12 * ((bx - ax) ** 2 + (by - ay) ** 2 + (dx - ax) ** 2 + (dy - ay) ** 2):
            continue
        za, zb, zd = pts[a, 2], pts[b, 2], pts[d, 2]
        inv_area = 1.0 / area
        for i in range(i_lo, i_hi + 1):
            for j in range(j_lo, j_hi + 1):
                wa = ((dx - j) * (by - i) - (bx - j) * (dy - i)) * inv_area
                wb = ((ax - j) * (dy - i) - (dx - j) * (ay - i)) * inv_area
                wd = 1.0 - wa - wb
                if wa >= -eps and wb >= -eps and wd >= -eps:
                    # Relative to za, so a flat triangle gives its height exactly.
                    z = za + wb * (zb - za) + wd * (zd - za)
                    if z > out[r0 + i - i0, c0 + j - j0]:
                        out[r0 + i - i0, c0 + j - j0] = z


@numba.njit(cache=True, nogil=True)
def _stamp(patch, i0, j0, anchors, r0, c0, out):  # pragma: no cover (jit)
    """Raise ``out`` (window at r0, c0) to ``patch`` (local samples i0.., j0..) at every anchor."""
    rows, cols = out.shape
    p_rows, p_cols = patch.shape
    for k in range(anchors.shape[0]):
        top = anchors[k, 0] + i0 - r0
        left = anchors[k, 1] + j0 - c0
        if top >= rows or left >= cols or top + p_rows <= 0 or left + p_cols <= 0:
            continue
        for r in range(max(0, top), min(rows, top + p_rows)):
            for col in range(max(0, left), min(cols, left + p_cols)):
                v = patch[r - top, col - left]
                if v > out[r, col]:
                    out[r, col] = v


class Group:
    """Instances of one mesh that share rotation, lift and sub-sample phase.

    They differ only by whole samples, so the mesh is rasterized once (a patch) and stamped at
    each instance's anchor (m, n): local sample (i, j) is grid sample (m + i, n + j).
    """

    def __init__(self, mesh, c: float, s: float, tz: float, f: float, g: float,
                 anchors: np.ndarray, step: float) -> None:
        self.mesh, self.c, self.s, self.tz, self.f, self.g = mesh, c, s, tz, f, g
        self.anchors = np.ascontiguousarray(anchors, dtype=np.int64)
        self.step = step
        x_min, y_min, x_max, y_max = mesh.turned_extent(c, s)
        eps = 1e-9
        self.j_lo = int(np.ceil(x_min / step - 0.5 + f - eps))
        self.j_hi = int(np.floor(x_max / step - 0.5 + f + eps))
        self.i_lo = int(np.ceil(g - 0.5 - y_max / step - eps))
        self.i_hi = int(np.floor(g - 0.5 - y_min / step + eps))
        # Bounding box of every instance's patch, in grid samples.
        self.bounds = (int(self.anchors[:, 0].min()) + self.i_lo,
                       int(self.anchors[:, 0].max()) + self.i_hi,
                       int(self.anchors[:, 1].min()) + self.j_lo,
                       int(self.anchors[:, 1].max()) + self.j_hi)
        self._patch: np.ndarray | None = None

    @property
    def count(self) -> int:
        return len(self.anchors)

    def patch(self, i0: int, i1: int, j0: int, j1: int) -> np.ndarray:
        """Local samples i0..i1, j0..j1 (inclusive) of the mesh's heights."""
        rows, cols = i1 - i0 + 1, j1 - j0 + 1
        out = np.zeros((rows, cols))
        _patch(self.mesh.vertices, self.mesh.upward_triangles, self.c, self.s, self.tz, self.f,
               self.g, self.step, i0, j0, rows, cols, out, 0, 0)
        return out

    def full_patch(self) -> np.ndarray:
        if self._patch is None:
            self._patch = self.patch(self.i_lo, self.i_hi, self.j_lo, self.j_hi)
        return self._patch

    def raise_window(self, window: Window, out: np.ndarray, cache: bool) -> None:
        """Raise ``out`` (the samples of ``window``) to this group's heights.

        With ``cache`` the whole patch is made once and kept; otherwise each instance that meets
        the window gets just the part of the patch inside it, so memory stays bounded by the
        window whatever the size of the mesh.
        """
        if cache:
            _stamp(self.full_patch(), self.i_lo, self.j_lo, self.anchors, window.r0, window.c0,
                   out)
            return
        m, n = self.anchors[:, 0], self.anchors[:, 1]
        i0 = np.maximum(self.i_lo, window.r0 - m)
        i1 = np.minimum(self.i_hi, window.r0 + window.rows - 1 - m)
        j0 = np.maximum(self.j_lo, window.c0 - n)
        j1 = np.minimum(self.j_hi, window.c0 + window.cols - 1 - n)
        for k in np.flatnonzero((i0 <= i1) & (j0 <= j1)):
            # Rasterize straight into the window: the maximum with what is there is the union.
            _patch(self.mesh.vertices, self.mesh.upward_triangles, self.c, self.s, self.tz, self.f,
                   self.g, self.step, int(i0[k]), int(j0[k]), int(i1[k] - i0[k] + 1),
                   int(j1[k] - j0[k] + 1), out, int(m[k] + i0[k] - window.r0),
                   int(n[k] + j0[k] - window.c0))


class Plan:
    """Placed meshes grouped for rasterization on one grid; render any window of it.

    Parameters
    ----------
    placements : iterable of scene.Placement
    grid : Grid
        The whole sampling grid (its origin fixes every instance's anchor and phase).
    """

    def __init__(self, placements, grid: Grid) -> None:
        self.grid = grid
        self.groups: list[Group] = []
        #: Placements evaluated per window (regional booleans), with ``meshes_for(box)``.
        self.regional = []
        for placement in placements:
            if hasattr(placement, "meshes_for"):
                self.regional.append(placement)
            elif len(placement.mesh.triangles):
                self.groups += groups_of(placement.mesh, placement.transforms, grid)
        bounds = np.array([grp.bounds for grp in self.groups], dtype=np.int64).reshape(-1, 4)
        self._bounds = bounds
        # Keep the patches of the groups with most instances, within the byte budget.
        budget = PATCH_CACHE_BYTES
        self._cached = np.zeros(len(self.groups), dtype=bool)
        for index in sorted(range(len(self.groups)), key=lambda k: -self.groups[k].count):
            grp = self.groups[index]
            size = 8 * (grp.i_hi - grp.i_lo + 1) * (grp.j_hi - grp.j_lo + 1)
            if grp.count > 1 and size <= budget:
                self._cached[index] = True
                budget -= size

    def heights(self, window: Window | None = None) -> np.ndarray:
        """Heights (µm) of the samples of ``window`` (the whole grid by default)."""
        if window is None:
            window = Window(0, 0, self.grid.rows, self.grid.cols)
        out = np.zeros((window.rows, window.cols))
        b = self._bounds
        hits = np.flatnonzero((b[:, 0] <= window.r0 + window.rows - 1) & (b[:, 1] >= window.r0)
                              & (b[:, 2] <= window.c0 + window.cols - 1) & (b[:, 3] >= window.c0))
        for index in hits:
            self.groups[index].raise_window(window, out, bool(self._cached[index]))
        if self.regional:
            g = self.grid
            box = np.array(
                [[g.x0 + window.c0 * g.step, g.y_top - (window.r0 + window.rows) * g.step],
                 [g.x0 + (window.c0 + window.cols) * g.step, g.y_top - window.r0 * g.step]])
            for placement in self.regional:
                for mesh in placement.meshes_for(box):
                    for group in groups_of(mesh, placement.transforms, g):
                        group.raise_window(window, out, False)
        return out


def groups_of(mesh, transforms: np.ndarray, grid: Grid) -> list[Group]:
    """The instances of one mesh, grouped by rotation, lift and sub-sample phase on ``grid``."""
    step = grid.step
    u = (transforms[:, 2] - grid.x0) / step
    v = (grid.y_top - transforms[:, 3]) / step
    n, f = _phase(u)
    m, g = _phase(v)
    keys = np.column_stack([transforms[:, 0], transforms[:, 1], transforms[:, 4], f, g])
    order = np.lexsort(keys.T[::-1])  # by cos, then sin, lift and phases; stable
    ordered = keys[order]
    starts = np.flatnonzero(np.r_[True, np.any(ordered[1:] != ordered[:-1], axis=1)])
    groups = []
    for start, members in zip(starts, np.split(order, starts[1:])):
        c, s, tz, fk, gk = ordered[start]
        anchors = np.column_stack([m[members], n[members]])
        groups.append(Group(mesh, c, s, tz, fk / PHASE_QUANTUM, gk / PHASE_QUANTUM, anchors,
                            step))
    return groups


def _phase(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Whole and quantized fractional parts of sample coordinates: u ≈ n + f / PHASE_QUANTUM."""
    n = np.floor(u)
    f = np.rint((u - n) * PHASE_QUANTUM)
    wrap = f >= PHASE_QUANTUM
    n = n + wrap
    f = np.where(wrap, 0.0, f)
    return n.astype(np.int64), f


def rasterize(placements, grid: Grid, window: Window | None = None) -> np.ndarray:
    """Height map, µm, of placed meshes over ``grid`` (or one ``window`` of it): the highest
    surface above each sample point, 0 where there is no solid.

    Parameters
    ----------
    placements : iterable of scene.Placement
    grid : Grid
    window : Window, optional
        Rows and columns of ``grid`` to render; any split of a grid into windows gives exactly
        the values of the whole.
    """
    return Plan(placements, grid).heights(window)


def block_mean(samples: np.ndarray, n: int) -> np.ndarray:
    """Mean over each n x n block: (rows·n, cols·n) -> (rows, cols)."""
    if n == 1:
        return samples
    rows, cols = samples.shape[0] // n, samples.shape[1] // n
    return samples.reshape(rows, n, cols, n).mean(axis=(1, 3))
