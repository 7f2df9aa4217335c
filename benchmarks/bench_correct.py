"""Proximity correction of a 1920 x 1080 lens-array frame: seconds, gain, and gain against an
optimum.

    python benchmarks/bench_correct.py [--repeat 3] [--against SRC] [--cases fig5,full]
                                       [--reference] [--profile]

Each case is ``graylitho render RECIPE --psf 'gaussian 1.5 um' --correct -q`` as a whole
process (start-up included), run ``--repeat`` times; with ``--against SRC`` (another source tree
of the package, e.g. ``git archive REV | tar -x -C SRC``) the same process runs on that tree
too, alternating with this one, and the ratio of the medians is printed. For every run the
sidecar's correction is read: the predicted RMS against the design before and after correction
(µm), the gain (before / after), the iterations and why the optimiser stopped; beside the
seconds, the CPU seconds (user + system) of the process, which a loaded machine inflates far
less than the wall time (it still shares caches). The load average is printed before each
case (numbers taken under load are slower and noisier: compare the ratios of one run).

Cases: ``fig5`` is ``shapes/fig5-lens-array.yaml`` (an 8 x 8 array of 30 µm lenses in a
1920 x 1080 px frame); ``full`` fills the same frame with 30 x 17 such lenses.

``--reference`` also runs, in this process, a long correction of each case (tolerance 1e-5,
no time budget) whose continuous RMS is the optimum the quick runs are judged against: the
printed ``of optimum`` is (RMS before − RMS after) / (RMS before − RMS of the optimum).

``--profile`` also runs one correction of each case in this process under cProfile, with timers
around each window (wall and the CPU time of the thread that ran it: under load the wall time
is mostly waiting), and prints where the time of ``correct()`` goes: the large windows and the
small ones (seconds, CPU seconds, iterations), the compiled objective, the L-BFGS direction,
the other vector steps, and loading numba's kernels from their cache.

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
import resource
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


def run(src: Path, recipe: Path, out: Path) -> tuple[float, float, dict]:
    """Seconds and CPU seconds (user + system) of one whole process, and its correction."""
    env = {**os.environ, "PYTHONPATH": str(src), "PYTHONDONTWRITEBYTECODE": "1"}
    used = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "graylitho_cad.cli", "render", str(recipe),
                           "-o", str(out), "--psf", PSF, "--correct", "-q", "--force"],
                          env=env, capture_output=True, text=True, cwd=out.parent)
    elapsed = time.perf_counter() - start
    now = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (now.ru_utime - used.ru_utime) + (now.ru_stime - used.ru_stime)
    if done.returncode != 0:
        raise SystemExit(f"render of {recipe.name} failed: {done.stderr.strip()}")
    side = json.loads(out.with_suffix(".json").read_text())
    return elapsed, cpu, side["prediction"]["correction"]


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


def profile(recipe: Path) -> None:
    """One correction in this process, under cProfile and with timers around each window."""
    import cProfile
    import pstats

    sys.path.insert(0, str(ROOT))
    from graylitho_cad import render
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.exposure.correction import correct as correction
    from graylitho_cad.exposure.forward.model import ForwardModel
    from graylitho_cad.exposure.psf.spread import parse_psf

    loaded = load_recipe(recipe)
    rendering = render(loaded, progress=False)
    model = ForwardModel(rendering.calibration, loaded.canvas.pixel, psf=parse_psf(PSF))
    windows = []
    optimise = correction._optimise

    def timed(design, start, free, *args, **kwargs):
        wall, cpu = time.perf_counter(), time.thread_time()
        out = optimise(design, start, free, *args, **kwargs)
        windows.append((int(free.sum()), out[1], time.perf_counter() - wall,
                        time.thread_time() - cpu))
        return out

    correction._optimise = timed
    profiler = cProfile.Profile()
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        profiler.enable()
        result = correction.correct(rendering.depth, model, max_depth=loaded.max_depth,
                                    start=rendering.gray)
        profiler.disable()
    finally:
        correction._optimise = optimise
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    stats = pstats.Stats(profiler).stats  # (file, line, name): (calls, _, tottime, cumtime, _)

    def spent(name: str, *, module: str = "correction/correct", cumulative: bool = False) -> tuple:
        rows = [v for k, v in stats.items() if k[2] == name and module in k[0]]
        return (sum(v[1] for v in rows), sum(v[3 if cumulative else 2] for v in rows))

    print(f"  profile (cProfile, one process): correct() {wall:.2f} s, {cpu:.2f} s CPU, "
          f"{result.iterations} iterations at most, {describe(result.describe())}")
    for label, group in (("large windows (>= 100000 free pixels)",
                          [w for w in windows if w[0] >= 100_000]),
                         ("small windows", [w for w in windows if w[0] < 100_000])):
        if group:
            print(f"    {label}: {len(group)}, {sum(w[0] for w in group)} free pixels, "
                  f"{sum(w[1] for w in group)} iterations, {sum(w[2] for w in group):.2f} s, "
                  f"{sum(w[3] for w in group):.2f} s CPU")
    for label, (calls, seconds) in (
            ("objective (compiled evaluate)", spent("evaluate", module="correction/kernels")),
            ("L-BFGS direction", spent("direction_from", module="correction/kernels")),
            ("held gradient", spent("held_gradient", module="correction/kernels")),
            ("trial point, Armijo term, change", tuple(map(sum, zip(
                spent("trial_point", module="correction/kernels"),
                spent("step_dot", module="correction/kernels"),
                spent("change", module="correction/kernels"))))),
            ("numba: loading kernels from the cache",
             spent("_compile_for_args", module="dispatcher", cumulative=True))):
        print(f"    {label}: {seconds:.2f} s ({calls} calls)")
    print(f"  {load()}", flush=True)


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
    parser.add_argument("--profile", action="store_true",
                        help="also one correction of each case in this process, profiled")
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
            ours, theirs, ours_cpu, theirs_cpu = [], [], [], []
            for i in range(args.repeat):
                t, cpu, c = run(ROOT, recipe, folder / "ours.tif")
                ours.append(t)
                ours_cpu.append(cpu)
                print(f"  this tree  run {i + 1}: {t:7.2f} s ({cpu:6.2f} s CPU)  {describe(c)}",
                      flush=True)
                if args.against:
                    t, cpu, a = run(args.against, recipe, folder / "theirs.tif")
                    theirs.append(t)
                    theirs_cpu.append(cpu)
                    print(f"  against    run {i + 1}: {t:7.2f} s ({cpu:6.2f} s CPU)  "
                          f"{describe(a)}", flush=True)
            mine = statistics.median(ours)
            line = f"  median this tree {mine:.2f} s ({statistics.median(ours_cpu):.2f} s CPU)"
            if args.against:
                other = statistics.median(theirs)
                line += (f", against {other:.2f} s ({statistics.median(theirs_cpu):.2f} s CPU), "
                         f"ratio {other / mine:.2f}x "
                         f"({statistics.median(theirs_cpu) / statistics.median(ours_cpu):.2f}x "
                         f"in CPU)")
            print(line, "PASS" if mine <= 10.0 else "FAIL (target 10 s)")
            print(load())
            if args.profile:
                profile(recipe)
            if args.reference:
                best = reference(recipe)
                gained = c["before"]["rms_um"] - c["after"]["rms_um"]
                possible = c["before"]["rms_um"] - best
                print(f"  optimum (tolerance 1e-5): unrounded RMS {best:.4f} µm; this tree's "
                      f"rounded result reaches {gained / possible:.3f} of the possible "
                      f"reduction", flush=True)


if __name__ == "__main__":
    main()
