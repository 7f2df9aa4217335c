"""Proximity correction of a 1920 x 1080 lens-array frame: seconds, gain, and gain against an
optimum.

    python benchmarks/bench_correct.py [--repeat 3] [--against SRC] [--cases fig5,full]
                                       [--reference]

Each case is ``graylitho render RECIPE --psf 'gaussian 1.5 um' --correct -q`` as a whole
process (start-up included), run ``--repeat`` times; with ``--against SRC`` (another source tree
of the package, e.g. ``git archive REV | tar -x -C SRC``) the same process runs on that tree
too, alternating with this one, and the ratio of the medians is printed. For every run the
sidecar's correction is read: the predicted RMS against the design before and after correction
(µm), the gain (before / after), the iterations and why the optimiser stopped. The load average
is printed before each case (numbers taken under load are slower and noisier: compare the
ratios of one run).

Cases: ``fig5`` is ``shapes/fig5-lens-array.yaml`` (an 8 x 8 array of 30 µm lenses in a
1920 x 1080 px frame); ``full`` fills the same frame with 30 x 17 such lenses.

``--reference`` also runs, in this process, a long correction of each case (tolerance 1e-5,
no time budget) whose continuous RMS is the optimum the quick runs are judged against: the
printed ``of optimum`` is (RMS before − RMS after) / (RMS before − RMS of the optimum).

Target: <= 10 s a frame (idle machine), at the same or better gain than before.

The first run after a change of ``graylitho_cad/exposure/correction/kernels.py`` compiles it
(numba caches it beside the module): run once before measuring. The correction uses a second
thread only when the load average leaves a processor idle, so timings under load are those of
one thread.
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

from source_trees import compiled

ROOT = Path(__file__).resolve().parent.parent
PSF = "gaussian 1.5 um"

FULL = """\
description: A 1920 x 1080 px frame full of 30 µm lenses (30 x 17 at 31.25 µm pitch)
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: resist
calibration: illustrative-thick-positive
shapes:
  - type: lens_array
    at: [480, 270]
    lens: {diameter: 30, sag: 15}
    pitch: [31.25, 31.25]
    count: [30, 17]
"""


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def recipes(folder: Path) -> dict[str, Path]:
    full = folder / "full-lens-array.yaml"
    full.write_text(FULL)
    return {"fig5": ROOT / "shapes" / "fig5-lens-array.yaml", "full": full}


def run(src: Path, recipe: Path, out: Path) -> tuple[float, dict]:
    env = {**os.environ, "PYTHONPATH": str(src), "PYTHONDONTWRITEBYTECODE": "1"}
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "graylitho_cad.cli", "render", str(recipe),
                           "-o", str(out), "--psf", PSF, "--correct", "-q", "--force"],
                          env=env, capture_output=True, text=True, cwd=out.parent)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"render of {recipe.name} failed: {done.stderr.strip()}")
    side = json.loads(out.with_suffix(".json").read_text())
    return elapsed, side["prediction"]["correction"]


def reference(recipe: Path) -> float:
    """The continuous RMS, µm, of a long correction (tolerance 1e-5, no time budget)."""
    sys.path.insert(0, str(ROOT))
    from graylitho_cad import render
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.exposure.correction.correct import correct
    from graylitho_cad.exposure.forward.model import ForwardModel
    from graylitho_cad.exposure.psf.spread import parse_psf

    loaded = load_recipe(recipe)
    rendering = render(loaded, progress=False)
    model = ForwardModel(rendering.calibration, loaded.canvas.pixel, psf=parse_psf(PSF))
    result = correct(rendering.depth, model, max_depth=loaded.max_depth, start=rendering.gray,
                     tolerance=1e-5, time_budget=float("inf"))
    return float(result.unrounded["rms_um"])


def describe(c: dict) -> str:
    return (f"RMS {c['before']['rms_um']:.4f} -> {c['after']['rms_um']:.4f} µm (gain "
            f"{c['gain']:.3f}), unrounded {c['unrounded']['rms_um']:.4f}, {c['iterations']} "
            f"iterations, {c['stopped']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--against", type=Path, help="another source tree, for the ratio")
    parser.add_argument("--cases", default="fig5,full")
    parser.add_argument("--reference", action="store_true",
                        help="also a long run of each case, the optimum to judge against")
    args = parser.parse_args()
    for tree in (ROOT, *([args.against] if args.against else [])):
        compiled(tree)  # bytecode, as an installed package has it
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cases = recipes(folder)
        for name in args.cases.split(","):
            recipe = cases[name]
            print(f"\n## {name}: render --correct --psf '{PSF}' of {recipe.name}, whole "
                  f"process, median of {args.repeat}")
            print(load())
            ours, theirs = [], []
            for i in range(args.repeat):
                t, c = run(ROOT, recipe, folder / "ours.tif")
                ours.append(t)
                print(f"  this tree  run {i + 1}: {t:7.2f} s  {describe(c)}", flush=True)
                if args.against:
                    t, a = run(args.against, recipe, folder / "theirs.tif")
                    theirs.append(t)
                    print(f"  against    run {i + 1}: {t:7.2f} s  {describe(a)}", flush=True)
            mine = statistics.median(ours)
            line = f"  median this tree {mine:.2f} s"
            if args.against:
                other = statistics.median(theirs)
                line += f", against {other:.2f} s, ratio {other / mine:.2f}x"
            print(line, "PASS" if mine <= 10.0 else "FAIL (target 10 s)")
            print(load())
            if args.reference:
                best = reference(recipe)
                gained = c["before"]["rms_um"] - c["after"]["rms_um"]
                possible = c["before"]["rms_um"] - best
                print(f"  optimum (tolerance 1e-5): unrounded RMS {best:.4f} µm; this tree's "
                      f"rounded result reaches {gained / possible:.3f} of the possible "
                      f"reduction", flush=True)


if __name__ == "__main__":
    main()
