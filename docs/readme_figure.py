"""Draw the README's figure: a mask and the relief it is predicted to develop.

    python docs/readme_figure.py [--force]

writes ``docs/_static/readme-figure.png`` (committed, so that the README shows it wherever it
is read): a 3 x 3 array of 24 µm lenses, 6 µm sag, cast from a mold in the bundled illustrative
thick-resist curve, its 8-bit mask as written, the relief predicted under a 1.5 µm Gaussian
blur, and a profile through a row of lenses, design against prediction.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

from graylitho_cad import Recipe, Shape, render
from graylitho_cad.io import plotstyle

OUT = Path(__file__).resolve().parent / "_static" / "readme-figure.png"
SIZE = 90.0
PIXEL = 0.5


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--force", action="store_true", help="overwrite the figure")
    args = parser.parse_args(argv)
    recipe = Recipe.create(size=(SIZE, SIZE), pixel=PIXEL, max_depth=15, polarity="mold",
                           calibration="illustrative-thick-positive", psf="gaussian 1.5 um",
                           shapes=[Shape.of("lens_array", lens={"diameter": 24, "sag": 6},
                                            pitch=26, count=3, at=(SIZE / 2, SIZE / 2))])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the blur's error is the point of the figure
        rendering = render(recipe, keep=("heights", "depth", "predicted"), progress=False)
    extent = (0, SIZE, 0, SIZE)
    fig = plotstyle.figure(9.6, 3.4)
    mask_ax = plotstyle.axes(fig, 1, 3, 1)
    mask_ax.imshow(rendering.gray, cmap="gray", extent=extent, interpolation="nearest")
    mask_ax.set(title="mask (8-bit gray levels)", xlabel="x (µm)", ylabel="y (µm)")
    mask_ax.grid(False)
    relief_ax = plotstyle.axes(fig, 1, 3, 2)
    # The cast of the mold: its height is the developed depth of the resist.
    relief = rendering.predicted
    image = relief_ax.imshow(relief, cmap="viridis", extent=extent, interpolation="nearest")
    relief_ax.set(title="predicted relief (1.5 µm blur)", xlabel="x (µm)")
    relief_ax.grid(False)
    plotstyle.colour_bar(fig, image, relief_ax, "height of the cast (µm)")
    row = rendering.gray.shape[0] // 2
    x = (np.arange(rendering.gray.shape[1]) + 0.5) * PIXEL
    profile_ax = plotstyle.axes(fig, 1, 3, 3)
    profile_ax.plot(x, rendering.depth[row], color="black", label="design")
    profile_ax.plot(x, relief[row], label="predicted")
    profile_ax.set(title=f"profile at y = {SIZE / 2:g} µm", xlabel="x (µm)",
                   ylabel="height (µm)", ylim=(-0.2, 7.6))
    profile_ax.legend(loc="upper center", ncol=2)
    plotstyle.write_figure(fig, OUT, force=args.force)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
