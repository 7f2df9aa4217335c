"""Hierarchical GDSII and OASIS masks: one cell per distinct unit, placed by AREF/SREF.

The rasterizer already groups the instances of a mesh by rotation, lift and sub-pixel phase
(:class:`~graylitho_cad.raster.zbuffer.Group`): instances of a group differ by whole pixels, so
their pixels are the same patch. When no two patches share a pixel, lie inside the canvas, and
each pixel's level depends on that pixel alone (no dither, no correction, no antialias), the mask
is exactly: every patch's levels where it stands, and the background level (the depth of no
solid) everywhere else. It is then written without rasterizing the canvas: each group's patch is
rendered once to gray levels and becomes a cell (its polygons the exact union of its pixels of
each level, on the pixel grid), placed at every instance by one AREF when the instances form a
full lattice, else one SREF each; the background is one set of polygons around the patches in
the top cell. Flattened, the file is the flat mask exactly (KLayout reads both the same).

A design that does not meet these conditions is written flat, with the reason in the sidecar.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..exposure.mask import depth_from_heights, gray_from_depth


class _ExactPatch:
    """A shape evaluated exactly in one piece (a closed-form solid or a boolean of them) as a
    group of one instance: its patch is the plan's own heights over its footprint, the same
    numbers a flat render writes there."""

    count = 1

    def __init__(self, placement, grid) -> None:
        (x_min, y_min), (x_max, y_max) = placement.footprint()
        eps = 1e-9
        j_lo = math.ceil((x_min - grid.x0) / grid.step - 0.5 - eps)
        j_hi = math.floor((x_max - grid.x0) / grid.step - 0.5 + eps)
        i_lo = math.ceil((grid.y_top - y_max) / grid.step - 0.5 - eps)
        i_hi = math.floor((grid.y_top - y_min) / grid.step - 0.5 + eps)
        self.placement, self.grid = placement, grid
        self.anchors = np.array([[i_lo, j_lo]], dtype=np.int64)
        self.i_lo, self.i_hi, self.j_lo, self.j_hi = 0, i_hi - i_lo, 0, j_hi - j_lo

    def full_patch(self) -> np.ndarray:
        from ..raster.zbuffer import Plan, Window

        (i0, j0), = self.anchors
        return Plan([self.placement], self.grid).heights(
            Window(int(i0), int(j0), self.i_hi + 1, self.j_hi + 1))


def _groups(plan) -> list:
    """The plan's groups, and each exactly evaluated shape as a group of one."""
    return [*plan.groups, *(_ExactPatch(p, plan.grid) for p, _ in plan.exact)]


@dataclass
class Unit:
    """One cell: a group's gray patch (row 0 at the top, as written) and where its instances'
    lower-left corners go, pixels from the canvas's lower-left corner."""

    gray: np.ndarray
    corners: np.ndarray  # (n, 2) int: column, row-from-bottom of each instance's lower-left
    depth: np.ndarray


def why_flat(prepared) -> str | None:
    """Why ``prepared`` cannot be written as cells (None if it can)."""
    recipe, plan = prepared.recipe, prepared.plan
    if recipe.antialias != 1:
        return "antialias averages sub-samples across patches"
    if recipe.dither != "none":
        return "dither makes each pixel's level depend on its neighbours"
    if recipe.correction:
        return "correction makes each pixel's level depend on its neighbours"
    if plan.regional:
        return "a boolean is evaluated over the canvas, not per instance"
    groups = _groups(plan)
    if not groups:
        return "nothing is placed"
    patches: list[np.ndarray] = []
    rows, cols = recipe.canvas.shape
    for group in groups:
        m, n = group.anchors[:, 0], group.anchors[:, 1]
        r0, r1 = m + group.i_lo, m + group.i_hi
        c0, c1 = n + group.j_lo, n + group.j_hi
        if r0.min() < 0 or c0.min() < 0 or r1.max() >= rows or c1.max() >= cols:
            return "a shape crosses the canvas edge"
        patches.append(np.column_stack([r0, c0, r1, c1]))
    rects = np.concatenate(patches)
    if _overlapping(rects):
        return "two shapes' pixel patches overlap"
    return None


def _overlapping(rects: np.ndarray) -> bool:
    """Whether any two inclusive pixel rectangles [r0, c0, r1, c1] share a pixel (sweep by c0)."""
    order = np.argsort(rects[:, 1], kind="stable")
    r = rects[order]
    active: list[int] = []
    for k in range(len(r)):
        c0 = r[k, 1]
        active = [a for a in active if r[a, 3] >= c0]
        for a in active:
            if r[a, 0] <= r[k, 2] and r[k, 0] <= r[a, 2]:
                return True
        active.append(k)
    return False


def units(prepared, *, mirror: str) -> tuple[list[Unit], list[str]]:
    """The cells of ``prepared`` (one per group) as written after ``mirror``, and the warnings
    of mapping their depths to levels."""
    import warnings as warnings_module

    recipe, calibration, model = prepared.recipe, prepared.calibration, prepared.model
    rows, cols = recipe.canvas.shape
    out, caught_all = [], []
    for group in _groups(prepared.plan):
        heights = group.full_patch()
        depth = depth_from_heights(heights, max_depth=recipe.max_depth, polarity=recipe.polarity)
        with warnings_module.catch_warnings(record=True) as caught:
            warnings_module.simplefilter("always")
            gray = gray_from_depth(depth, calibration, tone=recipe.tone,
                                   response=model.response if model is not None else None)
        caught_all += [str(w.message) for w in caught]
        h, w = gray.shape
        top = group.anchors[:, 0] + group.i_lo  # row of each patch's top, image rows
        left = group.anchors[:, 1] + group.j_lo
        if mirror == "x":
            gray, left = gray[:, ::-1], cols - (left + w)
        elif mirror == "y":
            gray, top = gray[::-1], rows - (top + h)
        corners = np.column_stack([left, rows - (top + h)])
        out.append(Unit(np.ascontiguousarray(gray), corners, depth))
    return out, sorted(set(caught_all))


def background_level(prepared) -> int:
    """The level of a pixel with no solid above it."""
    recipe = prepared.recipe
    depth = depth_from_heights(np.zeros((1, 1)), max_depth=recipe.max_depth,
                               polarity=recipe.polarity)
    model = prepared.model
    return int(gray_from_depth(depth, prepared.calibration, tone=recipe.tone,
                               response=model.response if model is not None else None)[0, 0])


def _lattice(corners: np.ndarray):
    """(origin, columns, rows, column step, row step) when the corners are a full lattice."""
    xs, ys = np.unique(corners[:, 0]), np.unique(corners[:, 1])
    if len(xs) * len(ys) != len(corners) or len(corners) < 2:
        return None
    dx = np.diff(xs)
    dy = np.diff(ys)
    if (len(dx) and np.any(dx != dx[0])) or (len(dy) and np.any(dy != dy[0])):
        return None
    return (int(xs[0]), int(ys[0])), len(xs), len(ys), int(dx[0]) if len(dx) else 0, \
        int(dy[0]) if len(dy) else 0


def _rects(cells: list[Unit]) -> np.ndarray:
    """Inclusive [y0, x0, y1, x1] pixel rectangles of every instance of every cell."""
    out = [np.column_stack([u.corners[:, 1], u.corners[:, 0],
                            u.corners[:, 1] + u.gray.shape[0] - 1,
                            u.corners[:, 0] + u.gray.shape[1] - 1]) for u in cells]
    return np.concatenate(out) if out else np.zeros((0, 4), np.int64)


def pad_to_lattice(cells: list[Unit], background: int, rows: int, cols: int) -> None:
    """Grow each cell placed on a lattice to the whole lattice step, filled with the background
    level, where the grown tiles still overlap nothing and stay on the canvas: the background
    between the instances is then in the cell, written once, not around each instance."""
    for unit in cells:
        lattice = _lattice(unit.corners)
        if lattice is None:
            continue
        _, ncol, nrow, dx, dy = lattice
        h, w = unit.gray.shape
        tw, th = (dx if ncol > 1 else w), (dy if nrow > 1 else h)
        if (tw, th) == (w, h) or tw < w or th < h:
            continue
        shift = _tile_shift(unit.corners, (w, h), (tw, th), (cols, rows))
        if shift is None:
            continue
        ox, oy = shift
        old, old_corners = unit.gray, unit.corners
        grown = np.full((th, tw), background, dtype=old.dtype)
        grown[th - h - oy:th - oy, ox:ox + w] = old  # the patch ox, oy px into the tile
        unit.gray, unit.corners = grown, old_corners - np.array([ox, oy])
        if _overlapping(_rects(cells)):
            unit.gray, unit.corners = old, old_corners


def _tile_shift(corners: np.ndarray, patch: tuple[int, int], tile: tuple[int, int],
                canvas: tuple[int, int]) -> tuple[int, int] | None:
    """Where a patch of ``patch`` (w, h) px sits in its grown ``tile``: the (x, y) px from the
    tile's lower-left corner, the patch centred when the tiles then stay on the canvas, else
    as near the centre as they do; None if no place keeps them all on it."""
    shift = []
    for axis in (0, 1):
        size, span, bound = patch[axis], tile[axis], canvas[axis]
        low = int(corners[:, axis].max()) + span - bound  # the least shift on the canvas
        high = min(span - size, int(corners[:, axis].min()))  # the most
        if low > high:
            return None
        shift.append(min(max((span - size) // 2, max(low, 0)), high))
    return shift[0], shift[1]


def build_cells(library, prepared, *, name: str, rules=None) -> tuple:
    """Add ``prepared`` (a recipe that :func:`why_flat` accepts) to a gdstk ``library`` as a cell
    ``name`` of cells placed by AREF/SREF; returns the cell and what was written (cells, their
    instances and placements, polygons, split polygons, the layers, warnings)."""
    import gdstk

    from ..io.gds import WriterRules, fracture, layer_map, level_polygons, level_rectangles

    recipe = prepared.recipe
    pixel = recipe.canvas.pixel
    rows, cols = recipe.canvas.shape
    rules = rules or WriterRules()
    limit = rules.limit("gds")
    cells, warnings = units(prepared, mirror=recipe.mirror)
    background = background_level(prepared)
    pad_to_lattice(cells, background, rows, cols)
    levels_present = sorted({int(v) for u in cells for v in np.unique(u.gray)} | {background})
    table = layer_map(np.array([levels_present], dtype=np.uint16))
    top = library.new_cell(name)
    split: list = []
    described = []
    polygons_total = 0
    for index, unit in enumerate(cells):
        cell = library.new_cell(f"{name[:24]}_U{index}")
        lv, rects = level_rectangles(unit.gray)
        for level, layer in table.items():
            a, b = np.searchsorted(lv, [level, level + 1])
            splits: list = []
            polys = level_polygons(rects[a:b], rows=unit.gray.shape[0], pixel=pixel,
                                   layer=layer, max_vertices=limit, simple=rules.simple,
                                   splits=splits)
            cell.add(*polys)
            polygons_total += len(polys)
            split += [{"level": level, "cell": cell.name, **s} for s in splits]
        lattice = _lattice(unit.corners)
        if lattice is not None:
            (x, y), ncol, nrow, dx, dy = lattice
            top.add(gdstk.Reference(cell, (x * pixel, y * pixel), columns=ncol, rows=nrow,
                                    spacing=(dx * pixel, dy * pixel)))
            placed: dict[str, Any] = {"aref": [ncol, nrow], "spacing_um": [dx * pixel, dy * pixel]}
        else:
            for x, y in unit.corners.tolist():
                top.add(gdstk.Reference(cell, (x * pixel, y * pixel)))
            placed = {"sref": len(unit.corners)}
        described.append({"cell": cell.name, "instances": len(unit.corners),
                          "size_px": [int(unit.gray.shape[1]), int(unit.gray.shape[0])],
                          **placed})
    if background and background in table:
        # The background level everywhere outside the patches, in pixel units (y up).
        canvas = gdstk.rectangle((0, 0), (cols, rows))
        holes = [gdstk.rectangle((x, y), (x + u.gray.shape[1], y + u.gray.shape[0]))
                 for u in cells for x, y in u.corners.tolist()]
        around = gdstk.boolean(canvas, holes, "not", precision=1e-3, layer=table[background])
        for polygon in around:
            pieces = fracture(polygon, max_vertices=limit, simple=rules.simple)
            if len(pieces) > 1:
                (x0, y0), (x1, y1) = polygon.bounding_box()
                split.append({"level": background, "cell": top.name,
                              "vertices": len(polygon.points), "pieces": len(pieces),
                              "bbox_um": [x0 * pixel, y0 * pixel, x1 * pixel, y1 * pixel]})
            for piece in pieces:
                piece.scale(pixel)
                top.add(piece)
                polygons_total += 1
    return top, {"cell": top.name, "layers": table, "background_level": background,
                 "units": described, "instances": int(sum(len(u.corners) for u in cells)),
                 "polygons": polygons_total, "max_vertices": limit, "split": split,
                 "warnings": warnings}


def save_library(library, path: Path, tmp) -> None:
    """Write a gdstk library as OASIS (``path`` ending in ``.oas``) or GDSII into ``tmp``."""
    from ..io.gds import GDS_MAX_VERTICES, TIMESTAMP

    if Path(path).suffix.lower() == ".oas":
        library.write_oas(tmp)
    else:
        library.write_gds(tmp, max_points=GDS_MAX_VERTICES, timestamp=TIMESTAMP)


def new_library():
    import gdstk

    from ..io.gds import DATABASE_UNIT, USER_UNIT

    return gdstk.Library("graylitho-cad", unit=USER_UNIT, precision=DATABASE_UNIT)


def write_hierarchical(path: str | os.PathLike, prepared, *, rules=None, force: bool = False,
                       name: str | None = None) -> dict:
    """Write ``prepared`` (a recipe that :func:`why_flat` accepts) as a hierarchical GDSII
    (``.gds``) or OASIS (``.oas``) file, atomically; returns what :func:`build_cells` did, and
    the seconds it took."""
    from ..io.atomic import atomic_path
    from ..io.gds import DATABASE_UNIT, USER_UNIT

    start = time.perf_counter()
    library = new_library()
    _, info = build_cells(library, prepared, name=_safe(Path(name or path).stem) or "MASK",
                          rules=rules)
    with atomic_path(Path(path), force=force) as tmp:
        save_library(library, Path(path), tmp)
    return {**info, "seconds": round(time.perf_counter() - start, 3),
            "database_unit_m": DATABASE_UNIT, "user_unit_m": USER_UNIT}


def _safe(text: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9_?$]", "_", text)[:32]


def predicted_error(prepared, cells: list[Unit], background: int) -> dict:
    """The predicted depth error without blur over the canvas: each cell's pixels once per
    instance, the background's pixels (none of error beyond its level's) for the rest."""
    from ..exposure.forward.model import OFF_FRACTION

    recipe, model = prepared.recipe, prepared.model
    rows, cols = recipe.canvas.shape
    sq = off = 0.0
    largest = 0.0
    covered = 0
    for unit in cells:
        gray = unit.gray
        if recipe.mirror == "x":
            gray = gray[:, ::-1]
        elif recipe.mirror == "y":
            gray = gray[::-1]
        design = unit.depth
        diff = model.predict(gray, blur=False) - design
        n = len(unit.corners)
        sq += n * float(np.sum(diff ** 2))
        off += n * float(np.sum(np.abs(diff) > OFF_FRACTION * recipe.max_depth))
        largest = max(largest, float(np.abs(diff).max(initial=0.0)))
        covered += n * diff.size
    rest = rows * cols - covered
    base = depth_from_heights(np.zeros((1, 1)), max_depth=recipe.max_depth,
                              polarity=recipe.polarity)
    diff = float(model.predict(np.array([[background]]), blur=False)[0, 0] - base[0, 0])
    sq += rest * diff ** 2
    off += rest * (abs(diff) > OFF_FRACTION * recipe.max_depth)
    largest = max(largest, abs(diff))
    total = rows * cols
    return {"rms_um": round(float(np.sqrt(sq / total)), 6), "max_abs_um": round(largest, 6),
            "fraction_off": round(off / total, 6), "pixels": int(total)}


def write_cells(prepared, mask, *, rules=None, force: bool = False) -> dict:
    """Write a hierarchical GDSII or OASIS mask and its sidecar (see
    :func:`write_hierarchical`); returns the sidecar's content."""
    from ..io.commit import OutputSet
    from ..io.sidecar import write_sidecar
    from .outputs import layer_properties, write_layer_properties
    from .render_recipe import provenance, sidecar_path

    recipe = prepared.recipe
    with OutputSet(mask, sidecar=sidecar_path(mask), others=layer_properties(mask),
                   force=force) as out:
        info = write_hierarchical(out.part(mask), prepared, rules=rules, force=True,
                                  name=Path(mask).stem)
        levels = sorted(info["layers"])
        warnings = list(prepared.warnings) + info.pop("warnings")
        payload = provenance(recipe, mask, gray_range=(min(levels, default=0),
                                                       max(levels, default=0)),
                             warnings=warnings, hashed=out.part(mask))
        payload["image"]["layout"] = "hierarchical: one cell per distinct unit, AREF/SREF"
        payload["calibration"] = prepared.calibration.describe()
        payload["polarity"] = recipe.polarity
        cells, _ = units(prepared, mirror=recipe.mirror)
        payload["prediction"] = {"without_blur": predicted_error(prepared, cells,
                                                                 info["background_level"]),
                                 "with_blur": None}
        key = "oasis" if Path(mask).suffix.lower() == ".oas" else "gds"
        split = info["split"]
        payload[key] = {
            "layers": {str(k): v for k, v in info["layers"].items()}, "datatype": 0,
            "database_unit_um": 0.001, "user_unit_um": 1.0,
            "hierarchy": {"top": info["cell"], "cells": info["units"],
                          "instances": info["instances"],
                          "background_level": info["background_level"]},
            "polygons": info["polygons"], "max_vertices": info["max_vertices"],
            "split": {"polygons": len(split), "pieces": sum(s["pieces"] for s in split),
                      "along": "pixel grid lines", "each": split},
            "origin": "lower-left corner of the image, x right, y up, µm"}
        write_layer_properties(out, mask, info["layers"], prepared.calibration, payload)
        write_sidecar(out.part(sidecar_path(mask)), payload, force=True)
    return payload
