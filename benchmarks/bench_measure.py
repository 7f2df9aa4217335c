"""Accuracy and speed of the measurement tools on simulated scans of the real rendered designs.

    python benchmarks/bench_measure.py [--trials 10]

1. compare: the published stairs (shapes/fig3-stairs.yaml, 0.5 µm pixels) scanned along a 300 µm
   line at 0.2 µm steps with a 2 µm tip, 20 nm noise, random shift (±20 µm), tilt (±3e-3) and
   offset (±2 µm); errors of the fitted shift and tilt, seconds per comparison (after render).
2. recalibrate: a 16-level ramp (1 µm pixels) exposed through a known curve and a 1.5 µm
   Gaussian PSF; RMS of the refitted curve against the known one over its valid range.
3. PSF fit: the same ramp exposed with sigma 0.75, 1.5 and 3 µm; relative error of the fit and
   seconds per fit.
Prints medians and maxima over the trials.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def simulate(surface_depth, pixel, line, *, shift, tilt, offset, noise, step, rng, tip=0.0):
    from graylitho_cad.measure.profile import sample_bilinear, tip_dilate

    fine = np.linspace(0.0, line.length, int(line.length / 0.02) + 1)
    surface = tip_dilate(-sample_bilinear(surface_depth, pixel, line, fine), fine[1] - fine[0],
                         tip)
    x = np.arange(min(0.0, shift), line.length + max(shift, 0.0), step)
    u = x - shift
    on = (u >= 0) & (u <= line.length)
    z = np.interp(u[on], fine, surface) + offset + tilt * u[on] + rng.normal(0, noise, on.sum())
    return x[on], z


def bench_compare(trials: int) -> None:
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.measure.compare import compare_profile
    from graylitho_cad.measure.profile import parse_line
    from graylitho_cad.pipeline.render_recipe import render

    recipe = load_recipe(ROOT / "shapes" / "fig3-stairs.yaml")
    depth = render(recipe, keep=("depth",)).depth
    line = parse_line("330,270,630,270")
    rng = np.random.default_rng(0)
    shift_err, tilt_err, seconds = [], [], []
    for _ in range(trials):
        shift, tilt, offset = rng.uniform(-20, 20), rng.uniform(-3e-3, 3e-3), rng.uniform(-2, 2)
        x, z = simulate(depth, 0.5, line, shift=shift, tilt=tilt, offset=offset, noise=0.02,
                        step=0.2, rng=rng, tip=2.0)
        start = time.perf_counter()
        report = compare_profile(x, z, line, design=depth, pixel=0.5, tip_radius=2.0,
                                 skip_edge=2.0)
        seconds.append(time.perf_counter() - start)
        shift_err.append(abs(report["shift"] - shift))
        tilt_err.append(abs(report["tilt"] - tilt))
    print(f"compare, fig3-stairs, {trials} scans of {x.size} points: |shift error| median "
          f"{statistics.median(shift_err):.4f} µm, max {max(shift_err):.4f} µm (half a pixel: "
          f"0.25); |tilt error| median {statistics.median(tilt_err):.2e}, max "
          f"{max(tilt_err):.2e}; {statistics.median(seconds):.3f} s per comparison (median)")


def bench_recalibrate_and_psf(trials: int) -> None:
    import tempfile

    from test_recalibrate import RAMP, true_depth

    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.exposure.calibration.calibrations import FittedCalibration
    from graylitho_cad.exposure.calibration.contrast import ContrastCurve, fit_curve
    from graylitho_cad.exposure.forward.model import ForwardModel
    from graylitho_cad.exposure.psf.spread import parse_psf
    from graylitho_cad.measure.compare import compare_profile
    from graylitho_cad.measure.expected import Expected
    from graylitho_cad.measure.profile import edge_distance, parse_line
    from graylitho_cad.measure.psf_fit import fit_gaussian_psf
    from graylitho_cad.measure.recalibrate import recalibration_points
    from graylitho_cad.pipeline.render_recipe import render

    folder = Path(tempfile.mkdtemp())
    (folder / "ramp.yaml").write_text(RAMP)
    rendering = render(load_recipe(folder / "ramp.yaml"), keep=("depth",))
    gray = np.arange(0, 256, 5)
    true_cal = FittedCalibration(fit_curve(ContrastCurve.from_points(gray, true_depth(gray)),
                                           model="pchip", name="true"))
    line = parse_line("20,15,380,15")
    edges = edge_distance(rendering.gray, 1.0)
    rng = np.random.default_rng(1)
    rms_list = []
    sigma_err = {s: [] for s in (0.75, 1.5, 3.0)}
    fit_seconds = []
    for _ in range(trials):
        for sigma in sigma_err:
            model = ForwardModel(true_cal, 1.0, psf=parse_psf(f"gaussian {sigma} um"))
            predicted = model.predict(rendering.gray)
            shift = rng.uniform(-5, 5)
            x, z = simulate(predicted, 1.0, line, shift=shift, tilt=rng.uniform(-2e-3, 2e-3),
                            offset=rng.uniform(-1, 1), noise=0.02, step=0.2, rng=rng)
            report = compare_profile(x, z, line, design=rendering.depth, pixel=1.0,
                                     gray=rendering.gray, edge_dist=edges)
            if sigma == 1.5:
                points = recalibration_points([("r", report)], margin=4.5)
                fit = fit_curve(ContrastCurve.from_points(points["gray"], points["depth"],
                                                          points["std"]), name="new")
                cal = FittedCalibration(fit)
                g = np.arange(cal.threshold_gray, cal.reach_gray + 1)
                rms_list.append(float(np.sqrt(np.mean((fit.evaluate(g) - true_depth(g))**2))))
            expected = Expected(depth=rendering.depth, pixel=1.0, gray=rendering.gray,
                                model=ForwardModel(true_cal, 1.0))
            start = time.perf_counter()
            fitted = fit_gaussian_psf(x, z, line, expected, shift=report["shift"])
            fit_seconds.append(time.perf_counter() - start)
            sigma_err[sigma].append(abs(fitted["sigma"] - sigma) / sigma)
    print(f"recalibrate, 16-level ramp, sigma 1.5 µm, 20 nm noise, {trials} scans: curve RMS "
          f"median {statistics.median(rms_list):.4f} µm, max {max(rms_list):.4f} µm "
          f"(target 0.2)")
    for sigma, errs in sigma_err.items():
        print(f"PSF fit, sigma {sigma} µm: relative error median {statistics.median(errs):.3%}, "
              f"max {max(errs):.3%} (target 10 %)")
    print(f"PSF fit: {statistics.median(fit_seconds):.3f} s per fit (median)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10)
    args = parser.parse_args()
    bench_compare(args.trials)
    bench_recalibrate_and_psf(args.trials)


if __name__ == "__main__":
    main()
