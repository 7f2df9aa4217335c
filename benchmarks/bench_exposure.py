"""Exposure model: how fast a frame is simulated and corrected, and how much correction gains.

    python benchmarks/bench_exposure.py [--repeat 3]

Prints, for the 1920 x 1080 figure frames with the bundled illustrative curve and a 1.5 µm
Gaussian at 0.5 µm pixels: the time to simulate a frame (after imports, median of the repeats),
and for the stairs and the lens array the time to correct, the predicted RMS before and after,
the gain, and the rounded result against what the optimiser reached unrounded.

Targets: simulate < 1 s; correct the stairs frame < 30 s on 2 cores, the rounded RMS within
10 % of the unrounded.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from pathlib import Path

SHAPES = Path(__file__).resolve().parent.parent / "shapes"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    from graylitho_cad import render
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.exposure.correction.correct import correct
    from graylitho_cad.exposure.forward.model import ForwardModel
    from graylitho_cad.exposure.psf.spread import parse_psf

    psf = parse_psf("gaussian 1.5 um")
    for name in ("fig3-stairs", "fig5-lens-array"):
        recipe = load_recipe(SHAPES / f"{name}.yaml")
        recipe = dataclasses.replace(recipe, calibration="illustrative-thick-positive")
        rendering = render(recipe)
        model = ForwardModel(rendering.calibration, recipe.canvas.pixel, psf=psf)
        model.predict(rendering.gray[:64, :64])  # warm
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            model.predict(rendering.gray)
            times.append(time.perf_counter() - start)
        print(f"{name}: simulate 1920 x 1080, gaussian 1.5 um: median "
              f"{statistics.median(times):.3f} s (min {min(times):.3f}, target < 1 s)")
        times, result = [], None
        for _ in range(max(1, args.repeat - 1)):
            start = time.perf_counter()
            result = correct(rendering.depth, model, max_depth=recipe.max_depth,
                             start=rendering.gray)
            times.append(time.perf_counter() - start)
        before, after = result.before["rms_um"], result.after["rms_um"]
        unrounded = result.unrounded["rms_um"]
        print(f"{name}: correct: median {statistics.median(times):.2f} s, "
              f"{result.iterations} iterations; predicted RMS {before:.4f} -> {after:.4f} µm "
              f"(gain {before / after:.2f}x); unrounded {unrounded:.4f} µm, rounded/unrounded "
              f"{after / unrounded:.3f} (target <= 1.10); out of reach {result.out_of_reach} px")


if __name__ == "__main__":
    main()
