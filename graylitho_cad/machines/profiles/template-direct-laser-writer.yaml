# A template: copy it, give it a name, and fill in each value with the vendor's figure and where
# it is stated (datasheet and page, acceptance report, your own measurement and its date).
# Delete a field nobody states rather than guess it. It is refused for rendering while any value
# is blank.
name: template-direct-laser-writer
description: Direct laser writer (focused spot scanned over the stage), to fill in from the vendor
kind: laser-writer
objective: WRITE_HEAD
frame: {value: null, source: ""}             # [columns, rows] of one write field, pixels
objectives:
  WRITE_HEAD: {value: null, source: ""}      # pixel (address grid) of this write head, µm
bits: {value: null, source: ""}              # bits per gray level of the input files
gray_range: {value: null, source: ""}        # [lowest, highest] gray level the writer uses
response: {value: null, source: ""}          # [[gray, relative exposure], ...] from 0 to 1
formats: {value: null, source: ""}           # accepted input formats: tiff, png, bmp, gds, dxf
mirror: {value: null, source: ""}            # none, x or y: how the writer flips the image
irradiance: {value: null, source: ""}        # mW/cm² at full gray
time: {value: null, source: ""}              # exposure time, s
psf: {value: null, source: ""}               # e.g. "gaussian 0.4 um"
max_vertices: {value: null, source: ""}      # vertices per polygon its conversion software reads
layer_names: {value: null, source: ""}       # DXF layer of each gray level, e.g. "{level}"
