"""Filled manifests close the loop: each measured cell of a chip or sweep, designed against
measured.

- A **chip** manifest (``id,gray,x_um,y_um,size_um,depth_um``, from ``graylitho chip``) with
  ``depth_um`` filled: each square's measured depth, and with a calibration the depth it was
  expected to develop (``calibration.gray_to_depth``) and the difference. The plot is measured
  depth against gray level, with the calibration's curve.
- A **sweep** manifest (``graylitho sweep``'s ``CHIP.cells.csv``) with ``measured_height_um``
  (and optionally ``measured_top_diameter_um``) filled: each cell's swept parameters, designed
  top ``top_um`` against the measured height, the difference and the ratio; a straight-line fit
  of measured against designed (the sweep's response); per swept parameter, its values with the
  designed and measured heights. The plot is measured against designed height.

Rows whose measurement is empty are counted, not reported.
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

import numpy as np

from ..errors import MeasurementError
from ..io.table import read_rows
from ..progress import counted

CHIP_COLUMNS = ("id", "gray", "x_um", "y_um", "size_um", "depth_um")
SWEEP_TAIL = ("polarity", "calibration", "x_um", "y_um", "xmin_um", "ymin_um", "xmax_um",
              "ymax_um", "top_um", "measured_height_um", "measured_top_diameter_um", "notes")


def _number(text: str, *, where: str, column: str) -> float | None:
    text = text.strip()
    if text == "":
        return None
    try:
        value = float(text)
    except ValueError:
        raise MeasurementError(f"{where}: {column}={text!r} is not a number") from None
    if not math.isfinite(value):
        raise MeasurementError(f"{where}: {column}={text!r} is not a finite number")
    return value


def _rows(path: Path) -> tuple[list[str], list[tuple[int, dict]], bytes]:
    from ..files import read_input

    data = read_input(path, what="manifest")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise MeasurementError(f"{path} is not a UTF-8 text file") from None
    _, table = read_rows(text, source=str(path))
    header = None
    rows = []
    for number, cells in table:
        if not any(c.strip() for c in cells):
            continue
        if header is None:
            header = [c.strip() for c in cells]
            continue
        if len(cells) != len(header):
            raise MeasurementError(f"{path} line {number}: {len(cells)} values where the header "
                                   f"has {len(header)} columns")
        rows.append((number, dict(zip(header, cells))))
    if header is None:
        raise MeasurementError(f"{path} is empty: expected a chip or sweep manifest")
    return header, rows, data


def _fit_line(x: np.ndarray, y: np.ndarray) -> dict | None:
    if x.size < 2 or np.ptp(x) == 0:
        return None
    slope, intercept = np.polyfit(x, y, 1)
    return {"slope": float(round(slope, 6)), "intercept": float(round(intercept, 6))}


def _r(v):
    return None if v is None else float(round(float(v), 6))


def manifest_report(path: str | os.PathLike, *, calibration: str | None = None) -> dict:
    """The report of a filled chip or sweep manifest (see the module doc)."""
    path = Path(path)
    header, rows, data = _rows(path)
    head = {"format": "graylitho-manifest-report", "version": 1,
            "units": {"length": "um"},
            "manifest": {"file": path.name, "sha256": hashlib.sha256(data).hexdigest()}}
    if tuple(header[:len(CHIP_COLUMNS)]) == CHIP_COLUMNS:
        return {**head, "sign": "error = measured depth - expected depth: too deep is positive",
                **_chip(path, rows, calibration)}
    if "measured_height_um" in header and "top_um" in header:
        return {**head, "sign": "error = measured height - designed height of each cell's "
                                "structure (top_um): too tall is positive",
                **_sweep(path, header, rows)}
    raise MeasurementError(f"{path} line 1: not a chip manifest ({','.join(CHIP_COLUMNS)}) nor "
                           f"a sweep manifest (with top_um and measured_height_um)")


def _chip(path: Path, rows, calibration: str | None) -> dict:
    cal = None
    if calibration is not None:
        from ..exposure.calibration.calibrations import load_calibration

        cal = load_calibration(calibration, max_depth=1.0, base_dir=path.parent)
    cells = []
    for number, row in counted(rows, "comparing chip squares", unit="square"):
        where = f"{path} line {number}"
        gray = _number(row["gray"], where=where, column="gray")
        depth = _number(row["depth_um"], where=where, column="depth_um")
        if depth is None:
            continue
        if gray is None:
            raise MeasurementError(f"{where}: gray is empty; a measured square needs its gray "
                                   f"level (as the chip's manifest was written)")
        cell = {"id": row["id"].strip(), "gray": int(gray), "measured_depth": _r(depth)}
        if cal is not None:
            expected = float(cal.gray_to_depth(np.array([int(gray)]))[0])
            cell.update(expected_depth=_r(expected), error=_r(depth - expected))
        cells.append(cell)
    if not cells:
        raise MeasurementError(f"{path}: no square has its depth_um filled in")
    errors = np.array([c["error"] for c in cells]) if cal is not None else np.empty(0)
    summary = {"cells": len(rows), "cells_measured": len(cells),
               "rms": _r(np.sqrt(np.mean(errors**2))) if errors.size else None,
               "max_abs": _r(np.max(np.abs(errors))) if errors.size else None}
    out = {"kind": "chip", "summary": summary, "cells": cells}
    if cal is not None:
        out["calibration"] = cal.describe()
        g = np.arange(0, cal.g_max + 1)
        try:
            curve_d = cal.gray_to_depth(g)
        except ValueError:
            g = g[:getattr(cal, "top_gray", cal.g_max) + 1]
            curve_d = cal.gray_to_depth(g)
        out["_curve"] = (g.astype(np.float64), curve_d)
    return out


def _sweep(path: Path, header: list[str], rows) -> dict:
    params = [c for c in header[4:] if c not in SWEEP_TAIL]
    cells = []
    for number, row in counted(rows, "comparing sweep cells", unit="cell"):
        where = f"{path} line {number}"
        height = _number(row["measured_height_um"], where=where, column="measured_height_um")
        if height is None:
            continue
        top = _number(row["top_um"], where=where, column="top_um")
        if top is None:
            raise MeasurementError(f"{where}: top_um is empty")
        cell = {"id": row["id"].strip(), "shape": row["shape"].strip(),
                "params": {p: row[p].strip() for p in params},
                "designed_height": _r(top), "measured_height": _r(height),
                "error": _r(height - top), "ratio": _r(height / top) if top else None}
        diameter = _number(row.get("measured_top_diameter_um", ""), where=where,
                           column="measured_top_diameter_um")
        if diameter is not None:
            cell["measured_top_diameter"] = _r(diameter)
        notes = row.get("notes", "").strip()
        if notes:
            cell["notes"] = notes
        cells.append(cell)
    if not cells:
        raise MeasurementError(f"{path}: no cell has its measured_height_um filled in")
    designed = np.array([c["designed_height"] for c in cells])
    measured = np.array([c["measured_height"] for c in cells])
    err = measured - designed
    per_param = {p: [{"value": c["params"][p], "id": c["id"],
                      "designed_height": c["designed_height"],
                      "measured_height": c["measured_height"]} for c in cells] for p in params}
    summary = {"cells": len(rows), "cells_measured": len(cells),
               "rms": _r(np.sqrt(np.mean(err**2))), "max_abs": _r(np.max(np.abs(err))),
               "mean_error": _r(np.mean(err)), "response": _fit_line(designed, measured)}
    return {"kind": "sweep", "parameters": params, "summary": summary, "cells": cells,
            "per_parameter": per_param}


def write_manifest_plot(report: dict, path: str | os.PathLike, *, force: bool = False) -> Path:
    """The response plot of a manifest report, as a PNG."""
    from ..io.profile_plot import render_response_plot, write_png

    cells = report["cells"]
    name = report["manifest"]["file"]
    if report["kind"] == "chip":
        image = render_response_plot([c["gray"] for c in cells],
                                     [c["measured_depth"] for c in cells], xlabel="gray level",
                                     ylabel="depth, um", identity=False,
                                     curve=report.get("_curve"),
                                     title=f"{name}: measured depth of each square"
                                     + (" and the calibration's curve (green)"
                                        if report.get("_curve") else ""))
    else:
        r = report["summary"]["response"]
        image = render_response_plot(
            [c["designed_height"] for c in cells], [c["measured_height"] for c in cells],
            xlabel="designed height, um", ylabel="measured height, um",
            title=f"{name}: measured against designed height"
            + (f" (measured = {r['slope']:.3g} x designed + {r['intercept']:.3g} um)"
               if r else ""))
    return write_png(image, path, force=force)
