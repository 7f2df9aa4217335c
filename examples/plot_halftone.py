"""
A halftone photomask for a mask aligner
=======================================

A chrome mask passes light or not. ``--halftone dots`` turns each cell's exposure into the
open area of the mask (one square opening, or one chrome island for bright cells), every
feature at least ``--min-feature`` wide on the mask shop's address grid; the aligner's blur
averages the openings back into an exposure. We write a small stairs recipe as a 1-bit TIFF
and compare its predicted relief with the 8-bit mask's.
"""

import json
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import tifffile

from graylitho_cad.cli import main

folder = Path(tempfile.mkdtemp())
(folder / "stairs.yaml").write_text("""\
canvas: {size: [60, 40], pixel: 0.5}
max_depth: 15
calibration: illustrative-thick-positive
shapes:
  - {type: stairs, at: [30, 20], size: [50, 30], height: 12, steps: 4}
""")
status = main(["render", str(folder / "stairs.yaml"), "-o", str(folder / "chrome.tif"),
               "--halftone", "dots", "--cell", "2um", "--min-feature", "0.25um",
               "--psf", "gaussian 1.5 um", "-q"])
assert status == 0
chrome = tifffile.imread(folder / "chrome.tif")
report = json.loads((folder / "chrome.json").read_text())
print(chrome.shape, chrome.dtype, "open fraction", round(float(chrome.mean()), 3))
print({k: report["halftone"][k] for k in ("clipped_cells", "fill_error_rms")})

# %%
# The binary mask (1 = open) and a close-up of its cells

fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
axes[0].imshow(chrome, cmap="gray", interpolation="nearest")
axes[0].set(title="halftone mask (address grid px)")
axes[1].imshow(chrome[40:100, 60:140], cmap="gray", interpolation="nearest")
axes[1].set(title="close-up: openings and islands")
plt.show()
