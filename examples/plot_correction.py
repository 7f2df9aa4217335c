"""
A corrected mask against the uncorrected one
============================================

Light spreads sideways: a 1.5 µm Gaussian blur rounds the rims of microlenses and the edges of
steps. The proximity correction chooses the levels whose blurred, developed relief is closest
to the design. We render a small lens array through the bundled illustrative resist curve,
with and without correction, and compare the predicted reliefs.
"""

import warnings

import matplotlib.pyplot as plt
import numpy as np

from graylitho_cad import Recipe, Shape, render

recipe = Recipe.create(size=(60, 60), pixel=0.5, max_depth=15, polarity="mold",
                       calibration="illustrative-thick-positive", psf="gaussian 1.5 um",
                       shapes=[Shape.of("lens_array", lens={"diameter": 24, "sag": 6},
                                        pitch=26, count=2, at=(30, 30))])
keep = ("heights", "depth", "predicted")
plain = render(recipe, keep=keep)
with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # kept in corrected.warnings, printed below
    corrected = render(recipe, correct=True, keep=keep)
print(*corrected.warnings, sep="\n")
design = plain.depth
for name, rendering in (("uncorrected", plain), ("corrected", corrected)):
    error = rendering.predicted - design
    print(f"{name}: predicted depth error RMS {np.sqrt(np.mean(error ** 2)):.3f} µm")

# %%
# Masks and predicted errors
# --------------------------
# error = predicted depth − designed depth (too deep is positive).

fig, axes = plt.subplots(2, 2, figsize=(8, 7), constrained_layout=True)
extent = (0, 60, 0, 60)
for col, (name, rendering) in enumerate((("uncorrected", plain), ("corrected", corrected))):
    axes[0, col].imshow(rendering.gray, cmap="gray", extent=extent)
    axes[0, col].set(title=f"{name} mask")
    image = axes[1, col].imshow(rendering.predicted - design, cmap="RdBu_r", vmin=-1.5,
                                vmax=1.5, extent=extent)
    axes[1, col].set(title=f"{name}: predicted error (µm)", xlabel="x (µm)")
fig.colorbar(image, ax=axes[1, :], shrink=0.8)

# %%
# A profile through a row of lenses

fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
x = (np.arange(design.shape[1]) + 0.5) * 0.5
row = design.shape[0] // 2 - 26
ax.plot(x, design[row], "k", label="design")
ax.plot(x, plain.predicted[row], label="uncorrected, predicted")
ax.plot(x, corrected.predicted[row], label="corrected, predicted")
ax.invert_yaxis()
ax.set(xlabel="x (µm)", ylabel="depth (µm)")
ax.legend()
plt.show()
