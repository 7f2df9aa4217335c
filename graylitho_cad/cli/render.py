"""The ``graylitho render`` command: a recipe to a mask and its sidecar (depth map, preview).

``register`` adds the subcommand to an argparse ``subparsers`` object; its handler returns the exit
status and raises a :class:`~graylitho_cad.errors.GrayLithoError` for bad input.
"""

from __future__ import annotations

import argparse
import sys


def register(commands) -> argparse.ArgumentParser:
    render = commands.add_parser("render", help="render a YAML recipe to a mask",
                                 description="Render a YAML recipe to a mask (TIFF by default; "
                                             ".png or .bmp by suffix) and a sidecar JSON.")
    render.add_argument("recipe", help="recipe YAML file")
    render.add_argument("-o", "--output", required=True, help="mask file (.tif, .png, .bmp)")
    render.add_argument("--depth", metavar="DEPTH.tif",
                        help="also write the depth map, float32 µm")
    render.add_argument("--preview", metavar="PREVIEW.png",
                        help="also write a PNG preview with scale and gray bars")
    render.add_argument("--predicted", metavar="PREDICTED.tif",
                        help="also write the predicted depth, float32 µm (with the psf's blur "
                             "when one is known)")
    render.add_argument("--psf", metavar="PSF",
                        help="point spread for the prediction and correction, e.g. "
                             "'gaussian 1.5 um' (overrides the recipe's psf)")
    render.add_argument("--correct", action="store_true",
                        help="proximity-correct the levels for the psf (as correction: true)")
    render.add_argument("--force", action="store_true", help="overwrite existing outputs")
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
    from ..errors import UsageError
    from ..pipeline.render_recipe import check_outputs, render, render_tiled, streams, write_outputs
    from ..design.recipe import load_recipe

    if args.workers < 1:
        raise UsageError(f"--workers {args.workers} must be >= 1")
    check_outputs(args.output, depth=args.depth, preview=args.preview, predicted=args.predicted,
                  force=args.force)
    recipe = load_recipe(args.recipe)
    options = {"workers": args.workers, "scheduler": args.scheduler, "cache": not args.no_cache,
               "psf": args.psf}
    if streams(recipe, args.tile):
        if args.correct or args.predicted:
            raise UsageError(f"{'--correct' if args.correct else '--predicted'} works on masks "
                             f"rendered in one piece; for a tiled mask run graylitho simulate "
                             f"on it")
        sidecar = render_tiled(recipe, args.output, tile=args.tile, depth=args.depth,
                               preview=args.preview, force=args.force,
                               progress=not args.quiet, **options)
        warnings = sidecar["warnings"]
    else:
        keep = tuple(k for k, v in (("depth", args.depth), ("predicted", args.predicted)) if v)
        rendering = render(recipe, keep=keep, correct=True if args.correct else None, **options)
        warnings = rendering.warnings
        sidecar = write_outputs(rendering, args.output, depth=args.depth,
                                preview=args.preview, predicted=args.predicted,
                                force=args.force)
    for warning in warnings:
        print(f"graylitho: warning: {warning}", file=sys.stderr)
    if not args.quiet:
        image = sidecar["image"]
        print(f"wrote {args.output}: {image['cols']} x {image['rows']} px at "
              f"{image['pixel_um']:g} µm, {image['bits']}-bit, gray {image['gray_min']}.."
              f"{image['gray_max']}, {recipe.polarity}, calibration "
              f"{sidecar['calibration'].get('name', recipe.calibration)}"
              + (" (ILLUSTRATIVE, not measured)" if sidecar["calibration"].get("illustrative")
                 else ""))
        print(prediction_line(sidecar.get("prediction")))
    return 0


def prediction_line(prediction: dict | None) -> str:
    """One line of the predicted depth error (and the correction's gain) for the terminal."""
    if not prediction:
        return "predicted: not computed"
    parts = []
    for key, what in (("without_blur", "as written"), ("with_blur", "with psf")):
        stats = prediction.get(key)
        if stats:
            parts.append(f"{what} RMS {stats['rms_um']:.3g} µm, max {stats['max_abs_um']:.3g} "
                         f"µm, {100 * stats['fraction_off']:.2g} % of pixels off by > 5 %")
    correction = prediction.get("correction")
    if correction:
        parts.append(f"corrected: RMS {correction['before']['rms_um']:.3g} -> "
                     f"{correction['after']['rms_um']:.3g} µm")
    return "predicted depth error: " + "; ".join(parts)
