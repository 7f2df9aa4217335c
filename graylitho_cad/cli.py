"""The ``graylitho`` command line: a thin layer over the library, heavy imports inside commands.

Bad input ends with one sentence on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_BAD_INPUT = 2


def _render(args: argparse.Namespace) -> int:
    from . import __version__
    from .errors import UsageError
    from .io.atomic import check_writable
    from .io.mask_file import mask_format, write_mask
    from .io.preview import write_preview
    from .io.sidecar import file_sha256, write_sidecar
    from .io.tiff import write_tiff
    from .mask import mirrored
    from .recipe import load_recipe
    from .render import render, sidecar_path

    mask_format(args.output)
    outputs = [Path(args.output), sidecar_path(args.output)]
    outputs += [Path(p) for p in (args.depth, args.preview) if p]
    if len({p.resolve() for p in outputs}) != len(outputs):
        raise UsageError("the mask, sidecar, depth and preview files must all be different")
    for path in outputs:
        check_writable(path, force=args.force)
    recipe = load_recipe(args.recipe)
    rendering = render(recipe)
    for warning in rendering.warnings:
        print(f"graylitho: warning: {warning}", file=sys.stderr)
    pixel = recipe.canvas.pixel
    written = mirrored(rendering.gray, recipe.mirror)
    write_mask(args.output, written, pixel=pixel, force=args.force)
    if args.depth:
        write_tiff(args.depth, rendering.depth.astype("float32"), pixel=pixel, force=args.force)
    if args.preview:
        write_preview(args.preview, rendering.gray, pixel=pixel, force=args.force,
                      g_max=rendering.calibration.g_max,
                      gray_to_depth=rendering.calibration.gray_to_depth,
                      title=f"{Path(args.recipe).name}: {recipe.polarity}, "
                            f"max_depth {recipe.max_depth:g} um, mirror {recipe.mirror}")
    rows, cols = written.shape
    payload = {
        "graylitho_cad": __version__,
        "recipe_file": str(args.recipe),
        "recipe": recipe.raw,
        "resolved": recipe.resolved(),
        "calibration": rendering.calibration.describe(),
        "image": {"file": Path(args.output).name, "sha256": file_sha256(args.output),
                  "rows": rows, "cols": cols, "dtype": str(written.dtype),
                  "pixel_um": pixel, "gray_min": int(written.min()),
                  "gray_max": int(written.max())},
        "orientation": {"row0": "top (largest y)", "col0": "left (x = 0)",
                        "sample": "pixel centres: x = (c + 0.5) p, y = H - (r + 0.5) p",
                        "mirror": recipe.mirror,
                        "antialias": recipe.antialias},
        "polarity": recipe.polarity,
        "tone": recipe.tone,
        "depth_file": str(args.depth) if args.depth else None,
        "warnings": rendering.warnings,
    }
    write_sidecar(sidecar_path(args.output), payload, force=args.force)
    if not args.quiet:
        print(f"wrote {args.output}: {cols} x {rows} px at {pixel:g} µm, "
              f"{written.dtype.itemsize * 8}-bit, gray {payload['image']['gray_min']}.."
              f"{payload['image']['gray_max']}, {recipe.polarity}, "
              f"calibration {rendering.calibration.describe().get('name', recipe.calibration)}")
    return 0


def _shapes(args: argparse.Namespace) -> int:
    from .library import REGISTRY, lookup

    if args.name:
        spec = lookup(args.name)
        print(f"{spec.name} ({spec.kind}): {spec.summary}")
        print("parameters (lengths in µm; strings such as '250 nm' or '0.25 mm' accepted):")
        for name, kind, default in spec.parameters():
            shown = "required" if default == "required" else f"default {default!r}"
            print(f"  {name:12s} {kind:28s} {shown}")
        print("  at           [x, y] µm                    default [0, 0]")
        print("  rotate       degrees                      default 0")
        print("  z            length >= 0                  default 0")
        doc = (spec.build.__doc__ or "").strip().split("\n\n", 1)
        if len(doc) > 1:
            print()
            print("\n".join(line.strip() and "  " + line.strip() for line in
                            doc[1].splitlines()))
        return 0
    print("shapes (every one also takes at: [x, y], rotate: deg, z; lengths in µm):")
    for name in sorted(REGISTRY):
        spec = REGISTRY[name]
        params = ", ".join(p if d == "required" else f"{p}={d!r}"
                           for p, _, d in spec.parameters())
        print(f"  {name:13s} {params}")
        print(f"  {'':13s} {spec.summary}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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
    render.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    render.set_defaults(func=_render)

    shapes = commands.add_parser("shapes", help="list the shape library",
                                 description="List the shapes and their parameters (µm).")
    shapes.add_argument("name", nargs="?", help="show one shape in full")
    shapes.set_defaults(func=_shapes)

    try:
        from .cli_calibration import register_calibrate, register_chip
    except ImportError:  # pragma: no cover
        pass
    else:
        register_chip(commands)
        register_calibrate(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the exit status."""
    from .errors import GrayLithoError

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from . import __version__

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
    except KeyboardInterrupt:
        print("graylitho: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
