# Figure 3b / 4a-c: a 250 x 250 µm ramp descending 15 µm into the resist, centred on the
# 960 x 540 µm DMD field (1920 x 1080 px at 0.5 µm).
# polarity mold: the model is the cavity, so the developed depth equals the model's height
# (black = unexposed surface, brightest = 15 µm of resist removed), as in the published render.
description: Ramp, 250 x 250 µm, 0 to 15 µm deep along +x
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: mold
calibration: illustrative-thick-positive   # ILLUSTRATIVE thick-resist curve (reaches ~25 µm), not measured
shapes:
  - {type: ramp, at: [480, 270], size: [250, 250], height: 15}
