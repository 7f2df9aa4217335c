"""The ``graylitho sweep`` command: a parametric sweep recipe to a labelled chip and manifest.

:func:`register` adds the subcommand to an argparse ``subparsers`` object and sets ``func``
to :func:`sweep_command`, which returns the exit status and raises a
:class:`~graylitho_cad.errors.GrayLithoError` for bad input (``cli.main`` prints it as one line
and exits 2). Heavy imports happen inside the handler.
"""

from __future__ import annotations

import argparse
import sys


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``graylitho sweep``."""
    p = subparsers.add_parser(
        "sweep", help="parametric sweep of any shape parameter on one chip",
        description="Render a sweep recipe: one cell per combination of the swept values "
                    "(shape parameters, polarity, calibration), laid out on a grid with row "
                    "and column labels in relief and an orientation mark. Writes the mask, a "
                    "sidecar JSON (provenance and every cell) and a manifest CSV whose "
                    "measured_* columns you fill in after measuring.")
    p.add_argument("recipe", metavar="RECIPE.yaml", help="sweep recipe")
    p.add_argument("-o", "--output", required=True, metavar="CHIP.tif",
                   help="mask file (.tif, .png, .bmp)")
    p.add_argument("--manifest", metavar="M.csv",
                   help="manifest CSV (default: CHIP.cells.csv beside the mask)")
    p.add_argument("--depth", metavar="D.tif", help="also write the depth map, float32 µm")
    p.add_argument("--preview", metavar="P.png", help="also write a PNG preview")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--machine", metavar="NAME|PROFILE.yaml",
                   help="check the chip against a machine profile before writing (overrides "
                        "the recipe's machine:)")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=sweep_command)
    return p


def sweep_command(args: argparse.Namespace) -> int:
    """Handler of ``graylitho sweep``."""
    from ..design.sweep import load_sweep
    from ..pipeline.render_sweep import check_sweep_outputs, output_paths, render_sweep, write_sweep

    check_sweep_outputs(args.output, manifest=args.manifest, depth=args.depth,
                        preview=args.preview, force=args.force)
    sweep = load_sweep(args.recipe)
    from ..pipeline.machine_outputs import machine_for, preflight

    profile = machine_for(sweep, args.machine)
    if sweep.fields is not None:
        from ..errors import UsageError

        raise UsageError(f"{args.recipe}: fields: splits a render into exposure fields; a sweep "
                         f"chip is written whole (lay it out to fit the machine's frame)")
    if profile is not None:
        profile.require_complete()
    rendering = render_sweep(sweep)
    if profile is not None:
        preflight(sweep, rendering.gray, args.output, profile, None)
    for warning in rendering.warnings:
        print(f"graylitho: warning: {warning}", file=sys.stderr)
    sidecar = write_sweep(rendering, args.output, manifest=args.manifest, depth=args.depth,
                          preview=args.preview, force=args.force)
    if not args.quiet:
        the_plan, image = rendering.plan, sidecar["image"]
        _, side, manifest = output_paths(args.output, manifest=args.manifest)
        print(f"sweep: {len(the_plan.cells)} cells ({the_plan.columns} columns x "
              f"{the_plan.rows} rows) of {the_plan.cell_size[0]:g} x {the_plan.cell_size[1]:g} "
              f"µm; {image['cols']} x {image['rows']} px at {image['pixel_um']:g} µm, "
              f"gray {image['gray_min']}..{image['gray_max']}")
        print(f"wrote {args.output}, {side} and {manifest}")
    return 0
