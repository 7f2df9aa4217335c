"""
A calibration chip
==================

A resist's contrast curve is measured on a chip of flat squares, each at one gray level. Here a
small chip of 8 squares of 40 µm over levels 10..150 is written on a free canvas, with its
manifest, whose ``depth_um`` column the lab fills in after measuring; the bundled illustrative
curve stands in for the measurement, and the fit is what ``graylitho calibrate`` stores.
"""

import csv
import tempfile
from importlib.resources import files
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import tifffile

from graylitho_cad.cli import main
from graylitho_cad.exposure.calibration.contrast import fit_curve, read_curve

folder = Path(tempfile.mkdtemp())
status = main(["chip", "-o", str(folder / "chip.tif"), "--count", "8", "--levels", "10:150",
               "--size", "40", "--gap", "10", "--canvas", "260", "110"])
assert status == 0
mask = tifffile.imread(folder / "chip.tif")
with open(folder / "chip.csv", newline="") as f:
    squares = list(csv.DictReader(f))
print(f"{mask.shape[1]} x {mask.shape[0]} px, {len(squares)} squares:",
      [int(s["gray"]) for s in squares])

# %%
# The chip as written
# -------------------
# Each square carries its level in a 5 x 7 font at gray 0 in its top-left corner; the L mark
# in the top-left cell tells rotations and mirror images apart.

fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
ax.imshow(mask, cmap="gray", extent=(0, mask.shape[1] * 0.5, 0, mask.shape[0] * 0.5))
for s in squares:
    ax.annotate(s["id"], (float(s["x_um"]), float(s["y_um"])), color="tab:red", ha="center")
ax.set(xlabel="x (µm)", ylabel="y (µm)", title="calibration chip (square ids in red)")

# %%
# Measure, then fit
# -----------------
# In the lab: the depth of each square by profilometer. Here: the illustrative curve plus
# 0.1 µm of noise. The fit is monotone, so it can be inverted from depth to gray.

lab = fit_curve(read_curve(files("graylitho_cad.calibrations")
                           / "illustrative-thick-positive.csv")).curve
noise = np.random.default_rng(1).normal(0, 0.1, len(squares))
for s, e in zip(squares, noise):
    s["depth_um"] = f"{max(float(lab(int(s['gray']))) + e, 0):.3f}"
with open(folder / "chip.csv", "w", newline="") as f:
    writer = csv.DictWriter(f, fieldnames=list(squares[0]))
    writer.writeheader()
    writer.writerows(squares)
fit = fit_curve(read_curve(folder / "chip.csv"))
gray = np.arange(0, 256)
fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
ax.plot([int(s["gray"]) for s in squares], [float(s["depth_um"]) for s in squares], "o",
        label="measured squares")
ax.plot(gray, fit.curve(gray), label="fitted curve")
ax.set(xlabel="gray level", ylabel="developed depth (µm)")
ax.legend()
plt.show()
