"""Atomic file output: a crash never leaves a half-written file under the final name."""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path

from ..errors import OutputExistsError, OutputFolderError, UsageError


def check_writable(path: str | os.PathLike, *, force: bool) -> Path:
    """Refuse an existing ``path`` unless ``force``; return it as a Path."""
    from ..files import is_input

    path = Path(path)
    if is_input(path):
        raise OutputExistsError(f"{path} is an input of this command; an output never replaces an "
                         f"input, not even with force=True: give the output another name")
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
    """Yield a temporary path beside ``path``; rename it into place when the block succeeds.
    Temporaries of ``path`` left by processes that died are removed first."""
    path = check_writable(path, force=force)
    remove_stale_parts(path.parent, names=[path.name])
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".part",
                               dir=path.parent)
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


#: Temporary files of this package: ``.NAME.PID.XXXXXXXX.part``, ``.STEM.PID.XXXXXXXX.part.SUFFIX``
#: and ``.KEY.PID.part.npz`` (the tessellation cache).
PART_NAME = re.compile(r"^\.(?P<stem>.+)\.(?P<pid>\d+)(?:\.[A-Za-z0-9_]+)?"
                       r"\.part(?:\.[A-Za-z0-9]+)?$")


def pid_alive(pid: int) -> bool:
    """Whether a process with this id runs on this machine."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return pid < 2 ** 31  # it exists (owned by someone else) / cannot be a pid
    return True


def remove_stale_parts(folder: str | os.PathLike[str], *, names=(), suffix: str = "") -> list[Path]:
    """Delete the temporary files left in ``folder`` by processes no longer alive.

    Only files named like this package's temporaries (:data:`PART_NAME`) are touched; with
    ``names``, only those of these output names (or their stems). Returns what was removed.
    """
    removed: list[Path] = []
    stems = {n for name in names for n in (Path(name).name, Path(name).stem)}
    try:
        entries = list(os.scandir(folder))
    except (OSError, RecursionError):
        return removed
    for entry in entries:
        match = PART_NAME.match(entry.name)
        if not match or not entry.name.endswith(suffix):
            continue
        stem = match["stem"]
        while inner := PART_NAME.match(stem):  # the temporary of a temporary
            stem = inner["stem"]
        if stems and stem not in stems:
            continue
        try:
            if entry.is_file(follow_symlinks=False) and not pid_alive(int(match["pid"])):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            continue
    return removed
