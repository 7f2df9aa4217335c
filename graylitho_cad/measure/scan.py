"""Reading measured surfaces: profilometer line scans and 2-D height maps, lengths in µm.

A **profile** is lateral position x and height z along one scan. Read from

- a Dektak-style export (CSV or text): header lines (instrument settings, column names), then a
  block of numeric rows; the first two columns are x and z. Their units come from tokens such as
  ``(µm)``, ``(um)``, ``[nm]``, ``(Å)``, ``(A)``, ``(mm)`` in the column-name line (the last
  header line before the numbers), or from ``x_unit`` / ``z_unit`` (``--x-unit`` / ``--z-unit``),
  which win over the header. Lines after the block (a footer) are ignored.
- plain two columns (comma, semicolon, tab or space separated; with semicolons a comma is a
  decimal comma); their units must be given.

A **height map** is z on a regular grid, row 0 at the top (largest y) like a mask: a float TIFF
whose X resolution tag gives the pixel size (pixels per cm or per inch; else ``pixel``), or x y z
text (three columns that fill a regular grid), or a Gwyddion Simple Field (``.gsf``, the
format Gwyddion exports from any instrument's file). NaN pixels of a map are missing data.
x y z text states where the map lies (its coordinates are taken as the design's); a TIFF or a
GSF does not (``origin_known`` is False: compare finds it by a 2-D alignment, or takes
``--origin``).

Every malformed scan is one :class:`~graylitho_cad.errors.ScanError` naming the file and line:
no numbers, one column, an unknown unit, a non-finite value, positions that do not increase (a
scan recorded backwards, decreasing throughout, is reversed).
"""

from __future__ import annotations

import hashlib
import io
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import GrayLithoError, InputFileError, ScanError, excerpt
from ..units import unit_scale

#: Largest scan file read, bytes, and most rows of a text scan (a profilometer writes 10⁵).
MAX_SCAN_BYTES = 256 * 1024 * 1024
MAX_SCAN_ROWS = 10_000_000
#: Suffixes read as images (height maps).
IMAGE_SUFFIXES = (".tif", ".tiff")

#: Largest magnitude of a number in a scan, in its own unit (a 100 mm scan in Å is 1e12): past
#: it, the unit scale and differences could overflow.
MAX_VALUE = 1e15

_SPLIT = re.compile(r"[,;\t ]+")
_UNIT_TOKEN = re.compile(r"[(\[]\s*([^()\[\]\s]+)\s*[)\]]")


@dataclass(frozen=True)
class Profile:
    """A line scan: positions ``x`` (µm, strictly increasing) and heights ``z`` (µm)."""

    x: np.ndarray
    z: np.ndarray
    source: str = "<profile>"
    sha256: str = ""
    units: dict = field(default_factory=dict)

    kind = "profile"


@dataclass(frozen=True)
class HeightMap:
    """A measured height map ``z`` (µm), row 0 at the top; pixel (r, c) is at
    x = x0 + (c + 0.5) p, y = y0 + (rows − r − 0.5) p; NaN where nothing was measured."""

    z: np.ndarray
    pixel: float
    source: str = "<height map>"
    sha256: str = ""
    origin: tuple[float, float] = (0.0, 0.0)
    units: dict = field(default_factory=dict)
    #: Whether the file states where the map lies (x y z coordinates do; a TIFF does not).
    origin_known: bool = True

    kind = "map"

    def sample(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear heights at points (µm); NaN outside the map or next to missing pixels."""
        from scipy.ndimage import map_coordinates

        rows = self.z.shape[0]
        c = (np.asarray(x) - self.origin[0]) / self.pixel - 0.5
        r = rows - (np.asarray(y) - self.origin[1]) / self.pixel - 0.5
        return map_coordinates(self.z, [r, c], order=1, mode="constant", cval=np.nan)


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _read_bytes(path: Path) -> bytes:
    from ..files import read_input

    return read_input(path, what="scan", limit=MAX_SCAN_BYTES)


def _fields(line: str) -> list[str]:
    """The cells of a line; with semicolons as separators a comma is a decimal comma."""
    if ";" in line:
        return [f.strip().replace(",", ".") for f in re.split(r"[;\t]", line.strip().strip(";"))
                if f.strip()]
    return [f for f in _SPLIT.split(line.strip().strip(",;")) if f]


def _decode(data: bytes) -> str:
    """The text of an export: UTF-16 after its byte-order mark, else UTF-8 line by line with
    Latin-1 for a line that is not UTF-8 (older instruments write Å as one byte), so that one
    stray byte in a footer does not turn every ``µm`` of the header into ``Âµm``."""
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            return data.decode("utf-16")
        except UnicodeDecodeError:
            pass
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    lines = data.splitlines(keepends=True)
    out = []
    for line in lines:
        try:
            out.append(line.decode("utf-8"))
        except UnicodeDecodeError:
            out.append(line.decode("latin-1"))
    return "".join(out)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _units_in(header: str) -> list[str]:
    """Unit tokens of a column-name line, one per column that carries one, in order."""
    if "," in header or ";" in header or "\t" in header:
        columns = [c for c in re.split(r"[,;\t]", header) if c.strip()]
    else:
        columns = [header]
    units = []
    for column in columns:
        units.extend(_UNIT_TOKEN.findall(column))
    return units


def _scale(unit: str | None, *, where: str, axis: str, flag: str) -> float:
    if unit is None:
        raise ScanError(f"{where}: no unit for {axis} (none in the column names); give {flag}, "
                        f"e.g. {flag} um")
    try:
        return unit_scale(unit)
    except GrayLithoError as error:
        raise ScanError(f"{where}: {axis}: {error}") from None


def read_table(path: str | os.PathLike, *, columns: tuple[int, ...] = (2,),
               data: bytes | None = None) -> tuple:
    """The first block of numeric rows of a text export.

    Returns ``(rows, first_line, header_line, header_text)``: a float64 array with one row per
    line, the 1-based line of its first row and the column-name line before it (0 and "" when
    there is none). ``columns`` are the column counts accepted; ``data`` is the file's bytes
    when the caller has read them (and hashes them: one read, so the hash is of what was
    parsed).
    """
    from array import array

    path = Path(path)
    text = _decode(_read_bytes(path) if data is None else data)
    rows = array("d")  # the values row after row: 8 bytes each, not a Python list of lists
    first = header_line = 0
    header_text = ""
    width = 0
    for number, line in enumerate(text.splitlines(), start=1):
        cells = _fields(line)
        if not cells:
            continue
        if not _is_number(cells[0]):
            if rows:
                break  # a footer
            header_line, header_text = number, line
            continue
        where = f"{path} line {number}"
        bad = next((c for c in cells if not _is_number(c)), None)
        if bad is not None:
            raise ScanError(f"{where}: {excerpt(bad)} is not a number")
        values = [float(c) for c in cells]
        if not rows:
            first, width = number, len(values)
            if width < min(columns):
                raise ScanError(f"{where}: a scan needs at least {min(columns)} columns "
                                f"(position and height), this line has {width}")
        elif len(values) != width:
            raise ScanError(f"{where}: {len(values)} values where the rows above have {width}")
        elif len(rows) >= MAX_SCAN_ROWS * width:
            raise ScanError(f"{where}: a scan may have at most {MAX_SCAN_ROWS:,} rows")
        if not all(np.isfinite(values)):
            bad = cells[int(np.argmin(np.isfinite(values)))]
            raise ScanError(f"{where}: {excerpt(bad)} is not a finite number")
        if max(map(abs, values)) > MAX_VALUE:
            big = cells[int(np.argmax(np.abs(values)))]
            raise ScanError(f"{where}: {excerpt(big)} is too large for a scan (more than "
                            f"{MAX_VALUE:g} in its unit)")
        rows.extend(values)
    if not rows:
        raise ScanError(f"{path}: no numeric rows (expected columns of position and height, "
                        f"after any header lines)")
    table = np.frombuffer(rows, dtype=np.float64).reshape(-1, width).copy()
    return table, first, header_line, header_text


def read_profile(path: str | os.PathLike, *, x_unit: str | None = None,
                 z_unit: str | None = None, z_column: int = 2) -> Profile:
    """Read a line scan (see the module doc); x and z in µm, x increasing.

    Parameters
    ----------
    path : path
        Dektak-style CSV/text export or two plain columns.
    x_unit, z_unit : str, optional
        Units of the position and height columns (``um``, ``nm``, ``Å``, ``A``, ``mm``); they
        override the header's.
    z_column : int, >= 2
        The 1-based column of the heights (an export may hold raw and levelled profiles).

    Raises
    ------
    ScanError
        For a malformed scan, naming the file and line.
    """
    path = Path(path)
    data = _read_bytes(path)
    rows, first, header_line, header = read_table(path, data=data)
    where = f"{path} line {header_line or first}"
    if not 2 <= z_column <= rows.shape[1]:
        raise ScanError(f"{path} line {first}: --z-column {z_column} must be 2.."
                        f"{rows.shape[1]} (the scan has {rows.shape[1]} columns)")
    found = _units_in(header) if header else []
    x_name = x_unit if x_unit is not None else (found[0] if found else None)
    z_name = z_unit if z_unit is not None else (found[z_column - 1] if len(found) >= z_column
                                                else None)
    sx = _scale(x_name, where=where, axis="the position column", flag="--x-unit")
    sz = _scale(z_name, where=where, axis="the height column", flag="--z-unit")
    x, z = rows[:, 0] * sx, rows[:, z_column - 1] * sz
    if len(x) < 2:
        raise ScanError(f"{path} line {first}: a scan needs at least two points")
    step = np.diff(x)
    if np.all(step < 0):
        x, z = x[::-1], z[::-1]
    elif not np.all(step > 0):
        k = int(np.argmax(step <= 0 if step[0] > 0 else step >= 0))
        raise ScanError(f"{path} line {first + k + 1}: position {rows[k + 1, 0]:g} does not "
                        f"{'increase' if step[0] > 0 else 'decrease'} from {rows[k, 0]:g} on "
                        f"the line before (a scan's positions must be monotone)")
    return Profile(x=np.ascontiguousarray(x), z=np.ascontiguousarray(z), source=str(path),
                   sha256=_sha256(data), units={"x": x_name, "z": z_name})


def read_height_map(path: str | os.PathLike, *, x_unit: str | None = None,
                    z_unit: str | None = None, pixel: float | None = None) -> HeightMap:
    """Read a 2-D height map: a float TIFF (z in µm unless ``z_unit``) or x y z text.

    ``pixel`` (µm) is needed only for a TIFF without resolution tags.
    """
    path = Path(path)
    if path.suffix.lower() in IMAGE_SUFFIXES:
        return _read_tiff_map(path, z_unit=z_unit, pixel=pixel)
    if path.suffix.lower() == ".gsf":
        return _read_gsf(path, z_unit=z_unit)
    data = _read_bytes(path)
    rows, first, header_line, header = read_table(path, columns=(3,), data=data)
    where = f"{path} line {header_line or first}"
    if rows.shape[1] < 3:
        raise ScanError(f"{path} line {first}: a height map needs three columns x y z")
    found = _units_in(header) if header else []
    x_name = x_unit if x_unit is not None else (found[0] if found else None)
    z_name = z_unit if z_unit is not None else (found[2] if len(found) > 2 else None)
    sx = _scale(x_name, where=where, axis="x and y", flag="--x-unit")
    sz = _scale(z_name, where=where, axis="z", flag="--z-unit")
    xs, ys = np.unique(rows[:, 0]), np.unique(rows[:, 1])
    if len(xs) < 2 or len(ys) < 2 or len(xs) * len(ys) != len(rows):
        raise ScanError(f"{path}: the x y z rows do not fill a regular grid ({len(xs)} x "
                        f"values by {len(ys)} y values for {len(rows)} rows)")
    dx, dy = np.diff(xs), np.diff(ys)
    if not (np.allclose(dx, dx[0], rtol=1e-6) and np.allclose(dy, dx[0], rtol=1e-6)):
        raise ScanError(f"{path}: x and y must be evenly spaced with one step (square pixels)")
    z = np.full((len(ys), len(xs)), np.nan)
    c = np.searchsorted(xs, rows[:, 0])
    r = len(ys) - 1 - np.searchsorted(ys, rows[:, 1])
    z[r, c] = rows[:, 2] * sz
    p = float(dx[0]) * sx
    origin = (float(xs[0]) * sx - p / 2, float(ys[0]) * sx - p / 2)
    return HeightMap(z=z, pixel=p, source=str(path), sha256=_sha256(data),
                     origin=origin, units={"x": x_name, "z": z_name})


def _read_tiff_map(path: Path, *, z_unit: str | None, pixel: float | None) -> HeightMap:
    import struct

    import tifffile

    from ..files import check_pixels

    data = _read_bytes(path)
    try:
        with tifffile.TiffFile(io.BytesIO(data)) as tif:
            page = tif.pages[0]
            check_pixels(page.shape, what="height map", path=path)
            z = page.asarray()
            tags = page.tags
            res = tags.get("XResolution")
            unit = tags.get("ResolutionUnit")
            per = res.value[0] / res.value[1] if res is not None and res.value[1] else None
            unit_value = int(unit.value) if unit is not None else 1
    except InputFileError:
        raise
    except (OSError, ValueError, IndexError, KeyError, TypeError, struct.error,
            tifffile.TiffFileError) as error:  # a truncated header fails in struct.unpack
        raise ScanError(f"{path}: not a readable TIFF ({error})") from None
    if z.ndim != 2 or not np.issubdtype(z.dtype, np.floating):
        raise ScanError(f"{path}: a height map is one channel of floats, not a "
                        f"{z.ndim}-D {z.dtype} image")
    if min(z.shape) < 2:
        raise ScanError(f"{path}: a height map needs at least 2 x 2 pixels, this one is "
                        f"{z.shape[1]} x {z.shape[0]}")
    if pixel is None:
        if per is None or unit_value not in (2, 3) or not per > 0:
            raise ScanError(f"{path}: no resolution tags give the pixel size; give --pixel")
        pixel = (25400.0 if unit_value == 2 else 1e4) / per
    if not pixel > 0:
        raise ScanError(f"{path}: pixel={pixel} must be > 0")
    sz = 1.0 if z_unit is None else _scale(z_unit, where=str(path), axis="z", flag="--z-unit")
    z = np.asarray(z, dtype=np.float64) * sz
    if np.any(np.isinf(z)) or np.all(np.isnan(z)):
        raise ScanError(f"{path}: the height map holds infinite values or nothing finite")
    return HeightMap(z=z, pixel=float(pixel), source=str(path), sha256=_sha256(data),
                     units={"x": "um", "z": z_unit or "um"}, origin_known=False)


#: Lengths of the units a Gwyddion Simple Field may state, in µm.
_GSF_UNITS = {"m": 1e6, "mm": 1e3, "um": 1.0, "µm": 1.0, "nm": 1e-3, "A": 1e-4, "Å": 1e-4}


def _read_gsf(path: Path, *, z_unit: str | None) -> HeightMap:
    """A Gwyddion Simple Field (``.gsf``): the magic line ``Gwyddion Simple Field 1.0``, then
    ``Key = Value`` lines (``XRes``, ``YRes`` required; ``XReal``, ``YReal`` the size and
    ``XYUnits``, ``ZUnits`` the units, metres by default), NUL padding to a multiple of 4 bytes,
    and XRes x YRes little-endian float32, row by row from the top. Like a TIFF, the map's place
    on the design is found by alignment (or ``--origin``)."""
    data = _read_bytes(path)
    magic = b"Gwyddion Simple Field 1.0\n"
    if not data.startswith(magic):
        raise ScanError(f"{path}: not a Gwyddion Simple Field (no 'Gwyddion Simple Field 1.0' "
                        f"line)")
    end = data.find(b"\x00")
    if end < 0:
        raise ScanError(f"{path}: the header has no NUL padding before the data")
    try:
        text = data[len(magic):end].decode("utf-8")
    except UnicodeDecodeError:
        raise ScanError(f"{path}: the header is not UTF-8 text") from None
    header = {}
    for number, line in enumerate(text.splitlines(), start=2):
        if not line.strip():
            continue
        key, sep, value = line.partition("=")
        if not sep:
            raise ScanError(f"{path} line {number}: {line.strip()!r} is not 'Key = Value'")
        header[key.strip()] = value.strip()
    try:
        cols, rows = int(header["XRes"]), int(header["YRes"])
    except KeyError as missing:
        raise ScanError(f"{path}: the header lacks {missing.args[0]}") from None
    except ValueError:
        raise ScanError(f"{path}: XRes and YRes must be whole numbers") from None
    if cols < 2 or rows < 2:
        raise ScanError(f"{path}: a height map needs at least 2 x 2 pixels, this one is "
                        f"{cols} x {rows}")
    start = end + (4 - end % 4)
    count = cols * rows
    if len(data) < start + 4 * count:
        raise ScanError(f"{path}: {count} float32 values announced, {max(len(data) - start, 0)} "
                        f"bytes found")

    def unit(key: str) -> float:
        name = header.get(key, "m")
        if name not in _GSF_UNITS:
            raise ScanError(f"{path}: {key}={name!r} is not a length unit this reader knows "
                            f"({', '.join(_GSF_UNITS)})")
        return _GSF_UNITS[name]

    try:
        x_real = float(header.get("XReal", cols))
        y_real = float(header.get("YReal", rows))
    except ValueError:
        raise ScanError(f"{path}: XReal and YReal must be numbers") from None
    xy = unit("XYUnits")
    px, py = x_real * xy / cols, y_real * xy / rows
    if not (px > 0 and py > 0) or abs(px / py - 1) > 1e-6:
        raise ScanError(f"{path}: pixels must be square ({px:g} x {py:g} µm)")
    sz = _scale(z_unit, where=str(path), axis="z", flag="--z-unit") if z_unit is not None \
        else unit("ZUnits")
    z = np.frombuffer(data, dtype="<f4", count=count, offset=start).reshape(rows, cols)
    z = z.astype(np.float64) * sz
    if np.any(np.isinf(z)) or np.all(np.isnan(z)):
        raise ScanError(f"{path}: the height map holds infinite values or nothing finite")
    return HeightMap(z=z, pixel=float(px), source=str(path), sha256=_sha256(data),
                     units={"x": header.get("XYUnits", "m"), "z": z_unit or header.get("ZUnits",
                                                                                          "m")},
                     origin_known=False)


def read_scan(path: str | os.PathLike, *, x_unit: str | None = None, z_unit: str | None = None,
              pixel: float | None = None, z_column: int | None = None) -> Profile | HeightMap:
    """A profile or a height map, by the file: a TIFF, or three-column text whose first two
    columns repeat (a grid of x y z), is a map; ``z_column`` makes it a profile."""
    path = Path(path)
    if path.suffix.lower() in IMAGE_SUFFIXES or path.suffix.lower() == ".gsf":
        return read_height_map(path, z_unit=z_unit, pixel=pixel)
    rows = read_table(path)[0]
    if z_column is None and rows.shape[1] == 3 and len(np.unique(rows[:, 1])) > 1 \
            and len(np.unique(rows[:, 0])) < len(rows):
        return read_height_map(path, x_unit=x_unit, z_unit=z_unit)
    return read_profile(path, x_unit=x_unit, z_unit=z_unit, z_column=z_column or 2)
