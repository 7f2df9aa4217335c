"""The machine's gray response e(g), fitted from the response cells of a calibration chip.

A response cell of level g and coverage c (:mod:`~graylitho_cad.exposure.calibration.chip`) is
exposed,
through any point spread wider than its 2 x 2 pattern, to the flat exposure c · e(g). The
chip's uniform squares give the depth D(g) each level develops, so the (fractional) level h whose
square would develop the cell's depth, D(h) = depth, has the same exposure::

    e(h) = c · e(g)

Each readable cell is one such equation. The response is a table of e at knots every
:data:`KNOT_STEP` levels (linear between them), from e(0) = 0 to e(g_max) = 1, non-decreasing:
its increments are the unknowns of a bounded linear least-squares problem (the cells' equations,
e(g_max) = 1, and a light penalty on changes of slope, which only shapes the levels no cell
informs). D(h) is the squares' depths made monotone (pool adjacent violators) and interpolated
by monotone PCHIP; a cell whose depth is not above the first removing square's or beyond the
deepest square's cannot be read and is skipped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import CalibrationError
from .response import GrayResponse

#: Levels between the knots of a fitted response (8-bit scale; scaled with g_max).
KNOT_STEP = 8
#: Weight of the slope-change penalty against the cells' equations (relative exposure units).
SMOOTHING = 0.3
#: Fewest readable cells a fit needs.
MIN_CELLS = 3


@dataclass(frozen=True)
class ResponseFit:
    """A fitted gray response and what it was fitted from.

    Attributes
    ----------
    response : GrayResponse
        The table, knots every :data:`KNOT_STEP` levels.
    used, skipped : int
        Cells read and cells whose depth fell outside the squares' range.
    rms : float
        RMS of e(h) − c · e(g) over the cells used, relative exposure.
    gamma : float
        The exponent of the power law (g / g_max) ** gamma closest to the table (a summary).
    """

    response: GrayResponse
    used: int
    skipped: int
    rms: float
    gamma: float
    #: The lowest and highest level the cells' equations inform (their levels g and the levels
    #: h of the squares they match); outside, the table is interpolated from e(0) = 0 or to
    #: e(g_max) = 1.
    informed: tuple[float, float] | None = None

    def table(self, digits: int = 5) -> list[list[float]]:
        """The table as [[gray, exposure], ...], rounded (gray an integer)."""
        return [[int(g), round(float(e), digits)] for g, e in self.response.table or ()]


def _isotonic(y: np.ndarray) -> np.ndarray:
    """Least-squares non-decreasing fit of ``y`` (pool adjacent violators)."""
    blocks: list[list[float]] = []  # [mean, count]
    for value in y:
        blocks.append([float(value), 1.0])
        while len(blocks) > 1 and blocks[-2][0] > blocks[-1][0]:
            m, n = blocks.pop()
            blocks[-1] = [(blocks[-1][0] * blocks[-1][1] + m * n) / (blocks[-1][1] + n),
                          blocks[-1][1] + n]
    return np.concatenate([np.full(int(n), m) for m, n in blocks])


def square_levels(gray, depth, *, g_max: int):
    """The fractional level that develops each depth, from the squares: a function of depth
    (NaN outside the range the squares measured), and that range (lowest, deepest), µm."""
    from scipy.interpolate import PchipInterpolator

    g = np.asarray(gray, dtype=np.float64)
    d = np.asarray(depth, dtype=np.float64)
    ok = np.isfinite(g) & np.isfinite(d)
    if ok.sum() < 3:
        raise CalibrationError(f"gray response: {int(ok.sum())} of {g.size} uniform squares "
                               f"have a depth (a scan that misses them gives none: check its "
                               f"extent and origin); the fit needs at least 3")
    order = np.argsort(g[ok])
    if order.size < 3:
        raise CalibrationError(f"gray response: {order.size} uniform squares have a depth; the "
                               f"fit needs at least 3")
    g, d = g[ok][order], _isotonic(d[ok][order])
    # Below the first square that removes resist, depth 0 says nothing about the level.
    noise = 0.02 * float(d.max()) if d.max() > 0 else 0.0
    start = max(int(np.argmax(d > noise)) - 1, 0)
    g, d = g[start:], d[start:]
    rising = np.concatenate(([True], np.diff(d) > 1e-12))
    g, d = g[rising], d[rising]
    if g.size < 2 or not g[-1] <= g_max:
        raise CalibrationError("gray response: the uniform squares do not develop rising "
                               "depths; no level can be read from them")
    fine = np.linspace(g[0], g[-1], int(64 * (g[-1] - g[0])) + 2)
    curve = PchipInterpolator(g, d)(fine)
    curve = np.maximum.accumulate(curve)
    low, high = float(d[1] if d[0] <= noise else d[0]), float(d[-1])

    def level_of(depths) -> np.ndarray:
        x = np.asarray(depths, dtype=np.float64)
        out = np.interp(x, curve, fine)
        return np.where((x >= low) & (x <= high), out, np.nan)

    return level_of, (low, high)


def _interpolation_rows(grays: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """Row i: the weights of the knot values that give e(grays[i]) by linear interpolation."""
    rows = np.zeros((grays.size, knots.size))
    j = np.clip(np.searchsorted(knots, grays, side="right") - 1, 0, knots.size - 2)
    t = (grays - knots[j]) / (knots[j + 1] - knots[j])
    rows[np.arange(grays.size), j] = 1.0 - t
    rows[np.arange(grays.size), j + 1] = t
    return rows


def fit_response(square_gray, square_depth, cell_gray, cell_coverage, cell_depth, *,
                 g_max: int = 255) -> ResponseFit:
    """Fit the gray response from a chip's squares and response cells (module doc).

    Parameters
    ----------
    square_gray, square_depth : sequences
        Each uniform square's level and developed depth, µm.
    cell_gray, cell_coverage, cell_depth : sequences
        Each response cell's level, coverage (fraction of its pixels at that level, in (0, 1))
        and developed depth, µm (NaN where unmeasured).
    g_max : int
        Largest gray level.

    Returns
    -------
    ResponseFit

    Raises
    ------
    CalibrationError
        With fewer than :data:`MIN_CELLS` readable cells.
    """
    from scipy.optimize import lsq_linear

    level_of, _ = square_levels(square_gray, square_depth, g_max=g_max)
    g = np.asarray(cell_gray, dtype=np.float64)
    c = np.asarray(cell_coverage, dtype=np.float64)
    h = level_of(np.asarray(cell_depth, dtype=np.float64))
    ok = np.isfinite(h) & (c > 0) & (c < 1) & (g > 0)
    if ok.sum() < MIN_CELLS:
        raise CalibrationError(f"gray response: only {int(ok.sum())} of {g.size} response cells "
                               f"developed a depth within the range of the uniform squares; the "
                               f"fit needs at least {MIN_CELLS} (expose longer, or give "
                               f"squares over a wider range of levels)")
    step = max(1, round(KNOT_STEP * g_max / 255))
    knots = np.unique(np.concatenate((np.arange(0, g_max, step), [g_max]))).astype(np.float64)
    # Unknowns: the increments of e from knot to knot (>= 0); e(knot k) = their sum up to k.
    cumulative = np.tril(np.ones((knots.size - 1, knots.size - 1)))
    to_e = np.vstack((np.zeros(knots.size - 1), cumulative))  # e at every knot, e(0) = 0
    data = (_interpolation_rows(h[ok], knots) - c[ok, None]
            * _interpolation_rows(g[ok], knots)) @ to_e
    top = 100.0 * to_e[-1:]  # e(g_max) = 1, held firmly
    widths = np.diff(knots)
    slope = np.eye(knots.size - 1) / widths[:, None] * step
    bend = SMOOTHING * (slope[1:] - slope[:-1])
    a = np.vstack((data, top, bend))
    b = np.concatenate((np.zeros(len(data)), [100.0], np.zeros(len(bend))))
    solution = lsq_linear(a, b, bounds=(0.0, np.inf), method="bvls")
    e = to_e @ solution.x
    e = np.clip(e / e[-1], 0.0, 1.0)
    e[-1] = 1.0
    response = GrayResponse(int(g_max), table=tuple(zip(knots.astype(int).tolist(),
                                                        np.round(e, 6).tolist())))
    residual = response.exposure(h[ok]) - c[ok] * response.exposure(g[ok])
    inner = (knots >= g_max / 4) & (knots < g_max) & (e > 0)
    x, y = np.log(knots[inner] / g_max), np.log(e[inner])
    gamma = float(np.sum(x * y) / np.sum(x * x)) if inner.any() else 1.0
    informed = (float(min(h[ok].min(), g[ok].min())), float(max(h[ok].max(), g[ok].max())))
    return ResponseFit(response=response, used=int(ok.sum()), skipped=int((~ok).sum()),
                       rms=float(np.sqrt(np.mean(residual ** 2))), gamma=gamma,
                       informed=informed)
