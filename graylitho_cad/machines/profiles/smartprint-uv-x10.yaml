# Smart Print UV with the x10 objective, as the seed paper used it (Borghi et al., "Rapid
# Prototyping of 3D Microstructures: A Simplified Grayscale Lithography Encoding Method Using
# Blender"). Only what the paper states is here. Not stated, so left out: the gray response
# (taken as linear, e = g / 255), the mirroring of the optics and the point spread.
name: smartprint-uv-x10
description: Smart Print UV (Microlight 3D), DMD projection, x10 objective
kind: dmd
objective: x10
frame:
  value: [1920, 1080]
  source: "seed paper, section 2.3: image dimensions set to 1920x1080 pixels"
objectives:
  x10:
    value: 0.5
    source: "seed paper, sections 2.1 and 2.3: x10 lens; a 960x540 µm² working area rendered
      at 1920x1080 pixels, 0.5 µm per pixel"
bits:
  value: 8
  source: "seed paper, section 2.3: output format grayscale TIFF (8-bit, uncompressed)"
gray_range:
  value: [0, 255]
  source: "seed paper, section 2.2: gray levels on a 255-level scale, in an 8-bit TIFF"
formats:
  value: [tiff]
  source: "seed paper, section 2.3: grayscale TIFF (8-bit, uncompressed); graylitho writes
    TIFF uncompressed"
irradiance:
  value: 1920
  source: "seed paper, section 2.1: 20% UV LED power (approximately 1920 mW/cm² at 385 nm)"
time:
  value: 5
  source: "seed paper, section 2.1: each digital mask was exposed for 5 seconds"
