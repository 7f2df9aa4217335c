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
                                             ".png, .bmp or .gds by suffix) and a sidecar JSON.")
    render.add_argument("recipe", help="recipe YAML file")
    render.add_argument("-o", "--output", required=True, help="mask file (.tif, .png, .bmp, .gds)")
    render.add_argument("--depth", metavar="DEPTH.tif",
                        help="also write the depth map, float32 µm")
    render.add_argument("--preview", metavar="PREVIEW.png",
                        help="also write a PNG preview with scale and gray bars")
    render.add_argument("--relief", metavar="RELIEF.stl|.glb",
                        help="also write the designed relief as a closed 3D mesh for viewers")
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
    check_outputs(args.output, depth=args.depth, preview=args.preview, force=args.force)
    if args.relief:
        from ..io.atomic import check_outputs_writable
        from ..io.relief import relief_format

        relief_format(args.relief)
        check_outputs_writable([args.output, args.relief], force=args.force,
                               names="the mask and the relief")
    recipe = load_recipe(args.recipe)
    options = {"workers": args.workers, "scheduler": args.scheduler, "cache": not args.no_cache}
    if streams(recipe, args.tile):
        if args.relief:
            raise UsageError("--relief needs the whole depth map at once; it is not written "
                             "by a tiled render")
        sidecar = render_tiled(recipe, args.output, tile=args.tile, depth=args.depth,
                               preview=args.preview, force=args.force,
                               progress=not args.quiet, **options)
        warnings = sidecar["warnings"]
    else:
        rendering = render(recipe, keep=("depth",) if args.depth or args.relief else (),
                           **options)
        warnings = rendering.warnings
        sidecar = write_outputs(rendering, args.output, depth=args.depth,
                                preview=args.preview, force=args.force)
        if args.relief:
            from ..io.relief import write_relief

            depth = rendering.depth
            relief = recipe.max_depth - depth if recipe.polarity == "resist" else depth
            write_relief(args.relief, relief.clip(min=0.0), pixel=recipe.canvas.pixel,
                         force=args.force)
    for warning in warnings:
        print(f"graylitho: warning: {warning}", file=sys.stderr)
    if not args.quiet:
        image = sidecar["image"]
        print(f"wrote {args.output}: {image['cols']} x {image['rows']} px at "
              f"{image['pixel_um']:g} µm, {image['bits']}-bit, gray {image['gray_min']}.."
              f"{image['gray_max']}, {recipe.polarity}, calibration "
              f"{sidecar['calibration'].get('name', recipe.calibration)}")
    return 0
