"""Booleans of shapes. Members are placed in the group's frame (its `at`, default [0, 0]).

The scene evaluates difference and intersection exactly with manifold3d; a union needs no
boolean for a top view and stays a set of instances."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

from pydantic import Field

from .node import Shape
from .registry import shape

if TYPE_CHECKING:
    from build123d import Part

Shapes = Annotated[tuple[Shape, ...], Field(min_length=1)]


@shape(kind="boolean", op="union", members=lambda p: list(p.shapes))
def union(*, shapes: Shapes) -> Part:
    """Union of the shapes.

    shapes : list of shapes
        The members, placed in the union's own frame (its `at`, `rotate` and `z`).
    """
    from build123d import Part

    from .build import build_part

    return Part() + [build_part(s) for s in shapes]


@shape(kind="boolean", op="difference", members=lambda p: [p.base, *p.minus])
def difference(*, base: Shape, minus: Shapes) -> Part:
    """The base with every shape of `minus` cut away.

    base : shape
        What is cut, placed in the difference's own frame.
    minus : list of shapes
        What is cut away from it, in the same frame.
    """
    from .build import build_part

    return build_part(base) - [build_part(s) for s in minus]


@shape(kind="boolean", op="intersection", members=lambda p: list(p.shapes))
def intersection(*, shapes: Shapes) -> Part:
    """What all the shapes share.

    shapes : list of shapes
        The members, placed in the intersection's own frame.
    """
    from .build import build_part

    parts = [build_part(s) for s in shapes]
    result = parts[0]
    for part in parts[1:]:
        result = result & part
    return result
