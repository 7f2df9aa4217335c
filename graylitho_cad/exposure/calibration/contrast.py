"""Contrast curves: measured points, their metadata, and monotone fits.

A contrast curve is measured data: gray level ``g`` -> developed depth ``d(g)`` in µm, for one
resist, machine, objective, exposure time, power and development. This module gathers the names
of the modules that handle one part each:

- :mod:`~graylitho_cad.exposure.calibration.points`: the measured points (:class:`ContrastCurve`),
  checked
  row by row, and :func:`pool_curves`;
- :mod:`~graylitho_cad.exposure.calibration.points_csv`: reading them from a CSV as labs write it
  (:func:`read_curve`, :func:`sidecar_path`);
- :mod:`~graylitho_cad.exposure.calibration.curve_metadata`: the metadata sidecar ``NAME.meta.yaml``
  (:func:`read_metadata`, :func:`check_metadata`);
- :mod:`~graylitho_cad.exposure.calibration.curves`: the models, each a class whose ``fit(points)``
  returns
  a curve you call (:data:`MODELS`, :func:`get_model`);
- :mod:`~graylitho_cad.exposure.calibration.cross_validation`: leave-one-out errors
  (:func:`cross_validate`);
- :mod:`~graylitho_cad.exposure.calibration.fitting`: :func:`fit_curve` -> :class:`CurveFit`,
  :func:`curve_direction`, :func:`level_table`;
- :mod:`~graylitho_cad.exposure.calibration.fit_file`: the fitted calibration YAML
  (:func:`read_fit`, :func:`write_fit`, :func:`dump_fit`, :func:`fit_from_dict`).
"""

from __future__ import annotations

from .cross_validation import cross_validate
from .curve_metadata import META_KEYS, check_metadata, read_metadata
from .curves import (
    MAX_POLY_DEGREE,
    MODELS,
    Curve,
    HurterDriffield,
    Pchip,
    Points,
    Poly,
    Sigmoid,
    get_model,
    isotonic,
)
from .fit_file import CalibrationFile, dump_fit, fit_from_dict, read_fit, write_fit
from .fitting import CurveFit, curve_direction, fit_curve, level_table
from .points import (
    CSV_COLUMNS,
    DARK_LOSS_RESOLUTION,
    MAX_CURVE_DEPTH,
    MIN_STD,
    NEGATIVE_DEPTH_TOLERANCE,
    ContrastCurve,
    pool_curves,
)
from .points_csv import COLUMN_ALIASES, RECIPROCITY_TOLERANCE, _parse_csv, read_curve, sidecar_path

__all__ = [
    "COLUMN_ALIASES", "CSV_COLUMNS", "DARK_LOSS_RESOLUTION", "MAX_CURVE_DEPTH", "MAX_POLY_DEGREE",
    "META_KEYS", "MIN_STD", "MODELS", "NEGATIVE_DEPTH_TOLERANCE", "RECIPROCITY_TOLERANCE",
    "CalibrationFile", "ContrastCurve", "Curve", "CurveFit", "HurterDriffield", "Pchip",
    "Points", "Poly", "Sigmoid", "_parse_csv", "check_metadata", "cross_validate",
    "curve_direction", "dump_fit", "fit_curve", "fit_from_dict", "get_model", "isotonic",
    "level_table", "pool_curves", "read_curve", "read_fit", "read_metadata", "sidecar_path",
    "write_fit",
]
