# A template: copy it, give it a name, and fill in each value with the figure and where it is
# stated (the aligner's and the mask shop's data sheets and pages, your own measurement and its
# date). Delete a field nobody states rather than guess it. It is refused for rendering while any
# value is blank. Used with `graylitho render RECIPE -o chrome.gds --halftone dots|diffusion`.
name: template-contact-aligner
description: Contact or proximity mask aligner (chrome photomask printed 1:1), to fill in
kind: mask-aligner
reduction: {value: 1, source: "contact and proximity printing image the mask 1:1"}
formats: {value: null, source: ""}       # what the mask shop takes: gds, dxf, tiff (1-bit)
psf: {value: null, source: ""}           # the print's blur on the resist, e.g. "gaussian 1.2 um"
                                         # (fit it: graylitho compare ... --fit-psf gaussian on a
                                         # printed halftone ramp; it grows with the gap)
min_feature: {value: null, source: ""}   # smallest opening and chrome line the mask shop writes, µm
address: {value: null, source: ""}       # the mask writer's address unit (grid), µm
max_vertices: {value: null, source: ""}  # vertices per polygon the mask shop's software reads
irradiance: {value: null, source: ""}    # mW/cm² at the mask plane (lamp, filter: i-line, h-line)
time: {value: null, source: ""}          # exposure time, s
