"""The on-disk tessellation cache: a re-render loads its meshes instead of building them.

Meshes are stored as uncompressed ``.npz`` files named by the sha256 of what determines them:
the shape (type and parameters, with the placement of its members for booleans), the
tessellation tolerance, the package version and :data:`MESHING_REVISION`. The folder is
``$GRAYLITHO_CACHE`` if set (``off`` disables the cache), else ``$XDG_CACHE_HOME/graylitho-cad`` or
``~/.cache/graylitho-cad``, read once where a render starts (:meth:`DiskCache.from_environment`,
by the CLI or :meth:`~graylitho_cad.geometry.scene.Scene.build`) and passed in. A loaded mesh is
bit-identical to the one that was stored, so the cache never changes an output; deleting the
folder is always safe.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import stat
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import CacheWarning
from ..library.mesh import TriMesh

#: Raised whenever a mesher or the tessellation changes, so that no stale mesh is reused.
MESHING_REVISION = 2
#: The layout of an entry (arrays plus a JSON ``meta`` with key, inputs and content hash).
ENTRY_FORMAT = 2


def cache_dir() -> Path | None:
    """The cache folder the environment names, or None when caching is off there."""
    setting = os.environ.get("GRAYLITHO_CACHE")
    if setting is not None:
        return None if setting.strip().lower() in ("", "off", "0", "no") else Path(setting)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "graylitho-cad"


def mesh_inputs(description: dict, tolerance: float) -> dict:
    """What a cached mesh depends on (its key is the sha256 of this, as sorted JSON)."""
    from .._version import __version__

    return {"shape": description, "tolerance": tolerance, "version": __version__,
            "meshing": MESHING_REVISION, "format": ENTRY_FORMAT}


def _inputs_key(inputs: object) -> str:
    return hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class MeshKey:
    """The cache key of a mesh and the inputs it is the sha256 of (recorded in the entry by
    :func:`store_mesh`, checked on load). Compared and hashed by ``digest``; ``str`` gives it."""

    digest: str
    inputs: dict = field(compare=False, hash=False, repr=False)

    def __str__(self) -> str:
        return self.digest


def mesh_key(description: dict, tolerance: float) -> MeshKey:
    """The cache key of a mesh: sha256 over its description, tolerance and package version."""
    inputs = mesh_inputs(description, tolerance)
    return MeshKey(_inputs_key(inputs), inputs)


@dataclass(frozen=True)
class DiskCache:
    """The on-disk cache of one render (or of every render of a CLI process): its ``folder``,
    resolved once, None when caching to disk is off."""

    folder: Path | None

    @classmethod
    def from_environment(cls) -> DiskCache:
        """The cache ``$GRAYLITHO_CACHE`` (or the user's cache folder) names."""
        return cls(cache_dir())

    def load(self, key: MeshKey) -> TriMesh | None:
        """See :func:`load_mesh`."""
        return load_mesh(key, self.folder)

    def store(self, key: MeshKey, mesh: TriMesh) -> None:
        """See :func:`store_mesh`."""
        store_mesh(key, mesh, self.folder)


def _folder(folder: Path | bool | None) -> Path | None:
    """A cache folder as given: True is the environment's (see :func:`cache_dir`)."""
    if folder is True:
        return cache_dir()
    return Path(folder) if folder else None


def load_mesh(key: MeshKey, folder: Path | bool | None = True) -> TriMesh | None:
    """The mesh cached for ``key`` in ``folder`` (True: the environment's; None: caching off),
    or None (missing, unreadable or caching off).

    An entry that is not a regular file, cannot be parsed, was stored under another key or whose
    content hash does not match is deleted with a :class:`~graylitho_cad.errors.CacheWarning`,
    and None is returned, so the mesh is rebuilt: a damaged cache never changes a mask.
    """
    folder = _folder(folder)
    if folder is None:
        return None
    path = folder / f"{key.digest}.npz"
    try:
        mesh = read_entry(path, key.digest)
    except FileNotFoundError:
        return None
    except (OSError, RecursionError):  # an unusable folder: as if caching were off
        return None
    except DamagedEntry as problem:
        _discard(path, str(problem))
        return None
    return mesh


class DamagedEntry(Exception):
    """A cache entry that must not be used."""


def read_entry(path: Path, key: str) -> TriMesh:
    """The mesh stored in ``path`` after checking that it is a regular file stored for ``key``
    with a matching content hash; :class:`DamagedEntry` otherwise."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags)
    except OSError as error:
        if error.errno == errno.ELOOP:
            raise DamagedEntry("it is a symbolic link") from None
        raise
    with os.fdopen(fd, "rb") as handle:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise DamagedEntry("it is not a regular file")
        try:
            with np.load(handle, allow_pickle=False) as data:
                meta = json.loads(bytes(data["meta"]).decode("utf-8"))
                vertices, triangles = data["vertices"], data["triangles"]
        except Exception as error:  # any malformed archive: zip, npy header, JSON
            raise DamagedEntry(f"it cannot be read: {type(error).__name__}") from None
    if not isinstance(meta, dict) or meta.get("key") != key or \
            _inputs_key(meta.get("inputs")) != key:
        raise DamagedEntry("it was stored for other inputs")
    if vertices.dtype != np.float64 or vertices.ndim != 2 or vertices.shape[1:] != (3,) or \
            triangles.dtype != np.int32 or triangles.ndim != 2 or triangles.shape[1:] != (3,):
        raise DamagedEntry("its arrays have the wrong type or shape")
    if meta.get("sha256") != content_hash(vertices, triangles):
        raise DamagedEntry("its content hash does not match")
    if not np.isfinite(vertices).all() or (triangles.size and (
            triangles.min() < 0 or triangles.max() >= len(vertices))):
        raise DamagedEntry("its mesh is malformed")
    return TriMesh(vertices, triangles)


def content_hash(vertices: np.ndarray, triangles: np.ndarray) -> str:
    """sha256 over the shapes, types and bytes of a mesh's arrays."""
    digest = hashlib.sha256()
    for array in (vertices, triangles):
        array = np.ascontiguousarray(array)
        digest.update(f"{array.dtype.str}{array.shape};".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def _discard(path: Path, why: str) -> None:
    warnings.warn(f"tessellation cache entry {path.name} is damaged ({why}); it was removed and "
                  f"the mesh rebuilt", CacheWarning, stacklevel=3)
    try:
        if path.is_symlink() or not path.is_dir():
            path.unlink(missing_ok=True)
    except OSError:
        pass


def store_mesh(key: MeshKey, mesh: TriMesh, folder: Path | bool | None = True) -> None:
    """Keep ``mesh`` under ``key`` in ``folder`` (True: the environment's; None: caching off); a
    cache that cannot be written is silently skipped (and leaves no partial file behind)."""
    folder = _folder(folder)
    if folder is None:
        return
    tmp = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        remove_stale_parts(folder)
        tmp = folder / f".{key.digest}.{os.getpid()}.part.npz"
        vertices, triangles = mesh.vertices, mesh.triangles
        meta = {"key": key.digest, "sha256": content_hash(vertices, triangles),
                "inputs": key.inputs}
        blob = np.frombuffer(json.dumps(meta, sort_keys=True).encode("utf-8"), np.uint8)
        np.savez(tmp, vertices=vertices, triangles=triangles, meta=blob)
        os.replace(tmp, folder / f"{key.digest}.npz")
        tmp = None
    except (OSError, RecursionError, ValueError):
        pass
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)


_cleaned: set = set()


def remove_stale_parts(folder: Path) -> None:
    """Delete ``.part.npz`` files left in ``folder`` by processes that are no longer alive
    (once per folder and process)."""
    from ..io.atomic import remove_stale_parts as remove

    if folder in _cleaned:
        return
    _cleaned.add(folder)
    remove(folder, suffix=".part.npz")
