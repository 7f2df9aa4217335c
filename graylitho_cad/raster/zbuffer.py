"""Top-view rasterization: the height map is the highest triangle above each sample point.

A z-buffer compiled with numba (:mod:`graylitho_cad.raster.kernels`, imported only when a scene
has triangles): every upward-facing triangle of every instance is interpolated barycentrically at
the sample points it covers, keeping the maximum. Downward-facing and vertical triangles never
hold the top of a closed solid and are skipped. Shapes with exact column intervals
(:class:`graylitho_cad.geometry.scene.ColumnPlacement`) are evaluated at the samples instead.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np

from ..design.canvas import Grid

#: Sub-pixel phases closer than 1/PHASE_QUANTUM of a sample are one phase.
PHASE_QUANTUM = 1 << 24
#: Groups of at least this many members of an array of one closed-form solid are stamped by the
#: compiled kernel, which loads numba (about 0.6 s in a new process); smaller ones by numpy,
#: member by member (about 3 µs each), so a scene of fewer members never waits for numba ...
STAMP_MEMBERS = 100_000
#: ... unless numba is loaded already (a watch, a batch, triangles): then from this many on.
STAMP_MEMBERS_LOADED = 2000


def stamped(count: int) -> bool:
    """Whether a group of ``count`` members is stamped by the compiled kernel (the same heights
    as numpy's member by member)."""
    return count >= STAMP_MEMBERS or (count >= STAMP_MEMBERS_LOADED and "numba" in sys.modules)
#: Samples evaluated at once by a shape with exact column heights.
EXACT_BAND = 1 << 15
#: Patches of instanced meshes are kept for reuse across windows up to this many bytes.
PATCH_CACHE_BYTES = 256 << 20


@dataclass(frozen=True)
class Window:
    """Rows r0..r0+rows-1 and columns c0..c0+cols-1 of a grid."""

    r0: int
    c0: int
    rows: int
    cols: int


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
        from .kernels import _patch

        out = np.zeros((rows, cols))
        _patch(self.mesh.vertices, self.mesh.upward_triangles, self.c, self.s, self.tz, self.f,
               self.g, self.step, i0, j0, rows, cols, out, 0, 0)
        return out

    def full_patch(self) -> np.ndarray:
        if self._patch is None:
            self._patch = self.patch(self.i_lo, self.i_hi, self.j_lo, self.j_hi)
        return self._patch

    def clipped(self, window: Window):
        """Each instance's anchor (m, n), its local rows i0..i1 and columns j0..j1 inside
        ``window``, and the indices of the instances that meet it."""
        m, n = self.anchors[:, 0], self.anchors[:, 1]
        i0 = np.maximum(self.i_lo, window.r0 - m)
        i1 = np.minimum(self.i_hi, window.r0 + window.rows - 1 - m)
        j0 = np.maximum(self.j_lo, window.c0 - n)
        j1 = np.minimum(self.j_hi, window.c0 + window.cols - 1 - n)
        return m, n, i0, i1, j0, j1, np.flatnonzero((i0 <= i1) & (j0 <= j1))

    def raise_window(self, window: Window, out: np.ndarray, cache: bool) -> None:
        """Raise ``out`` (the samples of ``window``) to this group's heights.

        With ``cache`` the whole patch is made once and kept; otherwise each instance that meets
        the window gets just the part of the patch inside it, so memory stays bounded by the
        window whatever the size of the mesh.
        """
        from .kernels import _patch, _stamp

        if cache:
            _stamp(self.full_patch(), self.i_lo, self.j_lo, self.anchors, window.r0, window.c0,
                   out)
            return
        m, n, i0, i1, j0, j1, hits = self.clipped(window)
        for k in hits:
            # Rasterize straight into the window: the maximum with what is there is the union.
            _patch(self.mesh.vertices, self.mesh.upward_triangles, self.c, self.s, self.tz, self.f,
                   self.g, self.step, int(i0[k]), int(j0[k]), int(i1[k] - i0[k] + 1),
                   int(j1[k] - j0[k] + 1), out, int(m[k] + i0[k] - window.r0),
                   int(n[k] + j0[k] - window.c0))


class ExactUnit:
    """A closed-form solid standing in for a mesh in a :class:`Group` (see ExactGroup).

    ``solid`` has the half-extent ``extent`` (ax, ay) of its footprint and ``top(u, v)``, its
    top in its own frame, NaN outside (:class:`~graylitho_cad.geometry.scene.ClosedForm`)."""

    def __init__(self, solid) -> None:
        self.solid = solid
        self.ax, self.ay = solid.extent

    def turned_extent(self, c: float, s: float) -> np.ndarray:
        slack = 1e-9 * max(self.ax, self.ay)
        hx = abs(c) * self.ax + abs(s) * self.ay + slack
        hy = abs(s) * self.ax + abs(c) * self.ay + slack
        return np.array([-hx, -hy, hx, hy])

    def heights(self, x: np.ndarray, y: np.ndarray, c: float, s: float, tz: float):
        """Heights at points (x, y) relative to a member turned by (c, s) and lifted by tz."""
        u, v = c * x + s * y, -s * x + c * y
        top = self.solid.top(u, v)
        return np.where(top >= 0, np.where(top >= 0, top, 0.0) + tz, 0.0)


class ExactGroup(Group):
    """Members of an array of one closed-form solid that share rotation, lift and phase: the
    solid's exact heights at the local samples, evaluated once and stamped at each member."""

    def patch(self, i0: int, i1: int, j0: int, j1: int) -> np.ndarray:
        x = (np.arange(j0, j1 + 1) + 0.5 - self.f) * self.step
        y = -(np.arange(i0, i1 + 1) + 0.5 - self.g) * self.step
        xs, ys = np.broadcast_arrays(x[None, :], y[:, None])
        return self.mesh.heights(xs, ys, self.c, self.s, self.tz)

    def raise_window(self, window: Window, out: np.ndarray, cache: bool) -> None:
        if cache and stamped(self.count):
            super().raise_window(window, out, cache)
            return
        m, n, i0, i1, j0, j1, hits = self.clipped(window)
        whole = self.full_patch() if cache else None
        for k in hits:
            if whole is None:
                part = self.patch(int(i0[k]), int(i1[k]), int(j0[k]), int(j1[k]))
            else:
                part = whole[i0[k] - self.i_lo:i1[k] - self.i_lo + 1,
                             j0[k] - self.j_lo:j1[k] - self.j_lo + 1]
            r, c = int(m[k] + i0[k] - window.r0), int(n[k] + j0[k] - window.c0)
            view = out[r:r + part.shape[0], c:c + part.shape[1]]
            np.maximum(view, part, out=view)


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
        #: Placements with exact heights at any points, ``heights_at(x, y)``.
        self.exact = []
        for placement in placements:
            if hasattr(placement, "heights_at"):
                members = placement.members()
                if members is not None:
                    self.groups += groups_of(ExactUnit(members[0]), members[1], grid,
                                             kind=ExactGroup)
                else:
                    self.exact.append((placement, sample_box(placement.footprint(), grid)))
            elif hasattr(placement, "meshes_for"):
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

    @property
    def loads_numba(self) -> bool:
        """Whether rendering its windows runs a compiled kernel, which loads numba: a group of
        triangles, or an array's members stamped (:func:`stamped`, as things stand now)."""
        return any(not isinstance(grp, ExactGroup) or (cached and stamped(grp.count))
                   for grp, cached in zip(self.groups, self._cached.tolist()))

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
        for placement, (i0, i1, j0, j1) in self.exact:
            i0, i1 = max(i0, window.r0), min(i1, window.r0 + window.rows - 1)
            j0, j1 = max(j0, window.c0), min(j1, window.c0 + window.cols - 1)
            if i0 > i1 or j0 > j1:
                continue
            g = self.grid
            # Sample coordinates from the grid's own indices: the same numbers in any window,
            # in bands of rows small enough to stay in cache.
            x = g.x0 + (np.arange(j0, j1 + 1) + 0.5) * g.step
            y = g.y_top - (np.arange(i0, i1 + 1) + 0.5) * g.step
            band = max(1, EXACT_BAND // len(x))
            block = placement.grid_heights(x, y[:band])
            if block is not None:  # on rows and columns: band by band, each value as the whole
                for r in range(i0, i1 + 1, band):
                    if r > i0:
                        block = placement.grid_heights(x, y[r - i0:r - i0 + band])
                    view = out[r - window.r0:r - window.r0 + block.shape[0],
                               j0 - window.c0:j1 - window.c0 + 1]
                    np.maximum(view, block, out=view)
                continue
            for r in range(i0, i1 + 1, band):
                y = g.y_top - (np.arange(r, min(r + band, i1 + 1)) + 0.5) * g.step
                xs, ys = np.broadcast_arrays(x[None, :], y[:, None])
                block = placement.heights_at(xs.ravel(), ys.ravel()).reshape(xs.shape)
                view = out[r - window.r0:r - window.r0 + len(y),
                           j0 - window.c0:j1 - window.c0 + 1]
                np.maximum(view, block, out=view)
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


def sample_box(footprint: np.ndarray, grid: Grid) -> tuple[int, int, int, int]:
    """Rows i0..i1 and columns j0..j1 of ``grid`` whose samples may lie in ``footprint``
    [[xmin, ymin], [xmax, ymax]] (µm), one sample of margin each side."""
    (x_min, y_min), (x_max, y_max) = footprint
    j0 = math.floor((x_min - grid.x0) / grid.step - 0.5) - 1
    j1 = math.ceil((x_max - grid.x0) / grid.step - 0.5) + 1
    i0 = math.floor((grid.y_top - y_max) / grid.step - 0.5) - 1
    i1 = math.ceil((grid.y_top - y_min) / grid.step - 0.5) + 1
    return max(i0, 0), min(i1, grid.rows - 1), max(j0, 0), min(j1, grid.cols - 1)


def groups_of(mesh, transforms: np.ndarray, grid: Grid, kind: type = Group) -> list[Group]:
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
        groups.append(kind(mesh, c, s, tz, fk / PHASE_QUANTUM, gk / PHASE_QUANTUM, anchors,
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
