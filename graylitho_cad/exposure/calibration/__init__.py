"""Contrast curves and calibrations: measured points, their fits and files, the gray response, the
calibration chip."""
