"""Exact column heights against the triangle path: cold renders, import time and a wafer.

    python benchmarks/bench_instant.py [--repeat 5] [--against SRC]
                                       [--sections cold,imports,batch,wafer]

Four sections, medians over ``--repeat`` runs, with the load average printed first (the numbers
of a busy machine are slower and noisier; compare ratios taken in the same run). The trees are
compiled to bytecode first, as ``pip install`` leaves an installed package (see
``source_trees.py``):

1. ``cold``: the whole ``graylitho render shapes/figN.yaml -o m.tif -q`` process of each figure
   recipe (start-up included; tessellation and numba caches as they are). With ``--against SRC``
   (another source tree of the package, e.g. ``git archive REV | tar -x -C SRC``) the same
   process runs on that tree too, alternating, and the ratio is printed. Target: <= 0.5 s each.
2. ``imports``: ``python -X importtime`` of the render command on the sinusoid figure: the total
   import time and the modules costing most (with ``--against``, alternating, and the ratio).
   Target: <= 0.35 s from process start to first work.
3. ``batch``: the seven figure recipes in one ``graylitho render shapes/fig*.yaml -o DIR/``
   process, wall and CPU time (with ``--against``, alternating). Target: <= 1.0 s.
4. ``wafer``: a 20000 x 20000 px canvas (0.5 µm pixel) of 625 x 625 = 390625 lenses (14 µm,
   5 µm sag, 16 µm pitch) in bands of 512 rows, each in its own process (numba loaded before
   it is timed, scene and plan included): its heights by the exact and triangle paths, and
   its ``mask``: the tile jobs of a render, run as a render runs them (in threads where the
   job is compiled: heights, depth, gray levels and the predicted depth error; nothing
   written). With ``--against`` the other tree alternates. Target: mask <= 2.5 s.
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

from source_trees import compiled, render_seconds

ROOT = Path(__file__).resolve().parent.parent


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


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
            render_seconds(ROOT, recipe, out)  # caches as a user has them
            if against:
                render_seconds(against, recipe, out)
            for _ in range(repeat):
                ours.append(render_seconds(ROOT, recipe, out))
                if against:
                    theirs.append(render_seconds(against, recipe, out))
            line = f"{recipe.stem:28s} {statistics.median(ours):12.3f}"
            if against:
                line += (f" {statistics.median(theirs):10.3f}"
                         f" {statistics.median(theirs) / statistics.median(ours):6.2f}")
            print(line, "PASS" if statistics.median(ours) <= 0.5 else "FAIL (target 0.5 s)")


def imports(repeat: int, against: Path | None = None) -> None:
    print(f"\n## imports: python -X importtime of `graylitho render`, median of {repeat}")
    print(load())
    recipe = ROOT / "shapes" / "fig3-sinusoid.yaml"
    pattern = re.compile(r"import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)")
    trees = [ROOT] + ([against] if against else [])
    totals: dict[Path, list[float]] = {tree: [] for tree in trees}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            for tree in trees:  # alternating, so that both see the same load
                env = {**os.environ, "PYTHONPATH": str(tree)}
                done = subprocess.run([sys.executable, "-X", "importtime", "-m",
                                       "graylitho_cad.cli", "render", str(recipe), "-o",
                                       str(Path(tmp) / "m.tif"), "-q", "--force"],
                                      env=env, capture_output=True, text=True,
                                      cwd=tmp)  # not this tree: `-m` puts the folder first
                if done.returncode != 0:
                    raise SystemExit(f"render of {recipe.name} failed: {done.stderr.strip()}")
                found = [m for m in map(pattern.match, done.stderr.splitlines()) if m]
                totals[tree].append(sum(int(m[2]) for m in found if len(m[3]) == 1) / 1e6)
                if tree == ROOT:
                    rows = found
    total = statistics.median(totals[ROOT])
    print(f"total import time {total:.3f} s",
          "PASS" if total <= 0.35 else "FAIL (target 0.35 s)")
    if against:
        theirs = statistics.median(totals[against])
        print(f"against {against}: {theirs:.3f} s, ratio {theirs / total:.2f}")
    for m in sorted((m for m in rows if len(m[3]) == 1), key=lambda m: -int(m[2]))[:10]:
        print(f"  {int(m[2]) / 1e6:7.3f} s  {m[4]}")
    names = {m[4] for m in rows}
    heavy = [name for name in ("numba", "build123d", "OCP", "manifold3d", "scipy")
             if name in names]
    print("heavy modules imported:", ", ".join(heavy) or "none")


WAFER_CHILD = """
import sys, time
import numpy as np
from graylitho_cad import Recipe, Shape
import numba  # loaded before the timing, as the wafer needs it
from graylitho_cad.raster import zbuffer
from graylitho_cad.raster.zbuffer import Window
try:  # one window job returning a WindowResult, run as a render runs it
    from graylitho_cad.pipeline.prepare import prepare
    from graylitho_cad.pipeline.windows import stream, window_job
    def job_of(prepared):
        job = window_job(prepared)
        return lambda window: job(window).gray
    def grays(prepared, windows):
        return (result.gray for _, result in stream(window_job(prepared), windows))
except ImportError:  # a tree from before: the job's result depends on its mode
    from graylitho_cad.pipeline.render_recipe import _job, prepare
    def job_of(prepared):
        job = _job(prepared, mode="tile")
        return lambda window: job(window)[0]
    def grays(prepared, windows):
        return map(job_of(prepared), windows)

mode, repeat = sys.argv[1], int(sys.argv[2])
n, side = 625, 10000.0
def lenses(count, at, size):
    return Recipe.create(size=size, pixel=0.5, max_depth=10, shapes=[Shape.of(
        "lens_array", lens={"diameter": 14, "sag": 5}, pitch=16, count=count, at=at)])
recipe = lenses(n, (side / 2, side / 2), (side, side))
rows, cols = recipe.canvas.shape
# Once on a small array first: numba's kernels are compiled or loaded then.
small = getattr(zbuffer, "STAMP_MEMBERS_LOADED", zbuffer.STAMP_MEMBERS) + 25
warm = lenses([small, 1], (8 * small, 8), (16 * small, 16))
for exact in (True, False):
    job_of(prepare(warm, exact=exact))(Window(0, 0, 32, 16 * 32))
times = []
for _ in range(repeat):
    start = time.perf_counter()
    prepared = prepare(recipe, exact=mode != "triangles")
    if mode == "mask":
        peak = 0
        bands = [Window(r, 0, min(512, rows - r), cols) for r in range(0, rows, 512)]
        for gray in grays(prepared, bands):
            peak = max(peak, int(gray.max()))
        assert peak == 255, peak
    else:
        peak = 0.0
        for r in range(0, rows, 512):
            band = prepared.plan.heights(Window(r, 0, min(512, rows - r), cols))
            peak = max(peak, float(band.max()))
        assert np.isclose(peak, 5.0, atol=0.01)
    times.append(time.perf_counter() - start)
print(" ".join(map(str, times)))
"""


def wafer(repeat: int, against: Path | None) -> None:
    print(f"\n## wafer: 20000 x 20000 px, 390625 lenses in bands of 512 rows, median of {repeat}")
    print("heights: exact and triangle paths; mask: heights, depth, gray levels and the "
          "predicted depth error of every band (the tile jobs of a render, nothing written)")
    print(load())
    trees = [ROOT, *([against] if against else [])]
    times: dict[tuple[Path, str], list[float]] = {}
    modes = ("exact", "triangles", "mask")
    for _ in range(repeat):  # alternating processes, so all see the same load
        for src in trees:
            for mode in modes:
                env = {**os.environ, "PYTHONPATH": str(src)}
                done = subprocess.run([sys.executable, "-c", WAFER_CHILD, mode, "1"], env=env,
                                      capture_output=True, text=True, cwd=src)
                if done.returncode != 0:
                    raise SystemExit(f"wafer {mode} on {src} failed: {done.stderr.strip()}")
                times.setdefault((src, mode), []).extend(map(float, done.stdout.split()))
    print(f"{'':10s} {'exact s':>8s} {'triangles s':>12s} {'mask s':>8s}")
    for src in trees:
        med = {mode: statistics.median(times[(src, mode)]) for mode in modes}
        print(f"{'this tree' if src == ROOT else 'against':10s} {med['exact']:8.2f} "
              f"{med['triangles']:12.2f} {med['mask']:8.2f}",
              ("PASS" if med["mask"] <= 2.5 else "FAIL (target 2.5 s, mask)") if src == ROOT
              else "")
    if against:
        ours = {mode: statistics.median(times[(ROOT, mode)]) for mode in modes}
        theirs = {mode: statistics.median(times[(against, mode)]) for mode in modes}
        print("ratio (against / this tree): " + ", ".join(
            f"{mode} {theirs[mode] / ours[mode]:.2f}" for mode in modes))
    print(load())


def batch(repeat: int, against: Path | None) -> None:
    print(f"\n## batch: the seven figure recipes in one `graylitho render shapes/fig*.yaml -o DIR/`"
          f" process, median of {repeat}")
    print(load())
    recipes = [str(p) for p in sorted((ROOT / "shapes").glob("fig*.yaml"))]
    trees = [ROOT, *([against] if against else [])]
    walls: dict[Path, list[float]] = {src: [] for src in trees}
    cpus: dict[Path, list[float]] = {src: [] for src in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat + 1):  # the first warms the caches
            for src in trees:
                env = {**os.environ, "PYTHONPATH": str(src)}
                used = _children_cpu()
                start = time.perf_counter()
                subprocess.run([sys.executable, "-m", "graylitho_cad.cli", "render", *recipes,
                                "-o", f"{tmp}/", "-q", "--force"], env=env, check=True,
                               cwd=tmp)
                if i:
                    walls[src].append(time.perf_counter() - start)
                    cpus[src].append(_children_cpu() - used)
    for src in trees:
        wall, cpu = statistics.median(walls[src]), statistics.median(cpus[src])
        print(f"{'this tree' if src == ROOT else 'against':10s} wall {wall:6.2f} s, cpu "
              f"{cpu:6.2f} s", ("PASS" if wall <= 1.0 else "FAIL (target 1.0 s)")
              if src == ROOT else "")
    if against:
        print(f"ratio (against / this tree): wall "
              f"{statistics.median(walls[against]) / statistics.median(walls[ROOT]):.2f}, cpu "
              f"{statistics.median(cpus[against]) / statistics.median(cpus[ROOT]):.2f}")


def _children_cpu() -> float:
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--against", type=Path, help="another source tree of the package")
    parser.add_argument("--sections", default="cold,imports,batch,wafer")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))  # this tree, as the subprocesses run it
    for tree in (ROOT, *([args.against] if args.against else [])):
        compiled(tree)  # bytecode, as an installed package has it
    sections = args.sections.split(",")
    if "cold" in sections:
        cold(args.repeat, args.against)
    if "imports" in sections:
        imports(args.repeat, args.against)
    if "batch" in sections:
        batch(args.repeat, args.against)
    if "wafer" in sections:
        wafer(max(1, args.repeat // 2), args.against)


if __name__ == "__main__":
    main()
