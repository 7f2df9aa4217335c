"""A cadquery plate with a hole beside a build123d box, in one recipe (needs the cadquery extra).

    python3 -m pip install ".[cadquery]"
    python shapes/cadquery_script.py [OUTPUT_FOLDER]

Writes cadquery.tif (the 8-bit mask), cadquery.json (its sidecar) and cadquery-preview.png
into OUTPUT_FOLDER (default: the current folder; made if missing), rewriting them on every run,
and prints the height at the middle of the plate, of its hole and of the box.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cadquery as cq
from build123d import Box

from graylitho_cad import Recipe, Shape, render
from graylitho_cad.pipeline import write_outputs


def design() -> Recipe:
    # 60 x 40 x 4 µm, a hole of 10 µm diameter through it 15 µm right of its centre.
    plate = cq.Workplane("XY").box(60, 40, 4).faces(">Z").workplane().center(15, 0).hole(10)
    shapes = [
        Shape.from_part(plate, name="plate", at=(50, 50)),          # top at 4 µm
        Shape.from_part(Box(20, 20, 6), name="box", at=(120, 50)),  # top at 6 µm
    ]
    return Recipe.create(size=(160, 100), pixel=0.5, max_depth=8, polarity="mold",
                         shapes=shapes, description="cadquery and build123d parts")


def main(argv: list[str]) -> int:
    folder = Path(next((a for a in argv if not a.startswith("--")), "."))
    folder.mkdir(parents=True, exist_ok=True)
    rendering = render(design())
    write_outputs(rendering, folder / "cadquery.tif", preview=folder / "cadquery-preview.png",
                  force=True)
    row = rendering.heights.shape[0] // 2  # y = 50 µm, through the middle of both parts
    for what, x in (("plate", 40), ("hole", 65), ("box", 120)):
        print(f"{what}: {rendering.heights[row, int(x / 0.5)]:g} µm")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
