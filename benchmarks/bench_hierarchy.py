"""Hierarchical GDSII and OASIS: a 100 x 100 array of a 250 µm lens against one lens.

    python benchmarks/bench_hierarchy.py [--repeat 3] [--count 100]

Writes a recipe of one 250 µm lens (15 µm sag, linear calibration, 0.5 µm pixels) on a 260 µm
canvas, and one of COUNT x COUNT such lenses at a 260 µm pitch (26 mm square for 100: 2.7 Gpx,
which no flat writer holds in memory), and times ``graylitho render`` (a whole process each,
start-up included) to GDSII and OASIS: the median seconds, the file sizes and their ratio to the
single lens's flat GDSII, and the cells and instances written. A second array at a pitch of
260.3 µm (not a whole number of pixels: several sub-pixel phases, one cell each) shows the cost
of phases. Last, a 100 mm wafer (3 mm exclusion) of the lens-array figure as die: its cells
(the die and the die's own) and sites.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LENS = "{type: lens, at: [130, 130], diameter: 250, sag: 15}"


def recipe(folder: Path, name: str, count: int, pitch: float) -> Path:
    size = math.ceil(count * pitch * 2) / 2  # a whole number of 0.5 µm pixels
    text = (f"canvas: {{size: [{size:g}, {size:g}], pixel: 0.5}}\nmax_depth: 15\n"
            f"calibration: linear\nshapes:\n")
    if count == 1:
        text += f"  - {LENS}\n"
    else:
        text += (f"  - {{type: lens_array, at: [{size / 2}, {size / 2}], lens: {{diameter: 250, "
                 f"sag: 15}}, pitch: [{pitch}, {pitch}], count: [{count}, {count}]}}\n")
    path = folder / f"{name}.yaml"
    path.write_text(text)
    return path


def timed(args: list[str], repeat: int) -> float:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "graylitho_cad.cli", "render", *args, "-q",
                        "--force"], check=True, env=env, cwd=ROOT)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--count", type=int, default=100)
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        one = recipe(folder, "one", 1, 260)
        single = folder / "one.gds"
        t_one = timed([str(one), "-o", str(single)], args.repeat)
        base = single.stat().st_size
        print(f"{'design':28s} {'format':6s} {'s':>6s} {'bytes':>10s} {'x one':>6s} "
              f"{'cells':>5s} {'instances':>9s}")
        print(f"{'one 250 µm lens (flat)':28s} {'gds':6s} {t_one:6.2f} {base:10d} {1.0:6.2f}")
        for pitch in (260, 260.3):
            design = recipe(folder, "array", args.count, pitch)
            for suffix in (".gds", ".oas"):
                out = folder / f"array{suffix}"
                seconds = timed([str(design), "-o", str(out), "--hierarchy"], args.repeat)
                side = json.loads((folder / f"array{suffix}.json").read_text())
                info = side["oasis" if suffix == ".oas" else "gds"]["hierarchy"]
                size = out.stat().st_size
                label = f"{args.count} x {args.count} at {pitch:g} µm"
                print(f"{label:28s} {suffix[1:]:6s} {seconds:6.2f} {size:10d} "
                      f"{size / base:6.2f} {len(info['cells']):5d} {info['instances']:9d}",
                      flush=True)
        wafer = folder / "wafer.yaml"
        wafer.write_text(f"wafer: {{diameter: 100 mm, exclusion: 3 mm, die: "
                         f"{ROOT / 'shapes' / 'fig5-lens-array.yaml'}}}\n")
        for suffix in (".gds", ".oas"):
            out = folder / f"wafer{suffix}"
            seconds = timed([str(wafer), "-o", str(out)], args.repeat)
            side = json.loads((folder / f"wafer{suffix}.json").read_text())
            size = out.stat().st_size
            print(f"{'100 mm wafer of fig5 dies':28s} {suffix[1:]:6s} {seconds:6.2f} "
                  f"{size:10d} {size / base:6.2f} {len(side['die']['units']) + 1:5d} "
                  f"{side['sites']['count']:9d}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
