"""Fitting a monotone contrast curve to measured points: :func:`fit_curve` -> :class:`CurveFit`.

A curve's direction is read from its points (:func:`curve_direction`): a negative resist's
falling curve is fitted as the depth the light keeps, which rises from 0 like a positive
resist's. ``auto`` fits every model with enough points and keeps the one of smallest
cross-validated error (:mod:`~graylitho_cad.exposure.calibration.cross_validation`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from ...errors import CalibrationError
from ..levels import allowed_levels, distinct_levels
from .cross_validation import cross_validate
from .curves import MODELS, Curve, get_model, isotonic
from .points import ContrastCurve

#: What a fitted calibration file says it is (``format:``).
FORMAT = "graylitho-calibration"


@dataclass(frozen=True)
class CurveFit:
    """A fitted contrast curve: the model's curve and how well it fits.

    ``evaluate(g)`` (or ``fit(g)``) gives the developed depth, µm, for gray levels in the
    measured curve's units (0..``g_max``); it is monotone non-decreasing for a rising curve,
    0 at ``g = 0``, and only meaningful up to the highest measured gray ``measured_gray[1]``.
    """

    curve: Curve
    g_max: int
    measured_gray: tuple[int, int]
    points: dict            # gray, depth_um, std_um (or None), fit_um, residual_um
    cv: dict                # method, chosen, per-model {rms_um, max_um} (or None)
    source: dict            # file, sha256
    metadata: dict
    name: str = ""
    #: ``rising`` (positive resist) or ``falling`` (negative resist: unexposed resist
    #: dissolves); a falling curve's model fits the depth *kept*, ``top_depth - d``.
    direction: str = "rising"
    #: Depth, µm, developed without light, for a falling curve.
    top_depth: float = 0.0

    @property
    def model(self) -> str:
        """The model's name (``pchip``, ``hd``, ``sigmoid``, ``poly``)."""
        return self.curve.name

    @property
    def params(self) -> dict[str, Any]:
        """The model's parameters, as the fitted file stores them."""
        return self.curve.to_dict()

    def evaluate(self, gray) -> np.ndarray:
        """Depth, µm, at gray levels ``gray`` (floats allowed), clipped to the measured range."""
        g = np.clip(np.asarray(gray, dtype=np.float64), 0.0, float(self.measured_gray[1]))
        model = np.maximum(self.curve(g), 0.0)
        model = np.where(g <= 0, 0.0, np.nan_to_num(model, nan=0.0))
        if self.direction == "falling":
            return np.maximum(self.top_depth - model, 0.0)
        return model

    __call__ = evaluate

    @property
    def reach(self) -> float:
        """Deepest depth, µm, the curve develops within the measured range."""
        at = 0 if self.direction == "falling" else self.measured_gray[1]
        return float(self.evaluate(np.array([at]))[0])

    @property
    def residual_rms(self) -> float:
        return float(np.sqrt(np.mean(np.square(self.points["residual_um"]))))

    def to_dict(self) -> dict:
        """The YAML-ready mapping of a fitted calibration file (see
        :mod:`~graylitho_cad.exposure.calibration.fit_file`)."""
        return fit_to_dict(self)


def level_table(fit: CurveFit, *, g_max: int, levels: int | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The depth, µm, each level develops through a fitted curve, for a ``g_max``-level machine.

    Returns the table of every level 0 up to the highest measured one (rescaled as fractions of
    full scale, non-decreasing, 0 at level 0) and the usable levels with their distinct depths
    (see :func:`~graylitho_cad.exposure.levels.distinct_levels`).
    """
    scale = fit.g_max / g_max
    top_gray = int(np.floor(fit.measured_gray[1] / scale + 1e-9))
    table = np.maximum(fit.evaluate(np.arange(top_gray + 1) * scale), 0.0)
    allowed = allowed_levels(g_max, levels)
    allowed = allowed[allowed <= top_gray]
    if fit.direction == "falling":
        table = np.minimum.accumulate(table)
        gray, depth = distinct_levels(allowed, table[allowed], falling=True)
        return table, gray, depth
    table = np.maximum.accumulate(table)
    table[0] = 0.0
    gray, depth = distinct_levels(allowed, table[allowed])
    return table, gray, depth


def curve_direction(curve: ContrastCurve) -> str:
    """``rising`` or ``falling``: the direction the points are monotone in, within their noise.

    The weighted isotonic fit in each direction is compared with the noise: the ``std_um``
    column where given, else the scatter of second differences (robust, median-based). A curve
    whose best monotone fit leaves residuals beyond twice the noise (RMS) in both directions is
    refused: it is not a contrast curve but a measurement to repeat.
    """
    from scipy.optimize import isotonic_regression

    d, w = curve.depth, curve.weights
    if len(d) < 3:
        return "rising"
    falling_fit = isotonic_regression(d, weights=w, increasing=False).x
    rise = d - isotonic_regression(d, weights=w, increasing=True).x
    fall = d - falling_fit
    if curve.std is not None and not np.all(np.isnan(curve.std)):
        chi_rise, chi_fall = float(np.mean(w * rise**2)), float(np.mean(w * fall**2))
        noise = float(np.sqrt(1.0 / np.mean(w)))
    else:
        second = np.diff(d, 2)
        noise = float(np.median(np.abs(second - np.median(second)))) / 0.6745 / math.sqrt(6)
        noise = max(noise, 1e-3 * float(np.max(np.abs(d))), 1e-9)
        chi_rise, chi_fall = (float(np.mean(rise**2)) / noise**2,
                              float(np.mean(fall**2)) / noise**2)
    # Falling only when the points clearly fall (a flat curve stays a rising one that
    # develops nothing, refused as such by the calibration).
    drop = float(falling_fit[0] - falling_fit[-1])
    direction = "falling" if chi_fall < chi_rise and drop > 2 * noise else "rising"
    if min(chi_rise, chi_fall) > 4.0:
        raise CalibrationError(
            f"{curve.source}: the points are monotone in neither direction within their noise "
            f"(the best rising fit leaves {math.sqrt(chi_rise) * noise:.3g} µm RMS, the best "
            f"falling one {math.sqrt(chi_fall) * noise:.3g} µm, the noise is about "
            f"{noise:.3g} µm); check the measurement")
    return direction


def _candidates(model: str, n: int, source: str) -> list[type[Curve]]:
    """The models ``model`` names that ``n`` points can fit."""
    if model == "auto":
        candidates = [m for m in MODELS.values() if n - 1 >= m.min_points]
        if not candidates:
            need = min(m.min_points for m in MODELS.values()) + 1
            raise CalibrationError(f"{source}: {n} points are too few for the auto model "
                                   f"(it needs at least {need})")
        return candidates
    chosen = get_model(model)
    if n < chosen.min_points:
        raise CalibrationError(f"{source}: {n} points are too few for the {model} "
                               f"model (it needs at least {chosen.min_points})")
    return [chosen]


def _choose(model: str, curve: ContrastCurve, cv: bool
            ) -> tuple[type[Curve], dict[str, dict | None]]:
    """The model to fit and the cross-validated errors of each model scored."""
    n = len(curve.gray)
    candidates = _candidates(model, n, curve.source)
    scores: dict[str, dict | None] = {}
    if cv or model == "auto":
        for m in (MODELS.values() if model == "auto" else candidates):
            scores[m.name] = cross_validate(m, curve.points()) if n >= m.min_points else None
    if model != "auto":
        return candidates[0], scores
    scored = [m for m in candidates if scores.get(m.name) is not None]
    if not scored:
        raise CalibrationError(f"{curve.source}: no model could be cross-validated")
    return min(scored, key=lambda m: cast(dict, scores[m.name])["rms_um"]), scores


def _fit_model(model: type[Curve], curve: ContrastCurve) -> Curve:
    try:
        with np.errstate(all="ignore"):
            return model.fit(curve.points())
    except (ValueError, RuntimeError, np.linalg.LinAlgError) as error:
        raise CalibrationError(f"{curve.source}: the {model.name} fit failed ({error})") from None


def fit_curve(curve: ContrastCurve, *, model: str = "auto", name: str = "",
              cv: bool = True) -> CurveFit:
    """Fit a monotone model to a contrast curve.

    Parameters
    ----------
    curve : ContrastCurve
        The measured points.
    model : {'auto', 'pchip', 'hd', 'sigmoid', 'poly'}
        ``auto`` fits every model that has enough points and keeps the one with the smallest
        leave-one-out cross-validated RMS error.
    name : str
        Name stored with the fit (defaults to the metadata's ``name`` or the source file's stem).
    cv : bool
        Compute cross-validated errors (always on for ``auto``).

    Raises
    ------
    CalibrationError
        For too few points for the model, an unknown model or a failed fit.
    """
    direction = curve_direction(curve)
    top_depth = 0.0
    if direction == "falling":
        # Fit the depth the light keeps, which rises from 0 like a positive resist's.
        top_depth = float(isotonic(curve.depth[::-1], curve.weights[::-1])[-1])
        curve = dataclasses.replace(curve, depth=top_depth - curve.depth)
    chosen, scores = _choose(model, curve, cv)
    fitted = _fit_model(chosen, curve)
    measured_gray = (int(np.floor(curve.gray[0] + 1e-6)), int(np.floor(curve.gray[-1] + 1e-6)))
    provisional = CurveFit(curve=fitted, g_max=curve.g_max, measured_gray=measured_gray,
                           points={}, cv={}, source={}, metadata={}, direction=direction,
                           top_depth=top_depth)
    measured = top_depth - curve.depth if direction == "falling" else curve.depth
    fit_um = provisional.evaluate(curve.gray)
    points = {
        "gray": [int(g) if float(g).is_integer() else float(g) for g in curve.gray],
        "depth_um": [float(d) for d in measured],
        "std_um": None if curve.std is None else
        [None if math.isnan(s) else float(s) for s in curve.std],
        "fit_um": [float(v) for v in fit_um],
        "residual_um": [float(v) for v in measured - fit_um],
    }
    cv_info = {"method": "leave-one-out over interior points", "chosen": chosen.name,
               "selected_by": "auto" if model == "auto" else "user", "models": scores}
    return dataclasses.replace(
        provisional, points=points, cv=cv_info,
        source={"file": Path(curve.source).name, "sha256": curve.sha256},
        metadata=dict(curve.metadata),
        name=name or str(curve.metadata.get("name", "")) or Path(curve.source).stem)


def _round(x: float, digits: int = 6) -> float:
    return float(round(x, digits))


def plain(obj: Any) -> Any:
    """``obj`` as plain dicts, lists and Python numbers (for YAML and JSON)."""
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def fit_to_dict(fit: CurveFit) -> dict:
    """The YAML-ready mapping of a fitted calibration file (see
    :class:`~graylitho_cad.exposure.calibration.fit_file.CalibrationFile`)."""
    _, gray, depth = level_table(fit, g_max=fit.g_max)
    res = np.asarray(fit.points["residual_um"])
    return {
        "format": FORMAT,
        "version": 1,
        "name": fit.name,
        "illustrative": bool(fit.metadata.get("illustrative", False)),
        "model": fit.model,
        "model_summary": fit.curve.summary,
        **({"direction": "falling", "top_depth_um": _round(fit.top_depth)}
           if fit.direction == "falling" else {}),
        "parameters": plain(fit.params),
        "g_max": fit.g_max,
        "measured_gray": list(fit.measured_gray),
        "valid_gray": [int(gray[1]), int(gray[-1])],
        "depth_range_um": [0.0, _round(float(depth[-1]))],
        "residuals": {"rms_um": _round(float(np.sqrt(np.mean(res**2)))),
                      "max_um": _round(float(np.max(np.abs(res))))},
        "cv": plain(fit.cv),
        "points": {k: (None if v is None else [_round(x) if isinstance(x, float) else x
                                                 for x in v])
                   for k, v in fit.points.items()},
        "source": dict(fit.source),
        "metadata": dict(fit.metadata),
    }
