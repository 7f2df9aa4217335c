"""Reading input files with bounds: every file a recipe, a command or a profile names is read here.

Only a regular file is read (a folder, a named pipe, a device such as ``/dev/zero`` or
``/dev/urandom`` or a socket is refused before anything is read: none of them can hang or fill
memory), and only up to :data:`MAX_INPUT_BYTES` (or a smaller limit the caller gives): a larger
file is refused from its size, and a file that grows while it is read is refused too. Errors are
:class:`~graylitho_cad.errors.InputFileError` with one sentence naming what the file is for;
``reason`` holds the sentence's end (``"is a folder, not a file"``) for callers that word it
their own way.
"""

from __future__ import annotations

import contextlib
import math
import os
import stat
from collections.abc import Iterator
from pathlib import Path

from .errors import InputFileError

#: Largest input file read, bytes (1 GiB: a 20-million-triangle binary STL is 1 GB).
MAX_INPUT_BYTES = 1 << 30
#: The package's own folder: its bundled calibrations and machine profiles are always readable.
PACKAGE_DIR = Path(__file__).resolve().parent

_confined: Path | None = None
#: The files read as inputs while :func:`inputs_kept` is active: (device, inode) -> (size,
#: modification time in ns) when read, so that an inode freed and given to a new file (an
#: output written after the input was replaced) is not taken for the input.
_read: dict[tuple[int, int], tuple[int, int]] | None = None


@contextlib.contextmanager
def inputs_kept() -> Iterator[None]:
    """Within the block (one command of the CLI), remember every file read as an input, by its
    device and inode, so that :func:`is_input` knows it whatever name an output gives it (a
    link, ``./r.yaml``, another spelling): an output never replaces an input."""
    global _read
    saved, _read = _read, {}
    try:
        yield
    finally:
        _read = saved


def is_input(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a file read as an input within :func:`inputs_kept`."""
    if _read is None:
        return False
    try:
        info = os.stat(path)
    except (OSError, ValueError):
        return False
    return _read.get((info.st_dev, info.st_ino)) == (info.st_size, info.st_mtime_ns)


@contextlib.contextmanager
def confined(folder: str | os.PathLike) -> Iterator[Path]:
    """Inside the block, read only files that resolve (symbolic links followed) inside
    ``folder`` (and the package's bundled data): a recipe from someone else cannot make
    graylitho-cad read ``/etc/passwd`` or ``../../secrets`` (the command line's ``confine``
    option)."""
    global _confined
    from .errors import UsageError

    root = Path(os.path.realpath(os.fspath(folder)))
    if not root.is_dir():
        raise UsageError(f"confine={folder} is not a folder")
    outer, _confined = _confined, root
    try:
        yield root
    finally:
        _confined = outer


def _inside(real: Path, root: Path) -> bool:
    return real == root or root in real.parents

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a named pipe (FIFO)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def _refuse(what: str, path: Path, reason: str, error=None) -> InputFileError:
    out = InputFileError(f"{what} {path} {reason}" if what else f"{path} {reason}")
    out.reason = reason
    out.missing = isinstance(error, FileNotFoundError)
    return out


def _check_mode(mode: int, size: int, *, what: str, path: Path, limit: int) -> None:
    for test, kind in _KINDS:
        if test(mode):
            raise _refuse(what, path, f"is {kind}, not a regular file")
    if not stat.S_ISREG(mode):
        raise _refuse(what, path, "is not a regular file")
    if size > limit:
        raise _refuse(what, path, f"is {size:,} bytes, more than the {limit:,} bytes an input "
                                  f"file may have")


def _os_reason(error: OSError) -> str:
    if isinstance(error, FileNotFoundError):
        return "does not exist"
    if isinstance(error, NotADirectoryError):
        return "does not exist (a part of its path is not a folder)"
    if isinstance(error, PermissionError):
        return "cannot be read (permission denied)"
    return f"cannot be read ({error.strerror or type(error).__name__})"


def check_input(path: str | os.PathLike, *, what: str = "", limit: int = MAX_INPUT_BYTES
                ) -> Path:
    """``path`` if it is a regular file of at most ``limit`` bytes (for readers that open the
    file themselves, such as a memory-mapped TIFF); else an :class:`InputFileError`."""
    path = Path(path)
    if _confined is not None:
        real = Path(os.path.realpath(path))
        if not (_inside(real, _confined) or _inside(real, PACKAGE_DIR)):
            where = f"resolves to {real}, " if real != Path(os.path.abspath(path)) else "is "
            raise _refuse(what, path, f"{where}outside the folder {_confined} that reading is "
                                      f"confined to")
    try:
        info = os.stat(path)
    except (OSError, ValueError) as error:
        if isinstance(error, ValueError):  # an embedded NUL
            raise _refuse(what, path, "is not a valid path") from None
        raise _refuse(what, path, _os_reason(error), error) from None
    _check_mode(info.st_mode, info.st_size, what=what, path=path, limit=limit)
    if _read is not None:
        _read[(info.st_dev, info.st_ino)] = (info.st_size, info.st_mtime_ns)
    return path


def read_input(path: str | os.PathLike, *, what: str = "", limit: int = MAX_INPUT_BYTES
               ) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    The file is checked by its status before it is opened (a named pipe is never opened, so
    nothing blocks) and again once open (the name cannot be swapped in between).
    """
    path = check_input(path, what=what, limit=limit)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    target = path
    if _confined is not None:  # open what was checked, and no link swapped in since
        target = Path(os.path.realpath(path))
        flags |= getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(target, flags)
    except OSError as error:
        raise _refuse(what, path, _os_reason(error), error) from None
    try:
        info = os.fstat(fd)
        _check_mode(info.st_mode, info.st_size, what=what, path=path, limit=limit)
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, min(1 << 24, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > limit:
                raise _refuse(what, path, f"grew beyond {limit:,} bytes while it was read")
        return b"".join(chunks)
    except OSError as error:
        if isinstance(error, InputFileError):
            raise
        raise _refuse(what, path, _os_reason(error), error) from None
    finally:
        os.close(fd)


def read_input_text(path: str | os.PathLike, *, what: str = "", limit: int = MAX_INPUT_BYTES
                    ) -> str:
    """The UTF-8 text of the regular file ``path`` (see :func:`read_input`)."""
    data = read_input(path, what=what, limit=limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise _refuse(what, Path(path), f"is not UTF-8 text (byte {error.start + 1} is "
                                        f"0x{data[error.start]:02x})") from None


#: Most pixels of an image read whole (a mask for simulate, a scan's height map): 150 Mpx, a
#: 12000 x 12500 mask (below Pillow's own decompression-bomb bound).
MAX_IMAGE_PIXELS = 150_000_000


def check_pixels(shape, *, what: str, path: str | os.PathLike, limit: int = MAX_IMAGE_PIXELS,
                 hint: str = "") -> None:
    """Refuse an image whose header gives more than ``limit`` pixels, before it is decoded.
    ``shape`` is (rows, cols, ...) as the header states it."""
    dims = [int(d) for d in tuple(shape)[:2]]
    count = math.prod(int(d) for d in shape) if shape else 0
    if count > limit or any(d < 0 for d in dims):
        size = " x ".join(str(d) for d in reversed(dims))
        raise _refuse(what, Path(path), f"is {size} px ({count:,} values), more than the "
                                        f"{limit:,} it may have" + (f"; {hint}" if hint else ""))


def check_image_header(head: bytes, *, what: str, path: str | os.PathLike,
                       limit: int = MAX_IMAGE_PIXELS, hint: str = "") -> None:
    """:func:`check_pixels` from the first bytes of a PNG or BMP file (``head``, 32 bytes are
    enough), before Pillow opens it (Pillow's own bound is a decompression-bomb error)."""
    import struct

    if head[:8] == b"\x89PNG\r\n\x1a\n" and len(head) >= 24 and head[12:16] == b"IHDR":
        cols, rows = struct.unpack(">II", head[16:24])
    elif head[:2] == b"BM" and len(head) >= 26:
        cols, rows = struct.unpack("<ii", head[18:26])
        cols, rows = abs(cols), abs(rows)
    else:
        return
    check_pixels((rows, cols), what=what, path=path, limit=limit, hint=hint)
