"""From heights to light: developed depth (polarity), gray levels, contrast-curve fits and the
calibrations that invert them, error diffusion, and the calibration chip."""
