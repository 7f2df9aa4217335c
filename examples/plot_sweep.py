"""
A sweep of lens sags
====================

A sweep names a base shape and the values its parameters take; every value becomes a labelled
cell of a chip, with a manifest of each cell's parameters, position and empty columns for the
measurements. Here 30 µm lenses of sag 3..9 µm, a 2 x 2 array in each cell.
"""

import csv
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import tifffile

from graylitho_cad.cli import main

folder = Path(tempfile.mkdtemp())
(folder / "sweep.yaml").write_text("""\
canvas: {size: [340, 110], pixel: 0.5}
max_depth: 10
calibration: linear
base:
  type: lens_array
  lens: {diameter: 30, sag: 5}
  pitch: [32, 32]
  count: [2, 2]
sweep:
  params:
    lens.sag: {start: 3, stop: 9, step: 2}
layout: {cell: 70, gap: 8, labels: {stroke: 1.5}}
""")
status = main(["sweep", str(folder / "sweep.yaml"), "-o", str(folder / "chip.tif"),
               "--depth", str(folder / "depth.tif"), "-q"])
assert status == 0
with open(folder / "chip.cells.csv", newline="") as f:
    cells = list(csv.DictReader(f))
print(list(cells[0]))
for cell in cells:
    print(cell["id"], cell["lens.sag"])

# %%
# The chip and its depth

mask = tifffile.imread(folder / "chip.tif")
depth = tifffile.imread(folder / "depth.tif")
fig, axes = plt.subplots(2, 1, figsize=(8, 6), constrained_layout=True)
extent = (0, 340, 0, 110)
axes[0].imshow(mask, cmap="gray", extent=extent)
axes[0].set(title="sweep chip (mask)", ylabel="y (µm)")
image = axes[1].imshow(depth, cmap="viridis", extent=extent)
axes[1].set(title="depth (µm)", xlabel="x (µm)", ylabel="y (µm)")
fig.colorbar(image, ax=axes[1])
plt.show()
