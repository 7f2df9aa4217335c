# A DMD projector with a 1080p micromirror array. Only the frame follows from the name; copy
# this file and add what your machine's documentation states (pixel size per objective, bits,
# gray response, formats, mirroring, irradiance and time, point spread), each with its source.
name: generic-dmd-1080p
description: Generic DMD projector, 1080p micromirror array (frame only)
kind: dmd
frame:
  value: [1920, 1080]
  source: "the 1080p format: 1920 x 1080 pixels (one micromirror a pixel)"
