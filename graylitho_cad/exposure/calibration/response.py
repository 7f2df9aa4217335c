"""Gray response: the relative exposure e(g) in [0, 1] each gray level gives, and dose.

A projector or laser writer does not always give light proportional to the gray level (a DMD's
gamma, a writer's power table). The response maps levels to relative exposure; light adds up in
exposure, so blurring, error diffusion and correction work on ``e``, never on depth or gray.
With the machine's irradiance P (mW/cm²) and exposure time t (s), the dose is E = P · t · e
(mJ/cm²).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import CalibrationError


@dataclass(frozen=True)
class GrayResponse:
    """Relative exposure of each gray level 0..g_max.

    Parameters
    ----------
    g_max : int, 1..65535
        Largest gray level.
    table : sequence of (gray, exposure) pairs, optional
        Measured points of the response, gray ascending, exposure non-decreasing in [0, 1]; it
        is interpolated linearly and must start at (0, 0) and end at (g_max, 1). Without a
        table the response is linear, ``e = g / g_max``.

    >>> GrayResponse(255).exposure(np.array([0, 51, 255])).tolist()
    [0.0, 0.2, 1.0]
    >>> r = GrayResponse(255, table=((0, 0), (128, 0.25), (255, 1)))
    >>> float(r.exposure(np.array([64]))[0])
    0.125
    """

    g_max: int = 255
    table: tuple | None = None

    def __post_init__(self) -> None:
        if not 1 <= int(self.g_max) <= 65535:
            raise CalibrationError(f"gray response: g_max={self.g_max} must be in 1..65535")
        if self.table is None:
            return
        try:
            points = np.asarray(self.table, dtype=np.float64)
        except (TypeError, ValueError):
            raise CalibrationError("gray response: table must be a list of [gray, exposure] "
                                   "pairs") from None
        if points.ndim != 2 or points.shape[1] != 2 or len(points) < 2 \
                or not np.all(np.isfinite(points)):
            raise CalibrationError("gray response: table must be at least two [gray, exposure] "
                                   "pairs of finite numbers")
        g, e = points[:, 0], points[:, 1]
        if not np.all(np.diff(g) > 0):
            raise CalibrationError("gray response: table grays must rise strictly")
        if not np.all(np.diff(e) >= 0):
            raise CalibrationError("gray response: table exposures must not fall as gray rises")
        if g[0] != 0 or e[0] != 0 or g[-1] != self.g_max or e[-1] != 1:
            raise CalibrationError(f"gray response: table must run from [0, 0] to "
                                   f"[{self.g_max}, 1] (relative exposure)")
        object.__setattr__(self, "table", tuple(map(tuple, points.tolist())))

    @property
    def is_linear(self) -> bool:
        return self.table is None

    def exposure(self, gray: np.ndarray) -> np.ndarray:
        """Relative exposure (float64, 0..1) of gray levels (float levels interpolate)."""
        gray = np.asarray(gray, dtype=np.float64)
        if self.table is None:
            return gray * (1.0 / self.g_max)
        points = np.asarray(self.table)
        return np.interp(gray, points[:, 0], points[:, 1])

    def gray_for(self, exposure) -> np.ndarray:
        """The (fractional) gray level that gives each relative exposure: the inverse of
        :meth:`exposure` (on a flat stretch of the table, its lowest level).

        >>> float(GrayResponse(255, table=((0, 0), (128, 0.25), (255, 1))).gray_for(0.125))
        64.0
        """
        e = np.asarray(exposure, dtype=np.float64)
        if self.table is None:
            return e * self.g_max
        points = np.asarray(self.table)
        keep = np.concatenate(([True], np.diff(points[:, 1]) > 0))
        return np.interp(e, points[keep, 1], points[keep, 0])

    def levels(self) -> np.ndarray:
        """Exposure of every level 0..g_max."""
        return self.exposure(np.arange(self.g_max + 1))

    def describe(self) -> dict:
        return {"g_max": self.g_max, "kind": "linear" if self.table is None else "table",
                **({} if self.table is None else {"table": [list(p) for p in self.table]})}


@dataclass(frozen=True)
class DoseScale:
    """Converts dose (mJ/cm²) to relative exposure: e = E / (P · t).

    Parameters
    ----------
    irradiance : float, > 0
        P, mW/cm², at full gray.
    time : float, > 0
        Exposure time t, s.

    >>> DoseScale(irradiance=50.0, time=2.0).exposure(np.array([25.0, 100.0])).tolist()
    [0.25, 1.0]
    """

    irradiance: float
    time: float

    def __post_init__(self) -> None:
        for name in ("irradiance", "time"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise CalibrationError(f"dose: {name}={value!r} must be a number > 0")
        if not np.isfinite(self.irradiance * self.time):
            raise CalibrationError(f"dose: irradiance x time = {self.irradiance:g} x "
                                   f"{self.time:g} is beyond any dose")

    @property
    def full_dose(self) -> float:
        """Dose at full gray, mJ/cm²."""
        return float(self.irradiance * self.time)

    def exposure(self, dose: np.ndarray) -> np.ndarray:
        return np.asarray(dose, dtype=np.float64) / self.full_dose

    def dose(self, exposure: np.ndarray) -> np.ndarray:
        return np.asarray(exposure, dtype=np.float64) * self.full_dose
