"""Comparing a measured height map with the design over its area.

The map's pixels are taken in design coordinates (its origin, µm, is where its lower-left corner
lies on the design). The model is::

    z_map(x, y) = expected(x − sx, y − sy) + offset + tilt_x · (x − sx) + tilt_y · (y − sy)

with ``expected`` minus the design (or predicted) depth, sampled bilinearly. The shift (sx, sy)
is found by cross-correlating the gradients of the map and of the expected surface (whole map
pixels), then refined by a Nelder–Mead minimisation of the residual after a provisional linear
fit of offset and tilts. The levelling (offset and tilts) is then fitted on the unexposed top
alone (design depth 0, more than two design pixels from any other depth), so that a depth error
of the structures is reported, not absorbed; the tilts only when the top spans a third of the map
both ways. A map that shows no top surface is refused. Residuals are reported overall and per
flat level of the design, with ``mean_error`` off the top.
"""

from __future__ import annotations

import numpy as np

from ..errors import MeasurementError


def _r(value, digits: int = 6):
    return None if value is None else float(round(float(value), digits))


def _plane_fit(x, y, r):
    a = np.column_stack([np.ones_like(x), x, y])
    coef, *_ = np.linalg.lstsq(a, r, rcond=None)
    res = r - a @ coef
    return coef, res


def _level_on_top(x, y, r, ok, design_z, *, pixels: float, where: str):
    """Offset and tilts of the residual ``r`` on the map pixels of the unexposed top, farther
    than ``pixels`` map pixels from any other design depth."""
    from scipy.ndimage import binary_erosion

    top = ok & np.isfinite(design_z) & (np.abs(np.nan_to_num(design_z, nan=1.0)) <= 1e-9)
    k = max(int(np.ceil(pixels)), 1)
    top = binary_erosion(top, structure=np.ones((2 * k + 1, 2 * k + 1), dtype=bool),
                         border_value=1) & top
    if top.sum() < 10:
        raise MeasurementError(f"{where}: the height map shows fewer than 10 pixels of unexposed "
                               f"top (design depth 0) away from the structures, so it cannot be "
                               f"levelled without absorbing a depth error; measure some "
                               f"untouched resist beside the structures")
    xt, yt = x[top], y[top]
    tilt_fitted = bool(np.ptp(xt) >= np.ptp(x[ok]) / 3 and np.ptp(yt) >= np.ptp(y[ok]) / 3)
    if tilt_fitted:
        (offset, tx, ty), _ = _plane_fit(xt, yt, r[top])
    else:
        offset, tx, ty = float(np.mean(r[top])), 0.0, 0.0
    return float(offset), float(tx), float(ty), top, tilt_fitted


def compare_area(height_map, expected) -> dict:
    """Align a :class:`~graylitho_cad.measure.scan.HeightMap` with the expected surface.

    Returns the report's measurement keys: ``shift`` and ``tilt`` as [x, y] pairs (µm, µm/µm),
    ``offset``, ``rms``, ``max_abs``, ``n_points`` and ``segments`` (one per flat design level:
    ``name``, ``depth``, ``rms``, ``n_points``; ``start`` and ``stop`` are None in 2-D).
    """
    from scipy.ndimage import map_coordinates
    from scipy.optimize import minimize

    surface = -(expected.predicted if expected.predicted is not None else expected.depth)
    design = -expected.depth
    p, rows = expected.pixel, expected.depth.shape[0]
    zm = height_map.z
    mr, mc = zm.shape
    pm = height_map.pixel
    x = height_map.origin[0] + (np.arange(mc) + 0.5) * pm
    y = height_map.origin[1] + (mr - np.arange(mr) - 0.5) * pm
    X, Y = np.meshgrid(x, y)
    valid = np.isfinite(zm)

    def sample(image, sx, sy):
        r = rows - (Y - sy) / p - 0.5
        c = (X - sx) / p - 0.5
        return map_coordinates(image, [r, c], order=1, mode="constant", cval=np.nan)

    def fit(sx, sy, image=surface):
        e = sample(image, sx, sy)
        ok = valid & np.isfinite(e)
        if ok.sum() < 10:
            return None
        coef, res = _plane_fit(X[ok] - sx, Y[ok] - sy, zm[ok] - e[ok])
        return coef, res, ok, e

    # Coarse: cross-correlate gradients (offset and tilt drop out), whole map pixels.
    e0 = sample(surface, 0.0, 0.0)
    a = np.where(valid, zm, np.nanmean(zm))
    b = np.where(np.isfinite(e0), e0, 0.0)
    ga = np.hypot(*np.gradient(a))
    gb = np.hypot(*np.gradient(b))
    ga -= ga.mean()
    gb -= gb.mean()
    if not np.any(gb):
        raise MeasurementError("the design is flat where the height map lies: nothing to align")
    shape = (2 * mr, 2 * mc)
    corr = np.fft.irfft2(np.fft.rfft2(ga, shape) * np.conj(np.fft.rfft2(gb, shape)), shape)
    dr, dc = np.unravel_index(int(np.argmax(corr)), shape)
    dr = dr - shape[0] if dr >= mr else dr
    dc = dc - shape[1] if dc >= mc else dc
    start = np.array([dc * pm, -dr * pm])

    def cost(s):
        f = fit(*s)
        return np.inf if f is None else float(np.mean(f[1] ** 2))

    found = minimize(cost, start, method="Nelder-Mead",
                     options={"xatol": 1e-3 * min(p, pm), "fatol": 1e-12,
                              "initial_simplex": [start, start + [pm, 0], start + [0, pm]]})
    sx, sy = (found.x if found.fun <= cost(start) else start)
    result = fit(sx, sy)
    if result is None:
        raise MeasurementError(f"{height_map.source}: the height map does not overlap the design")
    _, _, ok, e = result
    offset, tx, ty, top, tilt_fitted = _level_on_top(
        X - sx, Y - sy, zm - e, ok, sample(design, sx, sy), pixels=2 * p / pm,
        where=height_map.source)
    res = (zm - e - offset - tx * (X - sx) - ty * (Y - sy))[ok]
    levels = sample(design, sx, sy)
    gy, gx = np.gradient(np.where(np.isfinite(levels), levels, 0.0))
    flat = ok & (np.hypot(gx, gy) <= 1e-9)
    segments = []
    values = np.round(-levels[flat], 6)
    residual = np.full(zm.shape, np.nan)
    residual[ok] = res
    for k, depth in enumerate(np.unique(values)):
        inside = np.zeros(zm.shape, dtype=bool)
        inside[flat] = values == depth
        part = residual[inside]
        segments.append({"name": "top" if depth == 0 else f"level {k}", "start": None,
                         "stop": None, "depth": _r(depth),
                         "rms": _r(np.sqrt(np.mean(part**2))), "n_points": int(part.size)})
    off_top = residual[ok & ~(np.abs(levels) <= 1e-9)]
    return {"shift": [_r(sx), _r(sy)], "offset": _r(offset), "tilt": [_r(tx, 9), _r(ty, 9)],
            "rms": _r(np.sqrt(np.mean(res**2))), "max_abs": _r(np.max(np.abs(res))),
            "n_points": int(res.size),
            "mean_error": _r(np.mean(off_top)) if off_top.size else None,
            "levelling": {"on": "top", "n_points": int(top.sum()), "tilt_fitted": tilt_fitted,
                          "design_depth": 0.0},
            "segments": segments,
            "model": "z_map(x, y) = expected(x - sx, y - sy) + offset + tilt_x (x - sx) + "
                     "tilt_y (y - sy); shift = [sx, sy], tilt = [tilt_x, tilt_y]"}
