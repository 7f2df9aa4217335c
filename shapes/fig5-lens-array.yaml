# Figure 5a-c: an 8 x 8 array of 30 µm plano-convex microlenses at 31.25 µm pitch, drawn as designed
# (15 µm sag: hemispherical; about 7 µm was the fabricated result), filling a 250 x 250 µm part. polarity resist: the lenses are domes left standing in the
# resist, whose surroundings are developed to the full 15 µm.
description: Microlens array, 8 x 8 lenses of 30 µm diameter and 15 µm sag
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: resist
calibration: illustrative-thick-positive   # ILLUSTRATIVE thick-resist curve (reaches ~25 µm), not measured
shapes:
  - type: lens_array
    at: [480, 270]
    lens: {diameter: 30, sag: 15}
    pitch: [31.25, 31.25]
    count: [8, 8]
