"""Exact column heights against the triangle path: cold renders, import time and a wafer.

    python benchmarks/bench_instant.py [--repeat 5] [--against SRC] [--sections cold,imports,wafer]

Three sections, medians over ``--repeat`` runs, with the load average printed first (the numbers
of a busy machine are slower and noisier; compare ratios taken in the same run):

1. ``cold``: the whole ``graylitho render shapes/figN.yaml -o m.tif -q`` process of each figure
   recipe (start-up included; tessellation and numba caches as they are). With ``--against SRC``
   (another source tree of the package, e.g. ``git archive REV | tar -x -C SRC``) the same
   process runs on that tree too, alternating, and the ratio is printed. Target: <= 0.5 s each.
2. ``imports``: ``python -X importtime`` of the render command on the sinusoid figure: the total
   import time and the modules costing most. Target: <= 0.35 s from process start to first work.
3. ``wafer``: the heights of a 20000 x 20000 px canvas (0.5 µm pixel) of 625 x 625 = 390625
   lenses (14 µm, 5 µm sag, 16 µm pitch), rasterized in bands of rows and dropped, in this
   process, exact and triangle paths (numba loaded before either is timed). Target: <= 2.5 s.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def run_render(src: Path, recipe: Path, out: Path) -> float:
    env = {**os.environ, "PYTHONPATH": str(src), "PYTHONDONTWRITEBYTECODE": "1"}
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "graylitho_cad.cli", "render", str(recipe),
                           "-o", str(out), "-q", "--force"], env=env, capture_output=True,
                          text=True, cwd=out.parent)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"render of {recipe.name} failed: {done.stderr.strip()}")
    return elapsed


def cold(repeat: int, against: Path | None) -> None:
    print(f"\n## cold: whole `graylitho render` process per figure recipe, median of {repeat}")
    print(load())
    header = f"{'recipe':28s} {'this tree s':>12s}"
    if against:
        header += f" {'against s':>10s} {'ratio':>6s}"
    print(header)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "m.tif"
        for recipe in sorted((ROOT / "shapes").glob("fig*.yaml")):
            ours, theirs = [], []
            run_render(ROOT, recipe, out)  # caches as a user has them
            if against:
                run_render(against, recipe, out)
            for _ in range(repeat):
                ours.append(run_render(ROOT, recipe, out))
                if against:
                    theirs.append(run_render(against, recipe, out))
            line = f"{recipe.stem:28s} {statistics.median(ours):12.3f}"
            if against:
                line += (f" {statistics.median(theirs):10.3f}"
                         f" {statistics.median(theirs) / statistics.median(ours):6.2f}")
            print(line, "PASS" if statistics.median(ours) <= 0.5 else "FAIL (target 0.5 s)")


def imports(repeat: int) -> None:
    print(f"\n## imports: python -X importtime of `graylitho render`, median of {repeat}")
    print(load())
    recipe = ROOT / "shapes" / "fig3-sinusoid.yaml"
    pattern = re.compile(r"import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)")
    totals, rows = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            env = {**os.environ, "PYTHONPATH": str(ROOT)}
            done = subprocess.run([sys.executable, "-X", "importtime", "-m", "graylitho_cad.cli",
                                   "render", str(recipe), "-o", str(Path(tmp) / "m.tif"), "-q",
                                   "--force"], env=env, capture_output=True, text=True)
            rows = [m for m in map(pattern.match, done.stderr.splitlines()) if m]
            totals.append(sum(int(m[2]) for m in rows if len(m[3]) == 1) / 1e6)
    total = statistics.median(totals)
    print(f"total import time {total:.3f} s",
          "PASS" if total <= 0.35 else "FAIL (target 0.35 s)")
    for m in sorted((m for m in rows if len(m[3]) == 1), key=lambda m: -int(m[2]))[:10]:
        print(f"  {int(m[2]) / 1e6:7.3f} s  {m[4]}")
    names = {m[4] for m in rows}
    heavy = [name for name in ("numba", "build123d", "OCP", "manifold3d", "scipy")
             if name in names]
    print("heavy modules imported:", ", ".join(heavy) or "none")


def wafer(repeat: int) -> None:
    import numpy as np

    from graylitho_cad import Recipe, Shape
    from graylitho_cad.pipeline import prepare
    from graylitho_cad.raster.zbuffer import STAMP_MEMBERS, Window

    print(f"\n## wafer: 20000 x 20000 px, 390625 lenses, heights in bands, median of {repeat}")
    print(load())
    n, side = 625, 10000.0
    recipe = Recipe.create(size=(side, side), pixel=0.5, max_depth=10, shapes=[
        Shape.of("lens_array", lens={"diameter": 14, "sag": 5}, pitch=16, count=n,
                 at=(side / 2, side / 2))])
    rows, cols = recipe.canvas.shape
    # Both paths once on a small array first: numba's kernels are compiled or loaded then.
    small = STAMP_MEMBERS + 25
    warm = Recipe.create(size=(16 * small, 16), pixel=0.5, max_depth=10, shapes=[
        Shape.of("lens_array", lens={"diameter": 14, "sag": 5}, pitch=16, count=[small, 1],
                 at=(8 * small, 8))])
    for exact in (True, False):
        prepare(warm, exact=exact).plan.heights()
    times: dict[bool, list[float]] = {True: [], False: []}
    for _ in range(repeat):
        for exact in (True, False):  # alternating, so both see the same load
            start = time.perf_counter()
            plan = prepare(recipe, exact=exact).plan
            peak = 0.0
            for r in range(0, rows, 512):
                band = plan.heights(Window(r, 0, min(512, rows - r), cols))
                peak = max(peak, float(band.max()))
            times[exact].append(time.perf_counter() - start)
            assert np.isclose(peak, 5.0, atol=0.01)
    results = {exact: statistics.median(values) for exact, values in times.items()}
    print(f"exact {results[True]:.2f} s, triangles {results[False]:.2f} s, ratio "
          f"{results[False] / results[True]:.2f};",
          "PASS" if results[True] <= 2.5 else "FAIL (target 2.5 s)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--against", type=Path, help="another source tree of the package")
    parser.add_argument("--sections", default="cold,imports,wafer")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))  # this tree, as the subprocesses run it
    sections = args.sections.split(",")
    if "cold" in sections:
        cold(args.repeat, args.against)
    if "imports" in sections:
        imports(args.repeat)
    if "wafer" in sections:
        wafer(max(1, args.repeat // 2))


if __name__ == "__main__":
    main()
