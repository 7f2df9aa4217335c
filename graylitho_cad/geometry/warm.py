"""Meshes kept in memory between renders of one process (``graylitho render A B ...`` and
``graylitho watch``), keyed like the on-disk cache by the shape's description and tolerance.

The store is a :class:`WarmMeshes` object owned by whoever renders many times (the CLI's batch
render and ``watch`` each make one); a scene uses the store passed to
:meth:`~graylitho_cad.geometry.scene.Scene.build`, else the one of the :func:`keep_meshes`
block it is built in. Off outside such a block, so a library call never holds meshes it was
not asked to. A mesh is immutable once made, so handing the same one to several scenes is safe
and gives the same bytes as building it again.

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


class WarmMeshes:
    """Meshes by cache key, least recently used dropped first beyond :data:`KEPT` meshes or
    :data:`KEPT_BYTES` bytes (the limits as they are when a mesh is added)."""

    def __init__(self) -> None:
        self._kept: OrderedDict = OrderedDict()

    def __len__(self) -> int:
        return len(self._kept)

    def recall(self, key):
        """The mesh kept under ``key``, or None."""
        if key not in self._kept:
            return None
        self._kept.move_to_end(key)
        return self._kept[key]

    def remember(self, key, mesh) -> None:
        """Keep ``mesh`` under ``key`` (a mesh larger than the byte limit alone is not kept)."""
        self._kept.pop(key, None)
        if _bytes(mesh) > KEPT_BYTES:
            return
        self._kept[key] = mesh
        while len(self._kept) > KEPT or \
                sum(_bytes(m) for m in self._kept.values()) > KEPT_BYTES:
            self._kept.popitem(last=False)


#: The store of the open :func:`keep_meshes` block, None outside every block (process-wide, as
#: scenes may be built in any thread of the renderer; the store itself belongs to its owner).
_current: WarmMeshes | None = None


@contextlib.contextmanager
def keep_meshes(store: WarmMeshes | None = None) -> Iterator[WarmMeshes]:
    """Keep the meshes scenes make inside the block in ``store`` (a new one if None; a nested
    block without a store shares the outer one). Yields the store."""
    global _current
    outer = _current
    _current = store if store is not None else outer if outer is not None else WarmMeshes()
    try:
        yield _current
    finally:
        _current = outer


def current() -> WarmMeshes | None:
    """The store of the open :func:`keep_meshes` block, or None."""
    return _current


def recall(key):
    """The mesh kept under ``key`` in the open block's store, or None (not kept, or no block)."""
    return None if _current is None else _current.recall(key)


def remember(key, mesh) -> None:
    """Keep ``mesh`` under ``key`` while a :func:`keep_meshes` block is open."""
    if _current is not None:
        _current.remember(key, mesh)


def _bytes(mesh) -> int:
    """Bytes of a mesh's arrays (vertices and triangles; 0 for anything else)."""
    return sum(getattr(getattr(mesh, name, None), "nbytes", 0)
               for name in ("vertices", "triangles"))
