# Figure 3c / 5d-f: a 250 x 250 µm sinusoidal surface, 50 µm period along x and y,
# depth 7.5 ± 7.5 µm (0 to 15 µm).
description: Sinusoidal surface, 250 x 250 µm, period 50 µm, 0 to 15 µm deep
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: mold
calibration: illustrative-thick-positive   # ILLUSTRATIVE thick-resist curve (reaches ~25 µm), not measured
shapes:
  - {type: sinusoid, at: [480, 270], size: [250, 250], period: [50, 50], amplitude: 7.5}
