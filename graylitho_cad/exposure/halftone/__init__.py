"""Error diffusion in exposure and halftone binary masks."""
