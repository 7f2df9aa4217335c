"""A recipe, rendered: scene -> height map -> depth -> gray, with timings and warnings."""

from __future__ import annotations

import time
import warnings as warnings_module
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
                            levels=recipe.levels, clip=recipe.clip, base_dir=base)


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
    timings.update(scene.timings)
    timings["scene"] = time.perf_counter() - start
    check_heights(scene.items, max_depth=recipe.max_depth)
    warnings = check_canvas(scene, recipe.canvas)
    start = time.perf_counter()
    n = recipe.antialias
    heights = block_mean(rasterize(scene.placements, recipe.canvas.grid(subsamples=n)), n)
    timings["rasterize"] = time.perf_counter() - start
    start = time.perf_counter()
    depth = depth_from_heights(heights, max_depth=recipe.max_depth, polarity=recipe.polarity)
    with warnings_module.catch_warnings(record=True) as caught:
        warnings_module.simplefilter("always")
        gray = gray_from_depth(depth, calibration, tone=recipe.tone,
                               dither=None if recipe.dither == "none" else recipe.dither)
    warnings += [str(w.message) for w in caught]
    timings["calibrate"] = time.perf_counter() - start
    return Rendering(recipe=recipe, scene=scene, calibration=calibration, heights=heights,
                     depth=depth, gray=gray, warnings=warnings, timings=timings)


def sidecar_path(mask: str | Path) -> Path:
    """Where the provenance JSON of a mask goes: beside it, ``.json``."""
    return Path(mask).with_suffix(".json")


def check_outputs(mask: str | Path, *, depth=None, preview=None, force: bool = False) -> None:
    """Refuse, before any work, outputs that exist (without ``force``), clash or have an unknown
    format."""
    from .errors import UsageError
    from .io.atomic import check_writable
    from .io.mask_file import mask_format

    mask_format(mask)
    outputs = [Path(mask), sidecar_path(mask)] + [Path(p) for p in (depth, preview) if p]
    if len({p.resolve() for p in outputs}) != len(outputs):
        raise UsageError("the mask, its sidecar (.json), the depth map and the preview must "
                         "be different files")
    for path in outputs:
        check_writable(path, force=force)


def write_outputs(rendering: Rendering, mask: str | Path, *, depth=None, preview=None,
                  force: bool = False) -> dict:
    """Write the mask (mirrored as the recipe asks), its sidecar JSON and, if asked, the depth
    map (float32 µm, before mirroring) and a PNG preview. Return the sidecar's content."""
    from . import __version__
    from .io.mask_file import write_mask
    from .io.preview import write_preview
    from .io.sidecar import file_sha256, write_sidecar
    from .io.tiff import write_tiff
    from .mask import mirrored

    check_outputs(mask, depth=depth, preview=preview, force=force)
    recipe, calibration = rendering.recipe, rendering.calibration
    pixel = recipe.canvas.pixel
    written = mirrored(rendering.gray, recipe.mirror)
    write_mask(mask, written, pixel=pixel, force=force)
    if depth:
        write_tiff(depth, rendering.depth.astype(np.float32), pixel=pixel, force=force)
    if preview:
        name = recipe.source.name if recipe.source else "recipe"
        write_preview(preview, rendering.gray, pixel=pixel, force=force,
                      g_max=calibration.g_max, level_table=calibration.level_table(),
                      title=f"{name}: {recipe.polarity}, max_depth {recipe.max_depth:g} um, "
                            f"mirror {recipe.mirror} (preview shows the unmirrored design)")
    rows, cols = written.shape
    payload = {
        "graylitho_cad": __version__,
        "recipe_file": recipe.source.name if recipe.source else None,
        "recipe": recipe.raw,
        "resolved": recipe.resolved(),
        "calibration": calibration.describe(),
        "image": {"file": Path(mask).name, "sha256": file_sha256(mask), "rows": rows,
                  "cols": cols, "bits": written.dtype.itemsize * 8, "pixel_um": pixel,
                  "gray_min": int(written.min()), "gray_max": int(written.max())},
        "orientation": {"row0": "top (largest y)", "col0": "left (x = 0)",
                        "sample": "pixel centres: x = (c + 0.5) p, y = H - (r + 0.5) p",
                        "mirror": recipe.mirror, "antialias": recipe.antialias},
        "polarity": recipe.polarity,
        "tone": recipe.tone,
        "depth_file": Path(depth).name if depth else None,
        "preview_file": Path(preview).name if preview else None,
        "scene": {"shapes": len(rendering.scene.items),
                  "unique_meshes": rendering.scene.unique_meshes(),
                  "triangles": sum(i.triangle_count() for i in rendering.scene.items),
                  "tolerance_um": recipe.tolerance},
        "warnings": rendering.warnings,
    }
    write_sidecar(sidecar_path(mask), payload, force=force)
    return payload
