# An 8-level blazed grating, figure style: 250 x 250 µm, period 20 µm, one wave deep at
# 633 nm for n = 1.5 (1.266 µm, steps of 0.158 µm, 2.5 µm wide), blazed towards +x; in scalar
# theory 95 % of the light goes to order +1. The relief is the cast of the mold. Optics:
#   graylitho optics shapes/optics-blazed-grating-8-level.yaml --wavelength 633nm --index 1.5 \
#     --window 360,150,600,390 --psf "gaussian 1.5 um" -o grating.json
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: mold
calibration: illustrative-thick-positive
shapes:
  - {type: blazed_grating, at: [480, 270], size: [250, 250], period: 20, wavelength: 633 nm,
     refractive_index: 1.5, steps: 8, direction: +x}
