"""Resident mode: a re-render in ``graylitho watch`` after a one-number edit, and the seven figure
recipes in one ``graylitho render`` process.

    python benchmarks/bench_watch.py [--repeat 9] [--batch-repeat 5] [--against SRC]

Watch: ``graylitho watch`` runs in its own process on a copy of a recipe; each edit changes one
number and saves the recipe in one step (a temporary file renamed over it). Times run from the
save to the moment the new mask is in place (its inode changes: masks are written to a
temporary file and renamed), and to the watch's printed line (mask, sidecar and line written).
Recipes and edits: ``shapes/fig3-sinusoid.yaml``, the position (``at: [480, 270]`` ->
``[480.5, 270]``, the mesh is reused) and the amplitude (7.5 -> 7.25 µm, a new surface); a
full-frame sinusoid (960 x 540 µm, period 100 µm), the amplitude; ``shapes/fig5-lens-array.yaml``,
the sag and the pitch; a full-frame lens array (30 x 17 lenses of 30 µm), the sag. Target: save
to mask <= 0.1 s. ``--against SRC`` runs a second watch on another source tree, edited
alternately with this one, and prints the ratio.

Batch: ``graylitho render shapes/fig*.yaml -o DIR/`` as a whole process (start-up included), and
the same seven recipes as seven ``graylitho render`` processes, for the ratio. Target: the batch
<= 1.0 s. The batch's CPU time is printed too: on a machine busy with other work the wall time
waits for a core, the CPU time does not. Both use your normal tessellation cache (warmed by a
first run that is not counted).
"""

from __future__ import annotations

import argparse
import os
import queue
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
SINUSOID = ROOT / "shapes" / "fig3-sinusoid.yaml"
EDITS = {
    "position (mesh reused)": ("at: [480, 270]", "at: [480.5, 270]"),
    "amplitude (new mesh)": ("amplitude: 7.5", "amplitude: 7.25"),
}


def save(path: Path, text: str) -> float:
    """Save ``text`` in one step; return the time of the save."""
    tmp = path.with_suffix(".part")
    tmp.write_text(text)
    now = time.perf_counter()
    os.replace(tmp, path)
    return now


def inode(path: Path) -> int | None:
    try:
        return path.stat().st_ino
    except OSError:
        return None


class Watch:
    """One ``graylitho watch`` process of a source tree on a copy of a recipe."""

    def __init__(self, src: Path, source: Path, folder: Path) -> None:
        folder.mkdir()
        self.recipe, self.mask = folder / source.name, folder / "mask.tif"
        self.original = source.read_text(encoding="utf-8")
        self.recipe.write_text(self.original)
        env = {**os.environ, "PYTHONPATH": str(src)}
        self.process = subprocess.Popen([*GRAYLITHO, "watch", str(self.recipe), "-o",
                                         str(self.mask), "--interval", "0.02"], cwd=src, env=env,
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        text=True, bufsize=1)
        self.lines: queue.Queue = queue.Queue()
        threading.Thread(target=lambda: [self.lines.put((time.perf_counter(), line))
                                         for line in self.process.stdout], daemon=True).start()
        self.lines.get(timeout=120)  # the first render (start-up included)

    def edit(self, text: str) -> tuple[float, float]:
        """Save ``text``; the seconds from the save to the new mask and to the printed line."""
        before = inode(self.mask)
        saved = save(self.recipe, text)
        while inode(self.mask) == before:
            time.sleep(0.0005)
        written = time.perf_counter()
        printed, line = self.lines.get(timeout=60)
        if line.startswith("graylitho: error"):
            raise SystemExit(f"watch failed: {line}")
        return written - saved, printed - saved

    def close(self) -> None:
        self.process.terminate()
        self.process.wait(timeout=10)


def bench_watch(repeat: int, against: Path | None = None, source: Path = SINUSOID,
                edits: dict = EDITS) -> dict[str, dict[Path, tuple[list[float], list[float]]]]:
    """Edits of each kind, alternating between this tree and ``against`` (when given)."""
    folder = Path(tempfile.mkdtemp(prefix="bench-watch-"))
    trees = [ROOT, *([against] if against else [])]
    watches = {}
    try:
        for k, src in enumerate(trees):
            watches[src] = Watch(src, source, folder / str(k))
        results = {}
        for name, (old, new) in edits.items():
            times: dict[Path, tuple[list[float], list[float]]] = {s: ([], []) for s in trees}
            for i in range(repeat + 1):  # the first of each kind warms it up
                for src, watch in watches.items():
                    assert old in watch.original, old
                    text = watch.original.replace(old, new) if i % 2 == 0 else watch.original
                    to_mask, to_line = watch.edit(text)
                    if i:
                        times[src][0].append(to_mask)
                        times[src][1].append(to_line)
            results[name] = times
        return results
    finally:
        for watch in watches.values():
            watch.close()
        shutil.rmtree(folder, ignore_errors=True)


def _children_cpu() -> float:
    """User + system CPU seconds of the finished child processes."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def bench_batch(repeat: int) -> tuple[list[float], list[float], list[float]]:
    recipes = sorted(str(p) for p in (ROOT / "shapes").glob("fig*.yaml"))
    assert len(recipes) == 7, recipes
    folder = Path(tempfile.mkdtemp(prefix="bench-batch-"))
    try:
        def batch() -> float:
            start = time.perf_counter()
            used = _children_cpu()
            subprocess.run([*GRAYLITHO, "render", *recipes, "-o", f"{folder}/", "--force",
                            "-q"], check=True)
            cpu.append(_children_cpu() - used)
            return time.perf_counter() - start

        def separate() -> float:
            start = time.perf_counter()
            for recipe in recipes:
                subprocess.run([*GRAYLITHO, "render", recipe, "-o",
                                str(folder / f"{Path(recipe).stem}.tif"), "--force", "-q"],
                               check=True)
            return time.perf_counter() - start

        cpu: list[float] = []
        batch()  # warm the tessellation and numba caches
        cpu.clear()
        walls = [batch() for _ in range(repeat)]
        return walls, list(cpu), [separate() for _ in range(max(1, repeat // 2))]
    finally:
        shutil.rmtree(folder, ignore_errors=True)


FULL_FRAME = """\
# The whole 960 x 540 µm frame: a sinusoid of 100 µm period, 0 to 15 µm deep.
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: mold
calibration: illustrative-thick-positive
shapes:
  - {type: sinusoid, at: [480, 270], size: [960, 540], period: [100, 100], amplitude: 7.5}
"""
FULL_LENSES = """\
# The whole 960 x 540 µm frame: 30 x 17 lenses of 30 µm at 31.25 µm pitch.
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: resist
calibration: illustrative-thick-positive
shapes:
  - {type: lens_array, at: [480, 270], lens: {diameter: 30, sag: 15}, pitch: [31.25, 31.25],
     count: [30, 17]}
"""
LENS_EDITS = {"sag (new lens)": ("sag: 15}", "sag: 14.5}"),
              "pitch (new array)": ("pitch: [31.25, 31.25]", "pitch: [31.5, 31.25]")}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=9, help="edits of each kind (default 9)")
    parser.add_argument("--batch-repeat", type=int, default=5, help="batches (default 5)")
    parser.add_argument("--against", type=Path, help="another source tree of the package: its "
                                                     "watch edited alternately, for the ratio")
    args = parser.parse_args()
    for tree in (ROOT, *([args.against] if args.against else [])):
        compiled(tree)  # bytecode, as an installed package has it
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    scratch = Path(tempfile.mkdtemp(prefix="bench-watch-recipes-"))
    full = scratch / "full-frame-sinusoid.yaml"
    full.write_text(FULL_FRAME)
    lenses = scratch / "full-frame-lens-array.yaml"
    lenses.write_text(FULL_LENSES)
    cases = [(SINUSOID, EDITS), (full, {"amplitude (new surface)": EDITS["amplitude (new mesh)"]}),
             (ROOT / "shapes" / "fig5-lens-array.yaml", LENS_EDITS),
             (lenses, {"sag (new lens)": LENS_EDITS["sag (new lens)"]})]
    try:
        for source, edits in cases:
            print(f"\nwatch, {source.name}, {args.repeat} edits of each kind (median, max; s)"
                  + (f"; against {args.against}, alternating" if args.against else ""))
            print(f"  {'edit':26s} {'save -> mask':>16s} {'save -> line':>16s}  target <= 0.1 s"
                  + ("   against: save -> mask, ratio" if args.against else ""))
            for name, times in bench_watch(args.repeat, args.against, source, edits).items():
                to_mask, to_line = times[ROOT]
                median = statistics.median(to_mask)
                line = (f"  {name:26s} {median:8.3f} ({max(to_mask):5.3f}) "
                        f"{statistics.median(to_line):8.3f} ({max(to_line):5.3f})  "
                        f"{'ok    ' if median <= 0.1 else 'MISSED'}")
                if args.against:
                    theirs = statistics.median(times[args.against][0])
                    line += f"   {theirs:8.3f} {theirs / median:5.2f}"
                print(line)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    print(f"load average {os.getloadavg()[0]:.2f}")
    if args.batch_repeat <= 0:
        return 0
    batches, cpu, separate = bench_batch(args.batch_repeat)
    median = statistics.median(batches)
    print(f"\nthe 7 figure recipes (median over {len(batches)}; s)")
    print(f"  one process (graylitho render shapes/fig*.yaml -o DIR/): {median:.2f}  "
          f"target <= 1.0 s: {'ok' if median <= 1.0 else 'MISSED'}")
    print(f"  its CPU time (user + system; single-threaded, so about its wall time idle): "
          f"{statistics.median(cpu):.2f}")
    print(f"  seven processes:                                        "
          f"{statistics.median(separate):.2f}  ratio {statistics.median(separate) / median:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
