"""The optics shapes from their closed-form columns against the triangle path.

    python benchmarks/bench_optics_columns.py --against SRC [--repeat 5]
                                              [--sections render,diffuser,accuracy]

``SRC`` is a source tree of the package that renders these shapes from triangles (e.g.
``git archive REV | tar -x -C SRC`` of a revision before the column forms). Medians over
``--repeat`` runs, alternating the two trees, with the load average printed first (compare
ratios taken in the same run):

1. ``render``: the whole ``graylitho render RECIPE -o m.tif -q`` process of
   shapes/optics-aspheric-mla.yaml and shapes/optics-blazed-grating-8-level.yaml, with the
   tessellation cache as a user has it after one render (``warm``) and empty (``cold``: a new
   ``$GRAYLITHO_CACHE`` for each run).
2. ``diffuser``: the same process for a 200 x 200 µm diffuser (256 cosines, ℓ = 5 µm, 0.5 µm
   pixels, 160 000 samples in its footprint), unturned (rows and columns) and turned 30°.
3. ``accuracy``: tests/library/test_shapes_accuracy.py's cases of the optics shapes in each
   tree: RMS and largest error of the rendered depth against the closed form written there,
   over the pixels it compares (off walls and slopes steeper than 60°).
4. ``same``: this tree alone, in one process: ``prepare(recipe, exact=...)`` and
   ``render_prepared`` of the recipes above by the exact and the triangle path (tessellation
   cache as a user has it, numba loaded by a first run), so that what both paths share (the
   shapes' checks, the calibration, the mask) is the same code.

Measured (2 cores, load average 2.3, against the tree before the column forms; s, medians):
whole render of optics-aspheric-mla.yaml 0.53 vs 1.19 (warm cache), 0.51 vs 1.13 (cold);
optics-blazed-grating-8-level.yaml 0.49 vs 1.10, 0.48 vs 1.07; the diffuser 0.94 vs 3.78
(warm), 0.91 vs 6.78 (cold), turned 30° 0.96 vs 3.80. In one process of this tree, prepare +
render, exact vs triangles: MLA 0.052 vs 0.053, grating 0.049 vs 0.049, diffuser 0.125 vs
0.170, turned 0.141 vs 0.163. Accuracy cases of the optics shapes: RMS against the closed form
below the 5e-6 µm the test prints, in every case (triangles: up to 3.7e-3 µm RMS, 9.3e-3 max).
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from source_trees import compiled, render_seconds

ROOT = Path(__file__).resolve().parent.parent
RECIPES = ("optics-aspheric-mla.yaml", "optics-blazed-grating-8-level.yaml")
DIFFUSER = """\
canvas: {{size: [240, 240], pixel: 0.5}}
max_depth: 3
polarity: mold
shapes:
  - {{type: diffuser, at: [120, 120], size: [200, 200], rms: 0.3, correlation_length: 5,
     seed: 2, rotate: {rotate}}}
"""
OPTICS_TYPES = ("asphere", "cylindrical_lens", "fresnel", "axicon", "blazed_grating",
                "spiral_phase_plate", "diffuser", "surface", "lens_array")


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def compare(recipes: list[tuple[str, Path]], repeat: int, against: Path, tmp: Path) -> None:
    print(f"{'recipe':40s} {'cache':>5s} {'columns s':>10s} {'triangles s':>12s} {'ratio':>6s}")
    out = tmp / "m.tif"
    for name, recipe in recipes:
        for mode in ("warm", "cold"):
            ours, theirs = [], []
            if mode == "warm":
                render_seconds(ROOT, recipe, out)
                render_seconds(against, recipe, out)
            for k in range(repeat):
                fresh = (tmp / f"cache-{mode}-{k}-a", tmp / f"cache-{mode}-{k}-b") \
                    if mode == "cold" else (None, None)
                ours.append(render_seconds(ROOT, recipe, out, fresh[0]))
                theirs.append(render_seconds(against, recipe, out, fresh[1]))
            a, b = statistics.median(ours), statistics.median(theirs)
            print(f"{name:40s} {mode:>5s} {a:10.3f} {b:12.3f} {b / a:6.2f}")


def render_section(repeat: int, against: Path) -> None:
    print(f"\n## render: whole `graylitho render` process, median of {repeat}")
    print(load())
    with tempfile.TemporaryDirectory() as tmp:
        compare([(r, ROOT / "shapes" / r) for r in RECIPES], repeat, against, Path(tmp))


def diffuser_section(repeat: int, against: Path) -> None:
    print(f"\n## diffuser: 200 x 200 µm, 256 cosines, whole process, median of {repeat}")
    print(load())
    with tempfile.TemporaryDirectory() as tmp:
        recipes = []
        for rotate in (0, 30):
            path = Path(tmp) / f"diffuser-{rotate}.yaml"
            path.write_text(DIFFUSER.format(rotate=rotate))
            recipes.append((f"diffuser rotate {rotate}", path))
        compare(recipes, repeat, against, Path(tmp))


LINE = re.compile(r"^(\S+)\s+rms ([\d.e-]+) µm\s+p99.9 ([\d.e-]+) µm\s+max ([\d.e-]+) µm")


def accuracy_of(src: Path) -> dict[str, tuple[float, float]]:
    env = {**os.environ, "PYTHONPATH": str(src), "PYTHONDONTWRITEBYTECODE": "1"}
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider",
                           str(src / "tests/library/test_shapes_accuracy.py"), "-k",
                           " or ".join(OPTICS_TYPES)], env=env, capture_output=True,
                          text=True, cwd=src)
    found = {}
    for line in done.stdout.splitlines():
        match = LINE.match(line.strip())
        if match:
            found[match.group(1)] = (float(match.group(2)), float(match.group(4)))
    if not found:
        raise SystemExit(f"no accuracy figures from {src}: {done.stdout[-2000:]}")
    return found


def accuracy_section(against: Path) -> None:
    print("\n## accuracy: rendered depth against the closed form (µm, compared pixels)")
    ours, theirs = accuracy_of(ROOT), accuracy_of(against)
    print(f"{'case':44s} {'rms columns':>12s} {'rms triangles':>14s} {'max columns':>12s} "
          f"{'max triangles':>14s}")
    for case in sorted(ours):
        a, b = ours[case], theirs.get(case, (float("nan"), float("nan")))
        print(f"{case:44s} {a[0]:12.2e} {b[0]:14.2e} {a[1]:12.2e} {b[1]:14.2e}")


SAME = """\
import statistics, sys, time
from graylitho_cad.design.recipe import load_recipe
from graylitho_cad.pipeline import prepare, render_prepared
recipe = load_recipe(sys.argv[1])
for exact in (False, True):
    render_prepared(prepare(recipe, exact=exact))  # caches and compiled kernels as a user's
times = {False: [], True: []}
for _ in range(int(sys.argv[2])):
    for exact in (False, True):
        start = time.perf_counter()
        render_prepared(prepare(recipe, exact=exact))
        times[exact].append(time.perf_counter() - start)
print(statistics.median(times[True]), statistics.median(times[False]))
"""


def same_section(repeat: int) -> None:
    print(f"\n## same: this tree, prepare + render_prepared in one process, median of {repeat}")
    print(load())
    print(f"{'recipe':40s} {'columns s':>10s} {'triangles s':>12s} {'ratio':>6s}")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONDONTWRITEBYTECODE": "1"}
    with tempfile.TemporaryDirectory() as tmp:
        recipes = [(r, ROOT / "shapes" / r) for r in RECIPES]
        for rotate in (0, 30):
            path = Path(tmp) / f"diffuser-{rotate}.yaml"
            path.write_text(DIFFUSER.format(rotate=rotate))
            recipes.append((f"diffuser rotate {rotate}", path))
        for name, recipe in recipes:
            done = subprocess.run([sys.executable, "-c", SAME, str(recipe), str(repeat)],
                                  env=env, capture_output=True, text=True, check=True)
            a, b = (float(t) for t in done.stdout.split())
            print(f"{name:40s} {a:10.3f} {b:12.3f} {b / a:6.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", type=Path, required=True,
                        help="a source tree that renders the optics shapes from triangles")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--sections", default="render,diffuser,accuracy,same")
    args = parser.parse_args()
    for tree in (ROOT, args.against):
        compiled(tree)  # bytecode, as an installed package has it
    sections = args.sections.split(",")
    if "render" in sections:
        render_section(args.repeat, args.against.resolve())
    if "diffuser" in sections:
        diffuser_section(args.repeat, args.against.resolve())
    if "accuracy" in sections:
        accuracy_section(args.against.resolve())
    if "same" in sections:
        same_section(args.repeat)


if __name__ == "__main__":
    main()
