"""Leave-one-out cross-validation of the contrast-curve models.

``auto`` chooses the model with the smallest leave-one-out cross-validated RMS error over the
interior points (the lowest and highest gray are always kept, because the fit is only used
between them).
"""

from __future__ import annotations

import numpy as np

from .curves import Curve, Points


def cross_validate(model: type[Curve], points: Points) -> dict | None:
    """Leave-one-out errors of ``model`` over the interior points: ``{rms_um, max_um}``, µm.

    None when leaving a point out leaves fewer points than the model needs, or a fit fails.
    """
    n = len(points.gray)
    if n - 1 < model.min_points or n < 3:
        return None
    misses: list[float] = []
    for i in range(1, n - 1):
        keep = np.arange(n) != i
        try:
            with np.errstate(all="ignore"):
                curve = model.fit(Points(points.gray[keep], points.depth[keep],
                                         points.weight[keep]))
                pred = float(np.maximum(curve(points.gray[i:i + 1]), 0.0)[0])
        except (ValueError, RuntimeError, np.linalg.LinAlgError):
            return None
        misses.append(pred - points.depth[i])
    errors = np.asarray(misses)
    if not np.all(np.isfinite(errors)):
        return None
    return {"rms_um": _round(float(np.sqrt(np.mean(errors**2)))),
            "max_um": _round(float(np.max(np.abs(errors))))}


def _round(x: float, digits: int = 6) -> float:
    return float(round(x, digits))
