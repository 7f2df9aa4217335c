"""The error hierarchy.

Every error the user can cause is a :class:`GrayLithoError`. Each also subclasses the builtin that
fits, so ``except ValueError`` keeps working in scripts. The CLI prints ``str(error)`` as one line
on stderr and exits with status 2.
"""

from __future__ import annotations

from typing import Any


class GrayLithoError(Exception):
    """Base of every error graylitho-cad raises for bad input."""

    def for_command_line(self) -> str:
        """The message as the CLI prints it (see :class:`OutputExistsError`)."""
        return str(self)


class UnitError(GrayLithoError, ValueError):
    """A length string with an unknown unit or a malformed number."""


class ShapeError(GrayLithoError, ValueError):
    """Shape parameters that cannot describe a solid (``cone: radius=-3 must be > 0``)."""


class PartError(ShapeError):
    """A part given in Python that holds no solid: an empty cadquery Workplane, a 2-D result."""


class RecipeError(GrayLithoError, ValueError):
    """A recipe that is malformed or violates the schema; the message names file, line and field."""


class CanvasError(GrayLithoError, ValueError):
    """A canvas that is not a whole number of pixels, or a shape entirely outside it."""


class DepthError(GrayLithoError, ValueError):
    """A developed depth outside [0, max_depth], or beyond what a calibration reaches."""


class CalibrationError(GrayLithoError, ValueError):
    """A contrast curve that cannot be read, fitted or inverted."""


class OutputExistsError(GrayLithoError, FileExistsError):
    """An output file exists and ``force`` was not given.

    The message names the Python keyword (``pass force=True``); the CLI names its flag.
    """

    def for_command_line(self) -> str:
        return str(self).replace("force=True", "--force")


class OutputFolderError(GrayLithoError, FileNotFoundError):
    """The folder an output file is to be written in does not exist.

    The message says so (``folder out does not exist (create it first)``); the CLI adds the
    shell command that does (``mkdir -p out``).
    """

    def for_command_line(self) -> str:
        import re

        text = str(self)
        found = re.match(r"folder (.+) does not exist \(create it first\)$", text)
        return f"{text}: mkdir -p {found.group(1)}" if found else text


class InputFileError(GrayLithoError, OSError):
    """An input file that cannot be read."""

    #: Why, in a few words ("does not exist", "is a folder"; set by ``files.read_input``).
    reason: str
    #: Whether the file is missing (rather than unreadable).
    missing: bool


class OutputError(GrayLithoError, OSError):
    """Outputs that could not be written (a full disk, a read-only folder); none was changed."""


class UsageError(GrayLithoError, ValueError):
    """Options that contradict each other or are out of range.

    The message names the Python keyword (``tile=20000``); the CLI names its option
    (``--tile 20000``).
    """

    #: Keywords that are command-line options of the same name.
    OPTIONS = ("tile", "scheduler", "workers")

    def for_command_line(self) -> str:
        import re

        return re.sub(rf"\b({'|'.join(self.OPTIONS)})=", r"--\1 ", str(self))


class GrayLithoWarning(UserWarning):
    """A result that needs attention but is written: a shape clipped at the canvas edge, depths
    clipped to a calibration's reach. Python callers get it through :mod:`warnings`."""


class SweepError(RecipeError):
    """A sweep recipe that cannot be expanded or laid out."""


class ScanError(GrayLithoError, ValueError):
    """A profilometer scan or height map that cannot be read; the message names file and line."""


class TableError(GrayLithoError, ValueError):
    """A text table (CSV, a lab's export) whose cells cannot be split; the message names the
    file and line."""


class MeasurementError(GrayLithoError, ValueError):
    """A comparison, recalibration or fit that the measured data cannot support."""


class MachineError(GrayLithoError, ValueError):
    """A machine profile that cannot be read, or a mask that breaks a machine's limits.

    The message names the Python keyword (``give pixel=``); the CLI names its option
    (``give --pixel``).
    """

    #: Keywords that are command-line options of the same name.
    OPTIONS = ("pixel", "size", "gap", "count", "levels")

    def for_command_line(self) -> str:
        import re

        return re.sub(rf"\b(give|pass) ({'|'.join(self.OPTIONS)})=", r"\1 --\2", str(self))


class CacheWarning(UserWarning):
    """A damaged tessellation cache entry was discarded (and its mesh rebuilt)."""


#: Longest value, in characters, that a message echoes.
SHOWN_CHARS = 80


def shorten(text: str, limit: int = SHOWN_CHARS) -> str:
    """``text`` cut to ``limit`` characters, marked with an ellipsis and its full length."""
    text = str(text)
    if len(text) <= limit:
        return text
    mark = f"…({len(text)} characters)"
    return text[:max(1, limit - len(mark))] + mark


#: Longest excerpt of an input file's content that a message quotes, in characters.
EXCERPT_CHARS = 24


def excerpt(text: str, limit: int = EXCERPT_CHARS) -> str:
    """A short, escaped quotation of a file's content for a message: ``repr`` of at most
    ``limit`` characters, an ellipsis marking a cut (a message never echoes a whole line of a
    file someone else chose).

    >>> excerpt("root:x:0:0:root:/root:/bin/bash")
    "'root:x:0:0:root:/root:/b…'"
    """
    text = str(text)
    return repr(text[:limit] + ("…" if len(text) > limit else ""))


def one_line(message: str, *, limit: int = 600) -> str:
    """A message as one printable line: control characters escaped, each word of more than
    :data:`SHOWN_CHARS` characters shortened, the whole cut to ``limit`` characters."""
    import re

    # A library's words about an in-memory file ("<_io.BytesIO object at 0x7f...>") mean the file.
    message = re.sub(r"<[\w.]+ object at 0x[0-9a-fA-F]+>", "the file", str(message))
    text = "".join(c if c.isprintable() else " " if c in "\n\r\t" else f"\\x{ord(c):02x}"
                   if ord(c) < 256 else f"\\u{ord(c):04x}" for c in str(message))
    text = " ".join(shorten(word) for word in text.split(" "))
    return shorten(text, limit)


def os_error_text(error: BaseException) -> str:
    """What an operating-system error means for the user, in words: a full disk says so (numpy
    reports a short write as "4096 requested and 1308 written", without an error number)."""
    import errno
    import re

    number = getattr(error, "errno", None)
    text = getattr(error, "strerror", None) or str(error) or type(error).__name__
    if number == errno.ENOSPC:
        return f"the disk is full ({text})"
    if number == getattr(errno, "EDQUOT", -1):
        return f"the disk quota is used up ({text})"
    if number == errno.EFBIG:
        return f"the file is larger than the file system or a file size limit allows ({text})"
    if number is None and re.search(r"\d+ requested and \d+ written", text):
        return f"the disk is full or a file size limit was reached (a write stopped short: {text})"
    return text


def locate(data: Any, loc: Any = ()) -> tuple[str | None, int | None]:
    """The file and line of ``loc`` (a pydantic error location such as ``("canvas", "size",
    0)``, or one key) inside ``data`` as the YAML loader read it.

    The path is followed down through mappings (the line of each key) and lists (the line of
    an item that is a mapping) as far as the loader recorded lines; a key that is not there
    (a missing field) gives the line of the mapping that lacks it. Data not read from a file
    gives ``(None, None)``.
    """
    parts = loc if isinstance(loc, tuple) else (() if loc is None else (loc,))
    holder = data
    source = getattr(data, "source", None)
    line = getattr(data, "line", None)
    for part in parts:
        if isinstance(holder, dict):
            if getattr(holder, "line", None) is not None:
                source, line = getattr(holder, "source", None), getattr(holder, "line", None)
            if part not in holder:
                break
            line = (getattr(holder, "key_lines", None) or {}).get(part, line)
            holder = holder[part]
        elif isinstance(holder, (list, tuple)) and isinstance(part, int) and \
                not isinstance(part, bool) and -len(holder) <= part < len(holder):
            holder = holder[part]
            if getattr(holder, "line", None) is not None:
                source, line = getattr(holder, "source", None), holder.line
        else:
            break
    return source, line


def at_line(label: str, data: Any, loc: Any = ()) -> str:
    """``label`` prefixed with the file and line of ``loc`` in ``data`` (see :func:`locate`);
    ``label`` alone (or "recipe") when ``data`` was not read from a file."""
    source, line = locate(data, loc)
    if source is None or line is None:
        return label or "recipe"
    return f"{source}, line {line}: {label}" if label else f"{source}, line {line}"
