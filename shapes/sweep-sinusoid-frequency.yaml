# Sweep version of Figures 3 and 5g-i: the 250 x 250 µm sinusoidal surface at a base period of
# 50 µm and at twice that frequency (25 µm), 0 to 15 µm deep, for molding.
#   graylitho sweep shapes/sweep-sinusoid-frequency.yaml -o sinusoids.tif
description: Sinusoidal surface at 1x and 2x a base frequency (periods 50 and 25 µm)
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: mold
calibration: linear
base: {type: sinusoid, size: [250, 250], period: [50, 50], amplitude: 7.5}
sweep:
  params:
    period: [[50, 50], [25, 25]]
layout: {cell: 250, gap: 40, labels: {stroke: 3}}
