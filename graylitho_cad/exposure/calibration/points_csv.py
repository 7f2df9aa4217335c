"""Reading measured contrast-curve points from a CSV file, as labs write them.

The header is ``gray,depth_um`` with an optional ``std_um`` column (a filled calibration-chip
manifest, ``id,gray,x_um,y_um,size_um,depth_um``, is accepted as is). Lab files are read too:
a commented or missing header; gray columns named gray, grey, greylevel or level, depth columns
depth, thickness or height, with a unit such as ``(nm)``; the file's dialect (commas,
semicolons with decimal commas, tabs, spaces, quoted cells) sniffed by
:func:`graylitho_cad.io.table.sniff`, the reader every command shares; a ``dose_mJ_cm2``
column instead of ``gray``, turned into levels through the machine's irradiance, exposure time
and gray response. The metadata sidecar ``NAME.meta.yaml`` is
:mod:`~graylitho_cad.exposure.calibration.curve_metadata`.
"""

from __future__ import annotations

import csv
import hashlib
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import CalibrationError, excerpt
from ...files import read_input
from ...io.table import Dialect, sniff
from .curve_metadata import read_metadata
from .points import (
    CSV_COLUMNS,
    ContrastCurve,
    GrayOf,
    Header,
    Row,
    check_g_max,
    check_rows,
    curve_of,
    integer_gray,
    number,
)

#: Column names as labs write them -> the column they are.
COLUMN_ALIASES = {
    **{name: "gray" for name in ("gray", "grey", "greylevel", "graylevel", "grey_level",
                                 "gray_level", "level", "gray_value", "grey_value",
                                 "grayvalue", "greyvalue")},
    "dose": "dose_mj_cm2", "dose_mj_cm2": "dose_mj_cm2",
    **{name: "depth_um" for name in ("depth", "depth_um", "removed", "removed_depth")},
    **{name: "thickness" for name in ("thickness", "height", "thickness_change",
                                      "height_change", "delta_thickness", "delta_height",
                                      "thickness_um", "height_um")},
    **{name: "std_um" for name in ("std", "std_um", "stdev", "sd", "sigma", "std_dev")},
}
#: Length units a depth column may name, in µm.
_LENGTH_UNITS = {"um": 1.0, "µm": 1.0, "μm": 1.0, "micron": 1.0, "microns": 1.0, "nm": 1e-3,
                 "mm": 1e3, "a": 1e-4, "å": 1e-4, "angstrom": 1e-4}

#: A stated exposure time or an implied full dose further than this from the machine's is refused.
RECIPROCITY_TOLERANCE = 0.05
_TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "min": 60.0}


def sidecar_path(csv_path: str | os.PathLike) -> Path:
    """The metadata sidecar of a CSV: ``NAME.meta.yaml`` beside ``NAME.csv``."""
    csv_path = Path(csv_path)
    return csv_path.with_name(csv_path.stem + ".meta.yaml")


def read_curve(path: str | os.PathLike, *, g_max: int = 255,
               meta: str | os.PathLike | None = None, dose=None, response=None) -> ContrastCurve:
    """Read a contrast curve from a CSV file and its metadata.

    Parameters
    ----------
    path : path
        CSV with header ``gray,depth_um[,std_um]`` (or a filled chip manifest). Blank lines and
        lines starting with ``#`` are skipped.
    g_max : int, 1..65535
        Largest gray level of the machine; levels outside ``0..g_max`` are errors.
    meta : path, optional
        Metadata YAML; by default ``NAME.meta.yaml`` beside ``NAME.csv`` if it exists.
    dose : DoseScale, optional
        The machine's irradiance and exposure time, for a curve measured against dose (a
        ``dose_mJ_cm2`` column instead of ``gray``): each dose becomes the (fractional) gray
        level that gives it, through ``response`` (linear by default).
    response : GrayResponse, optional
        The machine's gray response.

    Raises
    ------
    InputFileError
        For a file that cannot be read.
    CalibrationError
        For a malformed file; the message names the file, the line and the rule.
    """
    path = Path(path)
    data = read_input(path, what="contrast curve")
    if meta is None:
        sidecar = sidecar_path(path)
        meta = sidecar if sidecar.is_file() else None
    metadata = read_metadata(meta) if meta is not None else {}
    return _parse_csv(data, source=str(path), g_max=g_max, metadata=metadata, label="line",
                      dose=dose, response=response)


def _csv_cells(line: str, where: str, dialect: Dialect | None = None) -> list[str]:
    """The cells of a line in the file's dialect (:mod:`~graylitho_cad.io.table`: commas,
    semicolons with decimal commas, tabs, quotes); a line that is one cell in it (a commented
    header written otherwise) is split by its own."""
    dialect = dialect or sniff([line])
    try:
        cells = dialect.cells(line)
        if len(cells) == 1 and line.strip():
            cells = sniff([line]).cells(line)
    except csv.Error as error:
        raise CalibrationError(f"{where}: malformed CSV ({error})") from None
    if dialect.delimiter == " " or len(cells) == 1:
        cells = [c for c in cells if c != ""]
    return cells


def _column_name(cell: str) -> tuple[str | None, float, str]:
    """(canonical column or None, µm per unit, the name as written) of a header cell:
    ``Thickness (nm)``, ``depth_um``, ``greylevel``, ``dose [mJ/cm2]``..."""
    written = cell.strip()
    text = written.lower()
    scale = 1.0
    unit = re.search(r"[(\[]\s*([^()\[\]]*?)\s*[)\]]", text)
    if unit:
        text = (text[:unit.start()] + text[unit.end():]).strip()
        token = unit.group(1).strip()
        if token in _LENGTH_UNITS:
            scale = _LENGTH_UNITS[token]
        elif token.replace(" ", "") not in ("mj/cm2", "mj/cm²", "mjcm-2"):
            return None, 1.0, written
    text = re.sub(r"[\s\-]+", "_", text).strip("_")
    if text not in COLUMN_ALIASES:
        for suffix, factor in (("_nm", 1e-3), ("_mm", 1e3)):
            if text.endswith(suffix) and text[:-len(suffix)] in COLUMN_ALIASES:
                text, scale = text[:-len(suffix)], factor
                break
    return COLUMN_ALIASES.get(text), scale, written


def _is_numeric_row(cells: list[str]) -> bool:
    try:
        [float(c) for c in cells if c.strip() != ""]
    except ValueError:
        return False
    return bool(cells)


def _commented_header(numbered: list[tuple[int, str]], before: int, *, source: str,
                      dialect: Dialect) -> tuple[int, list[str]] | None:
    """The last comment line before line ``before`` that names a gray and a depth column."""
    for n, line in reversed([(n, ln) for n, ln in numbered if n < before]):
        named = _csv_cells(line.lstrip()[1:], f"{source} line {n}", dialect)
        kinds = [_column_name(c)[0] for c in named]
        if len(named) >= 2 and ("gray" in kinds or "dose_mj_cm2" in kinds) \
                and any(k in ("depth_um", "thickness") for k in kinds):
            return n, named
    return None


def _find_header(text: str, *, source: str, dialect: Dialect):
    """The header (line number, cells, how it was found) and the data lines of a curve file.

    The header is the first line that is not a comment; if that line is already numbers, the
    last comment line before it that names a gray and a depth column (``#greylevel,thickness``);
    else there is none and the columns are gray, depth[, std].
    """
    numbered = [(n, line) for n, line in enumerate(text.splitlines(), start=1) if line.strip()]
    data = [(n, line) for n, line in numbered if not line.lstrip().startswith("#")]
    if not data:
        raise CalibrationError(f"{source} is empty: expected a header gray,depth_um[,std_um]")
    first_n, first = data[0]
    cells = _csv_cells(first, f"{source} line {first_n}", dialect)
    if not _is_numeric_row(cells):
        return first_n, cells, "header", data[1:]
    commented = _commented_header(numbered, first_n, source=source, dialect=dialect)
    if commented is not None:
        return commented[0], commented[1], "commented header", data
    count = len(cells)
    if count not in (2, 3):
        raise CalibrationError(f"{source} line {first_n}: no header, and {count} columns: a "
                               f"file without a header has two columns gray, depth (µm) or "
                               f"three gray, depth, std")
    names = ["gray", "depth_um", "std_um"][:count]
    return first_n, names, "no header", data


def _header(written: list[str], line: int, found: str) -> Header:
    """The canonical columns of header cells, their units, and whether depth is a thickness."""
    names, scales = [], {}
    for cell in written:
        name, scale, _ = _column_name(cell)
        low = cell.strip().lower()
        canonical = name if name is not None else low
        names.append(canonical)
        scales[canonical] = scale
    thickness = "thickness" in names and "depth_um" not in names
    if thickness:
        names = ["depth_um" if h == "thickness" else h for h in names]
        scales["depth_um"] = scales.pop("thickness")
    return Header(names=tuple(names), line=line, found=found, written=tuple(written),
                  scales=scales, thickness=thickness)


def _check_header(header: Header, *, by_dose: bool, where: str) -> None:
    """Every column known, gray (or, ``by_dose``, dose) and depth present, none twice."""
    names = ["gray" if by_dose and h == "dose_mj_cm2" else h for h in header.names]
    unknown = [h for h in names if h not in CSV_COLUMNS]
    if unknown or "gray" not in names or "depth_um" not in names:
        column = dict(zip(names, header.written)).get(unknown[0], unknown[0]).strip() \
            if unknown else ""
        what = (f"unknown column {excerpt(column)}" if unknown
                else f"missing column {'gray' if 'gray' not in names else 'depth_um'!r}")
        raise CalibrationError(f"{where}: {what}; the header must be gray,depth_um[,std_um] (or "
                               f"a filled chip manifest; gray may be grey, greylevel, level or "
                               f"dose, depth may be thickness or height, with a unit such as "
                               f"(nm))")
    if len(set(names)) != len(names):
        raise CalibrationError(f"{where}: repeated column in header")


def _rows(lines: list[tuple[int, str]], header: Header, *, by_dose: bool, source: str,
          label: str, dialect: Dialect) -> Iterator[Row]:
    """The data rows, each split and counted when it is reached."""
    col = {h: i for i, h in enumerate(header.names)}
    gray_col = col["dose_mj_cm2" if by_dose else "gray"]
    for n, line in lines:
        where = f"{source} {label} {n}"
        cells = _csv_cells(line, where, dialect)  # stripped by the dialect
        if len(cells) != len(header.names):
            raise CalibrationError(f"{where}: {len(cells)} values where the header has "
                                   f"{len(header.names)} columns")
        yield Row(n, cells[gray_col], cells[col["depth_um"]],
                  cells[col["std_um"]] if "std_um" in col else "")


def _parse_csv(data: bytes, *, source: str, g_max: int, metadata: dict,
               label: str, dose=None, response=None) -> ContrastCurve:
    """The curve of a CSV file's bytes (see :func:`read_curve`)."""
    check_g_max(g_max)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise CalibrationError(f"{source} is not a UTF-8 text file") from None
    dialect = sniff(text.splitlines())
    header_line, written, found, lines = _find_header(text, source=f"{source}", dialect=dialect)
    header = _header(written, header_line, found)
    where = f"{source} {label} {header_line}"
    by_dose = "dose_mj_cm2" in header.names and "gray" not in header.names
    gray_of: GrayOf = integer_gray
    if by_dose and "depth_um" in header.names and all(h in CSV_COLUMNS for h in header.names):
        gray_of, response = _dose_levels(dose, response, g_max, metadata, where=where)
        metadata = {**metadata, "measured_against": "dose_mJ_cm2",
                    "full_dose_mJ_cm2": dose.full_dose, "gray_response": response.describe()}
    _check_header(header, by_dose=gray_of is not integer_gray, where=where)
    grays, depths, stds, numbers = check_rows(
        _rows(lines, header, by_dose=by_dose, source=source, label=label, dialect=dialect),
        header,
        source=source, g_max=g_max, gray_of=gray_of, label=label)
    if not by_dose and "dose_mj_cm2" in header.names and dose is not None:
        col = {h: i for i, h in enumerate(header.names)}
        _check_doses_against_gray(lines, col, grays, dose, response, g_max, source=source,
                                  dialect=dialect)
    return curve_of(grays, depths, stds, numbers, header, source=source, g_max=g_max,
                    metadata=metadata, sha256=hashlib.sha256(data).hexdigest(),
                    fractional=by_dose, label=label,
                    layout="" if dialect == Dialect() else dialect.describe())


def _dose_levels(dose, response, g_max: int, metadata: dict, *, where: str):
    """The function turning a dose cell into its (fractional) gray level, and the response."""
    if dose is None:
        raise CalibrationError(f"{where}: the curve is measured against dose (dose_mJ_cm2); "
                               f"turning doses into gray levels needs the machine's irradiance "
                               f"and exposure time (dose=, or a machine profile that states "
                               f"them)")
    from .response import GrayResponse

    response = response or GrayResponse(g_max)
    _check_exposure_time(metadata, dose, where=where)

    def gray_of(cell: str | float, at: str) -> float:
        value = number(cell, where=at, column="dose_mJ_cm2")
        if not 0 <= value <= dose.full_dose * (1 + 1e-9):
            raise CalibrationError(f"{at}: dose_mJ_cm2={cell} is outside the machine's range "
                                   f"0..{dose.full_dose:g} (irradiance x exposure time)")
        return round(float(response.gray_for(dose.exposure(value))), 6)

    return gray_of, response


def _seconds(value: Any) -> float | None:
    """A metadata exposure time in seconds (a number is seconds; '500 ms', '5 s', '2 min'), or
    None when it is not a time (e.g. 'illustrative')."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    found = re.fullmatch(r"\s*([0-9.eE+-]+)\s*(s|sec|ms|min)?\s*", str(value))
    if not found:
        return None
    try:
        return float(found.group(1)) * _TIME_UNITS[found.group(2) or "s"]
    except ValueError:
        return None


def _check_exposure_time(metadata: dict, dose, *, where: str) -> None:
    """Doses become gray levels through the machine's P · t, assuming reciprocity: a curve
    measured with another exposure time than the machine states would shift every level."""
    stated = _seconds(metadata.get("exposure_time"))
    if stated is None or not stated > 0:
        return
    if abs(stated / dose.time - 1) > RECIPROCITY_TOLERANCE:
        raise CalibrationError(
            f"{where}: the curve was measured with exposure_time {stated:g} s, but the machine "
            f"exposes {dose.time:g} s: turning its doses into gray levels through "
            f"{dose.irradiance:g} mW/cm² x {dose.time:g} s would scale every level by "
            f"{stated / dose.time:.3g}; give the machine's time of the chip (or fix the "
            f"metadata)")


def _check_doses_against_gray(rows, col, grays, dose, response, g_max, *, source,
                              dialect: Dialect) -> None:
    """A CSV with both gray and dose columns: the doses must be what the machine's P · t and
    gray response give those levels (within :data:`RECIPROCITY_TOLERANCE`)."""
    from .response import GrayResponse

    response = response or GrayResponse(g_max)
    ratios = []
    for (n, line), gray in zip(rows, grays):
        cells = _csv_cells(line, f"{source} line {n}", dialect)
        text = cells[col["dose_mj_cm2"]]
        if text == "" or gray <= 0:
            continue
        value = number(text, where=f"{source} line {n}", column="dose_mJ_cm2")
        e = float(response.exposure(np.array([gray]))[0])
        if e > 0:
            ratios.append(value / (e * dose.full_dose))
    if not ratios:
        return
    ratio = float(np.median(ratios))
    if abs(ratio - 1) > RECIPROCITY_TOLERANCE:
        raise CalibrationError(
            f"{source}: its doses are {ratio:.3g} times what the machine's {dose.irradiance:g} "
            f"mW/cm² x {dose.time:g} s gives their gray levels (full dose {dose.full_dose:g} "
            f"mJ/cm²; the chip's would be {ratio * dose.full_dose:.4g}): the exposure time or "
            f"irradiance of the profile is not the chip's")
