# ILLUSTRATIVE, NOT MEASURED. A made-up curve with the shape of a thick positive resist, for
# trying the pipeline out. Do not expose real wafers with it: measure your own curve
# (graylitho chip -> profilometer -> graylitho calibrate).
name: illustrative-thick-positive
illustrative: true
resist: ma-P 1275G (shape only, not measured)
thickness: 30
machine: DMD maskless projector (illustrative)
objective: 10x (illustrative)
exposure_time: illustrative
led_power: illustrative
developer: ma-D 331/S (illustrative)
development_time: illustrative
date: "2025-01-01"
notes: >-
  Synthetic points: depth = 30 * (1 - exp(-(g - 10) / 75)) um above a threshold at gray 10, 0
  below it, plus Gaussian noise of 0.25 um (numpy default_rng(2024)), clipped at 0 and rounded to
  0.01 um; 50 levels floor(linspace(1, 150, 50) + 0.5).
