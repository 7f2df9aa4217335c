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

from dataclasses import dataclass

import numpy as np

from ..errors import MeasurementError

#: A best fit whose RMS exceeds this fraction of the relief's spread is poor: a warning.
POOR_FIT = 0.25
#: ... and so is one with less than this fraction of the map on the design.
MIN_OVERLAP = 0.5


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


@dataclass(frozen=True)
class MapAlignment:
    """Where a height map lies on the design: its origin (lower-left corner, µm) as used, how
    it was known (``file``, ``option`` or ``alignment``), the fitted shift from it, and how well
    the best fit matches (RMS after a free plane, and the relief's spread under the map)."""

    origin: tuple[float, float]
    origin_from: str
    shift: tuple[float, float]
    fit_rms: float
    spread: float
    overlap: float

    @property
    def poor(self) -> bool:
        return self.fit_rms > POOR_FIT * max(self.spread, 1e-12) or self.overlap < MIN_OVERLAP

    def warning(self, where: str) -> str | None:
        if not self.poor:
            return None
        return (f"{where}: the best alignment of the height map with the design leaves RMS "
                f"{self.fit_rms:.3g} µm ({100 * self.fit_rms / max(self.spread, 1e-12):.0f} % of "
                f"the relief's spread {self.spread:.3g} µm, {100 * self.overlap:.0f} % of the map "
                f"on the design): its origin or pixel size may be wrong; give --origin X,Y "
                f"(µm, where its lower-left corner lies on the design)")


def _sampler(height_map, expected, origin):
    from scipy.ndimage import map_coordinates

    p, rows = expected.pixel, expected.depth.shape[0]
    mr, mc = height_map.z.shape
    pm = height_map.pixel
    x = origin[0] + (np.arange(mc) + 0.5) * pm
    y = origin[1] + (mr - np.arange(mr) - 0.5) * pm
    X, Y = np.meshgrid(x, y)

    def sample(image, sx, sy):
        r = rows - (Y - sy) / p - 0.5
        c = (X - sx) / p - 0.5
        return map_coordinates(image, [r, c], order=1, mode="constant", cval=np.nan)

    return X, Y, sample


def _gradient(image: np.ndarray) -> np.ndarray:
    g = np.hypot(*np.gradient(image))
    return g - g.mean()


def _locate(height_map, expected, surface) -> tuple[float, float]:
    """The map's origin on the design (µm) from the peak of the cross-correlation of gradients,
    the map brought to the design's pixel, searched over the whole design."""
    from scipy.ndimage import zoom

    zm = height_map.z
    a = np.where(np.isfinite(zm), zm, np.nanmean(zm))
    ratio = height_map.pixel / expected.pixel
    if abs(ratio - 1) > 1e-6:
        a = zoom(a, ratio, order=1)
    ga, gb = _gradient(a), _gradient(surface)
    shape = (gb.shape[0] + ga.shape[0], gb.shape[1] + ga.shape[1])
    corr = np.fft.irfft2(np.fft.rfft2(gb, shape) * np.conj(np.fft.rfft2(ga, shape)), shape)
    dr, dc = np.unravel_index(int(np.argmax(corr)), shape)
    dr = dr - shape[0] if dr > gb.shape[0] else dr
    dc = dc - shape[1] if dc > gb.shape[1] else dc
    p, rows = expected.pixel, expected.depth.shape[0]
    return float(dc * p), float((rows - dr) * p - zm.shape[0] * height_map.pixel)


def align_map(height_map, expected, *, origin=None):
    """Where ``height_map`` lies on the design, fitted with a free plane.

    ``origin`` (µm, the map's lower-left corner on the design) wins; else the file's (x y z
    text); else the whole design is searched. Returns (MapAlignment, fit) with ``fit`` the
    sampled expected surface, the valid mask and the sampling function at the best shift.
    """
    from scipy.optimize import minimize

    surface = -(expected.predicted if expected.predicted is not None else expected.depth)
    p = expected.pixel
    zm = height_map.z
    mr, mc = zm.shape
    pm = height_map.pixel
    if origin is not None:
        origin_from, where = "option", tuple(float(v) for v in origin)
    elif getattr(height_map, "origin_known", True):
        origin_from, where = "file", tuple(float(v) for v in height_map.origin)
    else:
        origin_from, where = "alignment", _locate(height_map, expected, surface)
    X, Y, sample = _sampler(height_map, expected, where)
    valid = np.isfinite(zm)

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
    ga, gb = _gradient(a), _gradient(b)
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

    if not np.isfinite(cost(start)):
        start = np.zeros(2)
    found = minimize(cost, start, method="Nelder-Mead",
                     options={"xatol": 1e-3 * min(p, pm), "fatol": 1e-12,
                              "initial_simplex": [start, start + [pm, 0], start + [0, pm]]})
    sx, sy = (found.x if found.fun <= cost(start) else start)
    result = fit(sx, sy)
    if result is None:
        raise MeasurementError(f"{height_map.source}: the height map does not overlap the design")
    _, res, ok, e = result
    alignment = MapAlignment(origin=where, origin_from=origin_from,
                             shift=(float(sx), float(sy)),
                             fit_rms=float(np.sqrt(np.mean(res**2))),
                             spread=float(np.std(e[ok])), overlap=float(ok.sum() / valid.sum()))
    return alignment, (X, Y, sample, result)


def compare_area(height_map, expected, *, origin=None) -> dict:
    """Align a :class:`~graylitho_cad.measure.scan.HeightMap` with the expected surface.

    Returns the report's measurement keys: ``shift`` and ``tilt`` as [x, y] pairs (µm, µm/µm),
    ``offset``, ``rms``, ``max_abs``, ``n_points`` and ``segments`` (one per flat design level:
    ``name``, ``depth``, ``rms``, ``n_points``; ``start`` and ``stop`` are None in 2-D), and
    ``origin`` (``value``, µm, and ``from``) with ``warnings`` when the best fit is poor.
    """
    design = -expected.depth
    p = expected.pixel
    zm = height_map.z
    pm = height_map.pixel
    alignment, (X, Y, sample, result) = align_map(height_map, expected, origin=origin)
    sx, sy = alignment.shift
    _, _, ok, e = result
    offset, tx, ty, top, tilt_fitted = _level_on_top(
        X - sx, Y - sy, zm - e, ok, sample(design, sx, sy), pixels=2 * p / pm,
        where=height_map.source)
    # A depth error: measured depth - expected depth (too deep is positive).
    res = -(zm - e - offset - tx * (X - sx) - ty * (Y - sy))[ok]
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
            "origin": {"value": [_r(v) for v in alignment.origin],
                       "from": alignment.origin_from},
            "alignment": {"fit_rms": _r(alignment.fit_rms), "spread": _r(alignment.spread),
                          "overlap": _r(alignment.overlap), "poor": alignment.poor},
            "warnings": [w for w in [alignment.warning(str(height_map.source))] if w],
            "model": "z_map(x, y) = expected(x - sx, y - sy) + offset + tilt_x (x - sx) + "
                     "tilt_y (y - sy); shift = [sx, sy], tilt = [tilt_x, tilt_y]"}
