"""The readers behind :mod:`graylitho_cad.measure.scan`: text exports as profilometers write
them, float TIFF and Gwyddion Simple Field height maps. Lengths in µm.

A text export is read as lines of cells. A line whose first cell is not a number is a header
line (instrument name, ``Key,Value[,Unit]`` metadata, column names, a line of units); the first
block of numeric rows after them is the data; what follows the block (a footer, another
section) is ignored. Cells are separated by commas, semicolons, tabs or spaces. A comma is a
decimal comma where it cannot be a separator: with semicolons between the cells (``0,5;-1,2``),
with tabs and no decimal point on the line (``0,5<TAB>-1,2``), and inside quotes
(``"0,5","-1,2"``).

Units come from the column-name line, as tokens in brackets (``Lateral (µm)``,
``Total Profile [Å]``), or from a line of units alone just below the names (``µm,Å`` or
``(um),(nm)``), as the Dektak and Alpha-Step software write them.
"""

from __future__ import annotations

import csv
import hashlib
import io
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import GrayLithoError, InputFileError, ScanError, excerpt
from ..io.table import sniff
from ..io.tiff_kind import is_mask, mask_sentence
from ..units import SCAN_UNITS, unit_scale
from .measured import HeightMap

#: Largest scan file read, bytes, and most rows of a text scan (a profilometer writes 10⁵).
MAX_SCAN_BYTES = 256 * 1024 * 1024
MAX_SCAN_ROWS = 10_000_000

#: Largest magnitude of a number in a scan, in its own unit (a 100 mm scan in Å is 1e12): past
#: it, the unit scale and differences could overflow.
MAX_VALUE = 1e15

_SPLIT = re.compile(r"[,;\t ]+")
_UNIT_TOKEN = re.compile(r"[(\[]\s*([^()\[\]\s]+)\s*[)\]]")

#: Instruments named in a header, as a reader's description calls the export.
_INSTRUMENTS = (("dektak", "Dektak"), ("alpha-step", "Alpha-Step"), ("alphastep", "Alpha-Step"),
                ("alpha step", "Alpha-Step"), ("tencor", "KLA-Tencor"), ("bruker", "Bruker"))


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def read_bytes(path: Path) -> bytes:
    from ..files import read_input

    return read_input(path, what="scan", limit=MAX_SCAN_BYTES)


def _fields(line: str, where: str = "a line") -> list[str]:
    """The cells of a line, in the line's own dialect (:func:`graylitho_cad.io.table.sniff`:
    a comma is a decimal comma with semicolons between the cells, with tabs and no decimal
    point, and inside quotes); empty cells dropped."""
    try:
        return [c for c in sniff([line]).cells(line) if c]
    except csv.Error as error:
        raise ScanError(f"{where}: malformed line ({error})") from None


def _layout(line: str) -> str:
    """How the cells of a data line are written, for a reader's description."""
    return sniff([line]).describe()


def decode(data: bytes) -> str:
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


def _columns(header: str) -> list[str]:
    if "," in header or ";" in header or "\t" in header:
        return [c.strip().strip('"').strip() for c in re.split(r"[,;\t]", header) if c.strip()]
    return [header.strip()]


def _bare_unit(cell: str) -> str | None:
    """The unit a cell is made of alone (``µm``, ``(Å)``, ``[nm]``), else None."""
    name = cell.strip().strip("()[]").strip()
    if name in SCAN_UNITS or name.lower() in SCAN_UNITS:
        return name
    return None


def units_in(header: str) -> list[str]:
    """Unit tokens of a column-name line, one per column that carries one, in order."""
    units: list[str] = []
    for column in _columns(header):
        units.extend(_UNIT_TOKEN.findall(column))
    return units


def _units_line(header: str) -> list[str] | None:
    """The units of a line made of units alone (``µm,Å``), else None."""
    cells = _columns(header) if any(s in header for s in ",;\t") else header.split()
    units = [_bare_unit(c) for c in cells]
    if len(units) < 2 or any(u is None for u in units):
        return None
    return [u for u in units if u is not None]


def scale(unit: str | None, *, where: str, axis: str, flag: str) -> float:
    if unit is None:
        raise ScanError(f"{where}: no unit for {axis} (none in the column names); give {flag}, "
                        f"e.g. {flag} um")
    try:
        return unit_scale(unit)
    except GrayLithoError as error:
        raise ScanError(f"{where}: {axis}: {error}") from None


@dataclass(frozen=True)
class Table:
    """The first block of numeric rows of a text export and the lines above it.

    ``rows`` holds one row per line; ``first`` is the 1-based line of its first row;
    ``headers`` the header lines above it as (line, text); ``last`` the line of its last row.
    """

    rows: np.ndarray
    first: int
    last: int
    headers: tuple[tuple[int, str], ...] = ()
    layout: str = ""
    footer: bool = False
    units: list[str] = field(default_factory=list)
    names: list[str] = field(default_factory=list)

    @property
    def header_line(self) -> int:
        return self.headers[-1][0] if self.headers else 0

    @property
    def header_text(self) -> str:
        return self.headers[-1][1] if self.headers else ""

    def instrument(self) -> str:
        """The instrument a header names, else ``text export`` (``plain columns`` without one)."""
        text = " ".join(line for _, line in self.headers).lower()
        found = next((name for key, name in _INSTRUMENTS if key in text), None)
        if found:
            return f"{found} export"
        return "text export" if self.headers else "plain columns"

    def describe(self) -> str:
        """Where the data is, in words."""
        n = len(self.headers)
        head = f"{n} header line{'s' if n > 1 else ''}, " if n else ""
        return (f"{self.instrument()} ({self.layout}): {head}{len(self.rows)} rows from line "
                f"{self.first} to {self.last}" + ("; footer ignored" if self.footer else ""))


def _header_units(headers: list[tuple[int, str]], width: int) -> tuple[list[str], list[str]]:
    """Units and column names from the header's last lines: a names line carrying units, or
    a line of units alone below the names."""
    if not headers:
        return [], []
    last = headers[-1][1]
    alone = _units_line(last)
    if alone is not None:
        names = _columns(headers[-2][1]) if len(headers) > 1 else []
        return alone, names
    names = [_UNIT_TOKEN.sub("", c).strip() for c in _columns(last)]
    if len(names) == 1:  # names separated by spaces: taken when there is one a column
        names = _UNIT_TOKEN.sub(" ", last).split()
        names = names if len(names) == width else []
    return units_in(last), names


def _numbers(cells: list[str], where: str) -> list[float]:
    bad = next((c for c in cells if not _is_number(c)), None)
    if bad is not None:
        raise ScanError(f"{where}: {excerpt(bad)} is not a number")
    return [float(c) for c in cells]


def _check_values(values: list[float], cells: list[str], where: str) -> None:
    if not all(np.isfinite(values)):
        bad = cells[int(np.argmin(np.isfinite(values)))]
        raise ScanError(f"{where}: {excerpt(bad)} is not a finite number")
    if max(map(abs, values)) > MAX_VALUE:
        big = cells[int(np.argmax(np.abs(values)))]
        raise ScanError(f"{where}: {excerpt(big)} is too large for a scan (more than "
                        f"{MAX_VALUE:g} in its unit)")


def read_text_table(path: Path, data: bytes, *, columns: tuple[int, ...] = (2,),
                    text: str | None = None) -> Table:
    """The first block of numeric rows of the text export ``data`` (the bytes of ``path``);
    ``columns`` are the column counts accepted."""
    from array import array

    text = decode(data) if text is None else text
    rows = array("d")  # the values row after row: 8 bytes each, not a Python list of lists
    first = last = 0
    headers: list[tuple[int, str]] = []
    width = 0
    layout = ""
    footer = False
    for number, line in enumerate(text.splitlines(), start=1):
        cells = _fields(line, f"{path} line {number}")
        if not cells:
            continue
        if not _is_number(cells[0]):
            if rows:
                footer = True
                break
            headers.append((number, line))
            continue
        where = f"{path} line {number}"
        values = _numbers(cells, where)
        if not rows:
            first, width, layout = number, len(values), _layout(line)
            if width < min(columns):
                raise ScanError(f"{where}: a scan needs at least {min(columns)} columns "
                                f"(position and height), this line has {width}")
        elif len(values) != width:
            raise ScanError(f"{where}: {len(values)} values where the rows above have {width}")
        elif len(rows) >= MAX_SCAN_ROWS * width:
            raise ScanError(f"{where}: a scan may have at most {MAX_SCAN_ROWS:,} rows")
        _check_values(values, cells, where)
        rows.extend(values)
        last = number
    if not rows:
        raise ScanError(f"{path}: no numeric rows (expected columns of position and height, "
                        f"after any header lines)")
    table = np.frombuffer(rows, dtype=np.float64).reshape(-1, width).copy()
    units, names = _header_units(headers, width)
    return Table(rows=table, first=first, last=last, headers=tuple(headers), layout=layout,
                 footer=footer, units=units, names=names)


# ------------------------------------------------------------------------------ height maps


def read_tiff_map(path: Path, *, z_unit: str | None, pixel: float | None) -> HeightMap:
    import struct

    import tifffile

    from ..files import check_pixels
    from ..io.tiff import check_page_bits
    data = read_bytes(path)
    try:
        with tifffile.TiffFile(io.BytesIO(data)) as tif:
            page = tif.pages.first
            check_pixels(page.shape, what="height map", path=path)
            check_page_bits(page, path=path, what="height map")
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
    if z.ndim == 2 and is_mask(z.dtype, path):
        raise ScanError(mask_sentence(path, how=(
            "a scan is the measured height map (float TIFF, µm); a design is its recipe or its "
            "depth map (render --depth), and the mask goes with --mask MASK.tif")))
    if z.ndim != 2 or not np.issubdtype(z.dtype, np.floating):
        raise ScanError(f"{path}: a height map is one channel of floats, not a "
                        f"{z.ndim}-D {z.dtype} image")
    if min(z.shape) < 2:
        raise ScanError(f"{path}: a height map needs at least 2 x 2 pixels, this one is "
                        f"{z.shape[1]} x {z.shape[0]}")
    given = pixel is not None
    if pixel is None:
        if per is None or unit_value not in (2, 3) or not per > 0:
            raise ScanError(f"{path}: no resolution tags give the pixel size; give --pixel")
        pixel = (25400.0 if unit_value == 2 else 1e4) / per
    if not pixel > 0:
        raise ScanError(f"{path}: pixel={pixel} must be > 0")
    sz = 1.0 if z_unit is None else scale(z_unit, where=str(path), axis="z", flag="--z-unit")
    z = np.asarray(z, dtype=np.float64) * sz
    if np.any(np.isinf(z)) or np.all(np.isnan(z)):
        raise ScanError(f"{path}: the height map holds infinite values or nothing finite")
    read_as = (f"float TIFF, {z.shape[1]} x {z.shape[0]} px of {pixel:.6g} µm ("
               f"{'--pixel' if given else 'resolution tags'}), z in {z_unit or 'um'}")
    return HeightMap(z=z, pixel=float(pixel), source=str(path), sha256=sha256(data),
                     units={"x": "um", "z": z_unit or "um"}, origin_known=False,
                     read_as=read_as)


#: Lengths of the units a Gwyddion Simple Field may state, in µm.
GSF_UNITS = {"m": 1e6, "mm": 1e3, "um": 1.0, "µm": 1.0, "nm": 1e-3, "A": 1e-4, "Å": 1e-4}
_GSF_MAGIC = b"Gwyddion Simple Field 1.0\n"


def _gsf_header(path: Path, data: bytes) -> tuple[dict[str, str], int]:
    """The ``Key = Value`` pairs of a GSF header and the offset of its NUL padding."""
    if not data.startswith(_GSF_MAGIC):
        raise ScanError(f"{path}: not a Gwyddion Simple Field (no 'Gwyddion Simple Field 1.0' "
                        f"line)")
    end = data.find(b"\x00")
    if end < 0:
        raise ScanError(f"{path}: the header has no NUL padding before the data")
    try:
        text = data[len(_GSF_MAGIC):end].decode("utf-8")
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
    return header, end


def _gsf_unit(path: Path, header: dict[str, str], key: str) -> float:
    name = header.get(key, "m")
    if name not in GSF_UNITS:
        raise ScanError(f"{path}: {key}={name!r} is not a length unit this reader knows "
                        f"({', '.join(GSF_UNITS)})")
    return GSF_UNITS[name]


def _gsf_size(path: Path, header: dict[str, str]) -> tuple[int, int]:
    try:
        cols, rows = int(header["XRes"]), int(header["YRes"])
    except KeyError as missing:
        raise ScanError(f"{path}: the header lacks {missing.args[0]}") from None
    except ValueError:
        raise ScanError(f"{path}: XRes and YRes must be whole numbers") from None
    if cols < 2 or rows < 2:
        raise ScanError(f"{path}: a height map needs at least 2 x 2 pixels, this one is "
                        f"{cols} x {rows}")
    return cols, rows


def read_gsf(path: Path, *, z_unit: str | None) -> HeightMap:
    """A Gwyddion Simple Field (``.gsf``): the magic line ``Gwyddion Simple Field 1.0``, then
    ``Key = Value`` lines (``XRes``, ``YRes`` required; ``XReal``, ``YReal`` the size and
    ``XYUnits``, ``ZUnits`` the units, metres by default), NUL padding to a multiple of 4 bytes,
    and XRes x YRes little-endian float32, row by row from the top. Like a TIFF, the map's place
    on the design is found by alignment (or ``--origin``)."""
    data = read_bytes(path)
    header, end = _gsf_header(path, data)
    cols, rows = _gsf_size(path, header)
    start = end + (4 - end % 4)
    count = cols * rows
    if len(data) < start + 4 * count:
        raise ScanError(f"{path}: {count} float32 values announced, {max(len(data) - start, 0)} "
                        f"bytes found")
    try:
        x_real = float(header.get("XReal", cols))
        y_real = float(header.get("YReal", rows))
    except ValueError:
        raise ScanError(f"{path}: XReal and YReal must be numbers") from None
    xy = _gsf_unit(path, header, "XYUnits")
    px, py = x_real * xy / cols, y_real * xy / rows
    if not (px > 0 and py > 0) or abs(px / py - 1) > 1e-6:
        raise ScanError(f"{path}: pixels must be square ({px:g} x {py:g} µm)")
    sz = scale(z_unit, where=str(path), axis="z", flag="--z-unit") if z_unit is not None \
        else _gsf_unit(path, header, "ZUnits")
    z = np.frombuffer(data, dtype="<f4", count=count, offset=start).reshape(rows, cols)
    z = z.astype(np.float64) * sz
    if np.any(np.isinf(z)) or np.all(np.isnan(z)):
        raise ScanError(f"{path}: the height map holds infinite values or nothing finite")
    units = {"x": header.get("XYUnits", "m"), "z": z_unit or header.get("ZUnits", "m")}
    read_as = (f"Gwyddion Simple Field, {cols} x {rows} px of {px:.6g} µm, XY in {units['x']}, "
               f"z in {units['z']}")
    return HeightMap(z=z, pixel=float(px), source=str(path), sha256=sha256(data),
                     units=units, origin_known=False, read_as=read_as)
