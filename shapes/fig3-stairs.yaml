# Figure 3a / 4d-f: a 250 x 250 µm staircase of five 3 µm steps descending to 15 µm.
description: Stairs, 250 x 250 µm, five steps of 3 µm down to 15 µm
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: mold
calibration: illustrative-thick-positive   # ILLUSTRATIVE thick-resist curve (reaches ~25 µm), not measured
shapes:
  - {type: stairs, at: [480, 270], size: [250, 250], steps: 5, height: 15}
