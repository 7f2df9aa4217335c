"""The ``graylitho compare`` and ``graylitho recalibrate`` commands: measured profiles against the
design, and new calibrations from them.

``register`` adds the subcommands to an argparse ``subparsers`` object; the handlers return the
exit status and raise a :class:`~graylitho_cad.errors.GrayLithoError` for bad input.
"""

from __future__ import annotations

import argparse

from .render_common import psf_argument


def _length(text: str) -> float:
    from ..units import parse_length

    try:
        return parse_length(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``graylitho compare`` and ``graylitho recalibrate``."""
    p = subparsers.add_parser(
        "compare", help="compare a measured profile or height map with the design",
        description="Align a profilometer scan (Dektak-style CSV/text, plain columns) or a height "
                    "map (float TIFF, x y z text, Gwyddion .gsf) with the design depth along a "
                    "line (fitting the shift, and levelling offset and tilt on the unexposed "
                    "top or --reference only, so that a depth error is reported), and report "
                    "residuals overall and per segment as JSON. With --manifest, report a "
                    "filled chip or sweep manifest instead.")
    p.add_argument("scan", nargs="?", metavar="SCAN", help="scan or height map file")
    p.add_argument("--design", metavar="RECIPE.yaml|DEPTH.tif",
                   help="the recipe, or a float32 depth TIFF (design or predicted depth, µm)")
    p.add_argument("--line", metavar="X0,Y0,X1,Y1",
                   help="the scanned line, design µm (without it a height map is compared over "
                        "its area)")
    p.add_argument("-o", "--output", required=True, metavar="REPORT.json")
    p.add_argument("--x-unit", help="unit of the scan's positions (um, nm, Å, A, mm)")
    p.add_argument("--z-unit", help="unit of the scan's heights (um, nm, Å, A, mm)")
    p.add_argument("--z-column", type=int, metavar="N",
                   help="1-based column of the heights in a profile export (default 2)")
    p.add_argument("--pixel", help="pixel size of a height map without tags, µm")
    p.add_argument("--origin", metavar="X,Y",
                   help="where a height map's lower-left corner lies on the design, µm "
                        "(default: the file's coordinates, or a 2-D alignment for a TIFF)")
    p.add_argument("--tip-radius", type=_length, default=0.0, metavar="R",
                   help="stylus tip radius, µm (the expected surface is dilated by the tip)")
    p.add_argument("--skip-edge", type=_length, default=0.0, metavar="S",
                   help="µm left out of the statistics either side of the outer transitions")
    p.add_argument("--reference", metavar="START:STOP,...",
                   help="stretches (µm along the line) of untouched resist to level the scan "
                        "on (default: the design's unexposed top beside the structures)")
    p.add_argument("--segments", metavar="NAME:START:STOP,...",
                   help="segments (µm along the line) instead of the automatic ones")
    p.add_argument("--calibration", metavar="C",
                   help="compare with the depth predicted through this calibration (the "
                        "recipe's own if only --psf is given)")
    p.add_argument("--psf", metavar="P", type=psf_argument,
                   help="point spread for the prediction: 'gaussian 1.5 um', a mapping as in a "
                        "recipe ('{kind: sum, terms: [...]}') or a YAML file of one "
                        "(default: the recipe's, else the machine's)")
    p.add_argument("--machine", metavar="NAME|PROFILE.yaml",
                   help="the machine the mask was exposed on: its gray response and point "
                        "spread (default: the recipe's machine:)")
    p.add_argument("--mask", metavar="MASK.tif",
                   help="the mask of a depth TIFF (as rendered, before mirror)")
    p.add_argument("--max-shift", type=_length, metavar="D", help="largest |shift| searched, µm")
    p.add_argument("--shift", type=_length, metavar="D", help="keep the shift fixed, µm")
    p.add_argument("--fit-psf", choices=("gaussian",),
                   help="also fit the PSF width that makes the prediction match the scan")
    p.add_argument("--fit-dose", action="store_true",
                   help="also fit the dose scale k (a drift of the machine's dose) whose "
                        "prediction f(k K * e) matches the scan over all its points")
    p.add_argument("--manifest", metavar="CELLS.csv",
                   help="a filled chip or sweep manifest: report each cell, designed against "
                        "measured (no SCAN)")
    p.add_argument("--plot", metavar="PLOT.png", help="also draw the comparison as a PNG")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=compare_command)

    r = subparsers.add_parser(
        "recalibrate", help="refit a calibration from compare reports of known masks",
        description="Take (gray, depth) points where the mask is locally constant (farther than "
                    "3 sigma of the PSF from any edge) from compare reports, and fit them into a "
                    "new calibration YAML whose metadata names the scans.")
    r.add_argument("reports", nargs="+", metavar="REPORT.json")
    r.add_argument("-o", "--output", required=True, metavar="NEW.yaml")
    r.add_argument("--psf", metavar="P", type=psf_argument,
                   help="PSF for the 3-sigma margin (default: the reports')")
    r.add_argument("--machine", metavar="NAME|PROFILE.yaml",
                   help="the machine the masks were exposed on (its PSF gives the margin; the "
                        "reports must have been compared through its gray response)")
    r.add_argument("--margin", type=_length, metavar="M",
                   help="distance from edges, µm, instead of 3 sigma")
    r.add_argument("--base", metavar="OLD",
                   help="an earlier calibration (name or file) whose points outside the gray "
                        "range the scans measured are kept")
    r.add_argument("--model", default="auto", help="curve model (default auto)")
    r.add_argument("--name", help="calibration name (default: the output's stem)")
    r.add_argument("--min-points", type=int, default=5,
                   help="fewest scan points a level needs (default 5)")
    r.add_argument("--plot", metavar="PLOT.png", help="also draw the fit as a PNG")
    r.add_argument("--force", action="store_true", help="overwrite existing outputs")
    r.set_defaults(func=recalibrate_command)
    return p


def _outputs(args) -> list[str]:
    return [args.output, *([args.plot] if args.plot else [])]


def compare_command(args: argparse.Namespace) -> int:
    """Handler of ``graylitho compare``."""

    from ..errors import UsageError
    from ..io.atomic import check_outputs_writable

    check_outputs_writable(_outputs(args), force=args.force,
                           names="the report and its plot")
    if args.manifest:
        if args.scan or args.line:
            raise UsageError("--manifest reports a manifest: give no SCAN and no --line")
        return _manifest(args)
    if not args.scan or not args.design:
        raise UsageError("compare needs SCAN, --design and --line (or --manifest)")
    from ..measure.compare import parse_reference, parse_segments
    from ..measure.expected import load_expected
    from ..measure.profile import parse_line
    from ..measure.report import compare_scan, write_report
    from ..measure.scan import read_scan
    from .options import parse_pixel

    line = parse_line(args.line) if args.line else None
    if line is None and (args.fit_psf or args.plot or args.fit_dose):
        raise UsageError("--fit-psf, --fit-dose and --plot work along a --line")
    segments = parse_segments(args.segments) if args.segments else None
    reference = parse_reference(args.reference) if args.reference else None
    origin = _origin(args.origin) if args.origin else None
    pixel = parse_pixel(args.pixel) if args.pixel is not None else None
    scan = read_scan(args.scan, x_unit=args.x_unit, z_unit=args.z_unit, pixel=pixel,
                     z_column=args.z_column)
    if line is None and scan.kind != "map":
        raise UsageError(f"{args.scan}: a profile scan needs --line (only a height map is "
                         f"compared over its area)")
    expected = load_expected(args.design, calibration=args.calibration, psf=args.psf,
                             mask=args.mask, machine=args.machine)
    report = compare_scan(scan, expected, line, tip_radius=args.tip_radius,
                          skip_edge=args.skip_edge, segments=segments, max_shift=args.max_shift,
                          shift=args.shift, reference=reference, origin=origin)
    if args.fit_psf:
        report["psf_fit"] = _fit_psf(args, report, scan, line, expected)
    import sys

    for warning in report.get("warnings") or []:
        print(f"graylitho: warning: {warning}", file=sys.stderr)
    blurred = _shift_against_sharp_walls(args, report, expected, line, scan)
    if blurred:
        print(f"graylitho: warning: {blurred}", file=sys.stderr)
    if args.fit_dose and line is not None:  # (refused above without a line)
        from ..measure.psf_fit import fit_dose_scale

        x, z = _along_line(scan, report, line)
        report["dose_fit"] = fit_dose_scale(x, z, line, expected, tip_radius=args.tip_radius,
                                            shift=report["shift"], reference=reference)
        if not report["dose_fit"]["separable"]:
            print(f"graylitho: warning: {args.scan}: the dose scale k = "
                  f"{report['dose_fit']['scale']:.4g} cannot be told from an error of the curve "
                  f"along this line (a scale and offset of the predicted depth explain "
                  f"{100 * report['dose_fit']['explained']:.1f} % of what k changes): it may "
                  f"absorb a calibration error", file=sys.stderr)
    lv = report.get("levelling") or {}
    if lv.get("design_depth"):
        print(f"graylitho: warning: the scan is levelled on stretches of design depth "
              f"{lv['design_depth']:.4g} µm, not on the unexposed top: a depth error there is "
              f"absorbed", file=sys.stderr)
    from ..io.commit import OutputSet

    # The report and its plot: one committed set.
    with OutputSet(args.output, sidecar=None, others=(args.plot,), force=args.force) as out:
        write_report(report, out.part(args.output), force=True)
        if args.plot:
            _plot(args, report, out.part(args.plot))
    if not args.quiet:
        _print_summary(args, report, over_area=line is None)
        from pathlib import Path

        print(f"compare: read {Path(args.scan).name}: {scan.read_as}")
    return 0


#: A step of the design between neighbouring samples of the line beyond this share of its depth
#: range is a wall; scan points closer than NEAR_WALL (µm) are at it. A scan's walls are blurred
#: when its residuals there are twice those elsewhere and beyond BLUR_SHARE of the depth range.
WALL_SHARE, NEAR_WALL, BLUR_SHARE = 0.1, 3.0, 0.02


def _shift_against_sharp_walls(args: argparse.Namespace, report: dict, expected, line,
                               scan) -> str | None:
    """The warning of a shift fitted against the design's sharp walls (no prediction): a scan's
    walls are blurred by the exposure's point spread, and through a nonlinear contrast curve not
    symmetrically, so the best shift against sharp walls is biased; None when the shift was
    fitted against a prediction, given, or the line crosses no wall."""
    import numpy as np

    if line is None or expected.predicted is not None or args.shift is not None:
        return None
    curves = report.get("_curves") or {}
    design = np.asarray(curves.get("design", ()), dtype=np.float64)
    design = design[np.isfinite(design)]
    if design.size < 2 or not np.ptp(design) > 0:
        return None
    grid = np.asarray(curves["u"], dtype=np.float64)
    full = np.asarray(curves["design"], dtype=np.float64)
    jumps = np.flatnonzero(np.abs(np.diff(full)) > WALL_SHARE * np.ptp(design))
    walls = int(jumps.size)
    if not walls:
        return None
    # Only when the scan's walls are blurred: its residuals crowd there.
    u = np.asarray(curves["scan_u"], dtype=np.float64)
    res = np.asarray(curves["residual"], dtype=np.float64)
    at = (grid[jumps] + grid[jumps + 1]) / 2
    distance = np.min(np.abs(u[:, None] - at[None, :]), axis=1)
    # A wall is as sharp as the scan samples it (a height map's pixel): only beyond that.
    step = float(scan.pixel) if getattr(scan, "kind", "") == "map" else \
        float(np.median(np.diff(np.sort(u)))) if u.size > 1 else 0.0
    near = (distance > 1.5 * step) & (distance < NEAR_WALL)
    far = distance >= NEAR_WALL
    ok = np.isfinite(res)
    if not (near & ok).any() or not (far & ok).any():
        return None
    rms_near = float(np.sqrt(np.mean(res[near & ok] ** 2)))
    rms_far = float(np.sqrt(np.mean(res[far & ok] ** 2)))
    if not rms_near > 2 * max(rms_far, BLUR_SHARE * float(np.ptp(design))):
        return None
    recipe = str(args.design).lower().endswith((".yaml", ".yml"))
    how = ("--psf 'gaussian SIGMA um' (the recipe's mask is known; --mask MASK.tif for the one "
           "exposed)" if recipe else "--mask MASK.tif --psf 'gaussian SIGMA um' --calibration "
                                      "C")
    return (f"the shift {report['shift']:.4g} µm was fitted against the design's sharp walls "
            f"({walls} along the line), but the scan's walls are blurred (RMS {rms_near:.3g} µm "
            f"within {NEAR_WALL:g} µm of them, {rms_far:.3g} µm elsewhere) by the exposure's "
            f"point spread, not symmetrically through the contrast curve: the shift is biased "
            f"and the residuals at the walls are the blur's; compare against the prediction "
            f"with {how}")


def _along_line(scan, report: dict, line):
    """The scan's points along the line (a height map placed at the fitted origin first)."""
    from ..measure.report import map_profile

    if scan.kind == "map":
        import dataclasses

        placed = dataclasses.replace(scan, origin=tuple(report["origin"]["value"]))
        return map_profile(placed, line)
    return scan.x, scan.z


def _fit_psf(args: argparse.Namespace, report: dict, scan, line, expected) -> dict:
    """The Gaussian PSF that best explains the scan, its source naming the scan."""
    from pathlib import Path

    from ..measure.psf_fit import fit_gaussian_psf

    x, z = _along_line(scan, report, line)
    fitted = fit_gaussian_psf(x, z, line, expected, tip_radius=args.tip_radius,
                              shift=report["shift"])
    fitted["machine_profile"]["source"] += f", scan {Path(args.scan).name} sha256 " \
        f"{scan.sha256[:12]}"
    return fitted


def _plot(args: argparse.Namespace, report: dict, path) -> None:
    """The design, levelled scan and residual along the line, as a PNG."""
    from pathlib import Path

    import numpy as np

    from ..io.profile_plot import render_profile_plot, write_png

    c = report["_curves"]
    ok = np.isfinite(c["residual"])
    u = c["scan_u"][ok]
    levelled = c["scan_z"][ok] - c["offset"] - c["tilt"] * u
    title = (f"{Path(args.scan).name} vs {Path(args.design).name}: shift "
             f"{report['shift']:.4g} um, tilt {report['tilt']:.3g}, RMS "
             f"{report['rms'] if report['rms'] is None else round(report['rms'], 4)} um")
    image = render_profile_plot(c["u"], c["design"], u, levelled, c["residual"][ok],
                                predicted=c["predicted"], title=title)
    write_png(image, path, force=True)


def _print_summary(args: argparse.Namespace, report: dict, *, over_area: bool) -> None:
    """The report's figures in a few lines on stdout."""
    if over_area:
        print(f"compare: over the area: shift {report['shift']} µm, offset "
              f"{report['offset']:.4g} µm, tilt {report['tilt']}, RMS {report['rms']:.4g} µm "
              f"over {report['n_points']} pixels, {len(report['segments'])} flat levels")
        print(f"wrote {args.output}")
        return
    rms = "n/a" if report["rms"] is None else f"{report['rms']:.4g} µm"
    lv = report["levelling"]
    mean = "" if report["mean_error"] is None else \
        f", mean error off the top {report['mean_error']:+.4g} µm (measured - designed depth)"
    print(f"compare: shift {report['shift']:.4g} µm, offset {report['offset']:.4g} µm, "
          f"tilt {report['tilt']:.3g}" + ("" if lv["tilt_fitted"] else " (not fitted)")
          + f" levelled on the {lv['on']} ({lv['n_points']} points), RMS {rms} over "
          f"{report['n_points']} points{mean}, {len(report['segments'])} segments")
    if args.fit_dose:
        f = report["dose_fit"]
        print(f"compare: dose fit: k = {f['scale']:.4g} on exposure (RMS {f['rms']:.4g} µm; at "
              f"k = 1 {f['rms_at_1']:.4g} µm)" + (" at the limit of the search"
                                                    if f["at_search_limit"] else ""))
    if args.fit_psf:
        f = report["psf_fit"]
        print(f"compare: PSF fit: {f['psf']} (RMS {f['rms']:.4g} µm; without blur "
              f"{f['rms_without_blur']:.4g} µm)"
              + (" at the limit of the search" if f["at_search_limit"] else ""))
    print(f"wrote {args.output}" + (f" and {args.plot}" if args.plot else ""))


def _origin(text: str) -> tuple[float, float]:
    from ..errors import UsageError
    from ..units import parse_length

    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError("give two lengths")
        return parse_length(parts[0].strip()), parse_length(parts[1].strip())
    except ValueError as error:
        raise UsageError(f"--origin {text!r} must be X,Y (µm): {error}") from None


def _manifest(args) -> int:
    from ..io.commit import OutputSet
    from ..measure.manifest import manifest_report, write_manifest_plot
    from ..measure.report import write_report

    report = manifest_report(args.manifest, calibration=args.calibration)
    with OutputSet(args.output, sidecar=None, others=(args.plot,), force=args.force) as out:
        write_report(report, out.part(args.output), force=True)
        if args.plot:
            write_manifest_plot(report, out.part(args.plot), force=True)
    if not args.quiet:
        s = report["summary"]
        print(f"compare: {report['kind']} manifest: {s['cells_measured']} of {s['cells']} cells "
              f"measured" + (f", RMS error {s['rms']:.4g} µm" if s.get("rms") is not None else ""))
        print(f"wrote {args.output}" + (f" and {args.plot}" if args.plot else ""))
    return 0


def recalibrate_command(args: argparse.Namespace) -> int:
    """Handler of ``graylitho recalibrate``."""
    from pathlib import Path

    from ..errors import CalibrationError
    from ..exposure.calibration.calibrations import FittedCalibration
    from ..exposure.calibration.contrast import get_model
    from ..io.atomic import check_outputs_writable
    from ..measure.recalibrate import recalibrate
    from .calibrate import write_fit_and_plot

    if args.model != "auto":
        get_model(args.model)
    check_outputs_writable(_outputs(args), force=args.force,
                           names="the calibration and its plot")
    name = args.name or Path(args.output).stem
    try:
        fit, points = recalibrate(args.reports, psf=args.psf, margin=args.margin,
                                  model=args.model, name=name, min_points=args.min_points,
                                  base=args.base,
                                  machine=args.machine)
    except CalibrationError as error:
        if args.base and "monotone in neither direction" in str(error):
            raise CalibrationError(_base_disagrees(error, args)) from None
        raise
    cal = FittedCalibration(fit)
    write_fit_and_plot(fit, cal, args.output, args.plot, force=args.force,
                       old=_old_curve(args.base) if args.base and args.plot else None)
    print(f"recalibrate: {name}: {len(points['gray'])} levels from {len(args.reports)} "
          f"report(s) (margin {points['margin']:.3g} µm from edges), model {fit.model}, "
          f"residual RMS {fit.residual_rms:.3g} µm, valid gray {cal.threshold_gray}.."
          f"{cal.reach_gray}")
    machine = fit.metadata.get("machine")
    print(f"recalibrate: machine {machine or 'none'}"
          + (f", gray response {fit.metadata['response']['kind']}"
             if "response" in fit.metadata else ""))
    if "base" not in fit.metadata:
        import sys

        lo, hi = fit.metadata["refitted"]["gray"]
        print(f"graylitho: warning: the scans measured gray {lo}..{hi} only: without "
              f"--base the new curve knows nothing below {lo} (it is anchored at gray 0, depth "
              f"0, so the old threshold is lost) nor above {hi} (its reach); give --base OLD "
              f"to keep the earlier calibration's points there", file=sys.stderr)
    if "dose_scale" in fit.metadata.get("refitted", {}):
        import sys

        refitted = fit.metadata["refitted"]
        print(f"recalibrate: refitted {fit.metadata['base']['file']} by the dose scale k = "
              f"{refitted['dose_scale']:.5g} of the reports' --fit-dose, on exposure through "
              f"the gray response ({refitted['response']['kind']}): f_new(e) = f_old(k e)")
        if refitted["gray"][1] < fit.g_max:
            print(f"graylitho: warning: {refitted['outside']}", file=sys.stderr)
        if refitted["confounded"]:
            print(f"graylitho: warning: {', '.join(refitted['confounded'])}: the scan cannot "
                  f"tell the dose scale k from an error of the curve (a scale and offset of the "
                  f"predicted depth explain what k changes): k may absorb a calibration error; "
                  f"scan structures that use more of the curve (a ramp, lenses, several "
                  f"levels)",
                  file=sys.stderr)
    elif "base" in fit.metadata:
        kept = fit.metadata["base"]["kept_gray"]
        print(f"recalibrate: kept {len(kept)} levels of {fit.metadata['base']['file']} outside "
              f"the measured range {min(points['gray'])}..{max(points['gray'])}")
        update = fit.metadata["update"]
        held = update["limited_gray"]
        print(f"recalibrate: damped update from {fit.metadata['base']['file']}: largest step "
              f"{update['largest_step_um']:.3g} µm (the scans asked for up to "
              f"{update['largest_wanted_um']:.3g} µm)"
              + (f", {len(held)} levels held at the trust region" if held else ""))
    from .calibrate import warn_about_fit

    warn_about_fit(fit, what=f"recalibrate {name}")
    for source in points["sources"]:
        if source.get("read_from") == "blurred exposure":
            print(f"recalibrate: {source['report']}: too few regions of constant level (a "
                  f"corrected mask?); every scan point read at its blurred exposure K * e(g)")
    print(f"wrote {args.output}" + (f" and {args.plot}" if args.plot else ""))
    return 0


def _base_disagrees(error, args) -> str:
    """The refusal of scans and a base curve that together are monotone in neither direction,
    pointing to the way that works: the dose changed, fit it (``compare --fit-dose``)."""
    return (f"{error}; with --base {args.base} the points outside the scanned levels are the "
            f"old curve's, so the scans disagree with it: if the dose changed since (lamp, "
            f"exposure time, development), the whole curve moved: run compare --fit-dose on "
            f"the scans, then recalibrate those reports with --base {args.base}, which refits "
            f"the old curve by the dose scale k on exposure (f_new(e) = f_old(k e))")


def _old_curve(spec: str):
    """The curve of an earlier calibration (a name or a file) over its measured range, for the
    recalibration's plot: ``(name, gray, depth)``."""
    import numpy as np

    from ..exposure.calibration.calibrations import resolve_calibration
    from ..measure.recalibrate import old_curve

    old = old_curve(spec)
    gray = np.linspace(0, old.measured_gray[1], 400)
    return resolve_calibration(spec).stem, gray, old.evaluate(gray)
