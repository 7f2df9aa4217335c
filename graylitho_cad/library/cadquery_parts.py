"""cadquery objects as build123d parts: both libraries wrap the same OCP shapes.

cadquery is never imported to find out whether an object is one of its own: the module of the
object's type tells (:func:`is_cadquery`); it is imported only to convert an object that is,
when the caller has loaded it already. cadquery 2.8 and build123d 0.12 are built on one OCP
(7.9), so a cadquery solid's ``wrapped`` OCP shape is a build123d ``Solid`` as it stands, in the
same lengths (µm here) and placement.
"""

from __future__ import annotations

from typing import Any

from ..errors import PartError


def is_cadquery(value: Any) -> bool:
    """Whether ``value`` is a cadquery object (of a class of cadquery's or one derived from it),
    told from its type's module alone, without importing cadquery."""
    return any(getattr(cls, "__module__", "").partition(".")[0] == "cadquery"
               for cls in type(value).__mro__)


def build123d_part(value: Any, *, name: str):
    """The build123d solid of a cadquery ``Workplane``, ``Shape`` (``Solid``, ``Compound``, ...)
    or ``Assembly``: its solids, in its own placement (a Workplane's are the shapes on its
    stack, an Assembly's are placed by its locations).

    Raises :class:`~graylitho_cad.errors.PartError` (one sentence naming ``name``) for an empty
    Workplane or Assembly, a 2-D result (wires, faces, a ``Sketch``) or any other cadquery
    object.
    """
    import cadquery as cq  # loaded already: ``value`` is one of its objects
    from build123d import Compound, Solid

    kind = type(value).__name__
    if isinstance(value, cq.Assembly):
        shapes = [value.toCompound()]
    elif isinstance(value, cq.Workplane):
        shapes = [v for v in value.vals() if isinstance(v, cq.Shape)]
        if not shapes:
            raise PartError(f"{name}: the cadquery Workplane is empty (no shape on its stack); "
                            f"pass it after an operation that makes a solid, such as box(), "
                            f"extrude() or revolve()")
    elif isinstance(value, cq.Shape):
        shapes = [value]
    elif isinstance(value, cq.Sketch):
        raise PartError(f"{name}: a cadquery Sketch is 2-D; place it on a Workplane and "
                        f"extrude() it into a solid (Workplane().placeSketch(sketch)"
                        f".extrude(height))")
    else:
        raise PartError(f"{name}: from_part takes a cadquery Workplane, Shape (Solid, Compound) "
                        f"or Assembly, not a cadquery {kind}")
    solids = [solid for shape in shapes for solid in shape.Solids()]
    if not solids:
        if not any(shape.Vertices() for shape in shapes):
            raise PartError(f"{name}: the cadquery {kind} is empty (it holds no shape)")
        held = "faces" if any(s.Faces() for s in shapes) else \
            "wires" if any(s.Edges() for s in shapes) else "points"
        raise PartError(f"{name}: the cadquery {kind} is 2-D (it holds {held} and no solid); "
                        f"extrude(), revolve() or loft() it into a solid")
    parts = [Solid(solid.wrapped) for solid in solids]
    return parts[0] if len(parts) == 1 else Compound(parts)
