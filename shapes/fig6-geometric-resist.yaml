# Figure 6: pyramids, cones, cylinders, cubes and hemispheres of 5, 10 and 15 µm (side or
# diameter, and height; hemispheres are 7.5 µm tall at 15 µm), for direct lithography: the shapes stand in the resist, whose surroundings
# are developed to the full 15 µm.
# Rows from the top: pyramid, cone, cylinder, cube, hemisphere; columns from the left: 5, 10, 15 µm.
description: Geometric set of Figure 6 for direct lithography
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: resist
calibration: illustrative-thick-positive   # ILLUSTRATIVE thick-resist curve (reaches ~25 µm), not measured
shapes:
  - {type: pyramid, at: [405, 370], base: 5, height: 5}
  - {type: pyramid, at: [480, 370], base: 10, height: 10}
  - {type: pyramid, at: [555, 370], base: 15, height: 15}
  - {type: cone, at: [405, 320], radius: 2.5, height: 5}
  - {type: cone, at: [480, 320], radius: 5, height: 10}
  - {type: cone, at: [555, 320], radius: 7.5, height: 15}
  - {type: cylinder, at: [405, 270], radius: 2.5, height: 5}
  - {type: cylinder, at: [480, 270], radius: 5, height: 10}
  - {type: cylinder, at: [555, 270], radius: 7.5, height: 15}
  - {type: cube, at: [405, 220], size: 5}
  - {type: cube, at: [480, 220], size: 10}
  - {type: cube, at: [555, 220], size: 15}
  - {type: hemisphere, at: [405, 170], radius: 2.5}
  - {type: hemisphere, at: [480, 170], radius: 5}
  - {type: hemisphere, at: [555, 170], radius: 7.5}
