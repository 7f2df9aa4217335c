"""Comparing a measured profile with the expected surface along a line.

The expected surface is minus the design depth (or a predicted depth) sampled along the line,
the unexposed top at 0, optionally dilated by the stylus tip. The scan is modelled as::

    z_scan(x) = expected(x − shift) + offset + tilt · (x − shift)

``shift`` is how far the scan is moved along the line (a feature at distance u from the line's
start in the design appears at u + shift in the scan). The shift is found by least squares over
every scan point that falls on the line (a coarse search over shifts, each with its exact linear
fit of a provisional offset and tilt, then a bounded 1-D minimisation around the best one).

``offset`` and ``tilt`` (µm/µm), the levelling, are then fitted on the reference alone: the
unexposed top (design depth 0) farther than a margin from the structures, or the ``reference``
stretches given. A depth error of the structures is therefore reported, not absorbed: a relief
1 µm too deep everywhere reads as 1 µm on every level. The tilt is fitted only when the reference
spans at least a third of the line (otherwise it is 0 and the report says so); a line that
crosses no top surface is refused unless a reference is given.

Residuals are reported overall (leaving out ``skip_edge`` µm either side of the outer
transitions, where the structure meets the top surface) and per segment, with ``mean_error``, the
mean residual off the top: the part of the error a free offset would have hidden. A residual is a
depth error, as everywhere in graylitho: measured depth − expected depth, so too deep is
positive (:data:`SIGN`).

With a stylus tip, ``profile.tip_gap`` holds, at each scan point, how far the tip's lowest point
rides above the expected surface there (the dilated minus the undilated surface, µm): 0 where
the tip follows the surface, larger near walls and in valleys narrower than the tip. A reading
that enters a curve is taken only where the tip follows the surface (see
:mod:`graylitho_cad.measure.recalibrate`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import MeasurementError
from .profile import Line
from .segments import (
    Segment,
    auto_segments,
    parse_reference,
    parse_segments,
    top_stretches,
)

__all__ = ["Aligner", "Alignment", "Levelling", "Segment", "auto_segments", "compare_profile",
           "level_on", "parse_reference", "parse_segments", "refine_shift", "top_stretches"]

#: The expected surface along a line is sampled at most this many times.
MAX_GRID = 2_000_000
#: Largest stylus tip radius or edge margin, µm (1 m).
MAX_TIP = 1e6
#: Coarse shift candidates are at most this many.
MAX_CANDIDATES = 4000
#: The coarse search uses at most this many scan points.
COARSE_POINTS = 2000
#: A shift must overlap at least this fraction of the best overlap any shift gives.
MIN_OVERLAP = 0.5
#: The tilt is fitted when the reference spans at least this fraction of the line.
TILT_SPAN = 1 / 3
#: Fewest scan points on the reference.
MIN_REFERENCE = 3
#: The sign of every error and residual graylitho reports.
SIGN = "error = measured depth - designed (or expected) depth: too deep is positive"


@dataclass(frozen=True)
class Alignment:
    shift: float
    offset: float
    tilt: float
    sse: float
    n_points: int


def _linear_fit(u: np.ndarray, r: np.ndarray) -> tuple[float, float, float]:
    """offset, tilt minimising sum (r − offset − tilt·u)²; and that sum."""
    n = u.size
    su, sr = u.sum(), r.sum()
    suu, sur = np.dot(u, u), np.dot(u, r)
    det = n * suu - su * su
    if n < 2 or det <= 1e-12 * max(1.0, n * suu):
        offset, tilt = (sr / n if n else 0.0), 0.0
    else:
        tilt = (n * sur - su * sr) / det
        offset = (sr - tilt * su) / n
    res = r - offset - tilt * u
    return float(offset), float(tilt), float(np.dot(res, res))


class Aligner:
    """Least-squares alignment of scan points (x, z) to an expected profile on a uniform grid.

    Parameters
    ----------
    grid_u, grid_z : ndarray
        The expected surface (µm) at distances ``grid_u`` (uniform, from 0 to the line length).
    x, z : ndarray
        Scan positions and heights, µm.
    """

    def __init__(self, grid_u: np.ndarray, grid_z: np.ndarray, x: np.ndarray, z: np.ndarray):
        self.u, self.e = grid_u, grid_z
        self.x, self.z = x, z
        self.length = float(grid_u[-1])

    def evaluate(self, shift: float) -> Alignment:
        u = self.x - shift
        inside = (u >= 0) & (u <= self.length)
        uu = u[inside]
        if uu.size < 3:
            return Alignment(shift, 0.0, 0.0, np.inf, int(uu.size))
        r = self.z[inside] - np.interp(uu, self.u, self.e)
        offset, tilt, sse = _linear_fit(uu, r)
        return Alignment(shift, offset, tilt, sse, int(uu.size))

    def align(self, *, step: float, max_shift: float | None = None,
              shift: float | None = None) -> Alignment:
        """Fit shift, offset and tilt; ``shift`` given is kept fixed; ``step`` is the coarse
        search step (µm)."""
        from scipy.optimize import minimize_scalar

        if shift is not None:
            return self.evaluate(float(shift))
        lo = float(self.x[0]) - self.length
        hi = float(self.x[-1])
        if max_shift is not None:
            lo, hi = max(lo, -max_shift), min(hi, max_shift)
        if not hi > lo:
            raise MeasurementError("no shift within --max-shift puts the scan on the line")
        step = max(step, (hi - lo) / MAX_CANDIDATES)
        candidates = np.arange(lo, hi + step / 2, step)
        # The coarse search on at most COARSE_POINTS of the scan, evenly spread.
        stride = max(1, -(-self.x.size // COARSE_POINTS))
        coarse = Aligner(self.u, self.e, self.x[::stride], self.z[::stride])
        results = [coarse.evaluate(s) for s in candidates]
        counts = np.array([a.n_points for a in results])
        enough = counts >= max(3, MIN_OVERLAP * counts.max())
        mse = np.array([a.sse / a.n_points if ok else np.inf
                        for a, ok in zip(results, enough)])
        best = int(np.argmin(mse))
        if not np.isfinite(mse[best]):
            raise MeasurementError("the scan does not overlap the line at any shift")
        s0 = float(candidates[best])
        a, b = s0 - 1.5 * step, s0 + 1.5 * step
        if max_shift is not None:
            a, b = max(a, -max_shift), min(b, max_shift)
        n_ref = self.evaluate(s0).n_points

        def cost(s: float) -> float:
            fit = self.evaluate(s)
            return fit.sse / fit.n_points if fit.n_points >= MIN_OVERLAP * n_ref else np.inf

        with np.errstate(invalid="ignore"):  # inf where the overlap is short: inf - inf
            found = minimize_scalar(cost, bounds=(a, b), method="bounded",
                                    options={"xatol": step * 1e-3})
        s = float(found.x) if found.fun <= cost(s0) else s0
        return self.evaluate(s)


# -------------------------------------------------------------------------------- levelling


@dataclass(frozen=True)
class Levelling:
    offset: float
    tilt: float
    on: str                   # "top" or "reference"
    stretches: list
    n_points: int
    tilt_fitted: bool
    design_depth: float       # mean design depth under the reference points, µm


def level_on(u: np.ndarray, r: np.ndarray, stretches: list[Segment], *, length: float,
             on: str, design_depth: np.ndarray) -> Levelling:
    """Offset and tilt of the residual ``r`` (scan minus expected) on the scan points ``u`` that
    fall in ``stretches``; the tilt only when they span a third of the line."""
    inside = np.zeros(u.shape, dtype=bool)
    for seg in stretches:
        inside |= (u >= seg.start) & (u <= seg.stop)
    n = int(inside.sum())
    what = ("the --reference stretches" if on == "reference"
            else "the unexposed top (design depth 0) beside the structures")
    if n < MIN_REFERENCE:
        raise MeasurementError(
            f"fewer than {MIN_REFERENCE} scan points lie on {what}, so the scan cannot be "
            f"levelled without absorbing a depth error: give --reference START:STOP (µm along "
            f"the line) where the resist is untouched")
    ui, ri = u[inside], r[inside]
    tilt_fitted = float(np.ptp(ui)) >= TILT_SPAN * length
    if tilt_fitted:
        offset, tilt, _ = _linear_fit(ui, ri)
    else:
        offset, tilt = float(np.mean(ri)), 0.0
    return Levelling(offset, tilt, on, [[_r(s.start), _r(s.stop)] for s in stretches], n,
                     tilt_fitted, float(np.mean(design_depth[inside])))


# ----------------------------------------------------------------------------------- report


def _stats(res: np.ndarray) -> tuple[float | None, float | None]:
    if res.size == 0:
        return None, None
    return float(np.sqrt(np.mean(res**2))), float(np.max(np.abs(res)))


def _r(value, digits: int = 6):
    return None if value is None else float(round(float(value), digits)) + 0.0  # no -0.0


def compare_profile(x: np.ndarray, z: np.ndarray, line: Line, *, design: np.ndarray,
                    pixel: float, predicted: np.ndarray | None = None,
                    gray: np.ndarray | None = None, tip_radius: float = 0.0,
                    skip_edge: float = 0.0, segments: list[Segment] | None = None,
                    max_shift: float | None = None, shift: float | None = None,
                    edge_dist: np.ndarray | None = None,
                    reference: list[Segment] | None = None, design_along=None) -> dict:
    """Align a scan with the expected surface along ``line`` and measure the residuals.

    Parameters
    ----------
    x, z : ndarray
        The scan, µm (x increasing).
    line : Line
        Design coordinates, µm.
    design, predicted : (rows, cols) ndarray
        Design depth and, optionally, predicted depth, µm, on the design grid.
    pixel : float
        Design pixel size, µm.
    gray : ndarray, optional
        The mask's gray levels; sampled into the report's ``profile`` for recalibration.
    tip_radius : float, >= 0
        Stylus tip radius, µm.
    skip_edge : float, >= 0
        µm left out either side of the outer transitions (and at transitions inside segments).
    segments : list of Segment, optional
        Segments to report instead of the automatic ones.
    max_shift : float, optional
        Largest |shift| searched, µm.
    shift : float, optional
        Keep the shift fixed instead of fitting it.
    reference : list of Segment, optional
        Stretches (µm along the line, design coordinates) the scan is levelled on instead of the
        unexposed top found in the design.
    design_along : callable, optional
        ``design_along(line, u)`` -> the design depth (µm) of the design itself at distances
        ``u`` along the line (see :meth:`Expected.design_along`), or None; without it (a depth
        map) the design raster is sampled bilinearly.

    Returns
    -------
    dict
        The report's measurement keys (see :mod:`graylitho_cad.measure.report`) and a
        ``profile`` with the samples at the scan points and the fine expected curves.
    """
    from .profile import sample_bilinear, sample_nearest, tip_dilate

    if not (0 <= tip_radius <= MAX_TIP and 0 <= skip_edge <= MAX_TIP):
        raise MeasurementError(f"--tip-radius and --skip-edge must be >= 0 and at most "
                               f"{MAX_TIP:g} µm")
    length = line.length
    step = min(pixel / 4, max(float(np.median(np.diff(x))), pixel / 16)) if x.size > 1 \
        else pixel / 4
    if tip_radius > 0:  # the tip's flanks are steep: a finer grid for the interpolation
        step = min(step, tip_radius / 50)
    if length / step > MAX_GRID:
        tip = f"--tip-radius {tip_radius:g} µm is too small for " if tip_radius > 0 else ""
        raise MeasurementError(f"{tip}the {length:g} µm line: the expected surface would need "
                               f"{length / step:.3g} samples {step:.3g} µm apart, more than "
                               f"{MAX_GRID:,}" + ("; give a larger tip radius, or 0 for none"
                                                  if tip_radius > 0 else ""))
    n = max(int(np.ceil(length / step)), 2) + 1
    grid = np.linspace(0.0, length, n)
    gstep = float(grid[1] - grid[0])
    exact = design_along(line, grid) if design_along is not None else None
    design_z = -(sample_bilinear(design, pixel, line, grid) if exact is None else exact)
    predicted_z = None if predicted is None else -sample_bilinear(predicted, pixel, line, grid)
    surface = design_z if predicted_z is None else predicted_z
    expected_z = tip_dilate(surface, gstep, tip_radius)
    aligner = Aligner(grid, expected_z, x, z)
    fit = aligner.align(step=pixel / 2, max_shift=max_shift, shift=shift)
    u = x - fit.shift
    on = (u >= 0) & (u <= length)
    if reference is not None:
        stretches, level_kind = reference, "reference"
    else:
        margin = max(skip_edge, tip_radius, pixel)
        stretches, level_kind = top_stretches(grid, design_z, margin=margin), "top"
    raw = z[on] - np.interp(u[on], grid, expected_z)
    level = level_on(u[on], raw, stretches, length=length, on=level_kind,
                     design_depth=-np.interp(u[on], grid, design_z))
    res = np.full(x.shape, np.nan)
    res[on] = -(raw - level.offset - level.tilt * u[on])  # depth: measured - expected
    auto, outer = auto_segments(grid, design_z, pixel=pixel, skip_edge=skip_edge)
    keep = on.copy()
    for t in outer:
        keep &= ~(np.abs(u - t) < skip_edge)
    rms, max_abs = _stats(res[keep])
    chosen = segments if segments is not None else auto
    seg_out = []
    for seg in chosen:
        inside = on & (u >= seg.start) & (u <= seg.stop)
        s_rms, s_max = _stats(res[inside])
        mid = np.interp((seg.start + seg.stop) / 2, grid, design_z)
        seg_out.append({"name": seg.name, "start": _r(seg.start), "stop": _r(seg.stop),
                        "rms": _r(s_rms), "max_abs": _r(s_max), "n_points": int(inside.sum()),
                        "design_depth_mid": _r(-mid)})
    scale = max(float(np.max(np.abs(design_z))), 1e-9)
    off_top = keep & (np.abs(np.interp(u, grid, design_z)) > 1e-9 * scale + 1e-12)
    mean_error = float(np.mean(res[off_top])) if off_top.any() else None
    measured_depth = -(z - level.offset - level.tilt * u)
    profile = {
        "u": [_r(v) for v in u[on]],
        "z": [_r(v) for v in z[on]],
        "depth": [_r(v) for v in measured_depth[on]],
        "expected_depth": [_r(v) for v in -np.interp(u[on], grid, expected_z)],
        "residual": [_r(v) for v in res[on]],
    }
    if tip_radius > 0:
        gap = np.interp(u[on], grid, expected_z - surface)
        profile["tip_gap"] = [_r(max(v, 0.0)) for v in gap]
    if gray is not None:
        profile["gray"] = [int(g) for g in sample_nearest(gray, pixel, line, u[on])]
    if edge_dist is not None:
        profile["edge_distance"] = [_r(min(v, 1e9)) for v in
                                    sample_nearest(edge_dist, pixel, line, u[on])]
    return {
        "shift": _r(fit.shift), "offset": _r(level.offset), "tilt": _r(level.tilt, 9),
        "rms": _r(rms), "max_abs": _r(max_abs), "n_points": int(keep.sum()),
        "mean_error": _r(mean_error),
        "levelling": {"on": level.on, "stretches": level.stretches,
                      "n_points": level.n_points, "tilt_fitted": level.tilt_fitted,
                      "design_depth": _r(level.design_depth)},
        "segments": seg_out,
        "outer_transitions": [_r(t) for t in outer],
        "fit_rms": _r(np.sqrt(fit.sse / max(fit.n_points, 1))), "fit_points": fit.n_points,
        "design_sampling": "raster (bilinear)" if exact is None else "design",
        "_curves": {"u": grid, "design": design_z, "predicted": predicted_z,
                    "expected": expected_z, "scan_u": u, "scan_z": z, "residual": res,
                    "offset": level.offset, "tilt": level.tilt},
        "profile": profile,
    }


def refine_shift(aligner: Aligner, shift: float, half_width: float) -> Alignment:
    """Best alignment with the shift within ``shift ± half_width`` (bounded 1-D search)."""
    from scipy.optimize import minimize_scalar

    n_ref = aligner.evaluate(shift).n_points

    def cost(s: float) -> float:
        fit = aligner.evaluate(s)
        return fit.sse / fit.n_points if fit.n_points >= MIN_OVERLAP * n_ref else np.inf

    found = minimize_scalar(cost, bounds=(shift - half_width, shift + half_width),
                            method="bounded", options={"xatol": half_width * 1e-4})
    best = float(found.x) if found.fun <= cost(shift) else shift
    return aligner.evaluate(best)
