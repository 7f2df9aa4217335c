"""A design written in Python: library shapes as objects, plus a custom build123d solid.

    python shapes/design_script.py [OUTPUT_FOLDER]

Writes design.tif (the 8-bit mask), design.json (its sidecar), design-depth.tif and
design-preview.png into OUTPUT_FOLDER (default: the current folder; made if missing), and
rewrites them on every run: they are this script's own outputs (``force=True``). Warnings, such
as a shape clipped at the canvas edge, arrive through Python's :mod:`warnings`. The custom
solid is a four-zone Fresnel lens, revolved from its sawtooth profile with build123d.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from graylitho_cad import Recipe, Shape, render
from graylitho_cad.pipeline import write_outputs


def fresnel_lens(*, radius: float, zones: int, height: float):
    """A Fresnel lens of ``zones`` concentric sawtooth rings whose ring edges lie at r_k ∝ √k,
    each ring the sag of a sphere segment cut down to ``height``, µm."""
    from build123d import Axis, Face, Polyline, Solid, Wire

    edges = [radius * math.sqrt(k / zones) for k in range(zones + 1)]
    points = [(0.0, 0.0, 0.0), (0.0, 0.0, height)]
    steps = 8
    for k in range(zones):
        r0, r1 = edges[k], edges[k + 1]
        for i in range(1, steps + 1):  # parabolic fall from height to 0 across the ring
            r = r0 + (r1 - r0) * i / steps
            t = (r * r - r0 * r0) / (r1 * r1 - r0 * r0)
            points.append((r, 0.0, height * (1.0 - t)))
        if k + 1 < zones:
            points.append((r1, 0.0, height))
    profile = Face(Wire(Polyline(*points, close=True).edges()))
    return Solid.revolve(profile, 360, Axis.Z)


def design() -> Recipe:
    shapes = [
        Shape.of("ramp", size=[200, 200], height=12, at=(150, 270)),
        Shape.of("lens_array", lens={"diameter": 30, "sag": 7}, pitch=[34, 29.44],
                 count=[5, 6], packing="hex", at=(420, 270)),
        Shape.of("difference", base={"type": "cylinder", "at": [650, 270], "radius": 80,
                                     "height": 10},
                 minus=[{"type": "cube", "at": [650, 270], "size": [70, 70, 10], "z": 4,
                         "rotate": 45}]),
        Shape.from_part(fresnel_lens(radius=70, zones=4, height=8), name="fresnel lens",
                        at=(850, 270)),
    ]
    return Recipe.create(size=(960, 540), pixel=0.5, max_depth=15, polarity="mold",
                         shapes=shapes, description="Python design script example")


def main(argv: list[str]) -> int:
    folder = Path(next((a for a in argv if not a.startswith("--")), "."))
    folder.mkdir(parents=True, exist_ok=True)
    rendering = render(design())
    sidecar = write_outputs(rendering, folder / "design.tif", depth=folder / "design-depth.tif",
                            preview=folder / "design-preview.png", force=True)
    print(f"wrote {folder / 'design.tif'}: {sidecar['scene']['triangles']} triangles, "
          f"gray {sidecar['image']['gray_min']}..{sidecar['image']['gray_max']}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
