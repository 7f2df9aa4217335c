"""Outputs that belong together (a mask, its depth map, preview, manifest and sidecar), written
to temporaries and committed in an order that keeps them consistent.

Each file is first written in full to a temporary beside it (``.STEM.PID.XXXXXXXX.part.SUFFIX``).
Only when all are written are they put in place:

1. the old sidecars are removed (from here on, what stands is described by no sidecar), then
   the old files the new set no longer has (``removed``: exposure fields now black, the
   ``CHIP_1.tif``, ``CHIP_2.tif``, ... of an earlier run that wrote several chips), in the
   order given (their sidecars first);
2. the old companions (depth map, preview, manifest) that are replaced are removed;
3. the masks are renamed over the old ones (atomic: a whole mask is always there);
4. the new companions are renamed into place;
5. the new sidecars are renamed into place.

A set may hold several masks (``masks``: the chips of one run) and sidecars (``sidecars``): all
masks and companions are in place before the first sidecar is, so any sidecar that stands
describes a whole new set. A set may have no sidecar (a fitted calibration and its plot: the
fit is the mask, the plot a companion).

The commit holds an advisory lock (``fcntl.flock``) on the folder the mask is written in, so two
processes writing the same outputs at once commit one after the other: the last set wins whole.

An interruption at any point leaves the old set, the new set, or a mask with a subset of its own
companions and no sidecar: never a sidecar or depth map beside a mask it does not describe, and
never a missing or half-written mask. Temporaries of a process that died are removed by the next
run that writes the same outputs (:func:`~graylitho_cad.io.atomic.remove_stale_parts`).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
from pathlib import Path

from ..errors import GrayLithoError, OutputError, os_error_text
from .atomic import check_writable, remove_stale_parts


class OutputSet:
    """A mask and the files that describe it, committed together.

    Use as a context manager: write each file's content to :meth:`part` and leave the block; the
    set is committed if the block succeeds, and every temporary is removed either way.

    Parameters
    ----------
    mask : path
    sidecar : path or None
        The provenance JSON, put in place last.
    others : paths
        The companions (depth map, preview, manifest, field files); None entries are skipped.
    removed : paths, or a function that returns them
        Files of an older set that the new one no longer has: removed (if they exist) when the
        set is committed, after the old sidecars, in this order. A function is called under the
        folder lock, so it sees what another writer committed meanwhile.
    masks, sidecars : paths
        More masks and sidecars of the same set (several chips of one run).
    force : bool
        Overwrite existing files.
    """

    #: What a writer of the set recorded in its sidecar, for its caller (set by that writer).
    payload: dict

    def __init__(self, mask, *, sidecar, others=(), removed=(), masks=(), sidecars=(),
                 force: bool = False):
        self.mask = Path(mask)
        self.masks = [self.mask, *(Path(p) for p in masks if p)]
        self.sidecars = [Path(p) for p in (sidecar, *sidecars) if p]
        self.sidecar = self.sidecars[0] if self.sidecars else None
        self.others = [Path(p) for p in others if p]
        self._removed = removed if callable(removed) else [Path(p) for p in removed if p]
        self.force = force
        self.parts: dict[Path, Path] = {}
        folders: dict[Path, list[str]] = {}
        for path in (*self.masks, *self.sidecars, *self.others):
            folders.setdefault(path.parent, []).append(path.name)
        for folder, names in folders.items():
            remove_stale_parts(folder, names=names)

    def part(self, path) -> Path:
        """The temporary file that holds the new content of ``path`` (made on first call)."""
        path = Path(path)
        if path not in self.parts:
            fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.{os.getpid()}.",
                                       suffix=f".part{path.suffix}", dir=path.parent)
            os.close(fd)
            self.parts[path] = Path(tmp)
        return self.parts[path]

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        try:
            if kind is None:
                self.commit()
        except GrayLithoError:
            raise  # a refusal (an output that is an input, or exists), already one sentence
        except OSError as error:
            raise self._failed(error) from None
        finally:
            self.discard()
        if kind is not None and issubclass(kind, OSError) and \
                not issubclass(kind, GrayLithoError):
            raise self._failed(value) from None

    def _failed(self, error: OSError) -> OutputError:
        what = os_error_text(error)
        return OutputError(f"cannot write {self.mask} and the files beside it: {what}")

    def commit(self) -> None:
        """Put every written part in place, in the order described in the module docstring."""
        with folder_lock(self.mask.parent):
            self._commit()

    @property
    def removed(self) -> list[Path]:
        """The files of an older set to remove (evaluated now, when given as a function)."""
        if callable(self._removed):
            return [Path(p) for p in self._removed() if p]
        return self._removed

    def _commit(self) -> None:
        removed = [p for p in self.removed if p not in self.parts]
        for path in [*self.parts, *(p for p in removed if p.is_symlink() or p.exists())]:
            check_writable(path, force=self.force)
        for part in self.parts.values():
            os.chmod(part, 0o644)
        companions = [p for p in self.others if p in self.parts]
        for path in [*(s for s in self.sidecars if s in self.parts), *removed, *companions]:
            _remove(path)
        for path in [*self.masks, *companions, *self.sidecars]:
            if path in self.parts:
                os.replace(self.parts[path], path)
                del self.parts[path]

    def discard(self) -> None:
        """Remove every temporary not yet committed."""
        for part in self.parts.values():
            with contextlib.suppress(OSError):
                part.unlink(missing_ok=True)
        self.parts.clear()


def _remove(path: Path) -> None:
    """Remove a file that is about to be replaced (a symbolic link itself, not its target)."""
    path.unlink(missing_ok=True)


@contextlib.contextmanager
def folder_lock(folder: Path):
    """Hold an exclusive advisory lock on ``folder`` (``flock`` on the folder itself, so no lock
    file is left beside the outputs); where the file system has none, go on unlocked."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        yield  # the commit itself reports a missing or unreadable folder
        return
    try:
        with contextlib.suppress(OSError):
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock
