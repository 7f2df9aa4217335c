"""The numba kernels of the z-buffer (:mod:`graylitho_cad.raster.zbuffer`), in their own module so
that a scene without triangles never imports numba."""

from __future__ import annotations

import numba
import numpy as np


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
