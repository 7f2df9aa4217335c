"""Wall time and peak memory of a 100-cell sweep on a 1920 x 1080 canvas (960 x 540 µm at 0.5 µm).

    python benchmarks/bench_sweep.py [--repeat 3] [--cells cone|lens|hemisphere] [RECIPE.yaml]

Each run is a fresh process, so "import" is the true cold cost and peak RSS belongs to that run.
Runs go twice: with the on-disk tessellation cache off (``GRAYLITHO_CACHE=off``: every solid is
built and tessellated) and warm (a private cache folder, filled by one extra run first).
"import" includes build123d, manifold3d, tifffile and Pillow, which the package loads lazily on
first use. "render" is everything after imports: load, expand and check (build + tessellate every
unique shape), rasterize every cell window and the labels, calibrate, and write the mask, manifest
and sidecar. The target is under 5 s of rendering after imports (median of the repeats).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HEAD = """\
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
calibration: linear
layout: {cell: 40, gap: 10}
"""

#: 100-cell sweeps: 10 x 10 products, every cell a different solid (no mesh reuse).
SWEEPS = {
    "cone": HEAD + """\
base: {type: cone, radius: 5, height: 10}
sweep:
  params:
    radius: {start: 2, stop: 18.2, num: 10}
    height: {start: 1.5, stop: 15, num: 10}
""",
    "lens": HEAD + """\
base: {type: lens_array, lens: {diameter: 8, sag: 2}, pitch: 9, count: 4}
sweep:
  params:
    lens.diameter: {start: 4, stop: 8.5, num: 10}
    lens.sag: {start: 0.2, stop: 2, num: 10}
""",
    "hemisphere": HEAD + """\
base: {type: hemisphere, radius: 5}
sweep:
  params:
    radius: {start: 2, stop: 11.9, num: 100}
""",
}

CHILD = r"""
import json, resource, sys, time
start = time.perf_counter()
from graylitho_cad.design.sweep import load_sweep
from graylitho_cad.pipeline.render_sweep import render_sweep, write_sweep
import build123d, manifold3d, tifffile, PIL.Image  # noqa: F401,E401  (loaded lazily otherwise)
imported = time.perf_counter()
rendering = render_sweep(load_sweep(sys.argv[1]))
rendered = time.perf_counter()
write_sweep(rendering, sys.argv[2], force=True)
done = time.perf_counter()
print(json.dumps({"import": imported - start, "plan": rendering.timings["plan"],
                  "rasterize+calibrate": rendering.timings["render"],
                  "write": done - rendered, "render": done - imported,
                  "cells": len(rendering.cells), "shape": list(rendering.gray.shape),
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recipe", nargs="?", help="a sweep recipe (default: the built-in one)")
    parser.add_argument("--cells", choices=sorted(SWEEPS), default="cone")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        recipe = Path(args.recipe) if args.recipe else Path(tmp) / f"bench-{args.cells}.yaml"
        if not args.recipe:
            recipe.write_text(SWEEPS[args.cells], encoding="utf-8")

        def run(cache: str) -> dict:
            env = {**os.environ, "GRAYLITHO_CACHE": cache}
            out = subprocess.run([sys.executable, "-c", CHILD, str(recipe),
                                  str(Path(tmp) / "chip.tif")],
                                 check=True, capture_output=True, text=True, env=env)
            return json.loads(out.stdout.strip().splitlines()[-1])

        warm_dir = str(Path(tmp) / "cache")
        for label, cache in (("cache off", "off"), ("cache warm", warm_dir)):
            if cache == warm_dir:
                run(cache)  # fill the cache
            report(recipe, label, [run(cache) for _ in range(args.repeat)])


def report(recipe: Path, label: str, runs: list[dict]) -> None:
    first = runs[0]
    print(f"{recipe.name} ({label}): {first['cells']} cells, {first['shape'][1]} x "
          f"{first['shape'][0]} px")
    for key in ("import", "plan", "rasterize+calibrate", "write", "render"):
        values = [r[key] for r in runs]
        print(f"  {key:20s} median {statistics.median(values):6.2f} s  "
              f"(runs: {', '.join(f'{v:.2f}' for v in values)})")
    print(f"  peak RSS             {max(r['peak_rss_mb'] for r in runs):6.0f} MB")
    render = statistics.median(r["render"] for r in runs)
    print(f"  target < 5 s after imports: {'met' if render < 5 else 'NOT met'} "
          f"({render:.2f} s)")

if __name__ == "__main__":
    main()
