"""Tessellation of build123d solids with an absolute chord tolerance.

build123d's own ``tessellate()`` takes a tolerance relative to the part and reuses a cached mesh;
here OCP's ``BRepMesh_IncrementalMesh`` meshes with an absolute deflection (µm) and the faces'
triangulations are welded into one closed mesh.
"""

from __future__ import annotations

import numpy as np

from ..library.mesh import DEFAULT_TOLERANCE, TriMesh, weld

#: Default largest angle, radians, between neighbouring triangles' normals on a curved face.
ANGULAR_TOLERANCE = 0.5


def tessellate(part, *, tolerance: float = DEFAULT_TOLERANCE,
               angular_tolerance: float = ANGULAR_TOLERANCE) -> TriMesh:
    """Closed, welded triangle mesh of a build123d ``Part``/``Solid`` (or an OCP shape).

    Parameters
    ----------
    part : build123d Shape or OCP TopoDS_Shape
        The solid.
    tolerance : float, > 0
        Absolute chord deflection, µm.
    angular_tolerance : float, > 0
        Angular deflection, radians.
    """
    from OCP.BRep import BRep_Tool
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.BRepTools import BRepTools
    from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopLoc import TopLoc_Location
    from OCP.TopoDS import TopoDS

    shape = getattr(part, "wrapped", part)
    BRepTools.Clean_s(shape)  # drop any cached triangulation made at another tolerance
    BRepMesh_IncrementalMesh(shape, tolerance, False, angular_tolerance, True)
    vertices, triangles, offset = [], [], 0
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        face = TopoDS.Face(explorer.Current())
        location = TopLoc_Location()
        poly = BRep_Tool.Triangulation_s(face, location)
        explorer.Next()
        if poly is None:
            continue
        transform = location.Transformation()
        nodes = np.array([poly.Node(i).Transformed(transform).Coord()
                          for i in range(1, poly.NbNodes() + 1)], dtype=np.float64)
        tris = np.array([poly.Triangle(i).Get() for i in range(1, poly.NbTriangles() + 1)],
                        dtype=np.int64) - 1
        if face.Orientation() == TopAbs_REVERSED:
            tris = tris[:, ::-1]
        vertices.append(nodes)
        triangles.append(tris + offset)
        offset += len(nodes)
    if not vertices:
        return TriMesh(np.zeros((0, 3)), np.zeros((0, 3), np.int32))
    points = np.concatenate(vertices)
    span = float(np.ptp(points, axis=0).max()) or 1.0
    return weld(points, np.concatenate(triangles), tolerance=max(span * 1e-9, 1e-9))
