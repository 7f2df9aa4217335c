# An aspheric microlens array, figure style: 8 x 8 parabolic lenses (k = -1) of 30 µm on a
# 32 µm square pitch, vertex radius 25 µm, sag 4.5 µm; with n = 1.5 each focuses at
# f = R / (n - 1) = 50 µm (NA 0.29). The relief is the cast of the mold, so the mask cuts the
# lenses into the resist. Optics (see the README):
#   graylitho optics shapes/optics-aspheric-mla.yaml --wavelength 633nm --index 1.5 \
#     --z-range 20,90 --window 400,190,560,350 --psf "gaussian 1.5 um" -o mla.json
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: mold
calibration: illustrative-thick-positive
shapes:
  - type: lens_array
    at: [480, 270]
    lens: {type: asphere, diameter: 30, radius_of_curvature: 25, conic: -1}
    pitch: [32, 32]
    count: [8, 8]
