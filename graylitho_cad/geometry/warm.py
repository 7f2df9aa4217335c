"""Meshes kept in memory between renders of one process (``graylitho render A B ...`` and
``graylitho watch``), keyed like the on-disk cache by the shape's description and tolerance.

Off unless a :func:`keep_meshes` block is open, so a library call never holds meshes it was not
asked to. A mesh is immutable once made, so handing the same one to several scenes is safe and
gives the same bytes as building it again.

>>> with keep_meshes():
...     remember("key", "mesh")
...     recall("key")
'mesh'
>>> recall("key") is None
True
"""

from __future__ import annotations

import contextlib
from collections import OrderedDict
from collections.abc import Iterator

#: Meshes kept at most, and their arrays' bytes at most (least recently used dropped first; a
#: mesh larger than the bytes alone is not kept).
KEPT = 256
KEPT_BYTES = 1 << 30

_kept: OrderedDict | None = None


@contextlib.contextmanager
def keep_meshes() -> Iterator[None]:
    """Keep the meshes scenes make inside the block (nested blocks share one store)."""
    global _kept
    outer = _kept
    if outer is None:
        _kept = OrderedDict()
    try:
        yield
    finally:
        if outer is None:
            _kept = None


def recall(key: str):
    """The mesh kept under ``key``, or None (not kept, or no block open)."""
    if _kept is None or key not in _kept:
        return None
    _kept.move_to_end(key)
    return _kept[key]


def remember(key: str, mesh) -> None:
    """Keep ``mesh`` under ``key`` while a :func:`keep_meshes` block is open."""
    if _kept is None:
        return
    _kept.pop(key, None)
    if _bytes(mesh) > KEPT_BYTES:
        return
    _kept[key] = mesh
    while len(_kept) > KEPT or sum(_bytes(m) for m in _kept.values()) > KEPT_BYTES:
        _kept.popitem(last=False)


def _bytes(mesh) -> int:
    """Bytes of a mesh's arrays (vertices and triangles; 0 for anything else)."""
    return sum(getattr(getattr(mesh, name, None), "nbytes", 0)
               for name in ("vertices", "triangles"))
