"""Mack development by fast marching: its cost on a frame and how far it departs from the local
model.

    python benchmarks/bench_development.py [--repeat 1] [--steps 8 16]

For the 1920 x 1080 frames of the stairs and lens-array figures (0.5 µm pixels), the exposure is
the mask's gray over its highest gray (the deepest level fully exposed) blurred by a 1.5 µm
Gaussian; an illustrative positive resist (r_max 0.1
µm/s, r_min 0.0005 µm/s, n 5, m_th 0.3, bleach 2, 60 s, 10 µm thick) develops it. Prints, per
number of depth steps, the median seconds of ``develop`` (after imports), the peak resident
memory, and the RMS and largest difference of the front's depth against the local model
(``local_depth``, each pixel alone), with the load average. With ``--skfmm`` (scikit-fmm
installed), the same grid is also marched by ``skfmm.travel_time(order=2)`` in the same run, for
the ratio of times and the largest difference of the depths.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time
from pathlib import Path

SHAPES = Path(__file__).resolve().parent.parent / "shapes"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--steps", type=int, nargs="+", default=[8, 16])
    parser.add_argument("--skfmm", action="store_true", help="also time scikit-fmm")
    parser.add_argument("--figures", nargs="+", default=["fig3-stairs", "fig5-lens-array"])
    args = parser.parse_args()

    import numpy as np
    from scipy.ndimage import gaussian_filter

    from graylitho_cad import render
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.exposure.forward.development import MackDevelopment

    model = MackDevelopment(r_max=0.1, r_min=0.0005, n=5, m_th=0.3, bleach=2.0, time=60.0,
                            thickness=10.0)
    print(f"load average {os.getloadavg()[0]:.2f}")
    model.develop(np.zeros((4, 4)), 1.0)  # numba compiles (or loads) the marcher
    for name in args.figures:
        recipe = load_recipe(SHAPES / f"{name}.yaml")
        gray = render(recipe).gray
        pixel = recipe.canvas.pixel
        exposure = gaussian_filter(gray.astype(np.float64) / max(int(gray.max()), 1), 1.5 / pixel,
                                   mode="constant")
        start = time.perf_counter()
        local = model.local_depth(exposure)
        local_s = time.perf_counter() - start
        print(f"{name}: {gray.shape[1]} x {gray.shape[0]} px, local depth "
              f"{float(local.min()):.2f}..{float(local.max()):.2f} µm in {local_s:.3f} s")
        for steps in args.steps:
            times = []
            for _ in range(args.repeat):
                start = time.perf_counter()
                depth = model.develop(exposure, pixel, dz=model.thickness / steps)
                times.append(time.perf_counter() - start)
            diff = depth - local
            peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            print(f"  {steps:3d} depth steps: {statistics.median(times):7.2f} s (median of "
                  f"{args.repeat}), {statistics.median(times) / local_s:6.0f} x the local model, "
                  f"peak RSS {peak:.0f} MiB; front - local: RMS "
                  f"{float(np.sqrt(np.mean(diff ** 2))):.3f} µm, max {float(diff.max()):.3f} µm, "
                  f"min {float(diff.min()):.3f} µm; load {os.getloadavg()[0]:.2f}")
            if args.skfmm:
                other = _skfmm_times(model, exposure, pixel, model.thickness / steps, args.repeat)
                ours, theirs = statistics.median(times), statistics.median(other[0])
                print(f"      scikit-fmm: {theirs:7.2f} s (median of {args.repeat}); own / "
                      f"scikit-fmm {ours / theirs:.2f}; largest depth difference "
                      f"{float(np.abs(other[1] - depth).max()):.4f} µm; load "
                      f"{os.getloadavg()[0]:.2f}")


def _skfmm_times(model, exposure, pixel, dz, repeat):
    """The same front marched by scikit-fmm: the seconds of each run and the depth."""
    import math

    import numpy as np
    import skfmm

    from graylitho_cad.exposure.forward.development import _front_depth

    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        nz = int(math.ceil(model.thickness / dz)) + 1
        z = (np.arange(nz + 1) - 0.5) * dz
        speed = model.rate(model.inhibitor(exposure[None, :, :], np.maximum(z, 0.0)[:, None,
                                                                                     None]))
        phi = np.broadcast_to(z[:, None, None], speed.shape).copy()
        arrival = np.asarray(skfmm.travel_time(phi, speed, dx=[dz, pixel, pixel], order=2))
        arrival[0] = -arrival[0]
        depth = _front_depth(arrival, z, model.time, model.thickness)
        times.append(time.perf_counter() - start)
    return times, depth


if __name__ == "__main__":
    main()
