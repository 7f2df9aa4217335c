"""From heights to light: developed depth (polarity), gray levels, contrast-curve fits and the
calibrations that invert them, error diffusion, and the calibration chip.

One subpackage a concern, each importing only those before it::

    calibration/ (points, curve fits and files, calibrations, gray response, chip)
      -> psf/ (point spreads) -> forward/ (the relief a mask develops)
      -> halftone/ (error diffusion, binary masks) -> correction/ (proximity correction)

beside the modules every part shares (levels.py: gray levels) and those that build on them
(mask.py: heights to gray; fused.py: mask and predicted error in one compiled pass;
quantisation.py: the cost of too few levels).
"""
