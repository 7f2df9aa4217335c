"""The ``graylitho view`` command: a recipe or a mask to one self-contained HTML page with 2-D
maps, a 3-D relief, a profile tool and the render's facts (see :mod:`graylitho_cad.io.view`).

``register`` adds the subcommand to an argparse ``subparsers`` object; its handler returns the exit
status and raises a :class:`~graylitho_cad.errors.GrayLithoError` for bad input.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .render_common import psf_argument

RECIPE_SUFFIXES = (".yaml", ".yml")


def register(commands) -> argparse.ArgumentParser:
    p = commands.add_parser(
        "view", help="write an interactive HTML view of a recipe or a mask",
        description="Write one self-contained HTML page (it opens from a file: no server, no "
                    "network) with the design depth, the mask and the predicted depth as 2-D "
                    "maps (pan, zoom, µm axes, cursor readout), a 3-D relief (orbit, zoom, "
                    "vertical exaggeration), a profile tool and the render's facts.")
    p.add_argument("input", metavar="RECIPE.yaml|MASK.tif",
                   help="a recipe (rendered in memory) or a mask image as written")
    p.add_argument("-o", "--output", required=True, metavar="VIEW.html", help="the page")
    p.add_argument("--calibration", help="linear, a calibration name, a fitted YAML or a CSV "
                                         "(default: the recipe's; needed for a mask)")
    p.add_argument("--psf", type=psf_argument,
                   help="point spread of the prediction: 'gaussian 1.5 um', a mapping as in a "
                        "recipe or a YAML file of one (default: the recipe's, else the "
                        "machine's; none: no blur)")
    p.add_argument("--machine", metavar="NAME|PROFILE.yaml",
                   help="the machine that exposes the mask: its gray response and point spread "
                        "(default: the recipe's machine:)")
    p.add_argument("--correct", action="store_true",
                   help="show the proximity-corrected mask and its predicted depth")
    p.add_argument("--scan", metavar="SCAN",
                   help="a profilometer line scan (as graylitho compare reads it) to draw, "
                        "aligned, in the profile along --line")
    p.add_argument("--line", metavar="X0,Y0,X1,Y1",
                   help="the line the scan was taken along, design µm (with --scan)")
    p.add_argument("--max-shift", metavar="D",
                   help="largest |shift| of the scan along the line searched, µm (for periodic "
                        "designs, less than a period)")
    p.add_argument("--x-unit", help="unit of the scan's positions if its header has none")
    p.add_argument("--z-unit", help="unit of the scan's heights if its header has none")
    p.add_argument("--pixel", help="pixel size of a mask without resolution tags")
    p.add_argument("--max-depth", help="max_depth of a linear calibration for a mask, µm")
    p.add_argument("--mirror", choices=("none", "x", "y"), default="none",
                   help="how a mask was mirrored for the machine (default none)")
    p.add_argument("--no-cache", action="store_true",
                   help="neither read nor write the tessellation cache")
    p.add_argument("--force", action="store_true", help="overwrite an existing page")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=view_command)
    return p


def view_command(args: argparse.Namespace) -> int:
    from ..io.atomic import check_outputs_writable
    from ..io.view import write_view

    check_outputs_writable([args.output], force=args.force, names="the page")
    if (args.scan is None) != (args.line is None):
        from ..errors import UsageError

        raise UsageError("--scan and --line go together: the scan is drawn along the line")
    if args.scan is not None and Path(args.input).suffix.lower() not in RECIPE_SUFFIXES:
        from ..errors import UsageError

        raise UsageError("--scan is compared with a design: view the recipe")
    if Path(args.input).suffix.lower() in RECIPE_SUFFIXES:
        data = recipe_view(args)
    else:
        data = mask_view(args)
    write_view(args.output, data, force=args.force)
    if not args.quiet:
        size = Path(args.output).stat().st_size
        print(f"wrote {args.output}: {data['cols']} x {data['rows']} px at {data['pixel']:g} µm "
              f"({size / 1e6:.2g} MB)")
    return 0


def calibration_fact(describe: dict) -> str:
    """The calibration's name and whether it is measured."""
    name = describe.get("name", describe.get("kind", "?"))
    if describe.get("kind") == "linear":
        return f"{name} (not measured)"
    state = "ILLUSTRATIVE, not measured" if describe.get("illustrative") else "measured"
    return f"{name} ({state})"


def error_facts(prediction) -> list[tuple[str, str]]:
    """The predicted depth error (a :class:`~graylitho_cad.pipeline.results.Prediction` or
    None), as written and with the psf."""
    out: list[tuple[str, str]] = []
    if prediction is None:
        return out
    for stats, what in ((prediction.without_blur, "predicted error as written"),
                        (prediction.with_blur, "predicted error with psf")):
        if stats:
            out.append((what, f"RMS {stats.rms:.3g} µm, max {stats.max_abs:.3g} µm, "
                              f"{100 * stats.fraction_off:.2g} % of pixels off by > 5 %"))
    return out


def psf_fact(describe: Mapping[str, Any] | None) -> str:
    """A psf's description in one line: ``gaussian, sigma 1.5``."""
    if not describe:
        return "none"
    rest = ", ".join(f"{k} {v}" for k, v in describe.items() if k != "kind")
    return f"{describe.get('kind', '?')}" + (f", {rest} (µm)" if rest else "")


def response_fact(machine, g_max: int) -> str:
    """The gray response the prediction went through, in one line."""
    if machine is None or machine.values.get("response") is None:
        return f"linear, e = g / {g_max} (no measured response)"
    return f"table of {len(machine.values['response'])} levels ({machine.sources['response']})"


def recipe_view(args: argparse.Namespace, recipe=None, rendering=None) -> dict:
    """The page's data for a recipe: render it (or take ``rendering``) with the prediction."""
    import numpy as np

    from ..design.recipe import load_recipe
    from ..errors import UsageError
    from ..io.view import view_data
    from ..pipeline.located import calibration_located
    from ..pipeline.machine_outputs import field_grid_for, machine_for
    from ..pipeline.render_recipe import STREAM_PIXELS, render

    recipe = recipe or load_recipe(args.input)
    rows, cols = recipe.canvas.shape
    if rendering is None and rows * cols > STREAM_PIXELS:
        raise UsageError(f"{args.input} is {cols} x {rows} px, too large to view from its "
                         f"recipe in memory: render it (graylitho render {args.input} -o "
                         f"MASK.tif) and view the mask with --calibration")
    with calibration_located(recipe):
        profile = machine_for(recipe, getattr(args, "machine", None))
        grid = field_grid_for(recipe, profile)
        if rendering is None:
            rendering = render(recipe, keep=("depth", "predicted"), psf=args.psf,
                               cache=not args.no_cache, machine=profile,
                               correct=True if getattr(args, "correct", False) else None)
    calibration = rendering.calibration
    used = np.unique(rendering.gray)
    psf = rendering.prediction.psf if rendering.prediction is not None else None
    facts = [("recipe", recipe.source.name if recipe.source else "recipe"),
             ("canvas", f"{recipe.canvas.width:g} x {recipe.canvas.height:g} µm, "
                        f"{rendering.gray.shape[1]} x {rendering.gray.shape[0]} px at "
                        f"{recipe.canvas.pixel:g} µm"),
             ("polarity", recipe.polarity), ("max_depth", f"{recipe.max_depth:g} µm"),
             ("calibration", calibration_fact(calibration.describe())),
             ("calibration reach", f"{calibration.max_reach:.4g} µm"),
             ("machine", profile.name if profile is not None else "none"),
             ("gray response", response_fact(profile, calibration.g_max)),
             ("psf", psf_fact(psf)),
             ("levels used", f"{len(used)} (gray {int(used.min())}..{int(used.max())} of "
                             f"0..{calibration.g_max})"),
             *error_facts(rendering.prediction)]
    if rendering.correction:
        before, after = rendering.correction.before, rendering.correction.after
        facts.append(("proximity correction", f"RMS {before.rms:.3g} -> {after.rms:.3g} µm"))
    if grid is not None:
        facts.append(("exposure fields", f"{grid.counts[0]} x {grid.counts[1]}"))
    for warning in rendering.warnings:
        facts.append(("warning", warning))
    scan = None
    if getattr(args, "scan", None):
        scan = scan_along(args, rendering)
        facts.append(("scan", f"{Path(args.scan).name} along {args.line} µm: shift "
                              f"{scan['shift']:.3g} µm, RMS {scan['rms']:.3g} µm against the "
                              f"{'predicted' if rendering.predicted is not None else 'design'}"
                              f" depth"))
    name = recipe.source.name if recipe.source else "recipe"
    return view_data(scan=scan,pixel=recipe.canvas.pixel, max_depth=recipe.max_depth,
                     polarity=recipe.polarity, g_max=calibration.g_max,
                     design=rendering.depth, gray=rendering.gray, predicted=rendering.predicted,
                     reach=calibration.max_reach,
                     fields=grid.rects() if grid is not None else (), facts=facts,
                     title=f"{name}: {recipe.polarity}, max_depth {recipe.max_depth:g} µm")


def scan_along(args: argparse.Namespace, rendering) -> dict:
    """The scan aligned with the expected depth along ``--line`` (as ``graylitho compare``
    aligns it): distances along the line and measured depths, µm."""
    from ..errors import UsageError
    from ..measure.compare import compare_profile
    from ..measure.measured import Profile
    from ..measure.profile import parse_line
    from ..measure.scan import read_scan
    from ..units import parse_length

    line = parse_line(args.line, option="--line")
    scan = read_scan(args.scan, x_unit=args.x_unit, z_unit=args.z_unit)
    if not isinstance(scan, Profile):
        raise UsageError(f"{args.scan} is a height map; the view draws a line scan")
    max_shift = None if args.max_shift is None else parse_length(args.max_shift)
    from ..errors import MeasurementError

    try:
        report = compare_profile(scan.x, scan.z, line, design=rendering.depth,
                                 pixel=rendering.recipe.canvas.pixel,
                                 predicted=rendering.predicted, max_shift=max_shift)
    except MeasurementError as error:
        text = str(error)
        if "give --reference" in text:  # an option of compare, which the view does not have
            text = text.split(": give --reference")[0] + (
                ": level it with graylitho compare --reference START:STOP (µm along the line, "
                "where the resist is untouched); the view draws a scan levelled on the top")
        raise MeasurementError(text) from None
    profile = report["profile"]
    return {"line": line.as_list(), "u": profile["u"], "depth": profile["depth"],
            "shift": report["shift"], "rms": report["rms"] or 0.0,
            "name": Path(args.scan).name}


def mask_view(args: argparse.Namespace) -> dict:
    """The page's data for a mask as written: its levels and the depth they are predicted to
    develop (no design)."""
    import numpy as np

    from ..errors import UsageError
    from ..exposure.calibration.calibrations import load_calibration
    from ..exposure.forward.model import ForwardModel
    from ..exposure.mask import mirrored
    from ..exposure.psf.spread import parse_psf
    from ..io.view import map_stride, view_data
    from ..units import parse_length
    from .options import read_mask_image

    if getattr(args, "correct", False):
        raise UsageError("--correct chooses the levels of a recipe; a mask is shown as written")
    gray, pixel = read_mask_image(args.input, args.pixel)
    if gray.dtype.kind not in "ui":
        from ..io.tiff_kind import map_sentence

        raise UsageError(map_sentence(args.input, gray.dtype, how=(
            "give the mask written with it (render -o MASK.tif), or view its recipe")))
    if args.calibration is None:
        raise UsageError(f"{args.input} is a mask: give --calibration (or view its recipe)")
    if args.calibration == "linear" and args.max_depth is None:
        raise UsageError("the linear calibration needs --max-depth")
    g_max = 65535 if gray.dtype.itemsize > 1 else 255
    max_depth = parse_length(args.max_depth) if args.max_depth is not None else None
    calibration = load_calibration(args.calibration, max_depth=max_depth or 1.0, g_max=g_max)
    max_depth = max_depth or calibration.max_reach
    machine = None
    if getattr(args, "machine", None):
        from .options import load_machine_option

        machine = load_machine_option(args.machine)
    psf = None if args.psf in (None, "none") else parse_psf(args.psf, where="--psf")
    if args.psf is None and machine is not None:
        psf = machine.psf()
    model = ForwardModel(calibration, pixel, psf=psf,
                         response=machine.response(g_max) if machine is not None else None)
    shown = np.ascontiguousarray(mirrored(gray, args.mirror))
    del gray
    rows, cols = shown.shape
    stride = map_stride((rows, cols))
    predicted = sampled_prediction(shown, model, stride)
    used = np.unique(shown)
    shown = shown[::stride, ::stride]
    facts = [("mask", Path(args.input).name),
             ("canvas", f"{cols * pixel:g} x {rows * pixel:g} µm, {cols} x {rows} px at "
                        f"{pixel:g} µm"),
             ("mirror", args.mirror),
             ("calibration", calibration_fact(calibration.describe())),
             ("calibration reach", f"{calibration.max_reach:.4g} µm"),
             ("machine", machine.name if machine is not None else "none"),
             ("gray response", response_fact(machine, g_max)),
             ("psf", psf.label() if psf is not None else "none"),
             ("levels used", f"{len(used)} (gray {int(used.min())}..{int(used.max())} of "
                             f"0..{g_max})")]
    if stride > 1:
        facts.append(("shown", f"every {stride}th pixel (the prediction computed at full "
                               f"resolution, tile by tile)"))
    return view_data(pixel=pixel, max_depth=max_depth, polarity="resist", g_max=g_max,
                     gray=shown, predicted=predicted, reach=calibration.max_reach, facts=facts,
                     title=f"{Path(args.input).name}: predicted depth",
                     sampled=(stride, (rows, cols)))


def sampled_prediction(gray, model, stride: int, *, tile: int = 2048):
    """The predicted depth at every ``stride``-th pixel of ``gray``, predicted tile by tile at
    full resolution (halos as wide as the kernel), so a large mask never holds its whole
    prediction."""
    import numpy as np

    from ..exposure.forward.simulate import predict_tiles

    if stride == 1:
        return model.predict(gray)
    if model.psf is None:  # no blur: each pixel develops on its own
        return model.predict(np.ascontiguousarray(gray[::stride, ::stride]))
    rows, cols = gray.shape
    out = np.empty((-(-rows // stride), -(-cols // stride)))
    for (r0, c0), part in predict_tiles(gray, model, tile=tile):
        a, b = -r0 % stride, -c0 % stride
        kept = part[a::stride, b::stride]
        i, j = (r0 + a) // stride, (c0 + b) // stride
        out[i:i + kept.shape[0], j:j + kept.shape[1]] = kept
    return out
