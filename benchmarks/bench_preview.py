"""Previews against the render: a cold ``render --preview`` process against the plain render, and
a one-number edit in ``watch --preview`` against ``watch`` without it.

    python benchmarks/bench_preview.py [--repeat 5] [RECIPE.yaml]

Cold: ``graylitho render RECIPE -o m.tif -q --force`` and the same with ``--preview p.png``,
alternating, each a whole process (start-up included); medians and their ratio (target <= 2).
In process: the preview alone (the PNG of a rendered frame), median seconds. Watch: one
``graylitho watch`` process with ``--preview`` and one without, edited alternately (the sag
or amplitude changed and restored); seconds from the save to the printed line, which comes after
the mask and the preview are written; medians and the difference (target: the preview adds
<= 0.1 s). Recipe: ``shapes/fig5-lens-array.yaml`` (1920 x 1080 px) by default. The load average
is printed: on a busy machine every figure is slower and noisier.
"""

from __future__ import annotations

import argparse
import os
import queue
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from source_trees import compiled

ROOT = Path(__file__).resolve().parent.parent
GRAYLITHO = [sys.executable, "-m", "graylitho_cad.cli"]
RECIPE = ROOT / "shapes" / "fig5-lens-array.yaml"


def cold(recipe: Path, folder: Path, repeat: int) -> tuple[list[float], list[float]]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    plain, preview = [], []
    base = [*GRAYLITHO, "render", str(recipe), "-o", str(folder / "m.tif"), "-q", "--force"]
    for i in range(repeat + 1):  # the first pair warms the caches
        for times, extra in ((plain, []), (preview, ["--preview", str(folder / "p.png")])):
            start = time.perf_counter()
            subprocess.run([*base, *extra], check=True, env=env)
            if i:
                times.append(time.perf_counter() - start)
    return plain, preview


def in_process(recipe: Path, folder: Path, repeat: int) -> list[float]:
    sys.path.insert(0, str(ROOT))
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.pipeline.outputs import preview_title, write_render_preview
    from graylitho_cad.pipeline.render_recipe import render

    loaded = load_recipe(recipe)
    rendering = render(loaded, keep=("depth",))
    times = []
    for i in range(repeat + 1):
        start = time.perf_counter()
        write_render_preview(folder / "q.png", rendering.gray, recipe=loaded,
                             calibration=rendering.calibration, pixel=loaded.canvas.pixel,
                             depth=rendering.depth, title=preview_title(loaded))
        if i:
            times.append(time.perf_counter() - start)
    return times


class Watch:
    """One ``graylitho watch`` process on a copy of the recipe."""

    def __init__(self, recipe: Path, folder: Path, *, preview: bool) -> None:
        folder.mkdir()
        self.recipe = folder / recipe.name
        self.original = recipe.read_text(encoding="utf-8")
        self.recipe.write_text(self.original)
        extra = ["--preview", str(folder / "p.png")] if preview else []
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        self.process = subprocess.Popen([*GRAYLITHO, "watch", str(self.recipe), "-o",
                                         str(folder / "m.tif"), "--interval", "0.02", *extra],
                                        env=env, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True, bufsize=1)
        self.lines: queue.Queue = queue.Queue()
        threading.Thread(target=lambda: [self.lines.put((time.perf_counter(), line))
                                         for line in self.process.stdout], daemon=True).start()
        self.lines.get(timeout=120)

    def edit(self, text: str) -> float:
        tmp = self.recipe.with_suffix(".part")
        tmp.write_text(text)
        saved = time.perf_counter()
        os.replace(tmp, self.recipe)
        printed, line = self.lines.get(timeout=60)
        if line.startswith("graylitho: error"):
            raise SystemExit(f"watch failed: {line}")
        return printed - saved

    def close(self) -> None:
        self.process.terminate()
        self.process.wait(timeout=10)


def edited(text: str) -> str:
    """The recipe with its first ``sag`` (or ``amplitude``) number changed."""
    match = re.search(r"(sag|amplitude): ([0-9.]+)", text)
    if match is None:
        raise SystemExit("the recipe has no sag or amplitude to edit")
    value = float(match.group(2)) * 0.97
    return text[:match.start(2)] + f"{value:.4g}" + text[match.end(2):]


def watch(recipe: Path, folder: Path, repeat: int) -> tuple[list[float], list[float]]:
    watches = {False: Watch(recipe, folder / "plain", preview=False),
               True: Watch(recipe, folder / "preview", preview=True)}
    times: dict[bool, list[float]] = {False: [], True: []}
    try:
        for i in range(repeat + 1):
            for kind, one in watches.items():
                text = edited(one.original) if i % 2 == 0 else one.original
                seconds = one.edit(text)
                if i:
                    times[kind].append(seconds)
    finally:
        for one in watches.values():
            one.close()
    return times[False], times[True]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recipe", nargs="?", type=Path, default=RECIPE)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    compiled(ROOT)
    folder = Path(tempfile.mkdtemp(prefix="bench-preview-"))
    median = statistics.median
    try:
        print(f"{args.recipe.name}; load average {os.getloadavg()[0]:.2f} on "
              f"{os.cpu_count()} cores")
        plain, preview = cold(args.recipe, folder, args.repeat)
        print(f"cold render            {median(plain):6.2f} s")
        print(f"cold render --preview  {median(preview):6.2f} s  "
              f"({median(preview) / median(plain):.2f}x the render; target <= 2)")
        alone = in_process(args.recipe, folder, args.repeat)
        print(f"the preview alone      {median(alone):6.3f} s (in process)")
        bare, with_preview = watch(args.recipe, folder, args.repeat)
        print(f"watch, edit to line    {median(bare):6.3f} s")
        print(f"watch --preview        {median(with_preview):6.3f} s  "
              f"(+{median(with_preview) - median(bare):.3f} s; target <= 0.1)")
        print(f"load average now {os.getloadavg()[0]:.2f}")
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
