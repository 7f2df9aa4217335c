"""Preparing a render: the scene built and checked, the calibration loaded, the forward model
and the rasterization plan made; and the one check of how a render may choose its levels."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from ..design.budget import check_raster_budget, check_shapes_budget
from ..design.canvas import Canvas
from ..design.recipe import Recipe
from ..errors import CalibrationError, CanvasError, UsageError
from ..exposure.calibration import Calibration, load_calibration
from ..exposure.forward import ForwardModel
from ..exposure.mask import check_heights
from ..exposure.psf import parse_psf
from ..geometry.cache import DiskCache
from ..geometry.scene import Scene
from ..raster.zbuffer import Plan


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


def calibration_for(recipe: Recipe, machine=None) -> Calibration:
    """The calibration a recipe names, at its bit depth (a curve measured against dose is
    converted through the machine's irradiance, time and gray response)."""
    base = recipe.source.parent if recipe.source else None
    dose = machine.dose() if machine is not None else None
    response = machine.response(recipe.g_max) if machine is not None else None
    return load_calibration(recipe.calibration, max_depth=recipe.max_depth, g_max=recipe.g_max,
                            levels=recipe.levels, clip=recipe.clip, base_dir=base, dose=dose,
                            response=response)


def forward_model_for(recipe: Recipe, calibration: Calibration, *, psf=None,
                      machine=None) -> ForwardModel:
    """The forward model of a recipe: its calibration, pixel, tone and point spread (``psf``
    given, e.g. on the command line; else the recipe's; else the machine profile's), with the
    machine's gray response when it states one."""
    base = recipe.source.parent if recipe.source else None
    spec, where = (recipe.psf, recipe.psf_where) if psf is None else (psf, "psf")
    parsed = None if spec is None else parse_psf(spec, where=where, base_dir=base)
    if parsed is None and machine is not None:
        parsed = machine.psf()
        if parsed is not None:  # too wide for this pixel: say which profile states it
            try:
                parsed.radius_px(recipe.canvas.pixel)
            except CalibrationError as error:
                from ..errors import MachineError

                raise MachineError(f"{Path(machine.file).name}: {machine.label('psf')}: "
                                   f"{error}") from None
    response = machine.response(calibration.g_max) if machine is not None else None
    tone = recipe.tone
    if calibration.direction == "falling":
        if tone == "negative":
            raise CalibrationError(f"calibration {recipe.calibration!r} falls with exposure: it "
                                   f"already describes a negative resist; drop tone: negative")
        tone = "positive"  # the curve itself maps levels to depths
    return ForwardModel(calibration, recipe.canvas.pixel, psf=parsed, response=response,
                        tone=tone)


@dataclass
class Prepared:
    """A recipe ready to rasterize: its scene checked, its calibration loaded, its plan made."""

    recipe: Recipe
    scene: Scene
    calibration: Calibration
    plan: Plan
    warnings: list[str]
    timings: dict[str, float]
    model: ForwardModel


CORRECTION_NEEDS_PSF = ("correction needs a psf: give psf: in the recipe (e.g. psf: gaussian "
                        "1.5 um) or psf=")


def prepare(recipe: Recipe, *, calibration: Calibration | None = None,
            cache: bool | DiskCache = True, psf=None, machine=None, correct: bool | None = None,
            exact: bool = True) -> Prepared:
    """Build and check the scene of ``recipe`` and plan its rasterization.

    Parameters
    ----------
    recipe : Recipe
    calibration : Calibration, optional
        Overrides the recipe's ``calibration``.
    cache : bool or DiskCache
        Reuse tessellations from this on-disk cache (True: the one the environment names; see
        :mod:`graylitho_cad.geometry.cache`).
    psf : str or mapping, optional
        Overrides the recipe's ``psf`` (see :func:`graylitho_cad.exposure.psf.parse_psf`).
    machine : MachineProfile, optional
        Overrides the recipe's ``machine`` (its gray response and point spread feed the
        prediction).
    correct : bool, optional
        The render will be corrected (the recipe's ``correction`` by default): a missing psf is
        refused here, before the scene is built.
    exact : bool
        Evaluate library shapes exactly from their closed forms (the default); False renders
        every shape from triangles.
    """
    timings: dict[str, float] = {}
    start = time.perf_counter()
    check_shapes_budget(recipe.shapes, max_depth=recipe.max_depth, tolerance=recipe.tolerance,
                        where=str(recipe.source or "recipe"))
    check_raster_budget(recipe.shapes, step=recipe.canvas.pixel / recipe.antialias,
                        tolerance=recipe.tolerance, exact=exact)
    if machine is None and recipe.machine:  # a bad profile fails here, naming its line
        from ..machines.profile import load_machine

        machine = load_machine(recipe.machine, where=recipe.machine_where,
                               base_dir=recipe.source.parent if recipe.source else None)
    calibration = calibration or calibration_for(recipe, machine)
    model = forward_model_for(recipe, calibration, psf=psf, machine=machine)
    if (recipe.correction if correct is None else correct) and model.psf is None:
        raise UsageError(CORRECTION_NEEDS_PSF)
    scene = Scene.build(recipe.shapes, tolerance=recipe.tolerance, cache=cache, exact=exact)
    timings.update(scene.timings)
    timings["scene"] = time.perf_counter() - start
    check_heights(scene.items, max_depth=recipe.max_depth)
    warnings = check_canvas(scene, recipe.canvas)
    start = time.perf_counter()
    plan = Plan(scene.placements, recipe.canvas.grid(subsamples=recipe.antialias))
    timings["plan"] = time.perf_counter() - start
    return Prepared(recipe, scene, calibration, plan, warnings, timings, model)


def check_levels(recipe: Recipe, *, correct: bool, tiled: bool,
                 model: ForwardModel | None = None) -> list[str]:
    """Refuse what the way a render chooses its levels cannot do, and warn of what it cannot
    do well: error diffusion and correction need the whole mask (``tiled`` refuses both, before
    anything is prepared), correction needs a psf and chooses every level itself (no dither),
    and both add the exposures of different levels through the machine's gray response, which
    should be measured. Returns the warnings."""
    if tiled:
        if recipe.dither != "none":
            raise UsageError("dither: floyd-steinberg diffuses error across the whole image and "
                             "cannot be rendered tile by tile; render in one piece (without "
                             "tiles)")
        if correct:
            raise UsageError("correction optimises the whole mask at once and is not streamed "
                             "tile by tile; render in one piece (without tiles) or without "
                             "correction")
        return []
    if correct and (model is None or model.psf is None):
        raise UsageError(CORRECTION_NEEDS_PSF)
    if correct and recipe.dither != "none":
        raise UsageError("correction chooses every level itself; drop dither or correction")
    if (correct or recipe.dither != "none") and model is not None \
            and model.gray_response.table is None:
        what = "correction" if correct else "error diffusion"
        return [f"the machine's gray response is not measured (exposure taken as linear in "
                f"gray, e = g / {model.calibration.g_max}), yet {what} adds the exposures of "
                f"different levels through it; give a machine profile whose response: table "
                f"was measured"]
    return []
