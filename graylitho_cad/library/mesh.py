"""Triangle meshes: the plain data between tessellation, booleans and rasterization.

A :class:`TriMesh` holds float64 vertices (µm) and int32 triangles, counter-clockwise seen from
outside. Conversions to and from manifold3d live here, so the rest of the package never touches
manifold3d's mesh types.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import ShapeError

#: Default largest distance, µm, between a curved surface and its triangles.
DEFAULT_TOLERANCE = 0.005


@dataclass(frozen=True, eq=False)
class TriMesh:
    """A closed triangle mesh.

    Parameters
    ----------
    vertices : (V, 3) float64 ndarray
        Positions, µm.
    triangles : (T, 3) int32 ndarray
        Vertex indices of each triangle, outward normals by the right-hand rule.
    """

    vertices: np.ndarray
    triangles: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", np.ascontiguousarray(self.vertices, np.float64))
        object.__setattr__(self, "triangles", np.ascontiguousarray(self.triangles, np.int32))

    @cached_property
    def bounds(self) -> np.ndarray:
        """[[xmin, ymin, zmin], [xmax, ymax, zmax]], µm."""
        if len(self.vertices) == 0:
            return np.zeros((2, 3))
        return np.array([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def volume(self) -> float:
        """Enclosed volume, µm³ (divergence theorem)."""
        a, b, c = (self.vertices[self.triangles[:, k]] for k in range(3))
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)

    @cached_property
    def upward_triangles(self) -> np.ndarray:
        """The triangles that face up (normal z > 0): only they can hold the top of a closed
        solid seen from above, whatever its turn about the vertical."""
        a, b, c = (self.vertices[self.triangles[:, k], :2] for k in range(3))
        nz = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
        return np.ascontiguousarray(self.triangles[nz > 0])

    def turned_extent(self, c: float, s: float) -> np.ndarray:
        """[xmin, ymin, xmax, ymax] of the footprint turned by (cos, sin) about the origin."""
        if c == 1.0 and s == 0.0:
            low, high = self.bounds
            return np.array([low[0], low[1], high[0], high[1]])
        cache = self.__dict__.setdefault("_extents", {})
        if (c, s) not in cache:
            x, y = self.vertices[:, 0], self.vertices[:, 1]
            turned_x, turned_y = c * x - s * y, s * x + c * y
            cache[(c, s)] = np.array([turned_x.min(), turned_y.min(), turned_x.max(),
                                      turned_y.max()])
        return cache[(c, s)]


def weld(vertices: np.ndarray, triangles: np.ndarray, *, tolerance: float) -> TriMesh:
    """Merge vertices closer than about ``tolerance`` and drop the triangles that collapse.

    OCP triangulates each face on its own, so the same point appears once per face; manifold3d
    needs one vertex per point.
    """
    vertices = np.asarray(vertices, np.float64)
    keys = np.round(vertices / tolerance).astype(np.int64)
    unique, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    welded = vertices[first]
    tris = inverse[np.asarray(triangles)]
    ok = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
    return TriMesh(welded, tris[ok])


def heightfield(xs: np.ndarray, ys: np.ndarray, heights: np.ndarray) -> TriMesh:
    """Closed mesh of the solid between z = 0 and ``heights`` over the grid ``xs`` x ``ys``.

    Parameters
    ----------
    xs, ys : 1-D ndarrays, increasing
        Grid lines, µm.
    heights : (len(xs), len(ys)) ndarray, >= 0
        Top surface at the grid nodes, µm.

    The top is split into two triangles per grid cell, the four sides into quads down to z = 0,
    and the bottom into a fan around its centre.

    >>> heightfield(np.array([0.0, 1.0]), np.array([0.0, 2.0]), np.ones((2, 2))).volume()
    2.0
    """
    nx, ny = len(xs), len(ys)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    top = np.column_stack([gx.ravel(), gy.ravel(), np.asarray(heights, np.float64).ravel()])
    index = np.arange(nx * ny, dtype=np.int32).reshape(nx, ny)
    a, b = index[:-1, :-1].ravel(), index[1:, :-1].ravel()
    c, d = index[1:, 1:].ravel(), index[:-1, 1:].ravel()
    faces = [np.column_stack([a, b, c]), np.column_stack([a, c, d])]
    # Boundary loop, counter-clockwise seen from above.
    ring = np.concatenate([index[:, 0], index[-1, 1:], index[-2::-1, -1], index[0, -2:0:-1]])
    n_ring = len(ring)
    bottom = top[ring].copy()
    bottom[:, 2] = 0.0
    base = nx * ny
    centre = base + n_ring
    bottom_index = base + np.arange(n_ring)
    nxt = np.roll(np.arange(n_ring), -1)
    faces.append(np.column_stack([ring, bottom_index, bottom_index[nxt]]))
    faces.append(np.column_stack([ring, bottom_index[nxt], ring[nxt]]))
    faces.append(np.column_stack([np.full(n_ring, centre), bottom_index[nxt], bottom_index]))
    centre_point = [[(xs[0] + xs[-1]) / 2, (ys[0] + ys[-1]) / 2, 0.0]]
    vertices = np.concatenate([top, bottom, centre_point])
    # Where the rim touches z = 0 its side triangles have zero area: harmless for the z-buffer
    # (seen edge-on) and for manifold3d, and the mesh stays closed.
    return TriMesh(vertices, np.concatenate(faces))


def to_manifold(mesh: TriMesh, *, label: str = "mesh"):
    """The manifold3d ``Manifold`` of a closed mesh; an open or self-touching mesh is an error."""
    import manifold3d

    # manifold3d 3.x returns a status; 4.x raises ManifoldError("Not manifold") instead. Both
    # become the same message, the status named as 3.x names it ("NotManifold").
    mesh64 = manifold3d.Mesh64(vert_properties=mesh.vertices,
                               tri_verts=mesh.triangles.astype(np.uint32))
    try:
        manifold = manifold3d.Manifold(mesh64)
    except getattr(manifold3d, "ManifoldError", ()) as error:
        status = "".join(word[:1].upper() + word[1:] for word in str(error).split()) or "Error"
        raise ShapeError(f"{label}: the tessellated solid is not a closed manifold "
                         f"({status})") from None
    status = manifold.status()
    if status != manifold3d.Error.NoError:
        raise ShapeError(f"{label}: the tessellated solid is not a closed manifold ({status.name})")
    return manifold


def from_manifold(manifold) -> TriMesh:
    """A TriMesh of a manifold3d ``Manifold``."""
    out = manifold.to_mesh64()
    # Copies: manifold3d's arrays are read-only, and a boolean of this mesh must be writable.
    return TriMesh(np.array(out.vert_properties, dtype=np.float64)[:, :3],
                   np.array(out.tri_verts))
