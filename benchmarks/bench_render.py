"""Wall time per stage and peak memory of ``graylitho render`` on the bundled figure recipes and
a 40 x 40 lens array.

    python benchmarks/bench_render.py [--repeat 3] [RECIPE.yaml ...]

Each render runs in a fresh process, so "import" is the true cold cost and peak RSS belongs to
that render alone. Figures are medians over the repeats; the target for the figure recipes is
under 2 s of rendering after imports (scene + rasterize + calibrate + write).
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
LENS_ARRAY_40 = """\
description: 40 x 40 microlenses of 30 µm at 32 µm pitch (benchmark)
canvas: {size: [1400, 1400], pixel: 0.5}
max_depth: 15
polarity: resist
shapes:
  - {type: lens_array, at: [700, 700], lens: {diameter: 30, sag: 7}, pitch: 32, count: 40}
"""
STAGES = ("import", "build", "tessellate", "boolean", "plan", "rasterize", "calibrate",
          "write")


def one(recipe: str) -> dict:
    """Render ``recipe`` once in this process and return stage times (s) and peak RSS (MB)."""
    import resource

    times = {}
    start = time.perf_counter()
    import numpy as np

    from graylitho_cad.design.canvas import Grid
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.geometry.scene import IDENTITY, Placement
    from graylitho_cad.library.mesh import TriMesh
    from graylitho_cad.pipeline import render, write_outputs
    from graylitho_cad.raster.zbuffer import rasterize

    # Load (or compile) the z-buffer once, so that it is not counted as rasterization.
    tri = TriMesh(np.array([[0, 0, 1.0], [1, 0, 1], [0, 1, 1]]), np.array([[0, 1, 2]]))
    rasterize([Placement(tri, IDENTITY)], Grid(0, 1, 0.5, 2, 2))
    import build123d  # noqa: F401  (counted as import, not as build)

    times["import"] = time.perf_counter() - start
    rendering = render(load_recipe(recipe))
    for key in ("build", "tessellate", "boolean", "plan", "rasterize", "calibrate"):
        times[key] = rendering.timings[key]
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        write_outputs(rendering, Path(folder) / "mask.tif")
        times["write"] = time.perf_counter() - start
    times["render"] = sum(times[k] for k in STAGES if k != "import")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    scene = rendering.scene
    return {"times": times, "peak_mb": peak, "triangles": sum(i.triangle_count()
                                                              for i in scene.items),
            "pixels": int(rendering.gray.size)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("recipes", nargs="*")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--cache", action="store_true",
                        help="use the tessellation cache (default: off, so build and "
                             "tessellate are measured)")
    parser.add_argument("--one", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(args.one)))
        return
    recipes = args.recipes or sorted(str(p) for p in (ROOT / "shapes").glob("fig*.yaml"))
    with tempfile.TemporaryDirectory() as folder:
        lens40 = Path(folder) / "lens-array-40x40.yaml"
        lens40.write_text(LENS_ARRAY_40)
        if not args.recipes:
            recipes.append(str(lens40))
        header = f"{'recipe':28s}" + "".join(f"{s:>11s}" for s in STAGES) + \
            f"{'render':>9s}{'peak MB':>9s}{'Mtri':>7s}{'Mpx':>6s}"
        print(f"medians of {args.repeat} runs, seconds (render = all stages after import); "
              f"tessellation cache {'on' if args.cache else 'off'}")
        print(header)
        for recipe in recipes:
            runs = []
            for _ in range(args.repeat):
                env = dict(os.environ)
                if not args.cache:
                    env["GRAYLITHO_CACHE"] = "off"
                out = subprocess.run([sys.executable, __file__, "--one", recipe], check=True,
                                     capture_output=True, text=True, cwd=ROOT, env=env)
                runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
            med = {k: statistics.median(r["times"][k] for r in runs)
                   for k in (*STAGES, "render")}
            peak = statistics.median(r["peak_mb"] for r in runs)
            print(f"{Path(recipe).stem:28s}" + "".join(f"{med[s]:11.3f}" for s in STAGES) +
                  f"{med['render']:9.3f}{peak:9.0f}{runs[0]['triangles'] / 1e6:7.2f}"
                  f"{runs[0]['pixels'] / 1e6:6.2f}", flush=True)


if __name__ == "__main__":
    main()
