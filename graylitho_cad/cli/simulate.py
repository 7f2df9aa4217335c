"""The ``graylitho simulate`` command: a mask and its calibration (and PSF) to the depth it is
predicted to develop, float32 µm; with the recipe, the error against the design, per shape.

``register`` adds the subcommand to an argparse ``subparsers`` object; its handler returns the exit
status and raises a :class:`~graylitho_cad.errors.GrayLithoError` for bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .render_common import psf_argument

#: Masks larger than this are predicted and written tile by tile.
STREAM_PIXELS = 64_000_000


def register(commands) -> argparse.ArgumentParser:
    p = commands.add_parser(
        "simulate", help="predict the depth a mask develops",
        description="Predict the developed depth of a mask: d = f(K * e(g)), the exposure e of "
                    "each level blurred by the psf and developed through the calibration. "
                    "The pixel size comes from the mask's resolution tags or --pixel. With "
                    "--recipe, the error against its design depth overall and per shape.")
    p.add_argument("mask", help="mask image (.tif, .png, .bmp) as written for the machine")
    p.add_argument("-o", "--output", required=True, metavar="PREDICTED.tif",
                   help="predicted depth, float32 µm, design orientation (before mirror)")
    p.add_argument("--calibration", help="linear, a calibration name, a fitted YAML or a CSV "
                                         "(default: the recipe's)")
    p.add_argument("--psf", type=psf_argument,
                   help="point spread: 'gaussian 1.5 um', a mapping as in a recipe ('{kind: "
                        "sum, terms: [...]}') or a YAML file of one (default: the recipe's, "
                        "else the machine's; none: no blur)")
    p.add_argument("--machine", metavar="NAME|PROFILE.yaml",
                   help="the machine that exposes the mask: its gray response and point spread "
                        "(default: the recipe's machine:)")
    p.add_argument("--recipe", metavar="RECIPE.yaml",
                   help="the recipe the mask was rendered from: its calibration, psf, tone, "
                        "mirror and max_depth, and its design depth to compare with")
    p.add_argument("--pixel", help="pixel size (e.g. 0.5 or '500 nm'), if the mask has no "
                                   "resolution tags")
    p.add_argument("--max-depth", help="max_depth of a linear calibration, µm")
    p.add_argument("--tone", choices=("positive", "negative"), help="default: the recipe's, or "
                                                                     "positive")
    p.add_argument("--mirror", choices=("none", "x", "y"),
                   help="how the mask was mirrored for the machine (default: the recipe's)")
    p.add_argument("--error", metavar="ERROR.tif",
                   help="also write predicted minus design depth, float32 µm (needs --recipe)")
    p.add_argument("--tile", type=int, metavar="N",
                   help="predict and write tile by tile (N x N px, multiple of 16); automatic "
                        "above 64 Mpx")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=simulate_command)
    return p


def simulate_command(args: argparse.Namespace) -> int:
    from ..design.recipe import load_recipe
    from ..errors import UsageError
    from ..io.atomic import check_outputs_writable
    from ..io.commit import OutputSet
    from ..io.sidecar import file_sha256, write_sidecar

    output = Path(args.output)
    sidecar = output.with_suffix(".json")
    check_outputs_writable([output, sidecar, *([args.error] if args.error else [])],
                           force=args.force, names="the predicted depth, its sidecar (.json) "
                                                   "and the error map")
    if args.error and not args.recipe:
        raise UsageError("--error compares with the design: give --recipe")
    if args.tile is not None and (args.tile <= 0 or args.tile % 16):
        raise UsageError(f"--tile {args.tile} must be a positive multiple of 16 pixels")
    recipe = load_recipe(args.recipe) if args.recipe else None
    gray, pixel, binary, g_max = _read_mask(args, recipe)
    model, max_depth, mirror, machine = _model(args, recipe, pixel=pixel, g_max=g_max)
    # The prediction, its error map and the sidecar that names the mask: one committed set.
    with OutputSet(output, sidecar=sidecar, others=(args.error,), force=args.force) as out:
        report, predicted, shape = _predict(args, out.part(output), gray, model, mirror=mirror,
                                            pixel=pixel, binary=binary,
                                            keep=recipe is not None)
        report["predicted_file"] = output.name
        report["predicted_sha256"] = file_sha256(out.part(output))
        report["machine"] = None if machine is None else {
            "name": machine.name, "file": Path(machine.file).name if machine.file else None}
        if recipe is not None:
            assert predicted is not None  # kept for the comparison
            _against_design(args, report, recipe, predicted, pixel=pixel, max_depth=max_depth,
                            error=out.part(args.error) if args.error else None)
        write_sidecar(out.part(sidecar), report, force=True)
    if not args.quiet:
        _print(output, report, shape, pixel=pixel, psf=model.psf)
    return 0


def _read_mask(args: argparse.Namespace, recipe):
    """The mask's levels (1-bit as 0/255), its pixel (µm), whether it is binary, its top level."""
    import numpy as np

    from ..errors import UsageError
    from .options import read_mask_image

    gray, pixel = read_mask_image(args.mask, args.pixel)
    binary = gray.dtype == bool
    if binary:  # a 1-bit halftone photomask: open passes the full exposure, chrome none
        if recipe is not None:
            raise UsageError(f"{args.mask} is a 1-bit halftone mask on the mask's address grid, "
                             f"not the recipe's pixels: its relief against the design is in "
                             f"the sidecar of render --halftone (leave --recipe out)")
        gray = gray.astype(np.uint8) * 255
    if gray.dtype.kind not in "ui":
        from ..io.tiff_kind import map_sentence

        raise UsageError(map_sentence(args.mask, gray.dtype, how=(
            "give the mask written with it (render -o MASK.tif), or predict from its recipe "
            "with render --predicted P.tif")))
    g_max = 65535 if gray.dtype.itemsize > 1 else 255
    if recipe is not None:
        rows, cols = recipe.canvas.shape
        if gray.shape != (rows, cols) or abs(pixel - recipe.canvas.pixel) > 1e-9 * pixel:
            raise UsageError(f"{args.mask} is {gray.shape[1]} x {gray.shape[0]} px at {pixel:g} "
                             f"µm but {args.recipe} renders {cols} x {rows} px at "
                             f"{recipe.canvas.pixel:g} µm")
        g_max = recipe.g_max
    return gray, pixel, binary, g_max


def _model(args: argparse.Namespace, recipe, *, pixel: float, g_max: int):
    """The forward model of the options (the recipe's where not given; the machine's gray
    response and point spread), the depth that bounds the error (µm), the mirror to undo and the
    machine profile (or None)."""
    from ..errors import UsageError
    from ..exposure.calibration.calibrations import load_calibration
    from ..exposure.forward.model import ForwardModel
    from ..exposure.mask import Mirror
    from ..exposure.psf.spread import parse_psf
    from ..units import parse_length

    spec = args.calibration or (recipe.calibration if recipe else None)
    if spec is None:
        raise UsageError("give --calibration (or --recipe)")
    if args.max_depth is not None:
        max_depth = parse_length(args.max_depth)
    elif recipe is not None:
        max_depth = recipe.max_depth
    elif spec == "linear":
        raise UsageError("the linear calibration needs --max-depth")
    else:
        max_depth = None
    base = recipe.source.parent if recipe and recipe.source else None
    calibration = load_calibration(spec, max_depth=max_depth or 1.0, g_max=g_max,
                                   levels=recipe.levels if recipe else None, base_dir=base)
    if max_depth is None:
        max_depth = calibration.max_reach
    machine = _machine(args, recipe)
    psf_spec = args.psf if args.psf is not None else (recipe.psf if recipe else None)
    psf = None if psf_spec in (None, "none") else parse_psf(
        psf_spec, where="--psf" if args.psf or recipe is None else recipe.psf_where,
        base_dir=base)
    if psf_spec is None and machine is not None:
        psf = machine.psf()
    response = machine.response(calibration.g_max) if machine is not None else None
    tone = args.tone or (recipe.tone if recipe else "positive")
    if calibration.direction == "falling":
        tone = "positive"
    unmirrored: Mirror = "none"
    mirror = args.mirror or (recipe.mirror if recipe else unmirrored)
    model = ForwardModel(calibration, pixel, psf=psf, response=response, tone=tone)
    return model, max_depth, mirror, machine


def _machine(args: argparse.Namespace, recipe):
    """The machine profile of ``--machine``, else the recipe's ``machine:``, else None."""
    from ..pipeline.machine_outputs import machine_for

    if recipe is not None:
        return machine_for(recipe, args.machine)
    if args.machine:
        from .options import load_machine_option

        return load_machine_option(args.machine)
    return None


def _predict(args: argparse.Namespace, output: Path, gray, model, *, mirror, pixel: float,
             binary: bool, keep: bool):
    """Write the predicted depth to ``output`` (a part of the output set; tile by tile for a
    large mask unless ``keep``); the report so far, the predicted map when kept, and the
    mask's shape."""
    import numpy as np

    from ..exposure.forward.simulate import predict, predict_tiles
    from ..exposure.mask import mirrored
    from ..io.sidecar import file_sha256
    from ..io.tiff import write_tiff, write_tiled_tiff

    design_gray = np.ascontiguousarray(mirrored(gray, mirror))
    rows, cols = design_gray.shape
    tile = args.tile if args.tile is not None else (1024 if rows * cols > STREAM_PIXELS else None)
    psf = model.psf
    report = {"mask_file": Path(args.mask).name, "mask_sha256": file_sha256(args.mask),
              "pixel_um": pixel, "mirror": mirror, "tone": model.tone,
              "calibration": model.calibration.describe(),
              "response": model.gray_response.describe(),
              "psf": None if psf is None else psf.describe(),
              "model": "d = f(K * e(g)), f interpolated between levels in exposure"
                       + ("; a 1-bit mask: open is the full exposure (level 255)" if binary
                          else ""),
              "layout": f"tiled BigTIFF, {tile} x {tile} px tiles" if tile else "strips"}
    predicted = None
    if tile and not keep:
        tiles = (part.astype(np.float32) for _, part in predict_tiles(design_gray, model,
                                                                      tile=tile))
        write_tiled_tiff(output, tiles, shape=(rows, cols), dtype=np.float32, tile=tile,
                         pixel=pixel, force=True)
    else:
        predicted = predict(design_gray, model, tile=tile)
        if tile:
            write_tiled_tiff(output, (predicted[r:r + tile, c:c + tile].astype(np.float32)
                                      for r in range(0, rows, tile)
                                      for c in range(0, cols, tile)),
                             shape=(rows, cols), dtype=np.float32, tile=tile, pixel=pixel,
                             force=True)
        else:
            write_tiff(output, predicted.astype(np.float32), pixel=pixel, force=True)
    return report, predicted, (rows, cols)


def _against_design(args: argparse.Namespace, report: dict, recipe, predicted, *,
                    pixel: float, max_depth: float, error=None) -> None:
    """Add the error against the recipe's design (overall and per shape) to ``report`` and write
    the error map when asked."""
    import numpy as np

    from ..exposure.forward.model import depth_error
    from ..exposure.forward.simulate import shape_errors
    from ..io.tiff import write_tiff
    from ..pipeline.render_recipe import render

    rendering = render(recipe, keep=("depth",))
    design = rendering.depth
    assert design is not None  # kept
    report["recipe_file"] = recipe.source.name if recipe.source else None
    report["error"] = depth_error(predicted, design, max_depth=max_depth)
    report["sign"] = "error = predicted depth - designed depth: too deep is positive"
    report["shapes"] = shape_errors(predicted, design, rendering.scene.items, pixel=pixel,
                                    height=recipe.canvas.height, max_depth=max_depth)
    if error is not None:
        write_tiff(error, (predicted - design).astype(np.float32), pixel=pixel, force=True)
        report["error_file"] = Path(args.error).name


def _print(output: Path, report: dict, shape: tuple[int, int], *, pixel: float, psf) -> None:
    rows, cols = shape
    line = f"wrote {output}: predicted depth, {cols} x {rows} px at {pixel:g} µm"
    if psf is not None:
        line += f", psf {psf.label()}"
    print(line)
    if "error" in report:
        e = report["error"]
        print(f"against the design: RMS {e['rms_um']:.3g} µm, max {e['max_abs_um']:.3g} µm, "
              f"{100 * e['fraction_off']:.2g} % of pixels off by more than 5 % of "
              f"max_depth", file=sys.stdout)
