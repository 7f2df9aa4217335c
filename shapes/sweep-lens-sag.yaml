# Microlens arrays of Figure 5a-c at several sags: 4 x 4 lenses of 30 µm diameter at 32 µm
# pitch, sag 3, 5, ..., 15 µm (a hemisphere at 15 µm), standing in the resist.
#   graylitho sweep shapes/sweep-lens-sag.yaml -o lens-sag.tif
description: Microlens arrays, 30 µm lenses, sag 3 to 15 µm in steps of 2 µm
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: resist
calibration: linear
base:
  type: lens_array
  lens: {diameter: 30, sag: 7}
  pitch: [32, 32]
  count: [4, 4]
sweep:
  params:
    lens.sag: {start: 3, stop: 15, step: 2}
layout: {cell: 130, gap: 20, labels: {stroke: 3}}
