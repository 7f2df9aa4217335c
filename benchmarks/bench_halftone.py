"""Halftone photomasks of the figures: write time, file sizes and the relief they predict.

    python benchmarks/bench_halftone.py [--repeat 1] [--psf "gaussian 1.5 um"] [RECIPE.yaml ...]

For each recipe (default the stairs and lens-array figures, 1920 x 1080 px at 0.5 µm) and each
halftone (dots in 2 µm cells with a 0.25 µm and a 0.8 µm minimum feature; error diffusion on a
0.5 µm grid), on a 0.125 µm address grid: the median time to render and write the 1-bit TIFF and
the GDSII file (through the CLI, start-up included), their sizes, the cells clipped to the
minimum feature, and the predicted relief through the point spread: RMS against the design, the
8-bit mask's RMS against the design, and the RMS between the two predictions, beside the depth
of one gray level.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ["fig3-stairs", "fig5-lens-array"]
CASES = {"dots 2/0.25": ["--halftone", "dots", "--cell", "2um", "--min-feature", "0.25um"],
         "dots 2/0.8": ["--halftone", "dots", "--cell", "2um", "--min-feature", "0.8um"],
         "diffusion 0.5": ["--halftone", "diffusion", "--min-feature", "0.5um"]}


def timed(args: list[str], repeat: int) -> float:
    times = []
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "graylitho_cad.cli", *args, "-q", "--force"],
                       check=True, env=env, cwd=ROOT)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recipes", nargs="*")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--psf", default="gaussian 1.5 um")
    args = parser.parse_args()
    recipes = args.recipes or [str(ROOT / "shapes" / f"{n}.yaml") for n in DEFAULT]
    print(f"load average {os.getloadavg()[0]:.2f}; psf {args.psf}")
    print(f"{'recipe':18s} {'halftone':14s} {'tif s':>6s} {'tif MB':>7s} {'gds s':>6s} "
          f"{'gds MB':>7s} {'clipped':>8s} {'rms ht':>7s} {'rms 8b':>7s} {'ht-8b':>7s} "
          f"{'level':>6s}  (µm)")
    with tempfile.TemporaryDirectory() as folder:
        for recipe in recipes:
            for name, options in CASES.items():
                tif, gds = Path(folder) / "m.tif", Path(folder) / "m.gds"
                common = ["render", recipe, *options, "--psf", args.psf]
                t_tif = timed([*common, "-o", str(tif)], args.repeat)
                t_gds = timed([*common, "-o", str(gds)], args.repeat)
                side = json.loads((Path(folder) / "m.json").read_text())
                pred = side["prediction"]
                print(f"{Path(recipe).stem:18s} {name:14s} {t_tif:6.2f} "
                      f"{tif.stat().st_size / 1e6:7.2f} {t_gds:6.2f} "
                      f"{gds.stat().st_size / 1e6:7.2f} {side['halftone']['clipped_cells']:8d} "
                      f"{pred['halftone_vs_design']['rms_um']:7.3f} "
                      f"{pred['gray_mask_vs_design']['rms_um']:7.3f} "
                      f"{pred['halftone_vs_gray_mask']['rms_um']:7.3f} "
                      f"{pred['one_level_um']:6.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
