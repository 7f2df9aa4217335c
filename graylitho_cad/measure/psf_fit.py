"""Fitting the point spread from a scan: the Gaussian width that makes the prediction match.

For each trial sigma the mask is put through the forward model ``f(K_σ ⊛ e(g))`` (on a window
around the line, wide enough that the blur there is exact), sampled along the line, dilated by
the stylus tip and aligned with the scan (the shift refined near the first alignment, offset and
tilt refitted); the sigma of least residual is found on a logarithmic grid, then refined by a
bounded 1-D minimisation. The result is what a machine profile stores as ``psf``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import MeasurementError
from .compare import Aligner, refine_shift
from .profile import Line, sample_bilinear, tip_dilate

#: Trial sigmas on the first, logarithmic pass.
GRID_POINTS = 16
#: A dose scale is not told from a curve error when a scale and offset of the predicted
#: depth explain more than this share of the change k makes along the line.
CONFOUNDED = 0.98


def _explained(model, received: np.ndarray, k: float, line: Line, pixel: float) -> float:
    """The share (R², 0..1) of the change of predicted depth with k along ``line`` that a
    scale and an offset of the predicted depth explain, over the lit points (1 when k changes
    nothing there)."""
    n = max(int(math.ceil(line.length / (pixel / 2))), 2) + 1
    u = np.linspace(0.0, line.length, n)
    light = sample_bilinear(received, pixel, line, u)
    depth, slope = model.develop_with_slope(k * light)
    effect = light * slope
    lit = depth > 1e-9
    if lit.sum() < 3:
        return 1.0
    a = np.column_stack([depth[lit], np.ones(int(lit.sum()))])
    y = effect[lit]
    spread = float(np.sum((y - y.mean()) ** 2))
    if spread <= 1e-18 * max(float(np.sum(y**2)), 1e-300):
        return 1.0
    rest = y - a @ np.linalg.lstsq(a, y, rcond=None)[0]
    return float(np.clip(1.0 - float(np.sum(rest**2)) / spread, 0.0, 1.0))


def _window(line: Line, shape, pixel: float, margin: float):
    rows, cols = shape
    xs, ys = (line.x0, line.x1), (line.y0, line.y1)
    c0 = max(int(math.floor((min(xs) - margin) / pixel)), 0)
    c1 = min(int(math.ceil((max(xs) + margin) / pixel)), cols)
    r0 = max(int(math.floor(rows - (max(ys) + margin) / pixel)), 0)
    r1 = min(int(math.ceil(rows - (min(ys) - margin) / pixel)), rows)
    return r0, r1, c0, c1


def fit_gaussian_psf(x: np.ndarray, z: np.ndarray, line: Line, expected, *,
                     tip_radius: float = 0.0, shift: float, sigma_range=None) -> dict:
    """The Gaussian sigma (µm) whose prediction best matches the scan (x, z) along ``line``.

    Parameters
    ----------
    x, z : ndarray
        The scan, µm.
    line : Line
    expected : Expected
        Needs the mask's gray levels and the calibration the mask was exposed with.
    tip_radius : float
        Stylus tip radius, µm.
    shift : float
        The shift of a first alignment, µm; refined within ± 2 pixels for each sigma.
    sigma_range : (float, float), optional
        Sigmas searched, µm; by default a fifth of a pixel to 20 pixels.

    Returns
    -------
    dict
        ``kind``, ``sigma``, ``psf`` (the ``"gaussian S um"`` string), ``machine_profile`` (the
        entry a machine profile stores, with its source), ``rms`` at the best sigma,
        ``rms_without_blur``, ``shift``, ``trials`` (sigma, rms pairs of the grid).
    """
    from scipy.optimize import minimize_scalar

    from ..exposure.forward.model import ForwardModel
    from ..exposure.psf.spread import PSF

    if expected.gray is None or expected.model is None:
        raise MeasurementError("--fit-psf needs the mask's gray levels and its calibration: "
                               "compare against a recipe (or a depth map with --mask and "
                               "--calibration)")
    pixel = expected.pixel
    lo, hi = sigma_range or (pixel / 5, 20 * pixel)
    r0, r1, c0, c1 = _window(line, expected.gray.shape, pixel, 4 * hi + 2 * pixel)
    gray = expected.gray[r0:r1, c0:c1]
    rows = expected.gray.shape[0]
    y_base = (rows - r1) * pixel
    local = Line(line.x0 - c0 * pixel, line.y0 - y_base, line.x1 - c0 * pixel, line.y1 - y_base)
    n = max(int(math.ceil(line.length / (pixel / 4))), 2) + 1
    grid = np.linspace(0.0, line.length, n)
    step = float(grid[1] - grid[0])
    base = replace(expected.model, psf=None) if expected.model.psf is not None \
        else expected.model

    def alignment(sigma: float | None):
        model = base if sigma is None else ForwardModel(
            base.calibration, pixel, psf=PSF("gaussian", sigma=float(sigma)),
            response=base.response, tone=base.tone)
        predicted = model.predict(gray)
        surface = tip_dilate(-sample_bilinear(predicted, pixel, local, grid), step, tip_radius)
        return refine_shift(Aligner(grid, surface, x, z), shift, 2 * pixel)

    def rms(fit) -> float:
        return float(np.sqrt(fit.sse / max(fit.n_points, 1)))

    sigmas = np.geomspace(lo, hi, GRID_POINTS)
    trials = [rms(alignment(s)) for s in sigmas]
    k = int(np.argmin(trials))
    a, b = sigmas[max(k - 1, 0)], sigmas[min(k + 1, len(sigmas) - 1)]
    found = minimize_scalar(lambda s: rms(alignment(s)), bounds=(a, b), method="bounded",
                            options={"xatol": 1e-3 * sigmas[k]})
    sigma = float(found.x) if found.fun <= trials[k] else float(sigmas[k])
    best = alignment(sigma)
    at_edge = k in (0, len(sigmas) - 1)
    return {"kind": "gaussian", "sigma": float(round(sigma, 6)),
            "machine_profile": {"psf": {"kind": "gaussian", "sigma": float(round(sigma, 4))},
                                "source": f"fitted to a profile scan by graylitho compare "
                                          f"--fit-psf gaussian (residual RMS "
                                          f"{rms(best):.3g} um)"},
            "psf": f"gaussian {sigma:.4g} um", "rms": float(round(rms(best), 6)),
            "rms_without_blur": float(round(rms(alignment(None)), 6)),
            "shift": float(round(best.shift, 6)),
            "at_search_limit": bool(at_edge),
            "search": [float(round(lo, 6)), float(round(hi, 6))],
            "trials": [[float(round(s, 6)), float(round(t, 6))] for s, t in zip(sigmas, trials)]}


def fit_dose_scale(x: np.ndarray, z: np.ndarray, line: Line, expected, *,
                   tip_radius: float = 0.0, shift: float, reference=None,
                   scale_range=(0.5, 2.0)) -> dict:
    """The dose scale k whose prediction f(k · K ⊛ e) best matches the scan along ``line``.

    A drift of the machine's dose (lamp ageing, another exposure time) scales every exposure
    alike, ramps and lenses as much as flat levels, so k is fitted over every scan point at
    once: for each k the scan is compared, levelled on the unexposed top as ``compare`` does,
    with the shift held, and the k of least RMS residual is found (a grid, then a bounded 1-D
    search).

    k acts on exposure, through the machine's gray response: the mask's e(g) is blurred, then
    scaled. Whether the scan can tell k from an error of the curve is measured too: the change
    of the predicted depth with k, e · f'(k e), along the line, against what a scale and an
    offset of the predicted depth (a curve too deep or too shallow in proportion) explain of
    it. When they explain more than :data:`CONFOUNDED` of it (a single flat level, or a
    stretch of the curve that is nearly straight through its threshold), k is not separable.

    Returns
    -------
    dict
        ``scale`` (k), ``rms`` at k, ``rms_at_1`` (no drift), ``search``, ``trials``,
        ``separable`` (bool) and ``explained`` (the share of k's effect a curve error explains).
    """
    from scipy.optimize import minimize_scalar

    from .compare import compare_profile

    if expected.gray is None or expected.model is None:
        raise MeasurementError("--fit-dose needs the mask's gray levels and its calibration: "
                               "compare against a recipe (or a depth map with --mask and "
                               "--calibration)")
    model = expected.model
    received = model.blur(model.exposure(expected.gray))
    along = getattr(expected, "design_along", None)

    def rms(k: float) -> float:
        predicted = model.develop(k * received)
        result = compare_profile(x, z, line, design=expected.depth, pixel=expected.pixel,
                                 predicted=predicted, tip_radius=tip_radius, shift=shift,
                                 reference=reference, design_along=along)
        return float(result["fit_rms"] if result["rms"] is None else result["rms"])

    lo, hi = scale_range
    scales = np.linspace(lo, hi, 31)
    trials = [rms(k) for k in scales]
    best = int(np.argmin(trials))
    a, b = scales[max(best - 1, 0)], scales[min(best + 1, len(scales) - 1)]
    found = minimize_scalar(rms, bounds=(a, b), method="bounded", options={"xatol": 1e-4})
    k = float(found.x) if found.fun <= trials[best] else float(scales[best])
    explained = _explained(model, received, k, line, expected.pixel)
    return {"scale": float(round(k, 5)), "rms": float(round(rms(k), 6)),
            "explained": float(round(explained, 6)),
            "separable": bool(explained < CONFOUNDED),
            "response": model.gray_response.describe(),
            "rms_at_1": float(round(rms(1.0), 6)),
            "meaning": "the resist received k times the exposure the calibration expects: "
                       "f(k K * e)",
            "at_search_limit": bool(best in (0, len(scales) - 1)),
            "search": [float(lo), float(hi)],
            "trials": [[float(round(s, 4)), float(round(t, 6))] for s, t in zip(scales, trials)]}
