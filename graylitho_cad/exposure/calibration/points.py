"""Measured contrast-curve points: gray level ``g`` -> developed depth ``d(g)``, µm.

:class:`ContrastCurve` holds the points of one file (or of arrays,
:meth:`ContrastCurve.from_points`), checked row by row the same way whatever they came from:
integer levels within the machine's range, each once, finite depths within
:data:`MAX_CURVE_DEPTH`, positive standard deviations. Depths are taken from the surface at
gray 0 (a dark loss is recorded), and negative depths beyond :data:`NEGATIVE_DEPTH_TOLERANCE`
are refused. Reading a CSV and the lab-file dialects is
:mod:`~graylitho_cad.exposure.calibration.points_csv`.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ...errors import CalibrationError, excerpt, shorten
from .curves import Points

#: Columns a contrast-curve CSV may have. ``gray`` and ``depth_um`` are required.
CSV_COLUMNS = ("id", "gray", "dose_mj_cm2", "x_um", "y_um", "size_um", "depth_um", "std_um",
               "notes")

#: Measured depths below this (µm) are taken as a sign error, not profilometer noise.
NEGATIVE_DEPTH_TOLERANCE = 1.0

#: Deepest depth (and largest std_um) a measured curve may give, µm; smallest std_um, µm.
MAX_CURVE_DEPTH, MIN_STD = 10_000.0, 1e-6

#: A depth at gray 0 beyond this, µm, is a dark loss (resist removed without light).
DARK_LOSS_RESOLUTION = 1e-6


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
        """Build a curve from arrays, checked like the rows of a CSV file ``gray,depth_um[,std_um]``
        (messages name row i as line i + 2, below the header)."""
        check_g_max(g_max)
        gray_list = np.asarray(gray).tolist()
        depth_list = np.asarray(depth, dtype=np.float64).tolist()
        std_list = None if std is None else np.asarray(std, dtype=np.float64).tolist()
        rows = [Row(i + 2, _cell(g), d, "" if std_list is None or math.isnan(std_list[i])
                    else std_list[i]) for i, (g, d) in enumerate(zip(gray_list, depth_list))]
        header = Header(names=("gray", "depth_um") + (() if std_list is None else ("std_um",)),
                        line=1, found="header")
        return build_curve(rows, header, source=source, g_max=g_max, metadata=metadata or {},
                           sha256=_points_digest(gray_list, depth_list, std_list))

    @property
    def weights(self) -> np.ndarray:
        """Least-squares weights 1/std² (rows without a std take the median std)."""
        if self.std is None or np.all(np.isnan(self.std)):
            return np.ones_like(self.depth)
        std = np.where(np.isnan(self.std), np.nanmedian(self.std), self.std)
        return 1.0 / std**2

    def points(self) -> Points:
        """The points a model is fitted to (gray, depth, weights)."""
        return Points(self.gray, self.depth, self.weights)


def _cell(value: Any) -> float | str:
    """A value given in Python as a row's cell: a float as it is, anything else as its text."""
    return value if isinstance(value, float) else repr(value)


def _points_digest(gray: list, depth: list, std: list | None) -> str:
    """sha256 of the points in their CSV form ``gray,depth_um[,std_um]`` (their provenance)."""
    lines = ["gray,depth_um" + ("" if std is None else ",std_um")]
    for i, (g, d) in enumerate(zip(gray, depth)):
        cells = [repr(g), repr(d)]
        if std is not None:
            cells.append("" if math.isnan(std[i]) else repr(std[i]))
        lines.append(",".join(cells))
    return hashlib.sha256(("\n".join(lines) + "\n").encode()).hexdigest()


def check_g_max(g_max: int) -> None:
    if not 1 <= int(g_max) <= 65535:
        raise CalibrationError(f"g_max={g_max} must be in 1..65535")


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


# ---------------------------------------------------------------------------------------------
# Rows, checked one by one


class Row(NamedTuple):
    """One measured point as given: its line, and each cell as text (a CSV) or a float
    (arrays); ``std`` is ``""`` where not given."""

    line: int
    gray: str | float
    depth: str | float
    std: str | float = ""


@dataclass(frozen=True)
class Header:
    """How the columns were read: canonical names, the names as written, units and the line.

    ``found`` is ``header``, ``commented header`` or ``no header``; ``written`` the header cells
    as in the file (the canonical names by default); ``thickness`` is true when the depth column
    is a thickness or height (see :func:`as_depth`).
    """

    names: tuple[str, ...]
    line: int
    found: str
    written: tuple[str, ...] = ()
    scales: dict[str, float] = field(default_factory=dict)
    thickness: bool = False

    @property
    def as_written(self) -> tuple[str, ...]:
        return self.written or self.names

    def named(self, column: str, default: str) -> str:
        """The name a canonical column has in the file."""
        return dict(zip(self.names, (w.strip() for w in self.as_written))).get(column, default)

    @property
    def plain(self) -> bool:
        """A header of the canonical names exactly (not a lab's own file)."""
        return self.found == "header" and all(
            w.strip().lower() in (h, "dose_mj_cm2") for w, h in zip(self.as_written, self.names))


def text_of(cell: str | float) -> str:
    return cell if isinstance(cell, str) else repr(cell)


def number(cell: str | float, *, where: str, column: str) -> float:
    """The finite number of a cell; a clear error naming the line and column otherwise."""
    try:
        value = float(cell)
    except ValueError:
        raise CalibrationError(f"{where}: {column}={excerpt(text_of(cell))} is not a "
                               f"number") from None
    if not math.isfinite(value):
        raise CalibrationError(f"{where}: {column}={excerpt(text_of(cell))} is not a finite "
                               f"number")
    return value


#: Turns a row's gray cell into its level (integer gray, or a dose turned into a fractional
#: level): ``(cell, where) -> level``.
GrayOf = Callable[[str | float, str], float]


def integer_gray(cell: str | float, where: str) -> float:
    """The gray level of a ``gray`` cell: an integer."""
    value = number(cell, where=where, column="gray")
    if value != int(value):
        raise CalibrationError(f"{where}: gray={text_of(cell)} is not an integer level")
    return int(value)


def _require_depth(row: Row, where: str) -> None:
    if row.depth == "":
        raise CalibrationError(f"{where}: depth_um is empty (fill in the measured depth or "
                               f"delete the line)")


def _std(row: Row, where: str, scale: float) -> float:
    if row.std == "":
        return math.nan
    std = number(row.std, where=where, column="std_um") * scale
    if not std > 0:
        raise CalibrationError(f"{where}: std_um={text_of(row.std)} must be > 0")
    if not MIN_STD <= std <= MAX_CURVE_DEPTH:
        raise CalibrationError(f"{where}: std_um={shorten(text_of(row.std))} must lie in "
                               f"{MIN_STD:g}..{MAX_CURVE_DEPTH:g} µm")
    return std


def check_rows(rows: Iterable[Row], header: Header, *, source: str, g_max: int,
               gray_of: GrayOf = integer_gray, label: str = "line"
               ) -> tuple[list[float], list[float], list[float], list[int]]:
    """Gray levels, depths (µm, in the header's unit), stds (NaN where not given) and line
    numbers of the rows, each row checked in turn."""
    depth_scale = header.scales.get("depth_um", 1.0)
    std_scale = header.scales.get("std_um", depth_scale)
    grays: list[float] = []
    depths: list[float] = []
    stds: list[float] = []
    lines: list[int] = []
    seen: dict[float, int] = {}
    for row in rows:  # rows may be read lazily: each line's problems in the order of the file
        where = f"{source} {label} {row.line}"
        _require_depth(row, where)  # before the gray is read
        gray = gray_of(row.gray, where)
        if not 0 <= gray <= g_max:
            raise CalibrationError(f"{where}: gray={gray} is outside the machine's range "
                                   f"0..{g_max}")
        if gray in seen:
            raise CalibrationError(f"{where}: gray={gray} repeats {label} {seen[gray]} "
                                   f"(average repeated measurements into one row with std_um)")
        seen[gray] = row.line
        depth = number(row.depth, where=where, column="depth_um") * depth_scale
        if abs(depth) > MAX_CURVE_DEPTH:
            raise CalibrationError(f"{where}: depth_um={shorten(text_of(row.depth))} is beyond "
                                   f"{MAX_CURVE_DEPTH:g} µm")
        grays.append(gray)
        depths.append(depth)
        stds.append(_std(row, where, std_scale))
        lines.append(row.line)
    if not grays:
        raise CalibrationError(f"{source} has a header but no data rows")
    return grays, depths, stds, lines


def build_curve(rows: Iterable[Row], header: Header, *, source: str, g_max: int,
                metadata: dict, sha256: str, gray_of: GrayOf = integer_gray,
                fractional: bool = False, label: str = "line") -> ContrastCurve:
    """The curve of checked rows: sorted by gray, as depths from the gray-0 surface."""
    grays, depths, stds, lines = check_rows(rows, header, source=source, g_max=g_max,
                                            gray_of=gray_of, label=label)
    return curve_of(grays, depths, stds, lines, header, source=source, g_max=g_max,
                    metadata=metadata, sha256=sha256, fractional=fractional, label=label)


def curve_of(grays: list[float], depths: list[float], stds: list[float], lines: list[int],
             header: Header, *, source: str, g_max: int, metadata: dict, sha256: str,
             fractional: bool = False, label: str = "line", layout: str = "") -> ContrastCurve:
    """The curve of checked values (see :func:`check_rows`); ``layout`` says how the file's
    cells were written when not plain commas (``semicolon-separated, decimal commas``)."""
    order = np.argsort(grays, kind="stable")
    gray = np.asarray(grays, dtype=np.float64 if fractional else np.int64)[order]
    std = np.asarray(stds, dtype=np.float64)[order] if "std_um" in header.names else None
    depth, how = as_depth(gray, np.asarray(depths, dtype=np.float64)[order],
                          thickness=header.thickness, name=header.named("depth_um", "depth_um"))
    depth, loss, said = _from_dark_surface(gray, depth)
    how += said
    for d, line in zip(depth, np.asarray(lines)[order]):
        if d < -NEGATIVE_DEPTH_TOLERANCE:
            raise CalibrationError(f"{source} {label} {line}: depth {d:.4g} µm is negative "
                                   f"beyond measurement noise; depths are measured down from the "
                                   f"unexposed resist surface")
    read_as = _read_as(header, how)
    if layout:
        read_as = f"{layout}; {read_as}"
    if not (header.plain and not how and not layout):  # a lab's own file: say how it was read
        metadata = {**metadata, "read_as": read_as}
    if loss:
        metadata["dark_loss_um"] = round(loss, 6)
    if not np.max(depth) > 0:
        raise CalibrationError(f"{source}: no gray level developed any depth (all depth_um <= 0)")
    return ContrastCurve(gray=gray, depth=depth, std=std, g_max=int(g_max), source=source,
                         sha256=sha256, metadata=dict(metadata), read_as=read_as)


def _from_dark_surface(gray: np.ndarray, depth: np.ndarray
                       ) -> tuple[np.ndarray, float, list[str]]:
    """Depths from the surface at gray 0, the dark loss (µm) and what was done, in words."""
    if gray[0] == 0 and abs(depth[0]) > DARK_LOSS_RESOLUTION and depth[0] < 0.5 * np.max(depth):
        loss = float(depth[0])
        return depth - loss, loss, [f"{loss:.4g} µm {'removed' if loss > 0 else 'gained'} at "
                                    f"gray 0 (dark loss): depths taken from the gray-0 surface"]
    return depth, 0.0, []


def _read_as(header: Header, how: list[str]) -> str:
    """One line saying how the file was read."""
    written = header.as_written
    scale = header.scales.get("depth_um", 1)
    gray_name = header.named("gray", "") or header.named("dose_mj_cm2", "") or "gray"
    return (f"{header.found}" + ("" if header.found == "no header" else f" {','.join(written)!s}")
            + f" (line {header.line}): gray from {gray_name!r}, depth from "
            f"{header.named('depth_um', 'column 2')!r}"
            + (f" in units of {scale:g} µm" if scale != 1 else " in µm")
            + "".join(f"; {h}" for h in how))


def as_depth(gray: np.ndarray, value: np.ndarray, *, thickness: bool, name: str
             ) -> tuple[np.ndarray, list[str]]:
    """Measured values (µm) as depths removed, and what was done, in words.

    A ``depth`` column is the depth removed. A ``thickness``/``height`` column is a thickness
    change, negative where resist was removed (most values <= 0: depth = −value), or, all
    positive and falling with gray, the thickness left (depth = the value at the lowest gray −
    value); positive and rising, it is taken as the thickness removed.
    """
    if not thickness:
        return value, []
    if np.median(value) < 0 or (np.max(value) <= DARK_LOSS_RESOLUTION):
        return -value, [f"{name!r} is a thickness change, negative where resist was removed: "
                        f"depth = −{name}"]
    slope = np.polyfit(gray.astype(np.float64), value, 1)[0] if gray.size > 1 else 0.0
    if slope < 0 and np.min(value) > 0:
        return value[0] - value, [f"{name!r} is the thickness left, falling with gray: depth = "
                                  f"{value[0]:.4g} µm (at gray {gray[0]:g}) − {name}"]
    return value, [f"{name!r} rises with gray and is positive: taken as the thickness removed"]
