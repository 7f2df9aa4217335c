"""Profiles of micro-optical surfaces and the meshes that follow them within a tolerance.

A profile is a height function of one coordinate (the radius of a rotationally symmetric
element, or x for a cylindrical lens or a grating), possibly cut by vertical walls at known
positions (Fresnel zones, grating periods). :func:`chord_nodes` places nodes along it so that the
polyline stays within a distance of the curve; :func:`revolved_mesh` and :func:`extruded_mesh`
close it into a solid.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from ..errors import ShapeError
from .mesh import TriMesh, heightfield

#: Samples of each smooth piece of a profile that the chords are checked against.
DENSE = 4001
#: Most nodes of one profile, and most angular segments of a revolved mesh.
MAX_NODES = 200_000

Profile = Callable[[np.ndarray], np.ndarray]


def conic_sag(r: np.ndarray, *, curvature: float, conic: float = 0.0,
              coefficients: Sequence[float] = ()) -> np.ndarray:
    """Sag of an even asphere from its vertex, µm:
    c r² / (1 + sqrt(1 − (1 + k) c² r²)) + Σ a_i r^(2i), i = 2, 3, ... (a_2 multiplies r⁴).

    >>> float(conic_sag(np.array(3.0), curvature=0.1, conic=-1))  # a paraboloid: c r² / 2
    0.45
    """
    r = np.asarray(r, np.float64)
    r2 = r * r
    root = np.sqrt(np.clip(1.0 - (1.0 + conic) * curvature * curvature * r2, 0.0, None))
    out = curvature * r2 / (1.0 + root)
    power = r2 * r2
    for a in coefficients:
        out = out + a * power
        power = power * r2
    return out


def chord_nodes(height: Profile, start: float, stop: float, tolerance: float,
                *, cluster_end: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (u, z) from ``start`` to ``stop`` whose polyline stays within ``tolerance`` (normal
    distance, µm) of the smooth profile ``height`` sampled at :data:`DENSE` points.

    Greedy: from each node the next is the farthest dense sample whose chord passes within the
    tolerance of every sample in between (binary search). ``cluster_end`` packs the samples
    towards ``stop``, where a lens rim may turn vertical.
    """
    t = np.linspace(0.0, 1.0, DENSE)
    if cluster_end:
        t = np.sin(t * np.pi / 2)
    u = start + (stop - start) * t
    z = np.asarray(height(u), np.float64)
    keep = [0]
    i = 0
    last = DENSE - 1
    while i < last:
        lo, hi = i + 1, last
        if _within(u, z, i, hi, tolerance):
            lo = hi
        else:
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if _within(u, z, i, mid, tolerance):
                    lo = mid
                else:
                    hi = mid
        keep.append(lo)
        i = lo
    return u[keep], z[keep]


def _within(u: np.ndarray, z: np.ndarray, i: int, j: int, tolerance: float) -> bool:
    if j <= i + 1:
        return True
    du, dz = u[j] - u[i], z[j] - z[i]
    length = math.hypot(du, dz)
    inner_u, inner_z = u[i + 1:j] - u[i], z[i + 1:j] - z[i]
    distance = np.abs(inner_u * dz - inner_z * du) / length
    return bool(distance.max() <= tolerance)


def piecewise_nodes(height: Profile, breaks: Sequence[float], tolerance: float,
                    *, cluster_end: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Nodes of a profile that is smooth between ``breaks`` (increasing, first and last the
    ends) and may jump at them: a wall is two nodes at the same position. The height just
    inside each piece is taken a relative 1e-12 from its ends."""
    us, zs = [], []
    pieces = len(breaks) - 1
    for k in range(pieces):
        a, b = breaks[k], breaks[k + 1]
        eps = 1e-12 * max(abs(a), abs(b), 1.0)

        def piece(u, a=a, b=b, eps=eps):
            return height(np.clip(u, a + eps, b - eps))
        u, z = chord_nodes(piece, a, b, tolerance, cluster_end=cluster_end and k == pieces - 1)
        us.append(u)
        zs.append(z)
        if sum(len(x) for x in us) > MAX_NODES:
            raise ShapeError(f"the profile needs over {MAX_NODES:,} nodes within "
                             f"tolerance={tolerance:g} µm; use a coarser tolerance")
    return np.concatenate(us), np.concatenate(zs)


def segments_for(radii: np.ndarray, heights: np.ndarray, tolerance: float) -> int:
    """Angular segments of a revolved profile: a chord of a circle of radius r sits
    r (1 − cos(π/N)) inside it, which is r π² sin β / (2 N²) from a surface of slope β; at
    most half the tolerance."""
    dr, dz = np.diff(radii), np.diff(heights)
    sin_beta = np.abs(dz) / np.maximum(np.hypot(dr, dz), 1e-300)
    worst = float(np.max(radii[1:] * np.where(dr > 0, sin_beta, 0.0), initial=0.0))
    worst = max(worst, float(radii[-1]) * 1e-3)  # a flat top still needs a round rim
    n = max(16, math.ceil(math.pi * math.sqrt(worst / tolerance)))
    if n > MAX_NODES:
        raise ShapeError(f"the element needs over {MAX_NODES:,} segments a turn within "
                         f"tolerance={tolerance:g} µm; use a coarser tolerance")
    return n


def revolved_mesh(radii: np.ndarray, heights: np.ndarray, segments: int) -> TriMesh:
    """Closed mesh of the solid of revolution under the profile (radii from 0, increasing, a
    repeated radius being a wall), on ``segments`` angles, with an outer wall down to z = 0 and
    a flat bottom."""
    radii, heights = np.asarray(radii, np.float64), np.asarray(heights, np.float64)
    if radii[0] != 0.0:
        raise ValueError("a revolved profile starts on the axis")
    n, rings = segments, len(radii) - 1
    angle = 2 * np.pi * np.arange(n) / n
    cos, sin = np.cos(angle), np.sin(angle)
    ring_r = np.concatenate([radii[1:], [radii[-1]]])
    ring_z = np.concatenate([heights[1:], [0.0]])
    ring_xyz = np.stack([ring_r[:, None] * cos, ring_r[:, None] * sin,
                         np.repeat(ring_z[:, None], n, axis=1)], axis=-1).reshape(-1, 3)
    vertices = np.concatenate([[[0.0, 0.0, heights[0]]], ring_xyz, [[0.0, 0.0, 0.0]]])
    top, bottom = 0, len(vertices) - 1
    j = np.arange(n)
    k = (j + 1) % n

    def ring(i):
        return 1 + i * n
    faces = [np.column_stack([np.full(n, top), ring(0) + j, ring(0) + k])]
    for i in range(rings):  # rings 0..rings-1 on the top, then the rim down to the bottom ring
        a, b = ring(i), ring(i + 1)
        faces.append(np.column_stack([a + j, b + j, b + k]))
        faces.append(np.column_stack([a + j, b + k, a + k]))
    last = ring(rings)
    faces.append(np.column_stack([np.full(n, bottom), last + k, last + j]))
    return TriMesh(vertices, np.concatenate(faces))


def extruded_mesh(xs: np.ndarray, heights: np.ndarray, width: float) -> TriMesh:
    """Closed mesh of the profile (x increasing, a repeated x being a wall) extruded along y
    over [−width/2, width/2]."""
    ys = np.array([-width / 2, width / 2])
    return heightfield(np.asarray(xs, np.float64), ys,
                       np.repeat(np.asarray(heights, np.float64)[:, None], 2, axis=1))


def polar_mesh(radii: np.ndarray, angles: np.ndarray, heights: np.ndarray) -> TriMesh:
    """Closed mesh of a relief over a disk whose height depends on the angle: ``heights[j]`` on
    the ray at ``angles[j]`` (increasing over one turn, a repeated angle being a radial wall),
    constant along each ray, on rings at ``radii`` (from 0, increasing); outer wall down to
    z = 0, flat bottom. The axis carries one vertex per angle (a vertical edge where the
    heights meet)."""
    radii, angles = np.asarray(radii, np.float64), np.asarray(angles, np.float64)
    heights = np.asarray(heights, np.float64)
    if radii[0] != 0.0:
        raise ValueError("a polar mesh starts on the axis")
    n, rings = len(angles), len(radii)
    cos, sin = np.cos(angles), np.sin(angles)
    ring_r = np.concatenate([radii, [radii[-1]]])
    z = np.concatenate([np.repeat(heights[None, :], rings, axis=0), np.zeros((1, n))])
    xyz = np.stack([ring_r[:, None] * cos, ring_r[:, None] * sin, z], axis=-1).reshape(-1, 3)
    vertices = np.concatenate([xyz, [[0.0, 0.0, 0.0]]])
    bottom = len(vertices) - 1
    j = np.arange(n)
    k = (j + 1) % n
    fan = np.arange(1, n - 1)
    faces = [np.column_stack([np.zeros(n - 2, np.int64), fan, fan + 1])]  # closes the axis
    for i in range(rings):  # ring i to ring i + 1 (the last step is the rim down to z = 0)
        a, b = i * n, (i + 1) * n
        faces.append(np.column_stack([a + j, b + j, b + k]))
        faces.append(np.column_stack([a + j, b + k, a + k]))
    last = rings * n
    faces.append(np.column_stack([np.full(n, bottom), last + k, last + j]))
    return TriMesh(vertices, np.concatenate(faces))
