"""A recipe, rendered: scene -> height map -> depth -> gray, with timings and warnings."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .calibration import Calibration, load_calibration
from .errors import CanvasError
from .mask import check_heights, depth_from_heights, gray_from_depth
from .raster import Canvas, block_mean, rasterize
from .recipe import Recipe
from .scene import Scene


@dataclass
class Rendering:
    """Everything a render produced, on the canvas grid (row 0 at the top, before ``mirror``)."""

    recipe: Recipe
    scene: Scene
    calibration: Calibration
    heights: np.ndarray
    depth: np.ndarray
    gray: np.ndarray
    warnings: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)


def check_canvas(scene: Scene, canvas: Canvas) -> list[str]:
    """Refuse a shape entirely outside the canvas; return a warning for each one clipped."""
    warnings = []
    for item in scene.items:
        (xmin, ymin), (xmax, ymax) = item.footprint()
        if xmax <= 0 or ymax <= 0 or xmin >= canvas.width or ymin >= canvas.height:
            raise CanvasError(f"{item.label}: the shape lies entirely outside the "
                              f"{canvas.width:g} x {canvas.height:g} µm canvas (its footprint "
                              f"spans x {xmin:.4g}..{xmax:.4g}, y {ymin:.4g}..{ymax:.4g} µm)")
        tol = 1e-9 * max(canvas.width, canvas.height)
        if xmin < -tol or ymin < -tol or xmax > canvas.width + tol or ymax > canvas.height + tol:
            warnings.append(f"{item.label} crosses the canvas edge and is clipped")
    return warnings


def calibration_for(recipe: Recipe) -> Calibration:
    """The calibration a recipe names, at its bit depth."""
    base = recipe.source.parent if recipe.source else None
    return load_calibration(recipe.calibration, max_depth=recipe.max_depth, g_max=recipe.g_max,
                            base_dir=base)


def render(recipe: Recipe, *, calibration: Calibration | None = None) -> Rendering:
    """Render a recipe to heights, depth and gray levels.

    Parameters
    ----------
    recipe : Recipe
    calibration : Calibration, optional
        Overrides the recipe's ``calibration``.
    """
    timings: dict[str, float] = {}
    start = time.perf_counter()
    calibration = calibration or calibration_for(recipe)
    scene = Scene.build(recipe.shapes, tolerance=recipe.tolerance)
    timings["build+tessellate"] = time.perf_counter() - start
    check_heights(scene.items, max_depth=recipe.max_depth)
    warnings = check_canvas(scene, recipe.canvas)
    start = time.perf_counter()
    n = recipe.antialias
    heights = block_mean(rasterize(scene.placements, recipe.canvas.grid(subsamples=n)), n)
    timings["rasterize"] = time.perf_counter() - start
    start = time.perf_counter()
    depth = depth_from_heights(heights, max_depth=recipe.max_depth, polarity=recipe.polarity)
    gray = gray_from_depth(depth, calibration, tone=recipe.tone,
                           dither=None if recipe.dither == "none" else recipe.dither)
    timings["calibrate"] = time.perf_counter() - start
    return Rendering(recipe=recipe, scene=scene, calibration=calibration, heights=heights,
                     depth=depth, gray=gray, warnings=warnings, timings=timings)


def sidecar_path(mask: str | Path) -> Path:
    """Where the provenance JSON of a mask goes: beside it, ``.json``."""
    return Path(mask).with_suffix(".json")
