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
    from ..pipeline.located import calibration_located
    from ..pipeline.render_recipe import check_outputs
    from ..design.budget import check_scheduler, check_tile
    from ..design.recipe import load_recipe

    if args.workers < 1:
        raise UsageError(f"--workers {args.workers} must be >= 1")
    if args.scheduler is not None:
        check_scheduler(args.scheduler)
    if args.tile is not None:
        check_tile(args.tile)
    check_outputs(args.output, depth=args.depth, preview=args.preview, force=args.force)
    recipe = load_recipe(args.recipe)
    with calibration_located(recipe):
        return _render(args, recipe)


def _render(args: argparse.Namespace, recipe) -> int:
    from ..pipeline.render_recipe import render, render_tiled, streams, write_outputs

    options = {"workers": args.workers, "scheduler": args.scheduler, "cache": not args.no_cache}
    if streams(recipe, args.tile):
        sidecar = render_tiled(recipe, args.output, tile=args.tile, depth=args.depth,
                               preview=args.preview, force=args.force,
                               progress=not args.quiet, **options)
        warnings = sidecar["warnings"]
    else:
        rendering = render(recipe, keep=("depth",) if args.depth else (), **options)
        warnings = rendering.warnings
        sidecar = write_outputs(rendering, args.output, depth=args.depth,
                                preview=args.preview, force=args.force)
    for warning in warnings:
        print(f"graylitho: warning: {warning}", file=sys.stderr)
    if not args.quiet:
        image = sidecar["image"]
        print(f"wrote {args.output}: {image['cols']} x {image['rows']} px at "
              f"{image['pixel_um']:g} µm, {image['bits']}-bit, gray {image['gray_min']}.."
              f"{image['gray_max']}, {recipe.polarity}, calibration "
              f"{sidecar['calibration'].get('name', recipe.calibration)}")
    return 0
