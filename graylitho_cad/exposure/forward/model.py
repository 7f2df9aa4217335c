"""The forward model: the relief a mask actually develops.

Gray level g gives relative exposure e(g) through the machine's gray response; light spreads
sideways and adds up, so the exposure the resist receives is K ⊛ e (K the point spread, exposure
0 outside the canvas); the developed depth follows through the contrast curve taken as a
continuous, monotone function of exposure, f, interpolated linearly between the levels::

    d̂ = f(K ⊛ e(g))

Without a PSF, K is the identity and d̂ = f(e(g)) is exactly the depth each level develops.
``tone: negative`` with the linear calibration reads the curve at 1 − e (a negative resist: light
keeps the resist). A fitted curve carries its own direction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ...errors import CalibrationError
from ..calibration.calibrations import Calibration
from ..calibration.response import GrayResponse
from ..psf.spread import PSF

#: A predicted depth off by more than this fraction of max_depth counts as off.
OFF_FRACTION = 0.05


@dataclass(frozen=True)
class ForwardModel:
    """Mask -> predicted depth, and the pieces correction and dithering need.

    Parameters
    ----------
    calibration : Calibration
        Supplies the depth each level develops.
    pixel : float, > 0
        Pixel size, µm (the PSF is sampled on this grid).
    psf : PSF, optional
        Point spread; None means no blur.
    response : GrayResponse, optional
        The machine's gray response; linear over 0..g_max by default.
    tone : positive or negative
    """

    calibration: Calibration
    pixel: float
    psf: PSF | None = None
    response: GrayResponse | None = None
    tone: str = "positive"

    if TYPE_CHECKING:
        # Set by __post_init__, not fields: the knots of the curve in exposure, their depths
        # and their gray levels.
        @property
        def _e(self) -> np.ndarray: ...
        @property
        def _d(self) -> np.ndarray: ...
        @property
        def _gray(self) -> np.ndarray: ...

    def __post_init__(self) -> None:
        response = self.response or GrayResponse(self.calibration.g_max)
        if response.g_max != self.calibration.g_max:
            raise CalibrationError(f"the gray response has g_max={response.g_max} but the "
                                   f"calibration {self.calibration.g_max}")
        object.__setattr__(self, "response", response)
        gray, depth = self.calibration.developed_table()
        knots = response.exposure(gray)
        # Equal exposures (a flat stretch of the response) keep the first level's depth.
        keep = np.concatenate(([True], np.diff(knots) > 0))
        object.__setattr__(self, "_e", knots[keep])
        object.__setattr__(self, "_d", depth[keep])
        object.__setattr__(self, "_gray", gray)

    # ------------------------------------------------------------------------------- pieces

    @property
    def gray_response(self) -> GrayResponse:
        """The gray response in use: the one given, or the linear one ``__post_init__`` sets."""
        return self.response or GrayResponse(self.calibration.g_max)

    @property
    def halo(self) -> int:
        """Pixels of context a window needs on each side for exact blurred values."""
        return 0 if self.psf is None else self.psf.radius_px(self.pixel)

    def levels(self) -> tuple[np.ndarray, np.ndarray]:
        """The levels a mask may use (the machine's, within the calibration's range) and their
        exposures, ascending in exposure; of levels that give the same light, the lowest."""
        cal = self.calibration
        top = int(self._gray[-1])
        gray = cal.usable_levels()
        gray = gray[gray <= top] if self.tone == "positive" else gray[gray >= cal.g_max - top]
        light = self.exposure(gray)
        keep = np.concatenate(([True], np.diff(light) > 0))
        return gray[keep], light[keep]

    def exposure(self, gray: np.ndarray) -> np.ndarray:
        """Relative exposure of each pixel's level, 0..1 (float64)."""
        return self.gray_response.exposure(gray)

    def blur(self, exposure: np.ndarray, *, transpose: bool = False) -> np.ndarray:
        if self.psf is None:
            return np.asarray(exposure, dtype=np.float64)
        return self.psf.blur(exposure, self.pixel, transpose=transpose)

    def _curve_at(self, exposure: np.ndarray) -> np.ndarray:
        return 1.0 - exposure if self.tone == "negative" else exposure

    def develop(self, exposure: np.ndarray) -> np.ndarray:
        """Depth, µm, that a received exposure develops: f(e), interpolated between levels."""
        return np.interp(self._curve_at(np.asarray(exposure, dtype=np.float64)), self._e, self._d)

    def develop_with_slope(self, exposure: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """f(e) and df/de at each exposure (the slope of the segment it falls in, 0 beyond the
        ends), with one search of the knots."""
        x = self._curve_at(np.asarray(exposure, dtype=np.float64))
        e, d = self._e, self._d
        slopes = np.diff(d) / np.diff(e)
        index = np.clip(np.searchsorted(e, x, side="right") - 1, 0, len(slopes) - 1)
        s = slopes[index]
        inside = (x >= e[0]) & (x <= e[-1])
        depth = np.where(inside, d[index] + s * (x - e[index]), np.where(x < e[0], d[0], d[-1]))
        s = np.where(inside, s, 0.0)
        return depth, (-s if self.tone == "negative" else s)

    def target_exposure(self, depth: np.ndarray) -> np.ndarray:
        """An exposure that develops each depth (the least such one), the inverse of f.

        Depth 0 is exposure 0 for a rising curve; depths beyond the curve's range are clipped
        to its ends (check the reach first).
        """
        d = np.asarray(depth, dtype=np.float64)
        e, dd = self._e, self._d
        if dd[-1] < dd[0]:  # falling: read the curve from its deep end
            e, dd = e[::-1], dd[::-1]
        # Least exposure reaching each depth: the first knot at or above it, then back along
        # the segment below (flat stretches keep their lowest exposure).
        j = np.clip(np.searchsorted(dd, d, side="left"), 1, len(dd) - 1)
        d0, d1, e0, e1 = dd[j - 1], dd[j], e[j - 1], e[j]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(d1 > d0, (d - d0) / (d1 - d0), 1.0)
        out = np.where(d <= dd[0], e[0], np.where(d >= dd[-1], e[-1], e0 + np.clip(t, 0, 1)
                                                  * (e1 - e0)))
        return 1.0 - out if self.tone == "negative" else out

    # --------------------------------------------------------------------------- prediction

    def predict(self, gray: np.ndarray, *, blur: bool = True) -> np.ndarray:
        """Predicted depth, µm, of a mask (row 0 at the top, as rendered, before ``mirror``).

        Without blur (or without a PSF) each pixel develops exactly its level's depth.
        """
        gray = np.asarray(gray)
        if (self.psf is None or not blur) and self.gray_response.is_linear:
            g = gray
            if self.tone == "negative" or g.dtype.kind not in "ui":
                g = gray.astype(np.int64)
            if self.tone == "negative":
                g = self.calibration.g_max - g
            if g.size and int(g.max()) > self._gray[-1]:
                raise CalibrationError(f"gray level {int(g.max())} is beyond the highest level "
                                       f"{int(self._gray[-1])} the calibration covers")
            table = self.calibration.developed_table()[1]
            if g.size and int(g.min()) < 0:
                return table[g]
            return np.take(table, g, mode="wrap")  # every index is in range: no buffering
        e = self.exposure(gray)
        return self.develop(self.blur(e) if blur else e)


def depth_error(predicted: np.ndarray, design: np.ndarray, *, max_depth: float,
                where: np.ndarray | None = None) -> dict:
    """RMS and largest error, µm, and the fraction of pixels off by more than 5 % of max_depth.

    >>> depth_error(np.array([1.0, 2.0]), np.array([1.0, 1.0]), max_depth=10.0)
    {'rms_um': 0.707107, 'max_abs_um': 1.0, 'fraction_off': 0.5, 'pixels': 2}
    """
    diff = np.asarray(predicted, dtype=np.float64) - np.asarray(design, dtype=np.float64)
    if where is not None:
        diff = diff[where]
    diff = diff.ravel()
    if diff.size == 0:
        return {"rms_um": 0.0, "max_abs_um": 0.0, "fraction_off": 0.0, "pixels": 0}
    return {"rms_um": round(float(np.sqrt(np.mean(diff**2))), 6),
            "max_abs_um": round(float(np.max(np.abs(diff))), 6),
            "fraction_off": round(float(np.mean(np.abs(diff) > OFF_FRACTION * max_depth)), 6),
            "pixels": int(diff.size)}


#: Pixels :class:`ErrorSums` scans at once.
SUM_BLOCK = 1 << 15


class ErrorSums:
    """Running sums of :func:`depth_error` over tiles, so that tiled renders report the same
    figures as one piece."""

    def __init__(self, max_depth: float) -> None:
        self.max_depth = max_depth
        self.n = 0
        self.sq = 0.0
        self.max = 0.0
        self.off = 0

    def add(self, predicted: np.ndarray, design: np.ndarray) -> None:
        diff = (np.asarray(predicted, dtype=np.float64) - design).ravel()
        self.n += diff.size
        # Block by block while it is in the processor's cache, in place: |diff|, its largest,
        # the count off, then diff² summed pairwise by numpy in this thread (the same sum on
        # any machine, unlike a threaded BLAS dot product).
        limit = OFF_FRACTION * self.max_depth
        for start in range(0, diff.size, SUM_BLOCK):
            part = np.abs(diff[start:start + SUM_BLOCK], out=diff[start:start + SUM_BLOCK])
            self.max = max(self.max, float(part.max()))
            self.off += int(np.count_nonzero(part > limit))
            self.sq += float(np.multiply(part, part, out=part).sum())

    def add_sums(self, n: int, *, sq: float, largest: float, off: int) -> None:
        """Add the sums of a window of ``n`` pixels computed elsewhere as :meth:`add` computes
        them (``sq`` the blocks' pairwise sums added in order, from 0)."""
        self.n += int(n)
        self.sq += float(sq)
        self.max = max(self.max, float(largest))
        self.off += int(off)

    def merge(self, other: ErrorSums | None) -> None:
        """Add the sums of another window (None adds nothing)."""
        if other is None:
            return
        self.n += other.n
        self.sq += other.sq
        self.max = max(self.max, other.max)
        self.off += other.off

    def result(self) -> dict:
        if self.n == 0:
            return {"rms_um": 0.0, "max_abs_um": 0.0, "fraction_off": 0.0, "pixels": 0}
        return {"rms_um": round(float(np.sqrt(self.sq / self.n)), 6),
                "max_abs_um": round(self.max, 6),
                "fraction_off": round(self.off / self.n, 6), "pixels": self.n}
