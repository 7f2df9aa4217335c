"""The on-disk tessellation cache: a re-render loads its meshes instead of building them.

Meshes are stored as uncompressed ``.npz`` files named by the sha256 of what determines them:
the shape (type and parameters, with the placement of its members for booleans), the
tessellation tolerance, the package version and :data:`MESHING_REVISION`. The folder is ``$GRAYLITHO_CACHE`` if set
(``off`` disables the cache), else ``$XDG_CACHE_HOME/graylitho-cad`` or
``~/.cache/graylitho-cad``. A loaded mesh is bit-identical to the one that was stored, so the
cache never changes an output; deleting the folder is always safe.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from ..library.mesh import TriMesh

#: Raised whenever a mesher or the tessellation changes, so that no stale mesh is reused.
MESHING_REVISION = 2


def cache_dir() -> Path | None:
    """The cache folder, or None when caching is off."""
    setting = os.environ.get("GRAYLITHO_CACHE")
    if setting is not None:
        return None if setting.strip().lower() in ("", "off", "0", "no") else Path(setting)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "graylitho-cad"


def mesh_key(description: dict, tolerance: float) -> str:
    """The cache key of a mesh: sha256 over its description, tolerance and package version."""
    from .._version import __version__

    payload = {"shape": description, "tolerance": tolerance, "version": __version__,
               "meshing": MESHING_REVISION}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def load_mesh(key: str) -> TriMesh | None:
    """The cached mesh of ``key``, or None (missing, unreadable or caching off)."""
    folder = cache_dir()
    if folder is None:
        return None
    path = folder / f"{key}.npz"
    try:
        with np.load(path, allow_pickle=False) as data:
            return TriMesh(data["vertices"], data["triangles"])
    except (OSError, KeyError, ValueError):
        return None


def store_mesh(key: str, mesh: TriMesh) -> None:
    """Keep ``mesh`` under ``key``; a cache that cannot be written is silently skipped."""
    folder = cache_dir()
    if folder is None:
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{key}.{os.getpid()}.part.npz"
        np.savez(tmp, vertices=mesh.vertices, triangles=mesh.triangles)
        os.replace(tmp, folder / f"{key}.npz")
    except OSError:
        pass
