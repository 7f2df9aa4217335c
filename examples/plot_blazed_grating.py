"""
A blazed grating and its efficiency
===================================

A blazed grating one wave deep (λ / (n − 1) = 1.266 µm at 633 nm, n = 1.5) sends all the
light into its first order; written with N levels, the staircase keeps sinc²(1/N) of it. We
render 2-, 4- and 8-level gratings of a 20 µm period and compare the first-order efficiency
the optics model finds with the closed form.
"""

import matplotlib.pyplot as plt
import numpy as np

from graylitho_cad import Recipe, Shape, render
from graylitho_cad.optics import analyse

wavelength, index = 0.633, 1.5
results = {}
for steps in (2, 4, 8):
    grating = Shape.of("blazed_grating", size=[80, 80], period=20, steps=steps,
                       wavelength=wavelength, refractive_index=index, at=(40, 40))
    recipe = Recipe.create(size=(80, 80), pixel=0.5, max_depth=2, polarity="mold",
                           shapes=[grating])
    heights = render(recipe).heights
    results[steps] = (heights, analyse(heights, pixel=0.5, wavelength=wavelength,
                                       index=index).report["orders"])

for steps, (_, orders) in results.items():
    print(f"{steps} levels: order +1 {orders['1']:.3f}, sinc²(1/N) {np.sinc(1 / steps) ** 2:.3f}")

# %%
# The profiles and the efficiencies
# ---------------------------------

fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
x = (np.arange(160) + 0.5) * 0.5
for steps, (heights, _) in results.items():
    axes[0].step(x, heights[80], where="mid", label=f"{steps} levels")
axes[0].set(xlabel="x (µm)", ylabel="height (µm)", title="one row of the relief", xlim=(0, 40))
axes[0].legend()
levels = np.array(list(results))
axes[1].plot(levels, [results[n][1]["1"] for n in levels], "o", label="optics model")
n = np.linspace(2, 8, 50)
axes[1].plot(n, np.sinc(1 / n) ** 2, "-", label="sinc²(1/N)")
axes[1].set(xlabel="levels N", ylabel="power in order +1", title="first-order efficiency")
axes[1].legend()
plt.show()
