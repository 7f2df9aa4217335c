"""Exposure fields: time to split a design into frames, and the round trip of exposures.

    python benchmarks/bench_fields.py [--repeat 5]

For designs of 1, 2 x 2 and 4 x 4 frames of the bundled smartprint-uv-x10 (1920 x 1080 px) with
a 20 µm overlap, it splits random gray levels with a linear response and with a gamma-like table,
and prints the median seconds of ``split_fields``, megapixels a second, and the round trip: the
largest difference between the summed field exposures and the design's, in levels (over all
pixels and off the overlaps).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from graylitho_cad.exposure.calibration.response import GrayResponse
from graylitho_cad.machines.fields import (
    field_exposure_sum,
    overlap_mask,
    plan_fields,
    split_fields,
)
from graylitho_cad.machines.profile import load_machine


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    machine = load_machine("smartprint-uv-x10")
    responses = {"linear": GrayResponse(255),
                 "table": GrayResponse(255, table=((0, 0), (64, 0.02), (128, 0.2), (192, 0.55),
                                                   (255, 1)))}
    print(f"{'design px':>12s} {'fields':>7s} {'response':>8s} {'split s':>8s} {'Mpx/s':>7s} "
          f"{'max diff (levels)':>18s} {'off overlaps':>13s}")
    rng = np.random.default_rng(0)
    for rows, cols in ((1080, 1920), (2100, 3800), (4200, 7600)):
        gray = rng.integers(0, 256, (rows, cols)).astype(np.uint8)
        grid = plan_fields(gray.shape, machine.frame, overlap=20, pixel=machine.pixel)
        shared = overlap_mask(grid)
        for name, response in responses.items():
            times = []
            for _ in range(args.repeat):
                start = time.perf_counter()
                fields = split_fields(gray, grid, response)
                times.append(time.perf_counter() - start)
            step = float(np.diff(response.levels()).max())
            diff = np.abs(field_exposure_sum(fields, grid, response) - response.exposure(gray))
            median = statistics.median(times)
            print(f"{cols:>5d} x {rows:<5d} {grid.counts[0] * grid.counts[1]:>7d} {name:>8s} "
                  f"{median:8.3f} {rows * cols / median / 1e6:7.1f} {diff.max() / step:18.3g} "
                  f"{diff[~shared].max() / step:13.3g}")


if __name__ == "__main__":
    main()
