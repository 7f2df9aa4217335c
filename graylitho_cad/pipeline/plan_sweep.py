"""Planning a sweep: its cells placed on the canvas, their footprints measured, labels laid out,
every check run; nothing is rasterized or written (the schema is in
:mod:`graylitho_cad.design.sweep`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..design import labels as labels_module
from ..design.budget import check_cells, check_shapes_budget
from ..design.labels import Box
from ..design.recipe import LineDict
from ..design.sweep import (
    DEFAULT_STROKE,
    Cell,
    Sweep,
    _cell_shapes,
    _clean,
    _describe_values,
    auto_columns,
    combinations,
)
from ..errors import CanvasError, GrayLithoError, SweepError, at_line
from ..exposure.calibration import Calibration, load_calibration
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



def _px(value: float, pixel: float) -> int:
    return int(round(value / pixel))


def plan(sweep: Sweep) -> Plan:
    """Expand a sweep into placed cells and labels, running every check; rasterizes nothing.

    Raises
    ------
    RecipeError, ShapeError, CanvasError, DepthError, CalibrationError
        For any input that cannot be rendered, before any rendering.
    """
    timings: dict[str, float] = {}
    start = time.perf_counter()
    p = sweep.canvas.pixel
    lay = sweep.layout
    check_cells(sweep.cell_count, str(sweep.source or "sweep"))
    combos = combinations(sweep)
    count = len(combos)
    columns = lay.columns or auto_columns(sweep)
    columns = min(columns, count)
    rows = math.ceil(count / columns)
    ids = [f"{labels_module.row_name(k // columns)}{k % columns + 1}" for k in range(count)]
    entries = _cell_shapes(sweep, combos, ids)
    try:
        check_shapes_budget([e[0] for e in entries], max_depth=sweep.max_depth,
                            tolerance=sweep.tolerance, where=str(sweep.source or "sweep"))
    except GrayLithoError as error:
        axis = next((a for a in sweep.axes if isinstance(a.holder, LineDict)), None)
        prefix = at_line("", axis.holder, axis.key) if axis else ""
        raise type(error)(f"{prefix + ': ' if prefix else ''}{error}") from None

    base_dir = sweep.source.parent if sweep.source else None
    calibrations: dict[str, Calibration] = {}
    for name in [sweep.calibration, *(e[3] for e in entries)]:
        if name not in calibrations:
            try:
                calibrations[name] = load_calibration(
                    name, max_depth=sweep.max_depth, g_max=sweep.g_max, levels=sweep.levels,
                    clip=sweep.clip, base_dir=base_dir)
            except GrayLithoError as error:
                axis = next((a for a in sweep.axes if a.kind == "calibration"), None)
                holder, key = (axis.holder, axis.key) if axis and name != sweep.calibration \
                    else (sweep.raw, "calibration")
                prefix = at_line("", holder, key) if isinstance(holder, LineDict) else ""
                raise type(error)(f"{prefix + ': ' if prefix else ''}{error}") from None

    # Footprints: build at the origin when the cell size depends on them, else in place.
    width_px, height_px = _px(sweep.canvas.width, p), _px(sweep.canvas.height, p)
    origin_scene = None
    if lay.cell is None:
        origin_scene = Scene.build([e[0] for e in entries], tolerance=sweep.tolerance)
        check_heights(origin_scene.items, max_depth=sweep.max_depth)
        spans = np.array([np.diff(item.footprint(), axis=0)[0] for item in origin_scene.items])
        cw = max(1, math.ceil(spans[:, 0].max() / p - 1e-9))
        ch = max(1, math.ceil(spans[:, 1].max() / p - 1e-9))
    else:
        cw, ch = _px(lay.cell[0], p), _px(lay.cell[1], p)
    g = _px(lay.gap, p)

    lab = lay.labels
    m = k = 0
    label_depth: float | None = None
    if lab.enabled:
        m = _px(lab.stroke, p) if lab.stroke else max(1, math.ceil(DEFAULT_STROKE / p - 1e-9))
        k = _px(lab.clearance, p) if lab.clearance else max(g, 2 * m)
        label_depth = lab.depth if lab.depth is not None else sweep.max_depth
        if label_depth > sweep.max_depth * (1 + 1e-9):
            raise SweepError(_label_prefix(sweep) + f"labels: depth={label_depth:g} must be "
                                                     f"<= max_depth={sweep.max_depth:g}")
        glyph_h = 7 * m
        longest_row = max(len(labels_module.row_name(r)) for r in range(rows))
        col_w = (len(str(columns)) * 6 - 1) * m
        if col_w > cw:
            raise SweepError(_label_prefix(sweep) + f"column labels up to {columns} are "
                              f"{col_w * p:g} µm wide but the cells only {cw * p:g} µm; use "
                              f"a smaller labels.stroke or labels: false")
        if glyph_h + m > ch + g:
            raise SweepError(_label_prefix(sweep) + f"row labels are {glyph_h * p:g} µm tall, "
                              f"more than a cell and a gap less one stroke "
                              f"({(ch + g - m) * p:g} µm); use a smaller labels.stroke or "
                              f"labels: false")
        # A row label taller than its cell overhangs it equally above and below.
        overhang = max(0, math.ceil((glyph_h - ch) / 2))
        band_w = (max(longest_row, 2) * 6 - 1) * m + k
        band_h = glyph_h + k + overhang
    else:
        band_w = band_h = overhang = 0
    block_w = band_w + columns * cw + (columns - 1) * g
    block_h = band_h + rows * ch + (rows - 1) * g + overhang
    if lay.origin is None:
        left, bottom = (width_px - block_w) // 2, (height_px - block_h) // 2
    else:
        left, bottom = _px(lay.origin[0], p), _px(lay.origin[1], p)
    if left < 0 or bottom < 0 or left + block_w > width_px or bottom + block_h > height_px:
        where = "" if lay.origin is None else f" at origin [{left * p:g}, {bottom * p:g}]"
        raise CanvasError(
            f"{_label_prefix(sweep)}the sweep does not fit the canvas: {count} cells of "
            f"{cw * p:g} x {ch * p:g} µm with gap {g * p:g} µm in {columns} columns x {rows} "
            f"rows{' and their labels' if lab.enabled else ''} need {block_w * p:g} x "
            f"{block_h * p:g} µm{where}, but the canvas is {sweep.canvas.width:g} x "
            f"{sweep.canvas.height:g} µm; change layout.columns, cell or gap, or enlarge the "
            f"canvas")
    top_px = bottom + block_h
    cells_top = top_px - band_h

    placed, windows = [], []
    for index, (shape, _values, _pol, _cal) in enumerate(entries):
        r, c = divmod(index, columns)
        x0 = left + band_w + c * (cw + g)
        y1 = cells_top - r * (ch + g)
        windows.append((x0, y1 - ch, x0 + cw, y1))
        centre = ((x0 + cw / 2) * p, (y1 - ch / 2) * p)
        placed.append(_moved(shape, centre))
    scene = Scene.build(placed, tolerance=sweep.tolerance)
    if origin_scene is None:
        check_heights(scene.items, max_depth=sweep.max_depth)
    # A solid or an array is centred on its `at` by definition; a boolean's `at` is only the
    # origin of its members' frame, so centre its footprint on the cell.
    offsets = []
    for item, (x0, y0, x1, y1) in zip(scene.items, windows):
        if lookup(item.shape.type).kind != "boolean":
            offsets.append((0.0, 0.0))
            continue
        (fx0, fy0), (fx1, fy1) = item.footprint()
        offsets.append((_clean((x0 + x1) * p / 2 - (fx0 + fx1) / 2),
                        _clean((y0 + y1) * p / 2 - (fy0 + fy1) / 2)))
    if any(abs(dx) > 1e-6 or abs(dy) > 1e-6 for dx, dy in offsets):
        placed = [_moved(s, (s.at[0] + dx, s.at[1] + dy)) if abs(dx) > 1e-6 or abs(dy) > 1e-6
                  else s for s, (dx, dy) in zip(placed, offsets)]
        scene = Scene.build(placed, tolerance=sweep.tolerance)
    timings["scene"] = time.perf_counter() - start

    cells = []
    for index, ((shape, values, pol, cal), item, win) in enumerate(
            zip(entries, scene.items, windows)):
        (fx0, fy0), (fx1, fy1) = item.footprint()
        if fx1 - fx0 > cw * p * (1 + 1e-9) + 1e-9 or fy1 - fy0 > ch * p * (1 + 1e-9) + 1e-9:
            raise CanvasError(
                f"{_label_prefix(sweep)}cell {ids[index]} "
                f"({_describe_values(combos[index], sweep.axes, sweep.base)}): the "
                f"{shape.type}'s footprint, {fx1 - fx0:.4g} x {fy1 - fy0:.4g} µm, does not fit "
                f"the {cw * p:g} x {ch * p:g} µm cell; enlarge layout.cell or use cell: auto")
        x0, y0, x1, y1 = win
        r, c = divmod(index, columns)
        cells.append(Cell(
            index=index + 1, id=ids[index], row=r + 1, column=c + 1, values=values,
            shape=placed[index], polarity=pol, calibration=cal,
            centre=((x0 + x1) * p / 2, (y0 + y1) * p / 2),
            bbox=(_clean(fx0), _clean(fy0), _clean(fx1), _clean(fy1)),
            window=(x0 * p, y0 * p, x1 * p, y1 * p),
            pixels=(height_px - y1, x0, ch, cw), top=_clean(item.top())))

    label_boxes: list[Box] = []
    mark_boxes: list[Box] = []
    texts: list[tuple[str, Box]] = []
    label_scene = None
    if lab.enabled:
        assert label_depth is not None  # set above when the labels are enabled
        to_um = p

        def text(name: str, x_px: int, ytop_px: int) -> None:
            boxes = labels_module.text_boxes(name, x0=x_px * to_um, y_top=ytop_px * to_um,
                                             stroke=m * to_um)
            w, h = labels_module.text_size(name, stroke=m * to_um)
            texts.append((name, Box(x_px * to_um, ytop_px * to_um - h, x_px * to_um + w,
                                    ytop_px * to_um)))
            label_boxes.extend(boxes)

        col_w_px = lambda n: (len(n) * 6 - 1) * m  # noqa: E731
        for c in range(min(columns, count)):
            name = str(c + 1)
            x0 = left + band_w + c * (cw + g) + (cw - col_w_px(name)) // 2
            text(name, x0, top_px)
        for r in range(rows):
            name = labels_module.row_name(r)
            y_top = cells_top - r * (ch + g) - (ch - 7 * m) // 2
            text(name, left, y_top)
        if lab.mark:
            mark_boxes = labels_module.mark_boxes(
                x0=left * p, y_top=top_px * p, long=(band_w - k) * p, short=7 * m * p,
                stroke=m * p)
        clearance = k * p
        for box in [*label_boxes, *mark_boxes]:
            for cell in cells:
                gap_um = box.gap_to(Box(*cell.window))
                assert gap_um >= clearance - 1e-9, (
                    f"label box {box} is {gap_um:g} µm from cell {cell.id}, less than the "
                    f"clearance {clearance:g} µm")
        label_scene = Scene.build(labels_module.cubes([*label_boxes, *mark_boxes],
                                                      depth=label_depth),
                                  tolerance=sweep.tolerance)
        reach = calibrations[sweep.calibration].max_reach
        if label_depth > reach * (1 + 1e-9) and not sweep.clip:
            raise SweepError(f"{_label_prefix(sweep)}labels: depth={label_depth:g} µm is "
                              f"beyond what calibration {sweep.calibration!r} reaches "
                              f"({reach:.4g} µm); give layout.labels.depth")
    timings["plan"] = time.perf_counter() - start
    return Plan(sweep=sweep, cells=cells, columns=columns, rows=rows,
                cell_size=(cw * p, ch * p),
                block=Box(left * p, bottom * p, (left + block_w) * p, top_px * p),
                label_boxes=label_boxes, mark_boxes=mark_boxes, label_texts=texts,
                label_depth=label_depth, label_stroke=m * p if lab.enabled else None,
                clearance=k * p if lab.enabled else None, scene=scene,
                label_scene=label_scene, calibrations=calibrations, timings=timings)


def _label_prefix(sweep: Sweep) -> str:
    """``file, line N: layout: `` for layout-level messages."""
    return f"{sweep.layout_where}: "


def _moved(shape: Shape, at: tuple[float, float]) -> Shape:
    from dataclasses import replace

    return replace(shape, at=(float(at[0]), float(at[1])))


def expand(sweep: Sweep) -> list[Cell]:
    """The cells of a sweep, placed and checked, in reading order (see the module docstring)."""
    return plan(sweep).cells
