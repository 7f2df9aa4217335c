"""The ``graylitho calibrate`` command: fit, invert, plot and store a contrast curve.

``register`` adds the subcommand to an argparse ``subparsers`` object and sets ``func`` to its
handler. The handler takes the parsed arguments, returns the exit status and raises a
:class:`~graylitho_cad.errors.GrayLithoError` for bad input (``cli.main`` prints it as one line).
Heavy imports happen inside the handlers.
"""

from __future__ import annotations

import argparse


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``graylitho calibrate``: fit, invert, plot and store a contrast curve."""
    p = subparsers.add_parser(
        "calibrate", help="fit a measured contrast curve and store it",
        description="Fit a monotone contrast curve to measured points (CSV gray,depth_um"
                    "[,std_um] or a filled chip manifest), choose the model by cross-validated "
                    "error, and store the fitted calibration as YAML.")
    p.add_argument("measured", metavar="MEASURED.csv", nargs="+",
                   help="measured points; several files (the manifests of chip_1, chip_2, "
                        "...) are pooled, each gray level once")
    p.add_argument("-o", "--output", required=True, metavar="NAME.yaml",
                   help="fitted calibration YAML (e.g. calibrations/NAME.yaml)")
    p.add_argument("--model", default="auto",
                   help="auto (default: smallest cross-validated error), pchip, hd, sigmoid, poly")
    p.add_argument("--meta", metavar="META.yaml",
                   help="metadata YAML (default: MEASURED.meta.yaml if it exists)")
    p.add_argument("--name", help="calibration name (default: metadata name or output stem)")
    p.add_argument("--plot", metavar="PLOT.png", help="also draw the fit as a PNG")
    p.add_argument("--g-max", type=int, default=255,
                   help="largest gray level of the machine (default 255)")
    p.add_argument("--irradiance", type=float, metavar="MW_CM2",
                   help="for a curve measured against dose (a dose_mJ_cm2 column): the "
                        "irradiance at full gray, mW/cm²")
    p.add_argument("--exposure-time", type=float, metavar="S",
                   help="with --irradiance: the exposure time, s")
    p.add_argument("--machine", metavar="NAME|PROFILE.yaml",
                   help="take irradiance, exposure time and gray response from a machine "
                        "profile")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.set_defaults(func=calibrate_command)
    return p


def calibrate_command(args: argparse.Namespace) -> int:
    """Handler of ``graylitho calibrate``."""
    from pathlib import Path

    from ..exposure.calibration.calibrations import FittedCalibration
    from ..exposure.calibration.contrast import fit_curve, get_model, pool_curves, read_curve
    from ..io.atomic import check_outputs_writable

    if args.model != "auto":
        get_model(args.model)
    check_outputs_writable([args.output, *([args.plot] if args.plot else [])], force=args.force,
                           names="the fitted calibration and its plot")
    dose = response = None
    if args.machine:
        from ..machines.profile import load_machine

        profile = load_machine(args.machine, base_dir=Path.cwd(), where="--machine")
        dose, response = profile.dose(), profile.response(args.g_max)
    if (args.irradiance is None) != (args.exposure_time is None):
        from ..errors import UsageError

        raise UsageError("--irradiance and --exposure-time go together")
    if args.irradiance is not None:
        from ..exposure.calibration.response import DoseScale

        dose = DoseScale(irradiance=args.irradiance, time=args.exposure_time)
    curves = [read_curve(path, g_max=args.g_max, meta=args.meta, dose=dose,
                         response=response) for path in args.measured]
    for path, part in zip(args.measured, curves):
        print(f"calibrate: read {Path(path).name}: {part.read_as}")
    curve = curves[0] if len(curves) == 1 else pool_curves(curves)
    name = args.name or str(curve.metadata.get("name", "")) or Path(args.output).stem
    fit = fit_curve(curve, model=args.model, name=name)
    cal = FittedCalibration(fit)
    write_fit_and_plot(fit, cal, args.output, args.plot, force=args.force)
    scores = fit.cv["models"]
    chosen = scores.get(fit.model)
    others = ", ".join(f"{k} {v['rms_um']:.3g}" if v else f"{k} n/a" for k, v in scores.items())
    from ..errors import one_line

    print(f"calibrate: {one_line(name)}: model {fit.model}"
          + (f" (CV RMS {chosen['rms_um']:.3g} µm; {others})" if chosen else "")
          + f", residual RMS {fit.residual_rms:.3g} µm, reach {cal.max_reach:.4g} µm at gray "
          f"{cal.reach_gray}, valid gray {cal.threshold_gray}..{cal.reach_gray}")
    warn_about_fit(fit, what=", ".join(Path(p).name for p in args.measured))
    if fit.metadata.get("illustrative"):
        print("calibrate: note: the metadata marks this curve as illustrative, not measured")
    print(f"wrote {args.output}" + (f" and {args.plot}" if args.plot else ""))
    return 0


def warn_about_fit(fit, *, what: str) -> None:
    """Print on stderr what the fit's points and errors say about its quality (see
    :mod:`~graylitho_cad.exposure.calibration.fit_warnings`)."""
    import sys

    import numpy as np

    from ..exposure.calibration.fit_warnings import curve_warnings

    depth = np.asarray(fit.points["depth_um"], dtype=np.float64)
    for warning in curve_warnings(fit.points["gray"], depth, fit.points["std_um"],
                                  direction=fit.direction, reach=float(np.ptp(depth)),
                                  model=fit.model, cv=fit.cv["models"].get(fit.model),
                                  source=what, scored=bool(fit.cv["models"])):
        print(f"graylitho: warning: {warning}", file=sys.stderr)


def write_fit_and_plot(fit, calibration, output, plot, *, force: bool, old=None) -> None:
    """The fitted calibration and its plot (if asked; ``old``: the earlier curve drawn beside
    it, see :func:`~graylitho_cad.io.calibration_plot.write_plot`), one committed set: a plot
    never stands beside a fit it does not show."""
    from ..exposure.calibration.contrast import write_fit
    from ..io.commit import OutputSet

    with OutputSet(output, sidecar=None, others=(plot,), force=force) as out:
        write_fit(fit, out.part(output), force=True)
        if plot:
            from ..io.calibration_plot import write_plot

            write_plot(fit, calibration, out.part(plot), force=True, old=old)
