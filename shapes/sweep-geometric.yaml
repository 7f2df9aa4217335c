# Sweep version of Figure 6: pyramids, cones, cylinders, cubes and hemispheres of 5, 10 and
# 15 µm (side or diameter = height; a hemisphere's radius is half the size), each for direct
# lithography (resist: the shape stands in a well developed to the full 15 µm) and for PDMS
# molding (mold: the resist is the shape's negative).
# `base` is a list, so the shape is the first (slowest) axis and polarity the fastest: rows A..E
# are pyramid, cone, cylinder, cube, hemisphere; columns 1..6 are 5 µm resist, 5 µm mold,
# 10 µm resist, 10 µm mold, 15 µm resist, 15 µm mold. The cells sit on a 75 µm pitch as in
# fig6-geometric-*.yaml.
#   graylitho sweep shapes/sweep-geometric.yaml -o geometric.tif --preview geometric.png
description: Geometric set of Figure 6, 5 shapes x 3 sizes x 2 polarities
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
calibration: linear
base:
  - {type: pyramid, base: 5, height: 5}
  - {type: pyramid, base: 10, height: 10}
  - {type: pyramid, base: 15, height: 15}
  - {type: cone, radius: 2.5, height: 5}
  - {type: cone, radius: 5, height: 10}
  - {type: cone, radius: 7.5, height: 15}
  - {type: cylinder, radius: 2.5, height: 5}
  - {type: cylinder, radius: 5, height: 10}
  - {type: cylinder, radius: 7.5, height: 15}
  - {type: cube, size: 5}
  - {type: cube, size: 10}
  - {type: cube, size: 15}
  - {type: hemisphere, radius: 2.5}
  - {type: hemisphere, radius: 5}
  - {type: hemisphere, radius: 7.5}
sweep:
  combine: product
  polarity: [resist, mold]
layout:
  cell: 40
  gap: 35
  columns: 6
  labels: {stroke: 2, clearance: 10}
