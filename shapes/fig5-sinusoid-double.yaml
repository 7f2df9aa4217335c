# Figure 5g-i: the sinusoidal surface of fig3-sinusoid.yaml at twice the frequency (25 µm period).
description: Sinusoidal surface, 250 x 250 µm, period 25 µm, 0 to 15 µm deep
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: mold
calibration: illustrative-thick-positive   # ILLUSTRATIVE thick-resist curve (reaches ~25 µm), not measured
shapes:
  - {type: sinusoid, at: [480, 270], size: [250, 250], period: [25, 25], amplitude: 7.5}
