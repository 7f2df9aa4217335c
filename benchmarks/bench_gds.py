"""GDSII and DXF output of figure masks: write time, polygon counts, splits, KLayout agreement.

    python benchmarks/bench_gds.py [--repeat 3] [--klayout] [--max-vertices N] [RECIPE.yaml ...]

Renders each recipe (default: the 1920 x 1080 figure recipes in shapes/), then writes its mask as
GDSII ``--repeat`` times and prints the median write time, the number of gray levels written
(level 0 is not), the polygons, the 4-connected regions of equal level (the fewest polygons an
exact union can have: the writer should match it, plus the pieces of what it had to split), the
polygons split to stay within ``--max-vertices`` (default GDSII's 8190), the largest polygon's
vertices, the number of lit pixels and the file size; then the same for DXF (simple polylines:
holes cut away), its median write time, polylines and size.
With ``--klayout`` the file is read back by KLayout and rasterized per layer (slow: tens of
seconds per figure) and the share of pixels whose level it reproduces is printed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ["fig3-stairs", "fig3-sinusoid", "fig5-lens-array", "fig6-geometric-resist"]


def klayout_agreement(path: Path, gray: np.ndarray, pixel: float) -> float:
    import klayout.db as db

    layout = db.Layout()
    layout.read(str(path))
    top = layout.top_cell()
    step = round(pixel / layout.dbu)
    rows, cols = gray.shape
    levels = np.zeros(gray.shape, np.int64)
    for index in layout.layer_indexes():
        region = db.Region(top.begin_shapes_rec(index))
        area = np.array(region.rasterize(db.Point(0, 0), db.Vector(step, step), cols, rows))
        levels[area[::-1] > 0.5 * step ** 2] = layout.get_info(index).layer
    return float((levels == gray).mean())


def main() -> int:
    from scipy import ndimage

    from graylitho_cad import render
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.exposure.mask import mirrored
    from graylitho_cad.io.dxf import write_dxf
    from graylitho_cad.io.gds import WriterRules, write_gds

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recipes", nargs="*")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--klayout", action="store_true")
    parser.add_argument("--max-vertices", type=int, default=None)
    args = parser.parse_args()
    rules = WriterRules(max_vertices=args.max_vertices)
    recipes = args.recipes or [str(ROOT / "shapes" / f"{n}.yaml") for n in DEFAULT]
    print(f"load average {os.getloadavg()[0]:.2f}")
    print(f"{'recipe':28s} {'size':>11s} {'write s':>8s} {'levels':>6s} {'polygons':>9s} "
          f"{'regions':>8s} {'split':>5s} {'max v':>6s} {'lit px':>8s} {'MB':>6s} "
          f"{'dxf s':>6s} {'dxf pl':>8s} {'dxf MB':>6s}" + ("  klayout" if args.klayout else ""))
    with tempfile.TemporaryDirectory() as folder:
        for name in recipes:
            recipe = load_recipe(name)
            gray = mirrored(render(recipe).gray, recipe.mirror)
            path = Path(folder) / "mask.gds"
            dxf = Path(folder) / "mask.dxf"
            times, dxf_times = [], []
            for _ in range(args.repeat):
                start = time.perf_counter()
                info = write_gds(path, gray, pixel=recipe.canvas.pixel, force=True, rules=rules)
                times.append(time.perf_counter() - start)
                start = time.perf_counter()
                dxf_info = write_dxf(dxf, gray, pixel=recipe.canvas.pixel, force=True,
                                     rules=rules)
                dxf_times.append(time.perf_counter() - start)
            regions = sum(ndimage.label(gray == level)[1] for level in info["layers"])
            import gdstk

            largest = max((len(p.points) for p in gdstk.read_gds(path).cells[0].polygons),
                          default=0)
            row = (f"{Path(name).stem:28s} {gray.shape[1]:>5d}x{gray.shape[0]:<5d} "
                   f"{statistics.median(times):8.2f} {len(info['layers']):6d} "
                   f"{sum(info['polygons'].values()):9d} {regions:8d} {len(info['split']):5d} "
                   f"{largest:6d} {int((gray > 0).sum()):8d} {path.stat().st_size / 1e6:6.2f} "
                   f"{statistics.median(dxf_times):6.2f} "
                   f"{sum(dxf_info['polygons'].values()):8d} {dxf.stat().st_size / 1e6:6.2f}")
            if args.klayout:
                row += f"  {klayout_agreement(path, gray, recipe.canvas.pixel):.6f}"
            print(row, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
