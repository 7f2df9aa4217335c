"""The ``graylitho`` command line: a thin layer over the library, heavy imports inside commands.

Bad input ends with one sentence on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys

EXIT_BAD_INPUT = 2


def _render(args: argparse.Namespace) -> int:
    from ..errors import UsageError
    from ..pipeline.render_recipe import check_outputs, render, render_tiled, streams, write_outputs
    from ..design.recipe import load_recipe

    if args.workers < 1:
        raise UsageError(f"--workers {args.workers} must be >= 1")
    check_outputs(args.output, depth=args.depth, preview=args.preview, force=args.force)
    recipe = load_recipe(args.recipe)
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


def _shapes(args: argparse.Namespace) -> int:
    import inspect

    from ..library import REGISTRY, lookup

    if args.name:
        spec = lookup(args.name)
        print(f"{spec.name} ({spec.kind}): {spec.summary}")
        print("parameters (lengths in µm; strings such as '250 nm' or '0.25 mm' accepted):")
        rows = [*spec.parameters(), ("at", "[x, y] µm", (0, 0)), ("rotate", "degrees", 0),
                ("z", "length >= 0", 0)]
        width = max(len(kind) for _, kind, _ in rows)
        for name, kind, default in rows:
            shown = "required" if default == "required" else f"default {default!r}"
            print(f"  {name:12s} {kind:{width}s}  {shown}")
        doc = (inspect.getdoc(spec.build) or "").split("\n\n", 1)
        if len(doc) > 1:
            print()
            print("\n".join("  " + line if line else "" for line in doc[1].splitlines()))
        return 0
    print("shapes (every one also takes at: [x, y], rotate: deg, z; lengths in µm):")
    for name in sorted(REGISTRY):
        spec = REGISTRY[name]
        params = ", ".join(p if d == "required" else f"{p}={d!r}"
                           for p, _, d in spec.parameters())
        print(f"  {name:13s} {params}")
        print(f"  {'':13s} {spec.summary}")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse, with usage errors as one line like every other error."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"graylitho: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="graylitho",
        description="Parametric 3D microstructures to calibrated grayscale lithography masks.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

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
    render.set_defaults(func=_render)

    shapes = commands.add_parser("shapes", help="list the shape library",
                                 description="List the shapes and their parameters (µm).")
    shapes.add_argument("name", nargs="?", help="show one shape in full")
    shapes.set_defaults(func=_shapes)

    from .calibrate import register_calibrate, register_chip
    from .sweep import register_sweep

    register_sweep(commands)
    register_chip(commands)
    register_calibrate(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the exit status."""
    from ..errors import GrayLithoError

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from .._version import __version__

        print(f"graylitho-cad {__version__}")
        return 0
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return args.func(args)
    except GrayLithoError as error:
        print(f"graylitho: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        sys.stderr.close()  # the reader went away (e.g. `graylitho shapes | head`)
        return 0
    except KeyboardInterrupt:
        print("graylitho: interrupted", file=sys.stderr)
        return 130

