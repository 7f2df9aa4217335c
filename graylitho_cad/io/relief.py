"""3D reliefs for viewers: a height map as a closed heightfield mesh, STL or GLB (trimesh).

The solid stands between z = 0 and the heights over the whole canvas: x in [0, W], y in [0, H]
(µm, origin at the lower-left corner, y up), with the heights sampled at pixel centres
x = (c + 0.5) p, y = H − (r + 0.5) p (row 0 at the top), held constant across the half-pixel
border, and linear on the two triangles of each grid cell between samples. Large maps are
decimated: every ``stride``-th pixel centre (and the last row and column) is kept.

Units: an STL has none, and its numbers are µm. glTF's unit is the metre and its up axis +Y, so
a GLB holds the same solid at true scale in metres, turned so that the relief stands up: glTF
(x, y, z) = (x, height, −y) · 10⁻⁶ (a 960 µm canvas is 0.00096 m wide in any glTF viewer).
:data:`UNITS` says which, and the sidecar records it.
"""

from __future__ import annotations

import io
import math
import os
from pathlib import Path

import numpy as np

from ..errors import UsageError
from .atomic import atomic_path

#: Suffix -> trimesh file type.
FORMATS = {".stl": "stl", ".glb": "glb"}
#: The unit of each format's numbers.
UNITS = {"stl": "um", "glb": "m"}
#: Automatic strides keep at most this many top-surface nodes.
MAX_NODES = 2_000_000


def relief_format(path: str | os.PathLike) -> str:
    """``stl`` or ``glb`` from the file name; anything else is an error."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise UsageError(f"{path}: unknown relief format {suffix or '(no suffix)'!r} (use .stl "
                         f"or .glb)")
    return FORMATS[suffix]


def auto_stride(shape: tuple[int, int], max_nodes: int = MAX_NODES) -> int:
    """The smallest stride that keeps a map of ``shape`` within ``max_nodes`` samples.

    >>> auto_stride((1080, 1920)), auto_stride((4000, 4000))
    (2, 3)
    """
    return max(1, math.ceil(math.sqrt(shape[0] * shape[1] / max_nodes)))


def relief_mesh(heights: np.ndarray, *, pixel: float, stride: int = 1):
    """(vertices, triangles) of the closed solid under ``heights`` (µm, row 0 at the top).

    The top is two triangles per grid cell, the four sides are quads down to z = 0 and the
    bottom is a fan around the canvas centre; normals point out.
    """
    heights = np.asarray(heights, np.float64)
    if heights.ndim != 2 or min(heights.shape) < 1:
        raise ValueError(f"relief_mesh takes a 2-D height map, not an array of shape "
                         f"{heights.shape}")
    if not np.isfinite(heights).all() or heights.min() < 0:
        raise ValueError("relief_mesh: heights must be finite and >= 0")
    rows, cols = heights.shape
    width, height = cols * pixel, rows * pixel
    keep_r = np.unique(np.append(np.arange(0, rows, stride), rows - 1))
    keep_c = np.unique(np.append(np.arange(0, cols, stride), cols - 1))
    # Grid index i runs along +x, j along +y; the border nodes sit on the canvas edges.
    xs = np.concatenate([[0.0], (keep_c + 0.5) * pixel, [width]])
    ys = np.concatenate([[0.0], height - (keep_r[::-1] + 0.5) * pixel, [height]])
    top = np.pad(heights[np.ix_(keep_r[::-1], keep_c)].T, 1, mode="edge")
    nx, ny = len(xs), len(ys)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    points = np.column_stack([gx.ravel(), gy.ravel(), top.ravel()])
    index = np.arange(nx * ny).reshape(nx, ny)
    a, b = index[:-1, :-1].ravel(), index[1:, :-1].ravel()
    c, d = index[1:, 1:].ravel(), index[:-1, 1:].ravel()
    parts = [np.column_stack([a, b, c]), np.column_stack([a, c, d])]
    ring = np.concatenate([index[:, 0], index[-1, 1:], index[-2::-1, -1], index[0, -2:0:-1]])
    n_ring = len(ring)
    bottom = points[ring].copy()
    bottom[:, 2] = 0.0
    base = nx * ny
    centre = base + n_ring
    # Where the rim lies on z = 0 the top node is its own bottom node (no doubled points).
    below = np.where(points[ring, 2] > 0, base + np.arange(n_ring), ring)
    nxt = np.roll(np.arange(n_ring), -1)
    parts.append(np.column_stack([ring, below, below[nxt]]))
    parts.append(np.column_stack([ring, below[nxt], ring[nxt]]))
    parts.append(np.column_stack([np.full(n_ring, centre), below[nxt], below]))
    vertices = np.concatenate([points, bottom, [[width / 2, height / 2, 0.0]]])
    faces = np.concatenate(parts)
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) &
                  (faces[:, 0] != faces[:, 2])]
    used, faces = np.unique(faces, return_inverse=True)
    return vertices[used], faces.reshape(-1, 3)


def gltf_vertices(vertices: np.ndarray) -> np.ndarray:
    """Design coordinates (x, y, z up, µm) as glTF's (x, y up, z toward the viewer, metres).

    The turn about x keeps the winding (it is a rotation), so normals still point out.

    >>> gltf_vertices(np.array([[960.0, 540.0, 15.0]])).tolist()
    [[0.00096, 1.5e-05, -0.00054]]
    """
    vertices = np.asarray(vertices, np.float64)
    return np.column_stack([vertices[:, 0], vertices[:, 2], -vertices[:, 1]]) / 1e6


def describe_relief(path: str | os.PathLike, *, of: str) -> dict:
    """What a sidecar records of a relief file: its name, what it shows and its unit."""
    kind = relief_format(path)
    entry = {"file": Path(path).name, "of": of, "format": kind, "unit": UNITS[kind]}
    if kind == "glb":
        entry["axes"] = "glTF: x = design x, y = height (up), z = -design y"
    return entry


def write_relief(path: str | os.PathLike, heights: np.ndarray, *, pixel: float,
                 stride: int | None = None, force: bool = False) -> Path:
    """Write the solid under ``heights`` as STL (binary, µm) or GLB (metres, +Y up), by
    suffix, atomically.

    Parameters
    ----------
    path : path
        ``.stl`` or ``.glb``.
    heights : (rows, cols) ndarray, >= 0
        Surface height at each pixel centre, µm, row 0 at the top (largest y): the designed
        relief (``max_depth − depth`` for a resist, ``depth`` for a mold) or a predicted one.
    pixel : float, > 0
        Pixel size, µm.
    stride : int, >= 1, optional
        Keep every ``stride``-th pixel centre; by default the smallest that keeps
        :data:`MAX_NODES` samples.
    force : bool
        Overwrite an existing file.
    """
    import trimesh

    kind = relief_format(path)
    stride = auto_stride(np.shape(heights)) if stride is None else int(stride)
    if stride < 1:
        raise UsageError(f"relief stride {stride} must be >= 1")
    vertices, triangles = relief_mesh(heights, pixel=pixel, stride=stride)
    if kind == "glb":
        vertices = gltf_vertices(vertices)
    mesh = trimesh.Trimesh(vertices, triangles, process=False)
    buffer = io.BytesIO()
    mesh.export(buffer, file_type=kind)
    with atomic_path(path, force=force) as tmp:
        tmp.write_bytes(buffer.getvalue())
    return Path(path)
