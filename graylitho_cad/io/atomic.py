"""Atomic file output: a crash never leaves a half-written file under the final name."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from ..errors import OutputExistsError, OutputFolderError, UsageError


def check_writable(path: str | os.PathLike, *, force: bool) -> Path:
    """Refuse an existing ``path`` unless ``force``; return it as a Path."""
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(f"{path} exists; pass force=True to overwrite it")
    if path.is_dir():
        raise OutputExistsError(f"{path} is a directory")
    if not path.parent.is_dir():
        raise OutputFolderError(f"folder {path.parent} does not exist (create it first)")
    return path


def check_outputs_writable(paths, *, force: bool, names: str) -> list[Path]:
    """Check, before any work, that ``paths`` are distinct files that may be written.

    ``names`` says what they are, for the message: ``"the mask and its manifest"``.
    """
    paths = [Path(p) for p in paths]
    if len({p.resolve() for p in paths}) != len(paths):
        raise UsageError(f"{names} must be different files")
    return [check_writable(p, force=force) for p in paths]


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, force: bool) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it into place when the block succeeds."""
    path = check_writable(path, force=force)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o644)
        os.replace(tmp_path, path)
    finally:
        tmp_path.unlink(missing_ok=True)


def write_bytes(path: str | os.PathLike, data: bytes, *, force: bool) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path, force=force) as tmp:
        tmp.write_bytes(data)
    return Path(path)
