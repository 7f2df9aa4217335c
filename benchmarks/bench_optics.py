"""Thin-element optics: seconds per analysis against the canvas size, and how the focal length
and Strehl ratio of one lens move with the pixel (sampling convergence).

    python benchmarks/bench_optics.py [--repeat 3]

A plano-convex lens of diameter D and vertex radius 1.25 D (n = 1.5, 633 nm) is rendered on a
canvas D + 4 µm wide at 0.5, 0.4 and 0.25 µm and analysed; then canvases of 64 to 256 µm
at 0.5 µm time the analysis (median of the repeats, with the padding the command uses).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def lens_heights(diameter: float, pixel: float) -> np.ndarray:
    from graylitho_cad import Recipe, render

    radius = 1.25 * diameter
    a = diameter / 2
    sag = radius - np.sqrt(radius ** 2 - a ** 2)
    size = diameter + 4
    recipe = Recipe.create(size=(size, size), pixel=pixel, max_depth=float(np.ceil(sag + 1)),
                           polarity="mold", shapes=[{"type": "lens", "at": [size / 2, size / 2],
                                                     "diameter": diameter, "sag": float(sag)}])
    return render(recipe).heights


def main() -> int:
    from graylitho_cad.optics import analyse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print("sampling: D = 40 µm, R = 50 µm, f = R / (n - 1) = 100 µm")
    print(f"{'pixel um':>9} {'focal um':>9} {'spot um':>8} {'strehl':>7} {'seconds':>8}")
    for pixel in (0.5, 0.4, 0.25):
        h = lens_heights(40.0, pixel)
        start = time.perf_counter()
        r = analyse(h, pixel=pixel, wavelength=0.633, index=1.5, z_range=(40, 200)).report
        print(f"{pixel:9.2f} {r['focal_length_um']:9.2f} {r['spot_fwhm_um']:8.3f} "
              f"{r['strehl']:7.4f} {time.perf_counter() - start:8.2f}")
    print("\ntime against canvas size (pixel 0.5 µm)")
    print(f"{'canvas um':>10} {'padded px':>10} {'median s':>9} {'s / Mpx':>8}")
    for diameter in (60.0, 124.0, 252.0):
        h = lens_heights(diameter, 0.5)
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            r = analyse(h, pixel=0.5, wavelength=0.633, index=1.5,
                        z_range=(diameter, 4 * diameter))
            times.append(time.perf_counter() - start)
        side = r.report["sampling"]["padded_px"][0]
        median = statistics.median(times)
        print(f"{diameter + 4:10.0f} {side:10d} {median:9.2f} {median / (side * side / 1e6):8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
