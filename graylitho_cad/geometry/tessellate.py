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


#: Area of an OCP triangle on a curved face of radius R meshed within a chord tolerance t is at
#: least about this times R·t (measured: 1.2 on hemispheres, 0.8 on lens caps, whose rims are
#: meshed finer), and a cylinder or cone takes at most about this many triangles per segment of
#: its circle (measured: 3 and 10).
TRIANGLE_AREA_RT = 0.8
STRIP_TRIANGLES = 10.0


def estimated_face_triangles(shape, tolerance: float) -> float:
    """About how many triangles OCP meshes ``shape`` into within ``tolerance`` (µm), from its
    faces, before meshing: none for a plane, a strip around a cylinder or cone (of the radius of
    its bounding box), and for a sphere
    or any other curved face its area over :data:`TRIANGLE_AREA_RT`·R·t, with R its radius (the
    half-side of its bounding box when it has none: a conservative guess)."""
    from OCP.Bnd import Bnd_Box
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepBndLib import BRepBndLib
    from OCP.BRepGProp import BRepGProp
    from OCP.GeomAbs import GeomAbs_Cone, GeomAbs_Cylinder, GeomAbs_Plane, GeomAbs_Sphere
    from OCP.GProp import GProp_GProps
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    from ..library.form import segments

    total = 0.0
    explorer = TopExp_Explorer(getattr(shape, "wrapped", shape), TopAbs_FACE)
    while explorer.More():
        face = TopoDS.Face(explorer.Current())
        explorer.Next()
        surface = BRepAdaptor_Surface(face)
        kind = surface.GetType()
        if kind == GeomAbs_Plane:
            continue
        box = Bnd_Box()
        BRepBndLib.Add_s(face, box)
        low, high = box.CornerMin(), box.CornerMax()
        half = max(high.X() - low.X(), high.Y() - low.Y(), high.Z() - low.Z(), tolerance) / 2
        if kind in (GeomAbs_Cylinder, GeomAbs_Cone):
            radius = surface.Cylinder().Radius() if kind == GeomAbs_Cylinder else half
            total += STRIP_TRIANGLES * segments(max(radius, tolerance), tolerance)
            continue
        radius = surface.Sphere().Radius() if kind == GeomAbs_Sphere else half
        props = GProp_GProps()
        BRepGProp.SurfaceProperties_s(face, props)
        total += abs(props.Mass()) / (TRIANGLE_AREA_RT * max(radius, tolerance) * tolerance)
    return total


def tessellate(part, *, tolerance: float = DEFAULT_TOLERANCE,
               angular_tolerance: float = ANGULAR_TOLERANCE, label: str = "solid",
               estimate: bool = True) -> TriMesh:
    """Closed, welded triangle mesh of a build123d ``Part``/``Solid`` (or an OCP shape).

    Parameters
    ----------
    part : build123d Shape or OCP TopoDS_Shape
        The solid.
    tolerance : float, > 0
        Absolute chord deflection, µm.
    angular_tolerance : float, > 0
        Angular deflection, radians.
    label : str
        What the solid is, for the message that refuses one of more than
        :data:`~graylitho_cad.design.budget.MAX_KERNEL_TRIANGLES` estimated triangles.
    estimate : bool
        Estimate the triangles from the faces first (:func:`estimated_face_triangles`); library
        shapes were bounded from their parameters already.
    """
    from OCP.BRep import BRep_Tool
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.BRepTools import BRepTools
    from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopLoc import TopLoc_Location
    from OCP.TopoDS import TopoDS

    from ..design.budget import MAX_KERNEL_TRIANGLES, triangles_message
    from ..errors import ShapeError

    shape = getattr(part, "wrapped", part)
    count = estimated_face_triangles(shape, tolerance) if estimate else 0.0
    if count > MAX_KERNEL_TRIANGLES:  # refused before OCP runs out of memory or crashes
        raise ShapeError(triangles_message(label, count, tolerance, kernel=True))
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
