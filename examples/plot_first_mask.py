"""
A first mask from a recipe
==========================

A recipe file, read and rendered in Python exactly as ``graylitho render`` renders it: the
8-bit mask, the developed depth, and the preview the command writes beside them. A cone and a
ramp standing in the resist, through the linear calibration.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from PIL import Image

from graylitho_cad import load_recipe, render, write_outputs

folder = Path(tempfile.mkdtemp())
(folder / "first.yaml").write_text("""\
canvas: {size: [120, 60], pixel: 0.5}
max_depth: 10
polarity: resist
calibration: linear
shapes:
  - {type: cone, at: [30, 30], radius: 20, height: 10}
  - {type: ramp, at: [85, 30], size: [50, 40], height: 10}
""")
recipe = load_recipe(folder / "first.yaml")
rendering = render(recipe)
write_outputs(rendering, folder / "first.tif", preview=folder / "first.png")
print(sorted(p.name for p in folder.iterdir()))
print(f"gray {rendering.gray.min()}..{rendering.gray.max()}, "
      f"depth {rendering.depth.min():.1f}..{rendering.depth.max():.1f} µm")

# %%
# The mask and its preview
# ------------------------
# In the resist polarity the depth is max_depth − height: the untouched resist is the top of
# the cone and of the ramp, and the canvas around them is developed to the full depth (white).

fig, axes = plt.subplots(1, 2, figsize=(10, 3.2), constrained_layout=True)
axes[0].imshow(rendering.gray, cmap="gray", extent=(0, 120, 0, 60))
axes[0].set(title="mask", xlabel="x (µm)", ylabel="y (µm)")
axes[1].imshow(Image.open(folder / "first.png"))
axes[1].set_axis_off()
axes[1].set(title="preview (first.png)")

# %%
# A row through both shapes

x = (np.arange(rendering.depth.shape[1]) + 0.5) * 0.5
fig, ax = plt.subplots(figsize=(7, 3), constrained_layout=True)
ax.plot(x, rendering.depth[60], label="depth")
ax.plot(x, rendering.gray[60] * 10 / 255, "--", label="gray × max_depth / 255")
ax.invert_yaxis()
ax.set(xlabel="x (µm)", ylabel="µm")
ax.legend()
plt.show()
