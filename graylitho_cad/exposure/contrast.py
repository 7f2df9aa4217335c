"""Contrast curves: measured points, their metadata, and monotone fits.

A contrast curve is measured data: gray level ``g`` -> developed depth ``d(g)`` in µm, for one
resist, machine, objective, exposure time, power and development. It is read from a CSV with the
header ``gray,depth_um`` and an optional ``std_um`` column (a filled calibration-chip manifest,
``id,gray,x_um,y_um,size_um,depth_um``, is accepted as is), with metadata in a sidecar
``NAME.meta.yaml``.

Fits are monotone non-decreasing in ``g`` whatever the noise:

``pchip``
    Weighted isotonic regression (pool adjacent violators), one knot per pooled block, then a
    monotone piecewise-cubic Hermite interpolant (PCHIP) through the knots and ``(0, 0)``.
``hd``
    Hurter-Driffield, log-linear with a threshold: ``d = depth_per_decade * log10(g / g0)`` for
    ``g > g0``, else 0.
``sigmoid``
    A sigmoid in log dose (Hill form): ``d = amplitude / (1 + (half_gray / g) ** steepness)``.
``poly``
    0 up to a threshold ``g0``, then a degree-4 polynomial in Bernstein form on
    ``[g0, highest measured gray]`` with non-negative, non-decreasing coefficients (non-negative
    least squares, the threshold by a grid search), which makes it monotone.

``auto`` chooses the model with the smallest leave-one-out cross-validated RMS error over the
interior points (the lowest and highest gray are always kept, because the fit is only used between
them).
"""

from __future__ import annotations

import csv
import dataclasses
import datetime
import hashlib
import io
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..design.yaml_numbers import load_yaml12
from ..errors import CalibrationError, excerpt, shorten
from ..files import read_input, read_input_text
from ..units import parse_length
from .levels import allowed_levels, distinct_levels

#: Columns a contrast-curve CSV may have. ``gray`` and ``depth_um`` are required.
CSV_COLUMNS = ("id", "gray", "dose_mj_cm2", "x_um", "y_um", "size_um", "depth_um", "std_um",
               "notes")

#: Measured depths below this (µm) are taken as a sign error, not profilometer noise.
NEGATIVE_DEPTH_TOLERANCE = 1.0

#: Metadata keys of the sidecar YAML.
META_KEYS = ("name", "illustrative", "resist", "thickness", "machine", "objective",
             "exposure_time", "led_power", "developer", "development_time", "date", "notes")


# ---------------------------------------------------------------------------------------------
# Data


@dataclass(frozen=True)
class ContrastCurve:
    """Measured contrast-curve points, sorted by gray level.

    Parameters
    ----------
    gray : (n,) ndarray of int64
        Distinct gray levels, ascending.
    depth : (n,) ndarray of float64
        Developed depth at each level, µm.
    std : (n,) ndarray of float64 or None
        Standard deviation of each depth, µm (NaN where not given), or None without a column.
    g_max : int
        Largest gray level of the machine the curve was measured on.
    source : str
        File name the points came from (for messages and provenance).
    sha256 : str
        sha256 of the source file's bytes.
    metadata : dict
        Sidecar metadata (resist, machine, ...); for a lab's own file also ``read_as`` and,
        when resist was removed at gray 0, ``dark_loss_um``.
    read_as : str
        One line saying how the file was read (header, columns, units, signs, dark loss).
    """

    gray: np.ndarray
    depth: np.ndarray
    std: np.ndarray | None = None
    g_max: int = 255
    source: str = "<points>"
    sha256: str = ""
    metadata: dict = field(default_factory=dict)
    read_as: str = ""

    @classmethod
    def from_points(cls, gray, depth, std=None, *, g_max: int = 255, source: str = "<points>",
                    metadata: dict | None = None) -> ContrastCurve:
        """Build a curve from arrays, validating them like a CSV file."""
        gray_list = np.asarray(gray).tolist()
        depth_list = np.asarray(depth, dtype=np.float64).tolist()
        std_list = None if std is None else np.asarray(std, dtype=np.float64).tolist()
        lines = ["gray,depth_um" + ("" if std_list is None else ",std_um")]
        for i, (g, d) in enumerate(zip(gray_list, depth_list)):
            cells = [repr(g), repr(d)]
            if std_list is not None:
                cells.append("" if math.isnan(std_list[i]) else repr(std_list[i]))
            lines.append(",".join(cells))
        data = ("\n".join(lines) + "\n").encode()
        return _parse_csv(data, source=source, g_max=g_max, metadata=metadata or {},
                          label="line")

    @property
    def weights(self) -> np.ndarray:
        """Least-squares weights 1/std² (rows without a std take the median std)."""
        if self.std is None or np.all(np.isnan(self.std)):
            return np.ones_like(self.depth)
        std = np.where(np.isnan(self.std), np.nanmedian(self.std), self.std)
        return 1.0 / std**2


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


def pool_curves(curves: list[ContrastCurve]) -> ContrastCurve:
    """One curve of the points of several files (e.g. the manifests of chips 1, 2, ...), each
    gray level in one file only; the first file's metadata, every file named in ``source``."""
    gray = np.concatenate([c.gray for c in curves])
    if len(np.unique(gray)) != gray.size:
        repeated = next(int(g) for g in gray if np.count_nonzero(gray == g) > 1)
        raise CalibrationError(f"gray={repeated} is measured in more than one of "
                               f"{', '.join(Path(c.source).name for c in curves)}")
    order = np.argsort(gray, kind="stable")
    stds = [c.std if c.std is not None else np.full(c.gray.shape, np.nan) for c in curves]
    std = np.concatenate(stds)[order] if any(c.std is not None for c in curves) else None
    digest = hashlib.sha256("".join(c.sha256 for c in curves).encode()).hexdigest()
    return ContrastCurve(gray=gray[order], depth=np.concatenate([c.depth for c in curves])[order],
                         std=std, g_max=curves[0].g_max,
                         source=" + ".join(c.source for c in curves), sha256=digest,
                         metadata=dict(curves[0].metadata),
                         read_as="; ".join(c.read_as for c in curves))


def sidecar_path(csv_path: str | os.PathLike) -> Path:
    """The metadata sidecar of a CSV: ``NAME.meta.yaml`` beside ``NAME.csv``."""
    csv_path = Path(csv_path)
    return csv_path.with_name(csv_path.stem + ".meta.yaml")


def _number(text: str, *, where: str, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise CalibrationError(f"{where}: {column}={excerpt(text)} is not a number") from None
    if not math.isfinite(value):
        raise CalibrationError(f"{where}: {column}={excerpt(text)} is not a finite number")
    return value


#: Deepest depth (and largest std_um) a measured curve may give, µm; smallest std_um, µm.
MAX_CURVE_DEPTH, MIN_STD = 10_000.0, 1e-6
#: Highest polynomial degree a fitted calibration may carry.
MAX_POLY_DEGREE = 32


def _csv_cells(line: str, where: str) -> list[str]:
    """The cells of a line: CSV with commas; without a comma, split on semicolons, tabs or
    spaces (a lab's two-column text)."""
    if "," not in line and line.strip():
        import re

        pattern = r"\s*[;\t]\s*" if (";" in line or "\t" in line) else r"\s+"
        return [c for c in re.split(pattern, line.strip()) if c != ""]
    try:
        return next(csv.reader([line]))
    except csv.Error as error:
        raise CalibrationError(f"{where}: malformed CSV ({error})") from None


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


def _column_name(cell: str) -> tuple[str | None, float, str]:
    """(canonical column or None, µm per unit, the name as written) of a header cell:
    ``Thickness (nm)``, ``depth_um``, ``greylevel``, ``dose [mJ/cm2]``..."""
    import re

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


def _find_header(text: str, *, source: str):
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
    cells = _csv_cells(first, f"{source} line {first_n}")
    if not _is_numeric_row(cells):
        return first_n, cells, "header", data[1:]
    for n, line in reversed([(n, ln) for n, ln in numbered if n < first_n]):
        named = _csv_cells(line.lstrip()[1:], f"{source} line {n}")
        kinds = [_column_name(c)[0] for c in named]
        if len(named) >= 2 and ("gray" in kinds or "dose_mj_cm2" in kinds) \
                and any(k in ("depth_um", "thickness") for k in kinds):
            return n, named, "commented header", data
    count = len(cells)
    if count not in (2, 3):
        raise CalibrationError(f"{source} line {first_n}: no header, and {count} columns: a "
                               f"file without a header has two columns gray, depth (µm) or "
                               f"three gray, depth, std")
    names = ["gray", "depth_um", "std_um"][:count]
    return first_n, names, "no header", data


def _parse_csv(data: bytes, *, source: str, g_max: int, metadata: dict,
               label: str, dose=None, response=None) -> ContrastCurve:
    if not 1 <= int(g_max) <= 65535:
        raise CalibrationError(f"g_max={g_max} must be in 1..65535")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise CalibrationError(f"{source} is not a UTF-8 text file") from None
    header_line, written, found, rows = _find_header(text, source=f"{source}")
    lines = [(header_line, "")] + rows
    header, scales = [], {}
    for cell in written:
        name, scale, _ = _column_name(cell)
        low = cell.strip().lower()
        canonical = name if name is not None else low
        if name is None and low in CSV_COLUMNS:
            canonical = low
        header.append(canonical)
        scales[canonical] = scale
    depth_kind = "thickness" if "thickness" in header and "depth_um" not in header \
        else "depth_um"
    if depth_kind == "thickness":
        header = ["depth_um" if h == "thickness" else h for h in header]
        scales["depth_um"] = scales.pop("thickness")
    named = {h: w.strip() for h, w in zip(header, written)}
    unknown = [h for h in header if h not in CSV_COLUMNS]
    by_dose = "dose_mj_cm2" in header and "gray" not in header
    if by_dose and not unknown and "depth_um" in header:
        if dose is None:
            raise CalibrationError(f"{source} {label} {header_line}: the curve is measured "
                                   f"against dose (dose_mJ_cm2); turning doses into gray "
                                   f"levels needs the machine's irradiance and exposure time "
                                   f"(dose=, or a machine profile that states them)")
        from .response import GrayResponse

        response = response or GrayResponse(g_max)
        _check_exposure_time(metadata, dose, where=f"{source} {label} {header_line}")
        header = ["gray" if h == "dose_mj_cm2" else h for h in header]
        metadata = {**metadata, "measured_against": "dose_mJ_cm2",
                    "full_dose_mJ_cm2": dose.full_dose, "gray_response": response.describe()}
    if unknown or "gray" not in header or "depth_um" not in header:
        column = dict(zip(header, written)).get(unknown[0], unknown[0]).strip() if unknown else ""
        what = (f"unknown column {excerpt(column)}" if unknown
                else f"missing column {'gray' if 'gray' not in header else 'depth_um'!r}")
        raise CalibrationError(f"{source} {label} {header_line}: {what}; the header must be "
                               f"gray,depth_um[,std_um] (or a filled chip manifest; gray may "
                               f"be grey, greylevel, level or dose, depth may be thickness or "
                               f"height, with a unit such as (nm))")
    if len(set(header)) != len(header):
        raise CalibrationError(f"{source} {label} {header_line}: repeated column in header")
    col = {h: i for i, h in enumerate(header)}
    grays: list[float] = []
    depths: list[float] = []
    stds: list[float] = []
    numbers: list[int] = []
    seen: dict[float, int] = {}
    for number, line in lines[1:]:
        where = f"{source} {label} {number}"
        cells = [c.strip() for c in _csv_cells(line, where)]
        if len(cells) != len(header):
            raise CalibrationError(f"{where}: {len(cells)} values where the header has "
                                   f"{len(header)} columns")
        gray_text, depth_text = cells[col["gray"]], cells[col["depth_um"]]
        if depth_text == "":
            raise CalibrationError(f"{where}: depth_um is empty (fill in the measured depth or "
                                   f"delete the line)")
        gray_value = _number(gray_text, where=where, column="dose_mJ_cm2" if by_dose else "gray")
        if by_dose:
            if not 0 <= gray_value <= dose.full_dose * (1 + 1e-9):
                raise CalibrationError(f"{where}: dose_mJ_cm2={gray_text} is outside the "
                                       f"machine's range 0..{dose.full_dose:g} (irradiance x "
                                       f"exposure time)")
            gray_value = round(float(response.gray_for(dose.exposure(gray_value))), 6)
        elif gray_value != int(gray_value):
            raise CalibrationError(f"{where}: gray={gray_text} is not an integer level")
        gray = gray_value if by_dose else int(gray_value)
        if not 0 <= gray <= g_max:
            raise CalibrationError(f"{where}: gray={gray} is outside the machine's range "
                                   f"0..{g_max}")
        if gray in seen:
            raise CalibrationError(f"{where}: gray={gray} repeats {label} {seen[gray]} "
                                   f"(average repeated measurements into one row with std_um)")
        seen[gray] = number
        depth = _number(depth_text, where=where, column="depth_um") \
            * scales.get("depth_um", 1.0)
        if abs(depth) > MAX_CURVE_DEPTH:
            raise CalibrationError(f"{where}: depth_um={shorten(depth_text)} is beyond "
                                   f"{MAX_CURVE_DEPTH:g} µm")
        numbers.append(number)
        std = math.nan
        if "std_um" in col and cells[col["std_um"]] != "":
            std = _number(cells[col["std_um"]], where=where, column="std_um") \
                * scales.get("std_um", scales.get("depth_um", 1.0))
            if not std > 0:
                raise CalibrationError(f"{where}: std_um={cells[col['std_um']]} must be > 0")
            if not MIN_STD <= std <= MAX_CURVE_DEPTH:
                raise CalibrationError(f"{where}: std_um={shorten(cells[col['std_um']])} must "
                                       f"lie in {MIN_STD:g}..{MAX_CURVE_DEPTH:g} µm")
        grays.append(gray)
        depths.append(depth)
        stds.append(std)
    if not grays:
        raise CalibrationError(f"{source} has a header but no data rows")
    if not by_dose and "dose_mj_cm2" in col and dose is not None:
        _check_doses_against_gray(lines[1:], col, grays, dose, response, g_max, source=source)
    order = np.argsort(grays, kind="stable")
    gray_arr = np.asarray(grays, dtype=np.float64 if by_dose else np.int64)[order]
    depth_arr = np.asarray(depths, dtype=np.float64)[order]
    std_arr = np.asarray(stds, dtype=np.float64)[order] if "std_um" in col else None
    row_of = np.asarray(numbers)[order]
    depth_arr, how = _as_depth(gray_arr, depth_arr, kind=depth_kind,
                               name=named.get("depth_um", "depth_um"))
    loss = 0.0
    if gray_arr[0] == 0 and abs(depth_arr[0]) > DARK_LOSS_RESOLUTION \
            and depth_arr[0] < 0.5 * np.max(depth_arr):
        loss = float(depth_arr[0])
        depth_arr = depth_arr - loss
        how.append(f"{loss:.4g} µm {'removed' if loss > 0 else 'gained'} at gray 0 (dark "
                   f"loss): depths taken from the gray-0 surface")
    for d, number in zip(depth_arr, row_of):
        if d < -NEGATIVE_DEPTH_TOLERANCE:
            raise CalibrationError(f"{source} {label} {number}: depth {d:.4g} µm is negative "
                                   f"beyond measurement noise; depths are measured down from the "
                                   f"unexposed resist surface")
    gray_name = named.get("gray") or named.get("dose_mj_cm2") or "gray"
    read_as = (f"{found}" + ("" if found == "no header" else f" {','.join(written)!s}")
               + f" (line {header_line}): gray from {gray_name!r}, depth from "
               f"{named.get('depth_um', 'column 2')!r}"
               + (f" in units of {scales['depth_um']:g} µm" if scales.get("depth_um", 1) != 1
                  else " in µm") + "".join(f"; {h}" for h in how))
    plain = found == "header" and not how and all(
        w.strip().lower() in (h, "dose_mj_cm2") for w, h in zip(written, header))
    if not plain:  # a lab's own file: say in the calibration how it was read
        metadata = {**metadata, "read_as": read_as}
    if loss:
        metadata["dark_loss_um"] = round(loss, 6)
    if not np.max(depth_arr) > 0:
        raise CalibrationError(f"{source}: no gray level developed any depth (all depth_um <= 0)")
    return ContrastCurve(gray=gray_arr, depth=depth_arr, std=std_arr, g_max=int(g_max),
                         source=source, sha256=hashlib.sha256(data).hexdigest(),
                         metadata=dict(metadata), read_as=read_as)


#: A stated exposure time or an implied full dose further than this from the machine's is refused.
RECIPROCITY_TOLERANCE = 0.05
_TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "min": 60.0}


def _seconds(value) -> float | None:
    """A metadata exposure time in seconds (a number is seconds; '500 ms', '5 s', '2 min'), or
    None when it is not a time (e.g. 'illustrative')."""
    import re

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


def _check_doses_against_gray(rows, col, grays, dose, response, g_max, *, source) -> None:
    """A CSV with both gray and dose columns: the doses must be what the machine's P · t and
    gray response give those levels (within :data:`RECIPROCITY_TOLERANCE`)."""
    from .response import GrayResponse

    response = response or GrayResponse(g_max)
    ratios = []
    for (number, line), gray in zip(rows, grays):
        cells = [c.strip() for c in _csv_cells(line, f"{source} line {number}")]
        text = cells[col["dose_mj_cm2"]]
        if text == "" or gray <= 0:
            continue
        value = _number(text, where=f"{source} line {number}", column="dose_mJ_cm2")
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


#: A depth at gray 0 beyond this, µm, is a dark loss (resist removed without light).
DARK_LOSS_RESOLUTION = 1e-6


def _as_depth(gray: np.ndarray, value: np.ndarray, *, kind: str, name: str):
    """Measured values (µm) as depths removed, and what was done, in words.

    A ``depth`` column is the depth removed. A ``thickness``/``height`` column is a thickness
    change, negative where resist was removed (most values <= 0: depth = −value), or, all
    positive and falling with gray, the thickness left (depth = the value at the lowest gray −
    value); positive and rising, it is taken as the thickness removed.
    """
    if kind != "thickness":
        return value, []
    if np.median(value) < 0 or (np.max(value) <= DARK_LOSS_RESOLUTION):
        return -value, [f"{name!r} is a thickness change, negative where resist was removed: "
                        f"depth = −{name}"]
    slope = np.polyfit(gray.astype(np.float64), value, 1)[0] if gray.size > 1 else 0.0
    if slope < 0 and np.min(value) > 0:
        return value[0] - value, [f"{name!r} is the thickness left, falling with gray: depth = "
                                  f"{value[0]:.4g} µm (at gray {gray[0]:g}) − {name}"]
    return value, [f"{name!r} rises with gray and is positive: taken as the thickness removed"]


def read_metadata(path: str | os.PathLike) -> dict:
    """Read and check a contrast-curve metadata YAML; return a plain dict.

    Known keys: name, illustrative (bool), resist, thickness (a length, µm), machine, objective,
    exposure_time, led_power, developer, development_time, date, notes. Unknown keys are errors.
    """
    import yaml

    path = Path(path)
    text = read_input_text(path, what="metadata")
    try:
        data = load_yaml12(text)
        root = yaml.compose(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        line = f" line {mark.line + 1}" if mark is not None else ""
        raise CalibrationError(f"{path}{line}: not valid YAML") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise CalibrationError(f"{path}: metadata must be a mapping of keys to values")
    lines = {k.value: k.start_mark.line + 1 for k, _ in root.value} \
        if isinstance(root, yaml.MappingNode) else {}
    return check_metadata(data, where=str(path), lines=lines)


def check_metadata(data: dict, *, where: str, lines: dict | None = None) -> dict:
    """Validate a metadata mapping (see :func:`read_metadata`); return a normalized copy."""
    lines = lines or {}
    out: dict[str, Any] = {}
    for key, value in data.items():
        at = f"{where} line {lines[key]}" if key in lines else where
        if key not in META_KEYS:
            import difflib

            close = difflib.get_close_matches(str(key), META_KEYS, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise CalibrationError(f"{at}: unknown metadata key {key!r} ({hint}known: "
                                   f"{', '.join(META_KEYS)})")
        if value is None:
            continue
        if key == "illustrative":
            if not isinstance(value, bool):
                raise CalibrationError(f"{at}: illustrative={value!r} must be true or false")
        elif key == "thickness":
            from ..errors import UnitError

            try:
                value = parse_length(value)
            except UnitError as error:
                raise CalibrationError(f"{at}: thickness: {error}") from None
        elif isinstance(value, (datetime.date, datetime.datetime)):
            value = value.isoformat()
        elif isinstance(value, bool) or not isinstance(value, (str, int, float)):
            raise CalibrationError(f"{at}: {key}={value!r} must be a number or a string")
        out[key] = value
    return out


# ---------------------------------------------------------------------------------------------
# Models. Each takes gray levels in the units of the measured curve.


class Model:
    """A monotone contrast-curve model: ``fit`` returns parameters, ``evaluate`` depths."""

    name: str = ""
    min_points: int = 4
    summary: str = ""

    def fit(self, gray: np.ndarray, depth: np.ndarray, weight: np.ndarray) -> dict:
        raise NotImplementedError

    def evaluate(self, params: dict, gray: np.ndarray) -> np.ndarray:
        raise NotImplementedError


def isotonic(y: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Weighted least-squares non-decreasing fit of ``y`` (pool adjacent violators)."""
    from scipy.optimize import isotonic_regression

    return np.asarray(isotonic_regression(y, weights=weight, increasing=True).x)


class PchipModel(Model):
    name = "pchip"
    min_points = 4
    summary = "isotonic regression, then monotone PCHIP through the pooled blocks"

    def fit(self, gray, depth, weight):
        fitted = np.maximum(isotonic(depth, weight), 0.0)
        knots_g: list[float] = []
        knots_d: list[float] = []
        start = 0
        for i in range(1, len(fitted) + 1):
            if i == len(fitted) or fitted[i] != fitted[start]:
                w = weight[start:i]
                if fitted[start] <= 0:
                    # Nothing is removed up to the block's last gray: the threshold lies past
                    # it, not at the block's mean (which would start removal far too early).
                    knots_g.append(float(gray[i - 1]))
                else:
                    knots_g.append(float(np.sum(w * gray[start:i]) / np.sum(w)))
                knots_d.append(float(fitted[start]))
                start = i
        if knots_g[0] > 0:
            knots_g.insert(0, 0.0)
            knots_d.insert(0, 0.0)
        return {"gray": knots_g, "depth_um": knots_d}

    def evaluate(self, params, gray):
        from scipy.interpolate import PchipInterpolator

        kg = np.asarray(params["gray"], dtype=np.float64)
        kd = np.asarray(params["depth_um"], dtype=np.float64)
        g = np.clip(np.asarray(gray, dtype=np.float64), kg[0], kg[-1])
        if len(kg) == 1:
            return np.full_like(g, kd[0])
        return PchipInterpolator(kg, kd, extrapolate=False)(g)


class HurterDriffieldModel(Model):
    name = "hd"
    min_points = 4
    summary = "log-linear with threshold: d = depth_per_decade * log10(g / threshold_gray)"

    @staticmethod
    def _slope(gray, depth, weight, g0):
        x = np.log10(np.maximum(gray / g0, 1.0))
        sxx = np.sum(weight * x * x, axis=-1)
        slope = np.where(sxx > 0, np.sum(weight * x * depth, axis=-1) / np.where(sxx > 0, sxx, 1),
                         0.0)
        slope = np.maximum(slope, 0.0)
        sse = np.sum(weight * (depth - slope[..., None] * x) ** 2, axis=-1)
        return slope, sse

    def fit(self, gray, depth, weight):
        from scipy.optimize import minimize_scalar

        gray = gray.astype(np.float64)
        hi = float(gray[-1])
        # g0 must leave at least two points above it.
        top = float(gray[-2]) * (1 - 1e-9)
        grid = np.geomspace(max(hi * 1e-3, 1e-3), top, 160)
        _, sse = self._slope(gray[None, :], depth[None, :], weight[None, :], grid[:, None])
        best = int(np.argmin(sse))
        lo_b, hi_b = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]

        def objective(log_g0):
            return float(self._slope(gray, depth, weight, 10.0**log_g0)[1])

        res = minimize_scalar(objective, bounds=(math.log10(lo_b), math.log10(hi_b)),
                              method="bounded", options={"xatol": 1e-10})
        g0 = float(10.0**res.x) if res.fun <= sse[best] else float(grid[best])
        slope = float(self._slope(gray, depth, weight, g0)[0])
        return {"threshold_gray": g0, "depth_per_decade": slope}

    def evaluate(self, params, gray):
        g = np.asarray(gray, dtype=np.float64)
        g0 = params["threshold_gray"]
        with np.errstate(divide="ignore"):
            x = np.log10(np.maximum(g / g0, 1.0))
        return params["depth_per_decade"] * x


class SigmoidModel(Model):
    name = "sigmoid"
    min_points = 5
    summary = "sigmoid in log dose: d = amplitude / (1 + (half_gray / g) ** steepness)"

    def fit(self, gray, depth, weight):
        from scipy.optimize import least_squares

        g = gray.astype(np.float64)
        sw = np.sqrt(weight)
        top = float(np.max(depth))
        iso = isotonic(depth, weight)
        half = float(g[np.searchsorted(iso, iso[-1] / 2)]) if iso[-1] > 0 else float(g[len(g) // 2])
        half = max(half, 1e-3)

        def residual(p):
            amp, g50, k = np.exp(p)
            return sw * (amp / (1.0 + (g50 / np.maximum(g, 1e-12)) ** k) - depth)

        best = None
        for k0 in (1.0, 3.0, 8.0):
            x0 = np.log([max(top, 1e-6) * 1.05, half, k0])
            res = least_squares(residual, x0, method="trf", x_scale=1.0, max_nfev=2000,
                                bounds=(np.log([1e-6, 1e-6, 0.05]), np.log([1e6, 1e7, 200.0])))
            if best is None or res.cost < best.cost:
                best = res
        amp, g50, k = (float(v) for v in np.exp(best.x))
        return {"amplitude": amp, "half_gray": g50, "steepness": k}

    def evaluate(self, params, gray):
        g = np.asarray(gray, dtype=np.float64)
        with np.errstate(divide="ignore", over="ignore"):
            ratio = np.where(g > 0, params["half_gray"] / np.where(g > 0, g, 1.0), np.inf)
            return params["amplitude"] / (1.0 + ratio ** params["steepness"])


class PolyModel(Model):
    name = "poly"
    degree = 4
    min_points = 7
    summary = ("0 up to threshold_gray, then a degree-4 Bernstein polynomial with non-negative, "
               "non-decreasing coefficients (non-negative least squares)")

    @staticmethod
    def _basis(t: np.ndarray, n: int) -> np.ndarray:
        from math import comb

        k = np.arange(n + 1)
        coef = np.array([comb(n, j) for j in k], dtype=np.float64)
        return coef * t[:, None] ** k * (1 - t[:, None]) ** (n - k)

    def _solve(self, gray, depth, sw, g0, scale):
        from scipy.optimize import nnls

        n = self.degree
        t = np.clip((gray - g0) / (scale - g0), 0.0, 1.0)
        basis = self._basis(t, n)
        # b_0 = 0 (continuous at the threshold), b_k = c_1 + ... + c_k with c >= 0: the design
        # columns are suffix sums of the basis.
        design = np.cumsum(basis[:, ::-1], axis=1)[:, ::-1][:, 1:]
        c, norm = nnls(design * sw[:, None], depth * sw, maxiter=50 * (n + 1))
        return np.concatenate([[0.0], np.cumsum(c)]), norm

    def fit(self, gray, depth, weight):
        gray = gray.astype(np.float64)
        scale = float(gray[-1])
        sw = np.sqrt(weight)
        # The threshold leaves at least degree points above it.
        top = float(gray[-self.degree]) if len(gray) > self.degree else float(gray[0])
        grid = np.concatenate([[0.0], np.linspace(float(gray[0]) * 0.5, top, 120)])
        grid = grid[grid < top] if top > 0 else grid[:1]
        best = None
        for g0 in grid:
            coefficients, norm = self._solve(gray, depth, sw, g0, scale)
            if best is None or norm < best[2] - 1e-12:
                best = (g0, coefficients, norm)
        g0, coefficients, _ = best
        return {"threshold_gray": float(g0), "degree": self.degree, "gray_scale": scale,
                "coefficients": [float(v) for v in coefficients]}

    def evaluate(self, params, gray):
        g = np.asarray(gray, dtype=np.float64)
        g0, scale = params["threshold_gray"], params["gray_scale"]
        t = np.clip((g - g0) / (scale - g0), 0.0, 1.0)
        basis = self._basis(t.ravel(), int(params["degree"]))
        return (basis @ np.asarray(params["coefficients"], dtype=np.float64)).reshape(t.shape)


#: The registry of models, in the order ``auto`` prefers on an exact tie.
MODELS: dict[str, Model] = {m.name: m for m in (HurterDriffieldModel(), SigmoidModel(),
                                                 PolyModel(), PchipModel())}


def get_model(name: str) -> Model:
    """The model registered under ``name``; a clear error with suggestions otherwise."""
    if name not in MODELS:
        import difflib

        close = difflib.get_close_matches(name, MODELS, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise CalibrationError(f"unknown model {name!r} ({hint}known: auto, "
                               f"{', '.join(MODELS)})")
    return MODELS[name]


# ---------------------------------------------------------------------------------------------
# Fitting


@dataclass(frozen=True)
class CurveFit:
    """A fitted contrast curve: the model, its parameters and how well it fits.

    ``evaluate(g)`` gives the developed depth, µm, for gray levels in the measured curve's units
    (0..``g_max``); it is monotone non-decreasing, 0 at ``g = 0``, and only meaningful up to the
    highest measured gray ``measured_gray[1]``.
    """

    model: str
    params: dict
    g_max: int
    measured_gray: tuple[int, int]
    points: dict            # gray, depth_um, std_um (or None), fit_um, residual_um
    cv: dict                # method, chosen, per-model {rms_um, max_um} (or None)
    source: dict            # file, sha256
    metadata: dict
    name: str = ""
    #: ``rising`` (positive resist) or ``falling`` (negative resist: unexposed resist
    #: dissolves); a falling curve's model fits the depth *kept*, ``top_depth - d``.
    direction: str = "rising"
    #: Depth, µm, developed without light, for a falling curve.
    top_depth: float = 0.0

    def evaluate(self, gray) -> np.ndarray:
        """Depth, µm, at gray levels ``gray`` (floats allowed), clipped to the measured range."""
        g = np.clip(np.asarray(gray, dtype=np.float64), 0.0, float(self.measured_gray[1]))
        model = np.maximum(MODELS[self.model].evaluate(self.params, g), 0.0)
        model = np.where(g <= 0, 0.0, np.nan_to_num(model, nan=0.0))
        if self.direction == "falling":
            return np.maximum(self.top_depth - model, 0.0)
        return model

    @property
    def reach(self) -> float:
        """Deepest depth, µm, the curve develops within the measured range."""
        at = 0 if self.direction == "falling" else self.measured_gray[1]
        return float(self.evaluate(np.array([at]))[0])

    @property
    def residual_rms(self) -> float:
        return float(np.sqrt(np.mean(np.square(self.points["residual_um"]))))

    def to_dict(self) -> dict:
        """The YAML-ready mapping of a fitted calibration file (see :func:`fit_from_dict`)."""
        _, gray, depth = level_table(self, g_max=self.g_max)
        res = np.asarray(self.points["residual_um"])
        return {
            "format": "graylitho-calibration",
            "version": 1,
            "name": self.name,
            "illustrative": bool(self.metadata.get("illustrative", False)),
            "model": self.model,
            "model_summary": MODELS[self.model].summary,
            **({"direction": "falling", "top_depth_um": _round(self.top_depth)}
               if self.direction == "falling" else {}),
            "parameters": _plain(self.params),
            "g_max": self.g_max,
            "measured_gray": list(self.measured_gray),
            "valid_gray": [int(gray[1]), int(gray[-1])],
            "depth_range_um": [0.0, _round(float(depth[-1]))],
            "residuals": {"rms_um": _round(float(np.sqrt(np.mean(res**2)))),
                          "max_um": _round(float(np.max(np.abs(res))))},
            "cv": _plain(self.cv),
            "points": {k: (None if v is None else [_round(x) if isinstance(x, float) else x
                                                     for x in v])
                       for k, v in self.points.items()},
            "source": dict(self.source),
            "metadata": dict(self.metadata),
        }


def level_table(fit: CurveFit, *, g_max: int, levels: int | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The depth, µm, each level develops through a fitted curve, for a ``g_max``-level machine.

    Returns the table of every level 0 up to the highest measured one (rescaled as fractions of
    full scale, non-decreasing, 0 at level 0) and the usable levels with their distinct depths
    (see :func:`~graylitho_cad.exposure.levels.distinct_levels`).
    """
    scale = fit.g_max / g_max
    top_gray = int(np.floor(fit.measured_gray[1] / scale + 1e-9))
    table = np.maximum(fit.evaluate(np.arange(top_gray + 1) * scale), 0.0)
    allowed = allowed_levels(g_max, levels)
    allowed = allowed[allowed <= top_gray]
    if fit.direction == "falling":
        table = np.minimum.accumulate(table)
        gray, depth = distinct_levels(allowed, table[allowed], falling=True)
        return table, gray, depth
    table = np.maximum.accumulate(table)
    table[0] = 0.0
    gray, depth = distinct_levels(allowed, table[allowed])
    return table, gray, depth


def _round(x: float, digits: int = 6) -> float:
    return float(round(x, digits))


def _plain(obj):
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _fit_model(model: Model, gray, depth, weight, *, source: str) -> dict:
    try:
        with np.errstate(all="ignore"):
            return model.fit(gray, depth, weight)
    except (ValueError, RuntimeError, np.linalg.LinAlgError) as error:
        raise CalibrationError(f"{source}: the {model.name} fit failed ({error})") from None


def cross_validate(model: Model, curve: ContrastCurve) -> dict | None:
    """Leave-one-out errors of ``model`` over the interior points: ``{rms_um, max_um}``.

    None when leaving a point out leaves fewer points than the model needs.
    """
    n = len(curve.gray)
    if n - 1 < model.min_points or n < 3:
        return None
    weight = curve.weights
    misses: list[float] = []
    for i in range(1, n - 1):
        keep = np.arange(n) != i
        try:
            with np.errstate(all="ignore"):
                params = model.fit(curve.gray[keep], curve.depth[keep], weight[keep])
                pred = float(np.maximum(model.evaluate(params, curve.gray[i:i + 1]), 0.0)[0])
        except (ValueError, RuntimeError, np.linalg.LinAlgError):
            return None
        misses.append(pred - curve.depth[i])
    errors = np.asarray(misses)
    if not np.all(np.isfinite(errors)):
        return None
    return {"rms_um": _round(float(np.sqrt(np.mean(errors**2)))),
            "max_um": _round(float(np.max(np.abs(errors))))}


def curve_direction(curve: ContrastCurve) -> str:
    """``rising`` or ``falling``: the direction the points are monotone in, within their noise.

    The weighted isotonic fit in each direction is compared with the noise: the ``std_um``
    column where given, else the scatter of second differences (robust, median-based). A curve
    whose best monotone fit leaves residuals beyond twice the noise (RMS) in both directions is
    refused: it is not a contrast curve but a measurement to repeat.
    """
    from scipy.optimize import isotonic_regression

    d, w = curve.depth, curve.weights
    if len(d) < 3:
        return "rising"
    falling_fit = isotonic_regression(d, weights=w, increasing=False).x
    rise = d - isotonic_regression(d, weights=w, increasing=True).x
    fall = d - falling_fit
    if curve.std is not None and not np.all(np.isnan(curve.std)):
        chi_rise, chi_fall = float(np.mean(w * rise**2)), float(np.mean(w * fall**2))
        noise = float(np.sqrt(1.0 / np.mean(w)))
    else:
        second = np.diff(d, 2)
        noise = float(np.median(np.abs(second - np.median(second)))) / 0.6745 / math.sqrt(6)
        noise = max(noise, 1e-3 * float(np.max(np.abs(d))), 1e-9)
        chi_rise, chi_fall = (float(np.mean(rise**2)) / noise**2,
                              float(np.mean(fall**2)) / noise**2)
    # Falling only when the points clearly fall (a flat curve stays a rising one that
    # develops nothing, refused as such by the calibration).
    drop = float(falling_fit[0] - falling_fit[-1])
    direction = "falling" if chi_fall < chi_rise and drop > 2 * noise else "rising"
    if min(chi_rise, chi_fall) > 4.0:
        raise CalibrationError(
            f"{curve.source}: the points are monotone in neither direction within their noise "
            f"(the best rising fit leaves {math.sqrt(chi_rise) * noise:.3g} µm RMS, the best "
            f"falling one {math.sqrt(chi_fall) * noise:.3g} µm, the noise is about "
            f"{noise:.3g} µm); check the measurement")
    return direction


def fit_curve(curve: ContrastCurve, *, model: str = "auto", name: str = "",
              cv: bool = True) -> CurveFit:
    """Fit a monotone model to a contrast curve.

    Parameters
    ----------
    curve : ContrastCurve
        The measured points.
    model : {'auto', 'pchip', 'hd', 'sigmoid', 'poly'}
        ``auto`` fits every model that has enough points and keeps the one with the smallest
        leave-one-out cross-validated RMS error.
    name : str
        Name stored with the fit (defaults to the metadata's ``name`` or the source file's stem).
    cv : bool
        Compute cross-validated errors (always on for ``auto``).

    Raises
    ------
    CalibrationError
        For too few points for the model, an unknown model or a failed fit.
    """
    n = len(curve.gray)
    direction = curve_direction(curve)
    top_depth = 0.0
    if direction == "falling":
        # Fit the depth the light keeps, which rises from 0 like a positive resist's.
        top_depth = float(isotonic(curve.depth[::-1], curve.weights[::-1])[-1])
        curve = dataclasses.replace(curve, depth=top_depth - curve.depth)
    if model == "auto":
        candidates = [m for m in MODELS.values() if n - 1 >= m.min_points]
        if not candidates:
            need = min(m.min_points for m in MODELS.values()) + 1
            raise CalibrationError(f"{curve.source}: {n} points are too few for the auto model "
                                   f"(it needs at least {need})")
        cv = True
    else:
        chosen = get_model(model)
        if n < chosen.min_points:
            raise CalibrationError(f"{curve.source}: {n} points are too few for the {model} "
                                   f"model (it needs at least {chosen.min_points})")
        candidates = [chosen]
    scores: dict[str, dict | None] = {}
    if cv:
        for m in (MODELS.values() if model == "auto" else candidates):
            scores[m.name] = cross_validate(m, curve) if n >= m.min_points else None
    if model == "auto":
        scored = [m for m in candidates if scores.get(m.name) is not None]
        if not scored:
            raise CalibrationError(f"{curve.source}: no model could be cross-validated")
        chosen = min(scored, key=lambda m: cast(dict, scores[m.name])["rms_um"])
    weight = curve.weights
    params = _fit_model(chosen, curve.gray, curve.depth, weight, source=curve.source)
    fitted_name = name or str(curve.metadata.get("name", "")) or Path(curve.source).stem
    provisional = CurveFit(model=chosen.name, params=_plain(params), g_max=curve.g_max,
                           measured_gray=(int(np.floor(curve.gray[0] + 1e-6)),
                                          int(np.floor(curve.gray[-1] + 1e-6))),
                           points={}, cv={}, source={}, metadata={}, direction=direction,
                           top_depth=top_depth)
    measured = top_depth - curve.depth if direction == "falling" else curve.depth
    fit_um = provisional.evaluate(curve.gray)
    points = {
        "gray": [int(g) if float(g).is_integer() else float(g) for g in curve.gray],
        "depth_um": [float(d) for d in measured],
        "std_um": None if curve.std is None else
        [None if math.isnan(s) else float(s) for s in curve.std],
        "fit_um": [float(v) for v in fit_um],
        "residual_um": [float(v) for v in measured - fit_um],
    }
    cv_info = {"method": "leave-one-out over interior points", "chosen": chosen.name,
               "selected_by": "auto" if model == "auto" else "user", "models": scores}
    return CurveFit(model=chosen.name, params=_plain(params), g_max=curve.g_max,
                    measured_gray=provisional.measured_gray, points=points, cv=cv_info,
                    source={"file": Path(curve.source).name, "sha256": curve.sha256},
                    metadata=dict(curve.metadata), name=fitted_name, direction=direction,
                    top_depth=top_depth)


def fit_from_dict(data: dict, *, where: str) -> CurveFit:
    """Rebuild a :class:`CurveFit` from the mapping :meth:`CurveFit.to_dict` wrote."""
    if not isinstance(data, dict) or data.get("format") != "graylitho-calibration":
        raise CalibrationError(f"{where}: not a fitted calibration (format: "
                               f"graylitho-calibration is missing)")
    if data.get("version", 1) != 1:
        raise CalibrationError(f"{where}: version={data.get('version')!r} is not supported "
                               f"(known: 1)")
    for key in ("model", "parameters", "g_max", "measured_gray"):
        if key not in data:
            raise CalibrationError(f"{where}: the field {key!r} is missing")
    model = get_model(str(data["model"]))
    try:
        g_max = int(data["g_max"])
        lo, hi = (int(v) for v in data["measured_gray"])
    except (TypeError, ValueError):
        raise CalibrationError(f"{where}: g_max and measured_gray must be integers") from None
    if not (1 <= g_max <= 65535 and 0 <= lo <= hi <= g_max and hi > 0):
        raise CalibrationError(f"{where}: measured_gray={[lo, hi]} must lie in 1..g_max={g_max}")
    params = data["parameters"]
    if not isinstance(params, dict):
        raise CalibrationError(f"{where}: parameters must be a mapping")
    degree = params.get("degree", 1)
    if isinstance(degree, bool) or not isinstance(degree, int) or \
            not 1 <= degree <= MAX_POLY_DEGREE:
        raise CalibrationError(f"{where}: parameters: degree={shorten(repr(degree))} must be a "
                               f"whole number in 1..{MAX_POLY_DEGREE}")
    direction = data.get("direction", "rising")
    if direction not in ("rising", "falling"):
        raise CalibrationError(f"{where}: direction={direction!r} must be rising or falling")
    top_depth = data.get("top_depth_um", 0.0)
    if direction == "falling" and (isinstance(top_depth, bool)
                                   or not isinstance(top_depth, (int, float))
                                   or not math.isfinite(top_depth) or not top_depth > 0):
        raise CalibrationError(f"{where}: a falling curve needs top_depth_um, a depth > 0")
    fit = CurveFit(model=model.name, params=params, g_max=g_max, measured_gray=(lo, hi),
                   points=data.get("points") or {}, cv=data.get("cv") or {},
                   source=data.get("source") or {}, metadata=data.get("metadata") or {},
                   name=str(data.get("name") or ""), direction=direction,
                   top_depth=float(top_depth) if direction == "falling" else 0.0)
    try:
        with np.errstate(all="ignore"):  # an overflow is refused below, not warned about
            table = fit.evaluate(np.arange(hi + 1))
            raw = model.evaluate(params, np.arange(1, hi + 1, dtype=np.float64))
    except (KeyError, TypeError, ValueError, IndexError, OverflowError, ZeroDivisionError,
            AttributeError) as error:
        raise CalibrationError(f"{where}: parameters of the {model.name} model are malformed "
                               f"({shorten(repr(error))})") from None
    reach = max(float(np.max(np.abs(raw), initial=0.0)), fit.top_depth) \
        if np.all(np.isfinite(raw)) else math.inf
    if not reach <= MAX_CURVE_DEPTH:
        raise CalibrationError(f"{where}: the {model.name} curve reaches {reach:.4g} µm, beyond "
                               f"{MAX_CURVE_DEPTH:g} µm (or is not a finite number); check its "
                               f"parameters")
    if not (np.all(np.isfinite(table)) and np.all(np.isfinite(raw))) \
            or np.any(np.diff(raw) < -1e-9):
        raise CalibrationError(f"{where}: the {model.name} curve is not monotone non-decreasing")
    return fit


def dump_fit(fit: CurveFit) -> str:
    """The fitted calibration as YAML text (deterministic)."""
    import yaml

    class _Dumper(yaml.SafeDumper):
        pass

    def _list(dumper, value):
        flow = all(not isinstance(v, (list, dict)) for v in value)
        return dumper.represent_sequence("tag:yaml.org,2002:seq", value, flow_style=flow)

    _Dumper.add_representer(list, _list)
    head = "# graylitho-cad fitted contrast curve. Written by `graylitho calibrate`.\n"
    if fit.metadata.get("illustrative"):
        head += "# ILLUSTRATIVE, NOT MEASURED: do not use it for real exposures.\n"
    return head + yaml.dump(fit.to_dict(), Dumper=_Dumper, sort_keys=False, allow_unicode=True,
                            width=100)


def read_fit(path: str | os.PathLike) -> CurveFit:
    """Read a fitted calibration YAML file."""
    import yaml

    path = Path(path)
    text = read_input_text(path, what="calibration")
    try:
        data = load_yaml12(io.StringIO(text))
    except RecursionError:
        raise CalibrationError(f"{path}: the YAML is nested too deeply") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        line = f" line {mark.line + 1}" if mark is not None else ""
        raise CalibrationError(f"{path}{line}: not valid YAML") from None
    return fit_from_dict(data, where=str(path))


def write_fit(fit: CurveFit, path: str | os.PathLike, *, force: bool = False) -> Path:
    """Write a fitted calibration YAML atomically; refuse an existing file unless ``force``."""
    from ..io.atomic import write_bytes

    return write_bytes(path, dump_fit(fit).encode("utf-8"), force=force)
