# A template: copy it, give it a name, and fill in each value with the figure and where it is
# stated (the stepper's and the mask shop's data sheets and pages, your own measurement and its
# date). Delete a field nobody states rather than guess it. It is refused for rendering while any
# value is blank. The reticle is written five times the wafer's pattern: --cell, --min-feature
# and --address (and min_feature, address here) are on the reticle, as the mask shop states them.
name: template-projection-stepper-5x
description: 5x reduction projection stepper (chrome reticle imaged 5 times smaller), to fill in
kind: mask-aligner
reduction: {value: 5, source: "a 5x reduction stepper images the reticle 5 times smaller"}
formats: {value: null, source: ""}       # what the mask shop takes: gds, dxf, tiff (1-bit)
psf: {value: null, source: ""}           # blur on the wafer, e.g. "gaussian 0.3 um" (about
                                         # 0.2 lambda / NA; fit it on a printed halftone ramp)
min_feature: {value: null, source: ""}   # smallest opening and chrome line on the reticle, µm
address: {value: null, source: ""}       # the reticle writer's address unit, µm on the reticle
max_vertices: {value: null, source: ""}  # vertices per polygon the mask shop's software reads
irradiance: {value: null, source: ""}    # mW/cm² on the wafer
time: {value: null, source: ""}          # exposure time, s
