"""Point spreads: the kernel, its models (``psf:``) and a measured kernel image."""
