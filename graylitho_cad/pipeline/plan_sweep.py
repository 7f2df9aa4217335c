"""Planning a sweep: its cells placed on the canvas, their footprints measured, labels laid out,
every check run; nothing is rasterized or written (the schema is in
:mod:`graylitho_cad.design.sweep`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..design import labels as labels_module
from ..design.budget import check_cells, check_shapes_budget
from ..design.labels import Box
from ..design.sweep import (
    DEFAULT_STROKE,
    Axis,
    Cell,
    Sweep,
    _cell_shapes,
    _describe_values,
    auto_columns,
    combinations,
    culprit,
)
from ..design.sweep_models import clean as _clean
from ..errors import CanvasError, GrayLithoError, SweepError
from ..exposure.calibration.calibrations import Calibration, load_calibration
from ..exposure.mask import check_heights
from ..geometry.scene import Scene
from ..library import Shape, lookup


@dataclass
class Plan:
    """A sweep expanded and laid out, checked, ready to rasterize."""

    sweep: Sweep
    cells: list[Cell]
    columns: int
    rows: int
    cell_size: tuple[float, float]
    block: Box
    label_boxes: list[Box]
    mark_boxes: list[Box]
    label_texts: list[tuple[str, Box]]
    label_depth: float | None
    label_stroke: float | None
    clearance: float | None
    scene: Any = field(repr=False, default=None)
    label_scene: Any = field(repr=False, default=None)
    calibrations: dict = field(repr=False, default_factory=dict)
    timings: dict = field(default_factory=dict)


@dataclass
class _Grid:
    """The layout in whole pixels of the canvas (x right, y up from the lower-left corner)."""

    pixel: float
    count: int
    columns: int
    rows: int
    cell_w: int
    cell_h: int
    gap: int
    stroke: int = 0  # label dot width (0: no labels)
    clearance: int = 0
    band_w: int = 0  # the row-label band left of the cells
    band_h: int = 0  # the column-label band above them
    overhang: int = 0  # of row labels taller than their cell, above and below
    left: int = 0
    bottom: int = 0

    @property
    def block_w(self) -> int:
        return self.band_w + self.columns * self.cell_w + (self.columns - 1) * self.gap

    @property
    def block_h(self) -> int:
        return self.band_h + self.rows * self.cell_h + (self.rows - 1) * self.gap + self.overhang

    @property
    def top(self) -> int:
        return self.bottom + self.block_h

    @property
    def cells_top(self) -> int:
        return self.top - self.band_h

    def window(self, index: int) -> tuple[int, int, int, int]:
        """Cell ``index`` (0-based, reading order): x0, y0, x1, y1 in pixels."""
        r, c = divmod(index, self.columns)
        x0 = self.left + self.band_w + c * (self.cell_w + self.gap)
        y1 = self.cells_top - r * (self.cell_h + self.gap)
        return (x0, y1 - self.cell_h, x0 + self.cell_w, y1)


def _px(value: float, pixel: float) -> int:
    return int(round(value / pixel))


def _with_line(error: GrayLithoError, axis: Axis | None) -> GrayLithoError:
    """``error`` prefixed with the file and line of ``axis`` (when it was read from a file)."""
    prefix = axis.where if axis else ""
    return type(error)(f"{prefix + ': ' if prefix else ''}{error}")


def plan(sweep: Sweep) -> Plan:
    """Expand a sweep into placed cells and labels, running every check; rasterizes nothing.

    Raises
    ------
    RecipeError, ShapeError, CanvasError, DepthError, CalibrationError
        For any input that cannot be rendered, before any rendering.
    """
    start = time.perf_counter()
    check_cells(sweep.cell_count, str(sweep.source or "sweep"))
    combos = combinations(sweep)
    columns = min(sweep.layout.columns or auto_columns(sweep), len(combos))
    ids = [f"{labels_module.row_name(k // columns)}{k % columns + 1}"
           for k in range(len(combos))]
    entries = _cell_shapes(sweep, combos, ids)
    _check_budget(sweep, combos, [e[0] for e in entries])
    calibrations = _calibrations(sweep, [e[3] for e in entries])
    grid, origin_scene, label_depth = _grid(sweep, [e[0] for e in entries], columns)
    _fit(sweep, grid)
    placed, scene = _place(sweep, [e[0] for e in entries], grid)
    if origin_scene is None:
        check_heights(scene.items, max_depth=sweep.max_depth)
    timings = {"scene": time.perf_counter() - start}
    cells = _cells(sweep, entries, combos, ids, placed, scene, grid)
    labels = _Labels(sweep, grid, cells, label_depth, calibrations)
    timings["plan"] = time.perf_counter() - start
    p, enabled = grid.pixel, sweep.layout.labels.enabled
    return Plan(sweep=sweep, cells=cells, columns=grid.columns, rows=grid.rows,
                cell_size=(grid.cell_w * p, grid.cell_h * p),
                block=Box(grid.left * p, grid.bottom * p, (grid.left + grid.block_w) * p,
                          grid.top * p),
                label_boxes=labels.boxes, mark_boxes=labels.marks, label_texts=labels.texts,
                label_depth=label_depth, label_stroke=grid.stroke * p if enabled else None,
                clearance=grid.clearance * p if enabled else None, scene=scene,
                label_scene=labels.scene, calibrations=calibrations, timings=timings)


def _check_budget(sweep: Sweep, combos: list[dict], shapes: list[Shape]) -> None:
    """The shapes' budget (heights, instances); a failing cell names the line of the axis
    whose value makes it fail (the first axis for the sweep as a whole)."""
    where = str(sweep.source or "sweep")

    def check(these: list[Shape]) -> None:
        check_shapes_budget(these, max_depth=sweep.max_depth, tolerance=sweep.tolerance,
                            where=where)

    try:
        check(shapes)
    except GrayLithoError as error:
        axis = next((a for a in sweep.axes if a.where), None)
        for values, shape in zip(combos, shapes):
            try:
                check([shape])
            except GrayLithoError:
                axis = culprit(sweep, values, lambda s: check([s])) or axis
                break
        raise _with_line(error, axis) from None


def _calibrations(sweep: Sweep, names: list[str]) -> dict[str, Calibration]:
    """Every calibration the chip uses, loaded once; a failing one names its line."""
    base_dir = sweep.source.parent if sweep.source else None
    out: dict[str, Calibration] = {}
    swept = next((a for a in sweep.axes if a.kind == "calibration"), None)
    for name in [sweep.calibration, *names]:
        if name in out:
            continue
        try:
            out[name] = load_calibration(name, max_depth=sweep.max_depth, g_max=sweep.g_max,
                                         levels=sweep.levels, clip=sweep.clip,
                                         base_dir=base_dir)
        except GrayLithoError as error:
            holder, key = (swept.holder, swept.key) if swept and name != sweep.calibration \
                else (sweep.raw, "calibration")
            raise _with_line(error, Axis("calibration", "calibration", (), holder, key)) \
                from None
    return out


def _grid(sweep: Sweep, shapes: list[Shape], columns: int
          ) -> tuple[_Grid, Scene | None, float | None]:
    """Cell size, gap and label bands in pixels, and the labels' depth; the cells are measured
    at the origin when the cell size is ``auto`` (that scene is returned, its heights
    checked)."""
    p, lay = sweep.canvas.pixel, sweep.layout
    origin_scene = None
    if lay.cell is None:
        origin_scene = Scene.build(shapes, tolerance=sweep.tolerance)
        check_heights(origin_scene.items, max_depth=sweep.max_depth)
        spans = np.array([np.diff(item.footprint(), axis=0)[0] for item in origin_scene.items])
        cw = max(1, math.ceil(spans[:, 0].max() / p - 1e-9))
        ch = max(1, math.ceil(spans[:, 1].max() / p - 1e-9))
    else:
        cw, ch = _px(lay.cell[0], p), _px(lay.cell[1], p)
    count = len(shapes)
    grid = _Grid(pixel=p, count=count, columns=columns, rows=math.ceil(count / columns),
                 cell_w=cw, cell_h=ch, gap=_px(lay.gap, p))
    label_depth = _label_depth(sweep)
    if label_depth is not None:
        _label_bands(sweep, grid)
    return grid, origin_scene, label_depth


def _label_bands(sweep: Sweep, grid: _Grid) -> None:
    """Label stroke, clearance and bands of ``grid``; labels that do not fit are refused."""
    p, lab = grid.pixel, sweep.layout.labels
    m = _px(lab.stroke, p) if lab.stroke else max(1, math.ceil(DEFAULT_STROKE / p - 1e-9))
    k = _px(lab.clearance, p) if lab.clearance else max(grid.gap, 2 * m)
    glyph_h = 7 * m
    longest_row = max(len(labels_module.row_name(r)) for r in range(grid.rows))
    col_w = (len(str(grid.columns)) * 6 - 1) * m
    cw, ch, g = grid.cell_w, grid.cell_h, grid.gap
    if col_w > cw:
        raise SweepError(_label_prefix(sweep) + f"column labels up to {grid.columns} are "
                          f"{col_w * p:g} µm wide but the cells only {cw * p:g} µm; use "
                          f"a smaller labels.stroke or labels: false")
    if glyph_h + m > ch + g:
        raise SweepError(_label_prefix(sweep) + f"row labels are {glyph_h * p:g} µm tall, "
                          f"more than a cell and a gap less one stroke "
                          f"({(ch + g - m) * p:g} µm); use a smaller labels.stroke or "
                          f"labels: false")
    # A row label taller than its cell overhangs it equally above and below.
    grid.overhang = max(0, math.ceil((glyph_h - ch) / 2))
    grid.stroke, grid.clearance = m, k
    grid.band_w = (max(longest_row, 2) * 6 - 1) * m + k
    grid.band_h = glyph_h + k + grid.overhang


def _label_depth(sweep: Sweep) -> float | None:
    """How deep the label grooves are, µm (None without labels)."""
    lab = sweep.layout.labels
    if not lab.enabled:
        return None
    depth = lab.depth if lab.depth is not None else sweep.max_depth
    if depth > sweep.max_depth * (1 + 1e-9):
        raise SweepError(_label_prefix(sweep) + f"labels: depth={depth:g} must be "
                                                 f"<= max_depth={sweep.max_depth:g}")
    return depth


def _fit(sweep: Sweep, grid: _Grid) -> None:
    """Place the block (centred, or at the origin given) and refuse one beyond the canvas."""
    p, lay = grid.pixel, sweep.layout
    width_px, height_px = _px(sweep.canvas.width, p), _px(sweep.canvas.height, p)
    if lay.origin is None:
        grid.left, grid.bottom = (width_px - grid.block_w) // 2, (height_px - grid.block_h) // 2
    else:
        grid.left, grid.bottom = _px(lay.origin[0], p), _px(lay.origin[1], p)
    left, bottom, block_w, block_h = grid.left, grid.bottom, grid.block_w, grid.block_h
    if left < 0 or bottom < 0 or left + block_w > width_px or bottom + block_h > height_px:
        where = "" if lay.origin is None else f" at origin [{left * p:g}, {bottom * p:g}]"
        raise CanvasError(
            f"{_label_prefix(sweep)}the sweep does not fit the canvas: {grid.count} cells of "
            f"{grid.cell_w * p:g} x {grid.cell_h * p:g} µm with gap {grid.gap * p:g} µm in "
            f"{grid.columns} columns x {grid.rows} rows"
            f"{' and their labels' if lay.labels.enabled else ''} need {block_w * p:g} x "
            f"{block_h * p:g} µm{where}, but the canvas is {sweep.canvas.width:g} x "
            f"{sweep.canvas.height:g} µm; change layout.columns, cell or gap, or enlarge the "
            f"canvas")


def _place(sweep: Sweep, shapes: list[Shape], grid: _Grid) -> tuple[list[Shape], Scene]:
    """Each shape centred on its cell, and their scene."""
    p = grid.pixel
    placed = []
    for index, shape in enumerate(shapes):
        x0, y0, x1, y1 = grid.window(index)
        placed.append(_moved(shape, ((x0 + x1) / 2 * p, (y0 + y1) / 2 * p)))
    scene = Scene.build(placed, tolerance=sweep.tolerance)
    # A solid or an array is centred on its `at` by definition; a boolean's `at` is only the
    # origin of its members' frame, so centre its footprint on the cell.
    offsets = []
    for index, item in enumerate(scene.items):
        if lookup(item.shape.type).kind != "boolean":
            offsets.append((0.0, 0.0))
            continue
        x0, y0, x1, y1 = grid.window(index)
        (fx0, fy0), (fx1, fy1) = item.footprint()
        offsets.append((_clean((x0 + x1) * p / 2 - (fx0 + fx1) / 2),
                        _clean((y0 + y1) * p / 2 - (fy0 + fy1) / 2)))
    if any(abs(dx) > 1e-6 or abs(dy) > 1e-6 for dx, dy in offsets):
        placed = [_moved(s, (s.at[0] + dx, s.at[1] + dy)) if abs(dx) > 1e-6 or abs(dy) > 1e-6
                  else s for s, (dx, dy) in zip(placed, offsets)]
        scene = Scene.build(placed, tolerance=sweep.tolerance)
    return placed, scene


def _cells(sweep: Sweep, entries: list[tuple], combos: list[dict], ids: list[str],
           placed: list[Shape], scene: Scene, grid: _Grid) -> list[Cell]:
    """The placed cells; a footprint larger than its cell is refused."""
    p = grid.pixel
    height_px = _px(sweep.canvas.height, p)
    cw, ch = grid.cell_w, grid.cell_h
    cells = []
    for index, ((shape, values, pol, cal), item) in enumerate(zip(entries, scene.items)):
        (fx0, fy0), (fx1, fy1) = item.footprint()
        if fx1 - fx0 > cw * p * (1 + 1e-9) + 1e-9 or fy1 - fy0 > ch * p * (1 + 1e-9) + 1e-9:
            raise CanvasError(
                f"{_label_prefix(sweep)}cell {ids[index]} "
                f"({_describe_values(combos[index], sweep.axes, sweep.base)}): the "
                f"{shape.type}'s footprint, {fx1 - fx0:.4g} x {fy1 - fy0:.4g} µm, does not fit "
                f"the {cw * p:g} x {ch * p:g} µm cell; enlarge layout.cell or use cell: auto")
        x0, y0, x1, y1 = grid.window(index)
        r, c = divmod(index, grid.columns)
        cells.append(Cell(
            index=index + 1, id=ids[index], row=r + 1, column=c + 1, values=values,
            shape=placed[index], polarity=pol, calibration=cal,
            centre=((x0 + x1) * p / 2, (y0 + y1) * p / 2),
            bbox=(_clean(fx0), _clean(fy0), _clean(fx1), _clean(fy1)),
            window=(x0 * p, y0 * p, x1 * p, y1 * p),
            pixels=(height_px - y1, x0, ch, cw), top=_clean(item.top())))
    return cells


class _Labels:
    """Row names, column numbers and the orientation mark as boxes, µm, and their scene
    (empty without labels); each box keeps the clearance from every cell."""

    def __init__(self, sweep: Sweep, grid: _Grid, cells: list[Cell], depth: float | None,
                 calibrations: dict[str, Calibration]) -> None:
        self.boxes: list[Box] = []
        self.marks: list[Box] = []
        self.texts: list[tuple[str, Box]] = []
        self.scene: Scene | None = None
        if depth is None:
            return
        p, m, g = grid.pixel, grid.stroke, grid.gap
        cw, ch = grid.cell_w, grid.cell_h
        for c in range(min(grid.columns, grid.count)):
            name = str(c + 1)
            x0 = grid.left + grid.band_w + c * (cw + g) + (cw - (len(name) * 6 - 1) * m) // 2
            self._text(name, x0, grid.top, grid)
        for r in range(grid.rows):
            y_top = grid.cells_top - r * (ch + g) - (ch - 7 * m) // 2
            self._text(labels_module.row_name(r), grid.left, y_top, grid)
        if sweep.layout.labels.mark:
            self.marks = labels_module.mark_boxes(
                x0=grid.left * p, y_top=grid.top * p, long=(grid.band_w - grid.clearance) * p,
                short=7 * m * p, stroke=m * p)
        self._check_clearance(cells, grid.clearance * p)
        self.scene = Scene.build(labels_module.cubes([*self.boxes, *self.marks], depth=depth),
                                 tolerance=sweep.tolerance)
        reach = calibrations[sweep.calibration].max_reach
        if depth > reach * (1 + 1e-9) and not sweep.clip:
            raise SweepError(f"{_label_prefix(sweep)}labels: depth={depth:g} µm is "
                              f"beyond what calibration {sweep.calibration!r} reaches "
                              f"({reach:.4g} µm); give layout.labels.depth")

    def _text(self, name: str, x_px: int, ytop_px: int, grid: _Grid) -> None:
        p, stroke = grid.pixel, grid.stroke * grid.pixel
        boxes = labels_module.text_boxes(name, x0=x_px * p, y_top=ytop_px * p, stroke=stroke)
        w, h = labels_module.text_size(name, stroke=stroke)
        self.texts.append((name, Box(x_px * p, ytop_px * p - h, x_px * p + w, ytop_px * p)))
        self.boxes.extend(boxes)

    def _check_clearance(self, cells: list[Cell], clearance: float) -> None:
        for box in [*self.boxes, *self.marks]:
            for cell in cells:
                gap_um = box.gap_to(Box(*cell.window))
                assert gap_um >= clearance - 1e-9, (
                    f"label box {box} is {gap_um:g} µm from cell {cell.id}, less than the "
                    f"clearance {clearance:g} µm")


def _label_prefix(sweep: Sweep) -> str:
    """``file, line N: layout: `` for layout-level messages."""
    return f"{sweep.layout_where}: "


def _moved(shape: Shape, at: tuple[float, float]) -> Shape:
    return replace(shape, at=(float(at[0]), float(at[1])))


def expand(sweep: Sweep) -> list[Cell]:
    """The cells of a sweep, placed and checked, in reading order (see the module docstring)."""
    return plan(sweep).cells
