"""
A lens array for a given focal length
=====================================

A plano-convex lens of radius of curvature R in a material of index n focuses at
f = R / (n − 1). For f = 50 µm in a resin of n = 1.5 that is R = 25 µm; a parabolic asphere
(conic −1) focuses a plane wave without spherical aberration. We draw a 3 x 3 array of such
lenses, 30 µm across at a 32 µm pitch, as the part cast from a mold, and check the focus with
the thin-element optics model.
"""

import matplotlib.pyplot as plt
import numpy as np

from graylitho_cad import Recipe, Shape, render
from graylitho_cad.optics import analyse

focal_length, index, wavelength = 50.0, 1.5, 0.633  # µm, -, µm
radius = focal_length * (index - 1)
lens = {"type": "asphere", "diameter": 30, "radius_of_curvature": radius, "conic": -1}
recipe = Recipe.create(size=(100, 100), pixel=0.5, max_depth=8, polarity="mold",
                       shapes=[Shape.of("lens_array", lens=lens, pitch=32, count=3,
                                        at=(50, 50))])
rendering = render(recipe)
print(f"R = {radius} µm, lens sag {rendering.heights.max():.2f} µm")

# %%
# The mask and the relief
# -----------------------
# The mask's gray levels are the mold's depth through the linear calibration; the heights are
# the cast lenses.

fig, axes = plt.subplots(1, 2, figsize=(9, 4), constrained_layout=True)
extent = (0, 100, 0, 100)
image = axes[0].imshow(rendering.gray, cmap="gray", extent=extent)
axes[0].set(title="mask (gray level)", xlabel="x (µm)", ylabel="y (µm)")
fig.colorbar(image, ax=axes[0])
image = axes[1].imshow(rendering.heights, cmap="viridis", extent=extent)
axes[1].set(title="relief (µm)", xlabel="x (µm)")
fig.colorbar(image, ax=axes[1])

# %%
# Where it focuses
# ----------------
# The centre lens alone (a 32 µm window around it, the light outside blocked), propagated by
# the angular spectrum; the axial intensity peaks near the designed 50 µm.

window = rendering.heights[68:132, 68:132]
result = analyse(window, pixel=0.5, wavelength=wavelength, index=index, z_range=(20, 90))
report = result.report
print(f"focus {report['focal_length_um']:.1f} µm (designed {focal_length} µm), "
      f"Strehl {report['strehl']:.2f}")

fig, ax = plt.subplots(figsize=(6, 3.5), constrained_layout=True)
ax.plot(result.axial_z, result.axial_peak / np.max(result.axial_peak))
ax.axvline(focal_length, color="k", linestyle="--", label="R / (n − 1)")
ax.set(xlabel="z (µm)", ylabel="axial intensity (relative)", title="focus of the centre lens")
ax.legend()
plt.show()
