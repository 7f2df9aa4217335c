"""Measurements: profilometer scans and height maps in, comparison with the design, recalibration
and point-spread fitting from what was measured."""
