"""Rendering a planned sweep cell by cell into one chip, and writing the chip, its manifest and
sidecar."""

from __future__ import annotations

import csv
import io
import time
import warnings as warnings_module
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..design.sweep import MANIFEST_HEAD, MANIFEST_TAIL, Cell, Sweep
from ..exposure.levels import gray_dtype
from ..exposure.mask import depth_from_heights, gray_from_depth, mirrored
from ..progress import meter
from ..raster.zbuffer import Window, block_mean, rasterize
from .plan_sweep import Plan, plan
from .render_recipe import provenance


@dataclass
class SweepRendering:
    """A rendered sweep: the assembled gray and depth images (row 0 at the top, before
    ``mirror``), the cells and everything needed to write the outputs."""

    sweep: Sweep
    plan: Plan
    gray: np.ndarray
    depth: np.ndarray
    warnings: list[str] = field(default_factory=list)
    timings: dict = field(default_factory=dict)

    @property
    def cells(self) -> list[Cell]:
        return self.plan.cells



# ------------------------------------------------------------------------------------ rendering


def render_sweep(sweep: Sweep | Plan) -> SweepRendering:
    """Render every cell in its own window and assemble the chip.

    Returns the gray image (``uint8`` or ``uint16``), the depth map (µm) and the cells.
    """
    the_plan = sweep if isinstance(sweep, Plan) else plan(sweep)
    sweep = the_plan.sweep
    timings = dict(the_plan.timings)
    start = time.perf_counter()
    canvas, n = sweep.canvas, sweep.antialias
    rows_px, cols_px = canvas.shape
    default = the_plan.calibrations[sweep.calibration]
    dither = None if sweep.dither == "none" else sweep.dither
    warnings: list[str] = []
    with warnings_module.catch_warnings(record=True) as caught:
        warnings_module.simplefilter("always")
        if the_plan.label_scene is not None:
            # Labels are grooves as deep as the cubes are tall (flat tops rasterize exactly).
            depth = rasterize(the_plan.label_scene.placements, canvas.grid())
        else:
            depth = np.zeros((rows_px, cols_px))
        gray = gray_from_depth(depth, default, tone=sweep.tone).astype(gray_dtype(sweep.g_max))
        grid = canvas.grid(subsamples=n)
        cells = meter("rendering sweep cells", len(the_plan.cells), unit="cell")
        for cell, item in zip(the_plan.cells, the_plan.scene.items):
            cells.step()
            r0, c0, rows, cols = cell.pixels
            window = Window(r0 * n, c0 * n, rows * n, cols * n)
            heights = block_mean(rasterize(item.placements, grid, window), n)
            cell_depth = depth_from_heights(heights, max_depth=sweep.max_depth,
                                            polarity=cell.polarity)
            depth[r0:r0 + rows, c0:c0 + cols] = cell_depth
            gray[r0:r0 + rows, c0:c0 + cols] = gray_from_depth(
                cell_depth, the_plan.calibrations[cell.calibration], tone=sweep.tone,
                dither=dither)
        cells.close()
    warnings += sorted({str(w.message) for w in caught})
    timings["render"] = time.perf_counter() - start
    return SweepRendering(sweep=sweep, plan=the_plan, gray=gray, depth=depth, warnings=warnings,
                          timings=timings)


# ------------------------------------------------------------------------------------- outputs


def manifest_columns(sweep: Sweep) -> list[str]:
    """Columns of the manifest CSV: id, row, column, shape, every swept parameter (by its path),
    ``shape_params`` when the shape is swept, polarity, calibration, the centre and footprint
    (µm), the designed top and the empty measurement columns."""
    middle = [a.name for a in sweep.axes if a.kind == "param"]
    if any(a.kind == "shape" for a in sweep.axes):
        middle.append("shape_params")
    return [*MANIFEST_HEAD, *middle, *MANIFEST_TAIL]


def _csv_value(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        text = f"{value:.6f}".rstrip("0").rstrip(".")
        return text if text not in ("", "-0") else "0"
    if isinstance(value, dict):
        return " ".join(f"{k}={_csv_value(v)}" for k, v in value.items()
                        if k not in ("type", "at") and v is not None)
    if isinstance(value, (list, tuple)):
        return "[" + " ".join(_csv_value(v) for v in value) + "]"
    return str(value)


def manifest_text(rendering: SweepRendering | Plan) -> str:
    """The manifest CSV (``\\n`` newlines); measurement columns are empty."""
    the_plan = rendering.plan if isinstance(rendering, SweepRendering) else rendering
    columns = manifest_columns(the_plan.sweep)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for cell in the_plan.cells:
        row = cell.manifest_row(the_plan.sweep.axes)
        writer.writerow([_csv_value(row.get(c)) for c in columns])
    return buffer.getvalue()


def output_paths(mask: str | Path, *, manifest=None) -> tuple[Path, Path, Path]:
    """(mask, sidecar JSON, manifest CSV): ``CHIP.json`` and ``CHIP.cells.csv`` by default."""
    from ..io.sidecar import sidecar_for

    mask = Path(mask)
    return mask, sidecar_for(mask), Path(manifest) if manifest else \
        mask.with_suffix(".cells.csv")


def check_sweep_outputs(mask, *, manifest=None, depth=None, preview=None,
                        force: bool = False) -> None:
    """Refuse, before any work, outputs that exist (without ``force``), clash or have an unknown
    format."""
    from ..io.atomic import check_outputs_writable
    from ..io.mask_file import mask_format

    mask_format(mask)
    check_outputs_writable([*output_paths(mask, manifest=manifest),
                            *(x for x in (depth, preview) if x)], force=force,
                           names="the mask, its sidecar (.json), the manifest (.cells.csv), "
                                 "the depth map and the preview")


def write_sweep(rendering: SweepRendering, mask: str | Path, *, manifest=None, depth=None,
                preview=None, force: bool = False) -> dict:
    """Write the chip mask (mirrored as the sweep asks), the manifest CSV, the sidecar JSON
    (provenance and every cell) and, if asked, the depth map (float32 µm) and a preview PNG.

    Returns the sidecar's content.
    """
    from ..io.commit import OutputSet

    check_sweep_outputs(mask, manifest=manifest, depth=depth, preview=preview, force=force)
    mask, sidecar, manifest = output_paths(mask, manifest=manifest)
    written = mirrored(rendering.gray, rendering.sweep.mirror)
    out = OutputSet(mask, sidecar=sidecar, others=(manifest, depth, preview), force=force)
    with out:
        _write_sweep_parts(rendering, out, mask, sidecar, manifest, depth, preview, written)
    return out.payload


def _write_sweep_parts(rendering, out, mask, sidecar, manifest, depth, preview, written):
    """Write every output of :func:`write_sweep` to its temporary in ``out``."""
    from ..io.atomic import write_bytes
    from ..io.mask_file import write_mask
    from ..io.preview import write_preview
    from ..io.sidecar import write_sidecar
    from ..io.tiff import write_tiff

    sweep, the_plan = rendering.sweep, rendering.plan
    p, force = sweep.canvas.pixel, True
    vector = write_mask(out.part(mask), written, pixel=p, force=force, name=Path(mask).stem)
    write_bytes(out.part(manifest), manifest_text(rendering).encode("utf-8"), force=force)
    if depth:
        write_tiff(out.part(depth), rendering.depth.astype(np.float32), pixel=p, force=force)
    default = the_plan.calibrations[sweep.calibration]
    if preview:
        name = sweep.source.name if sweep.source else "sweep"
        write_preview(out.part(preview), rendering.gray, pixel=p, force=force,
                      g_max=default.g_max, level_table=default.level_table(),
                      depth=rendering.depth, calibration=default.describe(),
                      max_depth=sweep.max_depth, reach=default.max_reach,
                      title=f"{name}: {len(the_plan.cells)} cells, max_depth "
                            f"{sweep.max_depth:g} um, gray bar: {sweep.calibration}")
    payload = {
        **provenance(sweep, mask, gray_range=(int(written.min()), int(written.max())),
                     depth=depth, preview=preview, warnings=rendering.warnings,
                     hashed=out.part(mask)),
        "kind": "sweep",
        "calibrations": {k: v.describe() for k, v in sorted(the_plan.calibrations.items())},
        "order": "axes in the order written (shape first); product: first axis slowest; cells "
                 "in reading order, left to right then top to bottom",
        "background": "depth 0 (gray 0) outside the cell windows",
        "layout": {"columns": the_plan.columns, "rows": the_plan.rows,
                   "cell_um": list(the_plan.cell_size), "gap_um": sweep.layout.gap,
                   "block_um": the_plan.block.as_list()},
        "labels": None if sweep.layout.labels.enabled is False else {
            "stroke_um": the_plan.label_stroke, "depth_um": the_plan.label_depth,
            "clearance_um": the_plan.clearance,
            "texts": [{"text": t, "box_um": b.as_list()} for t, b in the_plan.label_texts],
            "mark": {"shape": "L: long arm along the top, short arm down the left",
                     "boxes_um": [b.as_list() for b in the_plan.mark_boxes]}},
        "manifest_file": manifest.name,
        "manifest_columns": manifest_columns(sweep),
        "cells": [{**{k: v for k, v in cell.manifest_row(sweep.axes).items()
                      if k != "shape_params"},
                   "index": cell.index, "window_um": list(cell.window),
                   "placed_shape": cell.shape.to_dict()} for cell in the_plan.cells],
    }
    from ..io.mask_file import describe_vector

    payload.update(describe_vector(vector, written))
    write_sidecar(out.part(sidecar), payload, force=force)
    out.payload = payload
