"""The ``graylitho optics`` command: what the relief of a recipe (or a height map) does to light,
in thin-element scalar theory; with a calibration and a PSF, also what the predicted relief
does.

``register`` adds the subcommand to an argparse ``subparsers`` object; its handler returns the exit
status and raises a :class:`~graylitho_cad.errors.GrayLithoError` for bad input.
"""

from __future__ import annotations

import argparse

from .render_common import psf_argument


def register(commands) -> argparse.ArgumentParser:
    p = commands.add_parser(
        "optics", help="focus, spot, Strehl ratio and diffraction orders of the relief",
        description="Propagate a unit plane wave through the relief as a thin element (phase "
                    "2π (n − n_medium) h / λ) by the angular spectrum, and report the focal "
                    "length (axial intensity maximum), spot FWHM and Strehl ratio, and for "
                    "periodic elements the power in orders −2..2. With --calibration or --psf, "
                    "also of the relief the mask is predicted to develop.")
    p.add_argument("input", metavar="RECIPE.yaml|HEIGHT.tif",
                   help="a recipe (its modelled part: the resist, or the cast of a mold), a "
                        "float TIFF of heights in µm with resolution tags, or a gray mask "
                        "(8-bit, or named by its render sidecar) with --calibration")
    p.add_argument("-o", "--output", required=True, metavar="REPORT.json")
    p.add_argument("--wavelength", required=True, help="vacuum wavelength, e.g. 633nm")
    p.add_argument("--index", required=True, type=float, help="refractive index of the element")
    p.add_argument("--medium", type=float, default=1.0, help="index of the medium after it "
                                                             "(default 1)")
    p.add_argument("--calibration", help="also the predicted relief, through this calibration "
                                         "(default: the recipe's, when --psf is given); for a "
                                         "gray mask, the relief it develops")
    p.add_argument("--psf", type=psf_argument,
                   help="point spread of the prediction: 'gaussian 1.5 um', a mapping as in a "
                        "recipe or a YAML file of one")
    p.add_argument("--machine", metavar="NAME|PROFILE.yaml",
                   help="the machine of the prediction: its gray response and point spread "
                        "(default: the recipe's machine:)")
    p.add_argument("--z-range", metavar="Z0,Z1",
                   help="distances scanned for the focus, µm (default λ to 2.5 times the "
                        "paraxial focus, or 4 canvas sides without one)")
    p.add_argument("--padding", type=int, metavar="PX",
                   help="zero padding on each side, pixels (default half the larger side)")
    p.add_argument("--window", metavar="X0,Y0,X1,Y1",
                   help="analyse only this part of the canvas, µm (the light outside it is "
                        "blocked), e.g. the footprint of a grating")
    p.add_argument("--depth-of", choices=("resist", "mold"),
                   help="the TIFF holds a depth map of this polarity, not heights")
    p.add_argument("--plot", metavar="PLOT.png", help="focal planes, axial profiles and orders")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=optics_command)
    return p


def optics_command(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from ..errors import UsageError
    from ..exposure.calibration.fitting import plain
    from ..io.atomic import check_outputs_writable
    from ..optics import analyse
    from ..units import parse_length

    outputs = [args.output, *([args.plot] if args.plot else [])]
    check_outputs_writable(outputs, force=args.force, names="the report and its plot")
    wavelength = parse_length(args.wavelength)
    if wavelength <= 0:
        raise UsageError(f"--wavelength {args.wavelength} must be > 0")
    z_range = None
    if args.z_range:
        try:
            z_range = tuple(parse_length(v) for v in args.z_range.split(","))
        except Exception:
            z_range = ()
        if len(z_range) != 2:
            raise UsageError(f"--z-range {args.z_range!r} must be Z0,Z1 in µm")
    if args.padding is not None and args.padding < 0:
        raise UsageError(f"--padding {args.padding} must be >= 0 pixels")
    source = Path(args.input)
    args.wavelength_um = wavelength
    heights, predicted, pixel, exposure = _reliefs(source, args)
    window = None
    if args.window:
        heights, predicted, window = _window(args.window, heights, predicted, pixel)
    common = dict(pixel=pixel, wavelength=wavelength, index=args.index, medium=args.medium,
                  z_range=z_range, padding=args.padding)
    aperture = heights > 0
    from ..optics.analyse import check_budget
    from ..optics.propagate import default_padding

    check_budget(heights.shape, padding=default_padding(heights.shape) if args.padding is None
                 else args.padding, z_max=z_range[1] if z_range else 0.0,
                 wavelength=wavelength, medium=args.medium, hint=HINT)
    try:
        results = {"design": analyse(heights, **common)}
        if predicted is not None:
            results["predicted"] = analyse(predicted, aperture=aperture, **common)
    except MemoryError:
        raise UsageError(f"the optics of the {heights.shape[1]} x {heights.shape[0]} px "
                         f"relief ran out of memory; give a smaller --padding, a --window or a "
                         f"coarser pixel") from None
    report = {"input": str(source), "wavelength_um": wavelength, "refractive_index": args.index,
              "medium_index": args.medium, "window_um": window,
              "model": results["design"].report.pop("model")}
    if exposure is not None:  # the machine model the predicted relief went through
        report["exposure"] = exposure
    for name, result in results.items():
        result.report.pop("model", None)
        if result.report.get("note"):  # the library's keyword is this command's option
            result.report["note"] = result.report["note"].replace("give z_range",
                                                                  "give --z-range")
        if window and result.report.get("focus_xy_um"):  # canvas coordinates, not the window's
            fx, fy = result.report["focus_xy_um"]
            result.report["focus_xy_um"] = [fx + window[0], fy + window[1]]
        if window and result.focal_extent is not None:
            x0, x1, y0, y1 = result.focal_extent
            result.focal_extent = (x0 + window[0], x1 + window[0], y0 + window[1],
                                   y1 + window[1])
        report["sampling"] = result.report.pop("sampling")
        report[name] = result.report
    from ..io.commit import OutputSet

    # The report and its plot: one committed set.
    with OutputSet(args.output, sidecar=None, others=(args.plot,), force=args.force) as out:
        out.part(args.output).write_bytes((json.dumps(plain(report), indent=2) + "\n").encode())
        if args.plot:
            from ..io.optics_plot import render_optics_plot
            from ..io.profile_plot import write_png

            write_png(render_optics_plot(results, title=f"{source.name}: wavelength "
                                                        f"{wavelength:g} um, n {args.index:g}"),
                      out.part(args.plot), force=True)
    if not args.quiet:
        for name, result in results.items():
            r = result.report
            focus = ("no focus" + (f" ({r['note']})" if r.get("note") else "")) \
                if r["focal_length_um"] is None else \
                f"focus at {r['focal_length_um']:.4g} µm, spot {_g(r['spot_fwhm_um'])} µm, " \
                f"Strehl {_g(r['strehl'])}"
            orders = "" if not r["orders"] else ", orders " + " ".join(
                f"{k}: {_g(v)}" for k, v in r["orders"].items())
            print(f"optics: {name}: {focus}{orders}")
        print(f"wrote {args.output}" + (f" and {args.plot}" if args.plot else ""))
    return 0


#: How to ask for less when the analysis would need too much memory.
HINT = "give a smaller --padding, a --window, a coarser pixel or a shorter --z-range"


def _reliefs(source, args):
    """(design heights, predicted heights or None, pixel µm, the exposure model of the
    prediction or None) of a recipe or a TIFF."""
    import numpy as np

    from ..errors import UsageError

    if source.suffix.lower() in (".yaml", ".yml"):
        from ..design.recipe import load_recipe
        from ..pipeline.machine_outputs import machine_for
        from ..pipeline.render_recipe import render

        recipe = load_recipe(source)
        machine = machine_for(recipe, args.machine)
        if not args.window:  # before the render: what the analysis of its canvas would need
            from ..optics.analyse import check_budget
            from ..optics.propagate import default_padding

            shape = recipe.canvas.shape
            check_budget(shape, padding=default_padding(shape) if args.padding is None
                         else args.padding, z_max=0.0, wavelength=args.wavelength_um,
                         medium=args.medium, hint=HINT)
        predict = args.calibration is not None or args.psf is not None \
            or args.machine is not None
        calibration = None
        if args.calibration:
            from ..exposure.calibration.calibrations import load_calibration

            calibration = load_calibration(args.calibration, max_depth=recipe.max_depth,
                                           g_max=recipe.g_max, levels=recipe.levels,
                                           clip=recipe.clip)
        rendering = render(recipe, calibration=calibration, psf=args.psf, machine=machine,
                           keep=("heights", "depth", "predicted") if predict else ("heights",))
        heights = rendering.heights.astype(np.float64)
        predicted = exposure = None
        if predict:
            depth = rendering.predicted.astype(np.float64)
            predicted = recipe.max_depth - depth if recipe.polarity == "resist" else depth
            from ..pipeline.render_recipe import forward_model_for

            model = forward_model_for(recipe, rendering.calibration, psf=args.psf,
                                      machine=machine)
            exposure = {"machine": machine.name if machine is not None else None,
                        "response": model.gray_response.describe(),
                        "psf": None if model.psf is None else model.psf.describe(),
                        "calibration": rendering.calibration.describe()}
        return heights, predicted, recipe.canvas.pixel, exposure
    if source.suffix.lower() not in (".tif", ".tiff"):
        raise UsageError(f"{source}: give a recipe (.yaml) or a float TIFF height map")
    from ..io.mask_read import read_image
    from ..io.tiff_kind import is_mask

    image, pixel = read_image(source)
    if pixel is None:
        raise UsageError(f"{source}: the TIFF has no resolution tags, so its pixel size is "
                         f"unknown")
    if is_mask(image.dtype, source):
        return _mask_relief(source, image, pixel, args), None, pixel, None
    if args.calibration or args.psf or args.machine:
        raise UsageError(f"{source.name} is a map of heights in µm, used as it is: "
                         f"--calibration, --psf and --machine predict the relief of a recipe or "
                         f"of a gray mask")
    image = np.asarray(image, np.float64)
    if args.depth_of == "resist":
        image = image.max() - image
    return image, None, pixel, None


def _mask_relief(source, gray, pixel: float, args):
    """The relief a gray mask develops through ``--calibration`` (and ``--psf``, ``--machine``:
    its gray response, and its PSF unless ``--psf`` is given): the cast's
    heights are the depths, the resist's their complement (``--depth-of``, else the polarity
    its render sidecar states, else resist); without a calibration, the refusal says how."""
    import sys

    import numpy as np

    from ..errors import UsageError
    from ..exposure.calibration.calibrations import load_calibration
    from ..exposure.forward.model import ForwardModel
    from ..exposure.psf.spread import parse_psf
    from ..io.tiff_kind import mask_sentence, mask_sidecar

    side = mask_sidecar(source) or {}
    if not args.calibration:
        named = (side.get("calibration") or {}).get("name")
        raise UsageError(mask_sentence(source, how=(
            f"give --calibration {named or 'NAME'} (and --psf) to take the relief it develops, "
            f"or give its recipe, or the float TIFF of heights")))
    recipe = side.get("recipe")
    max_depth = recipe.get("max_depth") if isinstance(recipe, dict) else None
    if args.calibration == "linear" and not max_depth:
        raise UsageError(f"{source.name}: the linear calibration needs the relief's max_depth, "
                         f"which only the recipe gives: give the recipe instead")
    if gray.dtype == np.bool_:
        gray = gray.astype(np.uint8) * 255
    g_max = 65535 if gray.dtype.itemsize > 1 else 255
    calibration = load_calibration(args.calibration, max_depth=float(max_depth or 1.0),
                                   g_max=g_max)
    psf = parse_psf(args.psf, where="--psf") if args.psf else None
    machine = None
    if args.machine:  # its gray response, and its PSF unless --psf gives one
        from .options import load_machine_option

        machine = load_machine_option(args.machine)
        if psf is None:
            psf = machine.psf()
    response = machine.response(calibration.g_max) if machine is not None else None
    depth = ForwardModel(calibration, pixel, psf=psf,
                         response=response).predict(gray).astype(np.float64)
    polarity = args.depth_of or side.get("polarity") or "resist"
    if not args.quiet:
        print(f"optics: {source.name} is a gray mask: its relief is the depth it develops "
              f"through {args.calibration}" + (f" and {args.psf}" if args.psf else "")
              + (f" on {machine.name}" if machine is not None else "")
              + f", as {'the cast (mold)' if polarity == 'mold' else 'the resist'}"
              + ("" if args.depth_of or side.get("polarity") else " (--depth-of mold for a "
                                                                  "cast)"), file=sys.stdout)
    return depth if polarity == "mold" else float(depth.max()) - depth


def _window(text, heights, predicted, pixel):
    """The relief (and prediction) inside X0,Y0,X1,Y1 µm, snapped to whole pixels."""
    from ..errors import UsageError
    from ..units import parse_length

    try:
        x0, y0, x1, y1 = (parse_length(v) for v in text.split(","))
    except Exception:
        raise UsageError(f"--window {text!r} must be X0,Y0,X1,Y1 in µm") from None
    rows, cols = heights.shape
    c0, c1 = round(x0 / pixel), round(x1 / pixel)
    r0, r1 = round(rows - y1 / pixel), round(rows - y0 / pixel)
    if not (0 <= c0 < c1 <= cols and 0 <= r0 < r1 <= rows):
        raise UsageError(f"--window {text} must lie inside the {cols * pixel:g} x "
                         f"{rows * pixel:g} µm canvas with x0 < x1 and y0 < y1")
    crop = (slice(r0, r1), slice(c0, c1))
    return (heights[crop], None if predicted is None else predicted[crop],
            [c0 * pixel, (rows - r1) * pixel, c1 * pixel, (rows - r0) * pixel])


def _g(value) -> str:
    return "n/a" if value is None else f"{value:.4g}"

