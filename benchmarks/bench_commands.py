"""Every command on a frame against the plain render: cold processes, medians and ratios.

    python benchmarks/bench_commands.py [--repeat 3] [--src SRC] [--rows render,optics,...]
                                        [--recipe RECIPE.yaml]

Each row is one whole ``graylitho`` process on ``shapes/fig5-lens-array.yaml`` (an 8 x 8 array
of 30 µm lenses in a 1920 x 1080 px frame; or ``--recipe``), start-up included, and each run of
it is paired with a run of the plain ``graylitho render RECIPE -o m.tif -q`` just before it, so
both see the same load: ``x render`` is the median over the pairs of command / render. The
trees are compiled to bytecode first, as ``pip install`` leaves an installed package (see
``source_trees.py``); ``--src`` runs another source tree of the package (e.g. ``git archive REV
| tar -x -C SRC``, for the table before a change). One unreported run of every row first fills
the tessellation and numba caches. The load average is printed before and after.

The targets are those of the speed work: previews within 2x the render, vector and halftone
outputs and optics within 3x, the correction within 10x.
"""

from __future__ import annotations

import argparse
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

#: name: (arguments after ``graylitho``, with {recipe} and {out} for the output folder), target
#: in renders (None: measured only).
ROWS: dict[str, tuple[list[str], float | None]] = {
    "render": (["render", "{recipe}", "-o", "{out}/m.tif"], None),
    "render --preview": (["render", "{recipe}", "-o", "{out}/m.tif", "--preview",
                          "{out}/p.png"], 2.0),
    "-o .gds": (["render", "{recipe}", "-o", "{out}/m.gds"], 3.0),
    "-o .oas": (["render", "{recipe}", "-o", "{out}/m.oas"], 3.0),
    "-o .dxf": (["render", "{recipe}", "-o", "{out}/m.dxf"], 3.0),
    "--halftone diffusion": (["render", "{recipe}", "-o", "{out}/h.tif", "--halftone",
                              "diffusion", "--min-feature", "0.5um"], 3.0),
    "view": (["view", "{recipe}", "-o", "{out}/v.html"], None),
    "optics": (["optics", "{recipe}", "--wavelength", "633nm", "--index", "1.5", "-o",
                "{out}/o.json"], 3.0),
    "--psf ... --predicted": (["render", "{recipe}", "-o", "{out}/m.tif", "--psf", PSF,
                               "--predicted", "{out}/pred.tif"], None),
    "--psf ... --correct": (["render", "{recipe}", "-o", "{out}/m.tif", "--psf", PSF,
                             "--correct"], 10.0),
}


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def run(src: Path, args: list[str], recipe: Path, out: Path) -> float:
    """Seconds of one whole ``graylitho ARGS -q --force`` process of tree ``src``."""
    env = {**os.environ, "PYTHONPATH": str(src), "PYTHONDONTWRITEBYTECODE": "1"}
    argv = [a.format(recipe=recipe, out=out) for a in args]
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "graylitho_cad.cli", *argv, "-q", "--force"],
                          env=env, capture_output=True, text=True, cwd=out)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"`graylitho {' '.join(argv)}` failed: {done.stderr.strip()}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--src", type=Path, default=ROOT, help="the source tree to run")
    parser.add_argument("--rows", default=",".join(ROWS),
                        help="comma-separated row names (default all)")
    parser.add_argument("--recipe", type=Path, default=ROOT / "shapes" / "fig5-lens-array.yaml")
    args = parser.parse_args()
    names = [n.strip() for n in args.rows.split(",") if n.strip()]
    unknown = [n for n in names if n not in ROWS]
    if unknown:
        raise SystemExit(f"unknown rows {unknown}; choose from {list(ROWS)}")
    compiled(args.src)
    recipe = args.recipe.resolve()
    print(f"tree {args.src}, recipe {recipe.name}, whole processes, median of {args.repeat}")
    print(load())
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for name in names:  # warm the caches
            run(args.src, ROWS[name][0], recipe, out)
        plain = ROWS["render"][0]
        rows = []
        for name in names:
            times, ratios = [], []
            for _ in range(args.repeat):
                base = run(args.src, plain, recipe, out)
                t = run(args.src, ROWS[name][0], recipe, out)
                times.append(t)
                ratios.append(t / base)
            rows.append((name, statistics.median(times), statistics.median(ratios)))
            print(f"  {name}: {' '.join(f'{t:.2f}' for t in times)} s", flush=True)
    print(load())
    print("\n| command | time (median) | x render | target |")
    print("|---|---|---|---|")
    for name, t, ratio in rows:
        target = ROWS[name][1]
        verdict = "" if target is None else \
            f"{target:g}x {'PASS' if ratio <= target else 'FAIL'}"
        print(f"| `{name}` | {t:.2f} s | {ratio:.2f} | {verdict} |")


if __name__ == "__main__":
    main()
