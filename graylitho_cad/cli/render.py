"""The ``graylitho render`` command: a recipe to a mask and its sidecar (depth map, preview).

``register`` adds the subcommand to an argparse ``subparsers`` object; its handler returns the exit
status and raises a :class:`~graylitho_cad.errors.GrayLithoError` for bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .render_common import (
    disk_cache,
    load_for,
    prediction_line,
    psf_argument,
    split_line,
)


def register(commands) -> argparse.ArgumentParser:
    render = commands.add_parser("render", help="render a YAML recipe to a mask",
                                 description="Render a YAML recipe to a mask (TIFF by default; "
                                             ".png, .bmp, .gds, .oas or .dxf by suffix) and a "
                                             "sidecar JSON.")
    render.add_argument("recipe", nargs="+",
                        help="recipe YAML file; several render in one process into the folder -o")
    render.add_argument("-o", "--output", required=True,
                        help="mask file (.tif, .png, .bmp, .gds, .oas, .dxf), or with several "
                             "recipes a folder (FOLDER/STEM.tif each)")
    render.add_argument("--depth", metavar="DEPTH.tif",
                        help="also write the depth map, float32 µm")
    render.add_argument("--preview", metavar="PREVIEW.png",
                        help="also write a PNG preview: depth in false colour, depth and "
                             "scale bars")
    render.add_argument("--preview-region", metavar="X0,Y0,X1,Y1",
                        help="show only this rectangle of the design in the preview, µm, at "
                             "native resolution")
    render.add_argument("--predicted", metavar="PREDICTED.tif",
                        help="also write the predicted depth, float32 µm (with the psf's blur "
                             "when one is known)")
    render.add_argument("--psf", metavar="PSF", type=psf_argument,
                        help="point spread for the prediction and correction: 'gaussian 1.5 "
                             "um', a mapping as in a recipe ('{kind: sum, terms: [...]}') or a "
                             "YAML file of one (overrides the recipe's psf)")
    render.add_argument("--correct", action="store_true",
                        help="proximity-correct the levels for the psf (as correction: true)")
    render.add_argument("--relief", metavar="RELIEF.stl|.glb",
                        help="also write the designed relief as a closed 3D mesh for viewers")
    render.add_argument("--predicted-relief", metavar="RELIEF.stl|.glb",
                        help="also write the predicted relief (with the psf's blur) as a mesh")
    render.add_argument("--force", action="store_true", help="overwrite existing outputs")
    render.add_argument("--machine", metavar="NAME|PROFILE.yaml",
                        help="check the mask against a machine profile before writing (and "
                             "split it into exposure fields if larger than the frame); "
                             "overrides the recipe's machine:")
    render.add_argument("--hierarchy", action="store_true",
                        help="GDSII/OASIS: one cell per distinct unit of arrays, placed by "
                             "AREF/SREF, without rasterizing the canvas, or refuse with the "
                             "reason (the default whenever the design allows it)")
    render.add_argument("--flat", action="store_true",
                        help="GDSII/OASIS: write every polygon in one cell, not arrays as "
                             "cells placed by AREF/SREF")
    render.add_argument("--halftone", choices=("dots", "diffusion"),
                        help="write a binary photomask for a mask aligner: each level's exposure "
                             "becomes the open fraction of its cell (dots) or an error-diffused "
                             "grid (diffusion); -o .tif (1-bit), .gds or .dxf")
    render.add_argument("--cell", metavar="LENGTH",
                        help="halftone dots: side of each cell, on the mask (e.g. 2um)")
    render.add_argument("--min-feature", metavar="LENGTH",
                        help="halftone: smallest opening and chrome line the mask shop writes, "
                             "on the mask (e.g. 0.8um; else the machine profile's)")
    render.add_argument("--address", metavar="LENGTH",
                        help="halftone: the mask's writing grid, on the mask (default a quarter "
                             "of the design pixel times the reduction; else the profile's)")
    render.add_argument("--profile", nargs=2, metavar=("X0,Y0,X1,Y1", "PLOT.png"),
                        help="also plot a cross-section of the design depth (and the predicted "
                             "depth) along the line from (X0, Y0) to (X1, Y1), µm")
    render.add_argument("--tile", type=int, metavar="N",
                        help="render tile by tile into a tiled BigTIFF with N x N px tiles "
                             "(multiple of 16; automatic, 1024, above 64 Mpx)")
    render.add_argument("--workers", type=int, default=1, metavar="N",
                        help="worker processes (default 1); the output does not depend on it")
    render.add_argument("--scheduler", metavar="ADDRESS",
                        help="render tiles on a Dask distributed cluster (tcp://host:8786)")
    render.add_argument("--no-cache", action="store_true",
                        help="neither read nor write the tessellation cache")
    render.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    render.set_defaults(func=render_command)
    return render


def render_command(args: argparse.Namespace) -> int:
    from ..design.budget import check_scheduler, check_tile
    from ..errors import UsageError
    from ..pipeline.located import calibration_located
    from ..pipeline.render_recipe import check_outputs

    if args.workers < 1:
        raise UsageError(f"--workers {args.workers} must be >= 1")
    if args.scheduler is not None:
        check_scheduler(args.scheduler)
    if args.tile is not None:
        check_tile(args.tile)
    if not isinstance(args.recipe, str):
        from .resident import is_batch, render_batch

        if is_batch(args.recipe, args.output):
            return render_batch(args, render_command)
        args = argparse.Namespace(**{**vars(args), "recipe": args.recipe[0]})
    args.preview_region = _preview_region(args)
    if args.halftone is None and (args.cell or args.min_feature or args.address):
        raise UsageError("--cell, --min-feature and --address describe a halftone mask; give "
                         "--halftone dots or --halftone diffusion")
    from .render_kinds import (
        halftone_render,
        hierarchical_render,
        is_wafer,
        needs_raster,
        wafer_render,
    )

    if is_wafer(args.recipe):
        return wafer_render(args)
    if args.halftone is not None:
        return halftone_render(args)
    vector = Path(args.output).suffix.lower() in (".gds", ".oas")
    if args.flat and (args.hierarchy or not vector):
        raise UsageError("--flat writes a GDSII or OASIS mask in one cell: give -o MASK.gds or "
                         "MASK.oas, without --hierarchy")
    prepared = None
    if vector and not args.profile:
        from ..pipeline.render_recipe import streams

        recipe = load_for(args)
        if args.hierarchy or streams(recipe, args.tile):
            with calibration_located(recipe):
                return hierarchical_render(args, recipe)
        if not args.flat and not needs_raster(args) and not (
                args.machine or recipe.machine or recipe.fields):
            with calibration_located(recipe):
                done, prepared = hierarchical_render(args, recipe, strict=False)
            if done is not None:
                return done
    elif args.hierarchy:
        raise UsageError("--hierarchy writes GDSII or OASIS: give -o MASK.gds or MASK.oas")
    if args.machine or args.profile:
        return _machine_render(args)
    check_outputs(args.output, depth=args.depth, preview=args.preview, predicted=args.predicted,
                  force=args.force)
    reliefs = _check_reliefs(args)
    recipe = load_for(args)
    check_write_size(args, recipe)
    with calibration_located(recipe):
        if recipe.machine or recipe.fields:
            return _machine_render(args, recipe)
        return _render(args, recipe, reliefs, prepared=prepared)


#: Outputs larger than this (bytes) are announced, with their size, before any work.
ANNOUNCED_BYTES = 1 << 30


def check_write_size(args: argparse.Namespace, recipe) -> None:
    """Say, before a long render starts, how many bytes its mask and maps will take when that
    is more than :data:`ANNOUNCED_BYTES`, and refuse when the output folder's disk has not that
    much free (the way around: free space, or write elsewhere)."""
    import shutil
    import sys

    from ..errors import UsageError

    rows, cols = recipe.canvas.shape
    pixels = rows * cols
    need = pixels * (2 if recipe.g_max > 255 else 1) + 4 * pixels * sum(
        1 for p in (args.depth, args.predicted) if p)
    if need <= ANNOUNCED_BYTES:
        return
    folder = Path(args.output).resolve().parent
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        free = None
    if free is not None and need > free:
        raise UsageError(f"the {cols:,} x {rows:,} px outputs take about {need / 1e9:.3g} GB "
                         f"but the disk of {folder} has {free / 1e9:.3g} GB free: free space, "
                         f"write them elsewhere, or use a coarser pixel")
    print(f"render: {cols:,} x {rows:,} px: writing about {need / 1e9:.3g} GB"
          + (f" ({free / 1e9:.3g} GB free)" if free is not None else ""), file=sys.stderr,
          flush=True)


def _check_reliefs(args: argparse.Namespace) -> list:
    """The relief meshes asked for, their formats and paths checked before any work."""
    reliefs = [r for r in (args.relief, args.predicted_relief) if r]
    if reliefs:
        from ..io.atomic import check_outputs_writable
        from ..io.relief import relief_format

        for relief in reliefs:
            relief_format(relief)
        check_outputs_writable([args.output, *reliefs], force=args.force,
                               names="the mask and the reliefs")
    return reliefs


def _preview_region(args: argparse.Namespace):
    """``--preview-region`` as (x0, y0, x1, y1), µm; it needs ``--preview``."""
    text = getattr(args, "preview_region", None)
    if text is None or isinstance(text, tuple):
        return text
    from ..errors import UsageError
    from ..measure.profile import parse_line

    if not args.preview:
        raise UsageError("--preview-region frames the preview: give --preview PREVIEW.png")
    return tuple(parse_line(text, option="--preview-region").as_list())


def _check_region(recipe, region) -> None:
    """Refuse a preview region that holds no pixel of the canvas, before any work."""
    if region is None:
        return
    from ..errors import UsageError
    from ..io.preview import region_window

    try:
        region_window(region, pixel=recipe.canvas.pixel, shape=recipe.canvas.shape)
    except ValueError as error:
        raise UsageError(f"--preview-region: {error}") from None


def _render(args: argparse.Namespace, recipe, reliefs: list, *, prepared=None) -> int:
    """A render in memory (or tile by tile); ``prepared`` is the recipe already prepared when
    it was found not to be writable as cells."""
    from ..errors import UsageError
    from ..pipeline.render_recipe import render, render_prepared, render_tiled, streams

    options = {"workers": args.workers, "scheduler": args.scheduler, "cache": disk_cache(args),
               "psf": args.psf}
    _check_region(recipe, args.preview_region)
    if streams(recipe, args.tile):
        if args.preview_region:
            raise UsageError("--preview-region frames a preview rendered in memory; a tiled "
                             "render's preview samples the whole canvas")
        if args.correct or args.predicted:
            raise UsageError(f"{'--correct' if args.correct else '--predicted'} works on masks "
                             f"rendered in one piece; for a tiled mask run graylitho simulate "
                             f"on it")
        if reliefs:
            raise UsageError("--relief needs the whole depth map at once; it is not written "
                             "by a tiled render")
        sidecar = render_tiled(recipe, args.output, tile=args.tile, depth=args.depth,
                               preview=args.preview, force=args.force,
                               progress=not args.quiet, **options)
        warnings = list(sidecar.warnings)
    else:
        keep = tuple(k for k, v in (("depth", True),  # for the levels' warning too
                                    ("predicted", args.predicted or args.predicted_relief
                                     or ((args.correct or recipe.correction)
                                         and args.preview))) if v)
        if prepared is not None:  # the recipe's own correction, psf and cache, as render()
            rendering = render_prepared(prepared, workers=args.workers,
                                        scheduler=args.scheduler, keep=keep)
        else:
            rendering = render(recipe, keep=keep, correct=True if args.correct else None,
                               **options)
        warnings = rendering.warnings
        sidecar = rendering.write(args.output, depth=args.depth, preview=args.preview,
                                  predicted=args.predicted, relief=args.relief,
                                  predicted_relief=args.predicted_relief,
                                  preview_region=args.preview_region, force=args.force)
        warnings = [*warnings, *_levels_warning(rendering)]
    for warning in warnings:
        print(f"graylitho: warning: {warning}", file=sys.stderr)
    if not args.quiet:
        image, calibration = sidecar.image, sidecar.calibration or {}
        print(f"wrote {args.output}: {image.cols} x {image.rows} px at "
              f"{image.pixel:g} µm, {image.bits}-bit, gray {image.gray_min}.."
              f"{image.gray_max}, {recipe.polarity}, calibration "
              f"{calibration.get('name', recipe.calibration)}"
              + (" (ILLUSTRATIVE, not measured)" if calibration.get("illustrative") else ""))
        print(prediction_line(sidecar.prediction))
        split = split_line(sidecar)
        if split:
            print(split)
    return 0


def _levels_warning(rendering) -> list[str]:
    """The warning of a structure that needs more levels than its mask uses (see
    :mod:`~graylitho_cad.exposure.quantisation`), as a list of none or one."""
    from ..exposure.quantisation import level_depths, optical_shapes, quantisation_warning

    if rendering.depth is None or rendering.gray.dtype == bool:
        return []
    cal = rendering.calibration
    warning = quantisation_warning(rendering.depth, rendering.gray, level_depths(cal),
                                   optics=optical_shapes(rendering.recipe.shapes),
                                   calibration=getattr(cal, "name", None) or "the calibration")
    return [warning] if warning else []


def _machine_render(args: argparse.Namespace, recipe=None) -> int:
    """A render for a machine (pre-flight, exposure fields) or with a profile plot: in memory."""
    from ..errors import UsageError
    from ..measure.profile import parse_line
    from ..pipeline.machine_outputs import check_machine_outputs, machine_plan, render_fields

    line = tuple(parse_line(args.profile[0], option="--profile").as_list()) \
        if args.profile else None
    plot = args.profile[1] if args.profile else None
    recipe = recipe or load_for(args)
    if line is not None:  # before the render: a line off the canvas is a typo, not a plot
        from ..measure.profile import Line, check_inside

        check_inside(Line(*line), recipe.canvas.width, recipe.canvas.height,
                     where=recipe.source.name if recipe.source else "the recipe",
                     option="--profile")
    _check_region(recipe, args.preview_region)
    profile, grid = machine_plan(recipe, args.machine)
    if args.tile is not None:
        raise UsageError("--tile renders one tiled BigTIFF; a render for a machine or with "
                         "--profile is written in memory (leave --tile out)")
    check_machine_outputs(args.output, grid, depth=args.depth, preview=args.preview,
                          profile_plot=plot, force=args.force)
    if grid is not None and (args.predicted or args.correct):
        raise UsageError("--predicted and --correct work on one mask; a design split into "
                         "exposure fields is predicted field by field with graylitho simulate")
    if args.predicted:
        from ..pipeline.render_recipe import check_outputs

        check_outputs(args.output, predicted=args.predicted, force=args.force)
    keep = tuple(k for k, v in (("depth", args.depth or args.preview or plot),
                                ("predicted", args.predicted or plot
                                 or ((args.correct or recipe.correction) and args.preview
                                     and grid is None))) if v)
    result = render_fields(recipe, machine=profile, keep=keep, workers=args.workers,
                           scheduler=args.scheduler, cache=disk_cache(args), psf=args.psf,
                           correct=True if args.correct else None)
    rendering = result.rendering
    plot_png = _profile_plot(rendering, line, profile=profile) if plot else None
    sidecar = result.write(args.output, depth=args.depth, preview=args.preview,
                           predicted=args.predicted, preview_region=args.preview_region,
                           force=args.force,
                           extra={Path(plot): plot_png} if plot and plot_png else None)
    for warning in rendering.warnings:
        print(f"graylitho: warning: {warning}", file=sys.stderr)
    if not args.quiet:
        _machine_lines(args, sidecar, result, plot)
    return 0


def _machine_lines(args: argparse.Namespace, sidecar, result, plot) -> None:
    """What a render for a machine wrote, on stdout."""
    image, profile, grid = sidecar.image, result.machine, result.grid
    where = f" for {profile.name}" if profile is not None else ""
    if grid is not None:
        fields = sidecar["fields"]
        print(f"wrote {len(fields['files'])} exposure fields{where} ({fields['rows']} x "
              f"{fields['cols']} of {grid.frame[1]} x {grid.frame[0]} px, overlap "
              f"{fields['overlap_um']:g} µm; {len(fields['skipped_black'])} black fields "
              f"skipped) and {fields['manifest']}")
    else:
        print(f"wrote {args.output}{where}: {image.cols} x {image.rows} px at "
              f"{image.pixel:g} µm, {image.bits}-bit, gray {image.gray_min}.."
              f"{image.gray_max}")
    print(prediction_line(result.rendering.prediction))
    split = split_line(sidecar)
    if split:
        print(split)
    if plot:
        print(f"wrote {plot}")


def _profile_plot(rendering, line, *, profile=None) -> bytes:
    """The PNG of the design's cross-section along ``line`` and the predicted depth (with the
    machine's gray response and point spread when its profile states them)."""
    from ..exposure.forward.model import ForwardModel
    from ..io.preview import render_profile_plot

    recipe = rendering.recipe
    predicted = rendering.predicted
    if predicted is None:
        psf = profile.psf() if profile is not None else None
        response = profile.response(rendering.calibration.g_max) if profile is not None \
            else None
        predicted = ForwardModel(rendering.calibration, recipe.canvas.pixel, psf=psf,
                                 response=response, tone=recipe.tone).predict(rendering.gray)
    return render_profile_plot(rendering.depth, line=line, pixel=recipe.canvas.pixel,
                               max_depth=recipe.max_depth, predicted=predicted,
                               title=f"{recipe.source.name if recipe.source else 'recipe'}: "
                                     f"cross-section")
