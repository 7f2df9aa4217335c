"""build123d parts of shape nodes, placed in their parent's frame (for export and inspection)."""

from __future__ import annotations

from .node import Shape


def build_part(node: Shape):
    """The build123d part of ``node``: its shape built at the origin, turned and moved into
    place."""
    from build123d import Location

    part = node.spec.build(**dict(node.params))
    return Location((node.at[0], node.at[1], node.z), (0, 0, 1), node.rotate) * part
