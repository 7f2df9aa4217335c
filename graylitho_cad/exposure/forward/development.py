"""Development that is not local: a Mack rate and a development front marching through the resist.

The forward model d̂ = f(K ⊛ e) develops each pixel alone. Real development is a front that
moves at the local rate in every direction, so resist beside a fast-developing region is eaten
sideways, and a lens develops deeper than its pixels alone would. This model:

1. the inhibitor left by the exposure (Dill): m = exp(−C · e · exp(−α z)), e the (blurred)
   relative exposure of the pixel, 0..1, C the bleaching of a full exposure (Dill's C times the
   full dose), α the absorption of the resist, 1/µm (0: the light reaches every depth alike);
2. the development rate (Mack)::

       R(m) = r_max · (a + 1) (1 − m)ⁿ / (a + (1 − m)ⁿ) + r_min,
       a = (n + 1) / (n − 1) · (1 − m_th)ⁿ

   r_max and r_min in µm/s, n > 1 the selectivity, m_th the threshold inhibitor level;
3. the front: the arrival time T of the developer solves |∇T| = 1 / R from the resist's top,
   by fast marching of second order (:mod:`graylitho_cad.exposure.forward.fast_marching`) on a grid
   of
   pixel x pixel x dz; the developed depth of a pixel is the depth where T reaches the
   development time t (the whole thickness where it passes).

With uniform exposure and α = 0 the front is flat and the depth is R · t (at most the
thickness), which is also the local depth :meth:`MackDevelopment.local_depth` gives for any
exposure: the chip's levels (exposure of each, depth measured) fit r_max, r_min, n and m_th
through :func:`fit_mack`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ...errors import CalibrationError

if TYPE_CHECKING:
    from .model import ForwardModel

#: Most nodes of a development grid (a 1920 x 1080 frame at 16 depth steps is 3.3·10⁷).
MAX_NODES = 60_000_000


@dataclass(frozen=True)
class MackDevelopment:
    """A Mack development model (see the module doc); lengths in µm, times in s.

    Parameters
    ----------
    r_max : float, > 0
        Rate of fully bleached resist, µm/s.
    r_min : float, >= 0
        Rate of unexposed resist (the dark loss over the time), µm/s.
    n : float, > 1
        Selectivity of the developer.
    m_th : float, 0 <= m_th < 1
        Threshold inhibitor level.
    bleach : float, > 0
        C · dose of a full exposure (e = 1): m = exp(−bleach · e).
    time : float, > 0
        Development time, s.
    thickness : float, > 0
        Resist thickness, µm.
    absorption : float, >= 0
        α, 1/µm: the exposure at depth z is e · exp(−α z).
    """

    r_max: float
    r_min: float
    n: float
    m_th: float
    bleach: float
    time: float
    thickness: float
    absorption: float = 0.0
    kind = "mack"

    def __post_init__(self) -> None:
        rules = (("r_max", self.r_max > 0, "> 0 µm/s"), ("r_min", self.r_min >= 0, ">= 0 µm/s"),
                 ("n", self.n > 1, "> 1"), ("m_th", 0 <= self.m_th < 1, "in [0, 1)"),
                 ("bleach", self.bleach > 0, "> 0"), ("time", self.time > 0, "> 0 s"),
                 ("thickness", self.thickness > 0, "> 0 µm"),
                 ("absorption", self.absorption >= 0, ">= 0 1/µm"))
        for name, ok, rule in rules:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and ok):
                raise CalibrationError(f"development: {name}={value!r} must be {rule}")

    @classmethod
    def from_dict(cls, values: dict, *, where: str = "development") -> MackDevelopment:
        """From ``{kind: mack, r_max, r_min, n, m_th, bleach, time, thickness[, absorption]}``."""
        values = dict(values)
        kind = values.pop("kind", "mack")
        if kind != "mack":
            raise CalibrationError(f"{where}: kind={kind!r} is not a development model (mack)")
        names = {"r_max", "r_min", "n", "m_th", "bleach", "time", "thickness", "absorption"}
        unknown = sorted(set(values) - names)
        if unknown:
            raise CalibrationError(f"{where}: unknown key {unknown[0]!r} (known: kind, "
                                   f"{', '.join(sorted(names))})")
        missing = sorted(names - {"absorption"} - set(values))
        if missing:
            raise CalibrationError(f"{where}: {missing[0]!r} is missing")
        return cls(**values)

    def inhibitor(self, exposure: np.ndarray, depth: np.ndarray | float = 0.0) -> np.ndarray:
        """m = exp(−bleach · e · exp(−α z))."""
        e = np.asarray(exposure, dtype=np.float64)
        return np.exp(-self.bleach * e * np.exp(-self.absorption * np.asarray(depth)))

    def rate(self, m: np.ndarray) -> np.ndarray:
        """Mack's rate R(m), µm/s."""
        a = (self.n + 1) / (self.n - 1) * (1 - self.m_th) ** self.n
        u = (1 - np.asarray(m, dtype=np.float64)) ** self.n
        return self.r_max * (a + 1) * u / (a + u) + self.r_min

    def local_depth(self, exposure: np.ndarray) -> np.ndarray:
        """The depth each pixel develops alone (a flat front: no lateral development), µm.

        With α = 0, min(R · t, thickness); else t = ∫₀ᵈ dz / R(z) solved for d on 256 steps.
        """
        e = np.asarray(exposure, dtype=np.float64)
        if self.absorption == 0:
            return np.minimum(self.rate(self.inhibitor(e)) * self.time, self.thickness)
        z = np.linspace(0.0, self.thickness, 257)
        flat = e.reshape(-1)
        slow = 1.0 / self.rate(self.inhibitor(flat[:, None], z[None, :]))
        steps = (slow[:, 1:] + slow[:, :-1]) / 2 * (z[1] - z[0])
        times = np.concatenate([np.zeros((flat.size, 1)), np.cumsum(steps, axis=1)], axis=1)
        out = np.full(flat.size, float(self.thickness))
        for i, row in enumerate(times):
            if row[-1] > self.time:
                out[i] = np.interp(self.time, row, z)
        return out.reshape(e.shape)

    def develop(self, exposure: np.ndarray, pixel: float, *, dz: float | None = None
                ) -> np.ndarray:
        """The depth the front reaches in each pixel after the development time, µm.

        Parameters
        ----------
        exposure : (rows, cols) array, 0..1
            Relative exposure the resist receives (after the PSF).
        pixel : float, > 0
            Pixel size, µm.
        dz : float, > 0
            Depth step of the grid, µm; default thickness / 16.
        """
        e = np.asarray(exposure, dtype=np.float64)
        if e.ndim != 2 or not np.all(np.isfinite(e)):
            raise CalibrationError("development: the exposure must be a 2-D array of finite "
                                   "values")
        if not pixel > 0:
            raise CalibrationError(f"development: pixel={pixel} must be > 0 µm")
        dz = self.thickness / 16 if dz is None else float(dz)
        if not dz > 0:
            raise CalibrationError(f"development: dz={dz} must be > 0 µm")
        nz = int(math.ceil(self.thickness / dz)) + 1
        if nz * e.size > MAX_NODES:
            raise CalibrationError(f"development: {nz} depth steps over {e.shape[1]} x "
                                   f"{e.shape[0]} pixels exceed {MAX_NODES:,} grid nodes; give "
                                   f"a larger dz")
        # Node k is at depth (k − ½) dz: node 0 sits above the top, whose zero contour is z = 0.
        z = (np.arange(nz + 1) - 0.5) * dz
        speed = self.rate(self.inhibitor(e[None, :, :], np.maximum(z, 0.0)[:, None, None]))
        phi = np.broadcast_to(z[:, None, None], speed.shape)
        # Imported here: numba compiles (or loads) the marcher only when a front is marched.
        from .fast_marching import travel_time

        # Node 0, above the top, gets a negative time: before the developer arrives.
        arrival = travel_time(phi, speed, (dz, pixel, pixel), order=2)
        return _front_depth(arrival, z, self.time, self.thickness)


def predict_developed(model: ForwardModel, gray: np.ndarray, development: MackDevelopment, *,
                      dz: float | None = None) -> np.ndarray:
    """The depth a mask develops by the front: the forward model's exposure of each level,
    blurred by its PSF, developed by ``development`` instead of the contrast curve, µm."""
    if model.tone != "positive":
        raise CalibrationError("development: the mack model is of a positive resist (light "
                               "removes it); this forward model is negative")
    exposure = model.blur(model.exposure(np.asarray(gray)))
    return development.develop(exposure, model.pixel, dz=dz)


def _front_depth(arrival: np.ndarray, z: np.ndarray, time: float, thickness: float
                 ) -> np.ndarray:
    """Per column, the depth where the arrival time crosses ``time`` (linear between nodes)."""
    passed = arrival <= time
    # The first node the developer has not reached, per column (nz + 1 where it reached all).
    first = np.where(passed.all(axis=0), arrival.shape[0], np.argmin(passed, axis=0))
    k = np.clip(first, 1, arrival.shape[0] - 1)
    rows, cols = np.indices(k.shape)
    t0, t1 = arrival[k - 1, rows, cols], arrival[k, rows, cols]
    frac = np.clip((time - t0) / np.maximum(t1 - t0, 1e-300), 0.0, 1.0)
    depth = z[k - 1] + frac * (z[k] - z[k - 1])
    depth = np.where(first >= arrival.shape[0], thickness, depth)
    return np.clip(depth, 0.0, thickness)


def fit_mack(exposure: np.ndarray, depth: np.ndarray, *, bleach: float, time: float,
             thickness: float, absorption: float = 0.0) -> MackDevelopment:
    """r_max, r_min, n and m_th fitted to a chip's levels by the local model (least squares).

    ``exposure`` are the levels' relative exposures (0..1) and ``depth`` their measured depths
    (µm, below ``thickness``: a cleared level says nothing of the rate); ``bleach``, ``time``,
    ``thickness`` and ``absorption`` are known from the process.
    """
    from scipy.optimize import least_squares

    e = np.asarray(exposure, dtype=np.float64)
    d = np.asarray(depth, dtype=np.float64)
    if e.shape != d.shape or e.size < 4:
        raise CalibrationError("development: fit_mack needs at least 4 levels, one depth each")

    def model(q: np.ndarray) -> MackDevelopment:
        r_max, r_min, n, m_th = math.exp(q[0]), math.exp(q[1]), 1 + math.exp(q[2]), \
            1 / (1 + math.exp(-q[3]))
        return MackDevelopment(r_max=r_max, r_min=r_min, n=n, m_th=m_th, bleach=bleach,
                               time=time, thickness=thickness, absorption=absorption)

    def residual(q: np.ndarray) -> np.ndarray:
        return model(q).local_depth(e) - d

    r_guess = max(float(d.max()), 1e-6) / time
    start = np.array([math.log(r_guess), math.log(max(float(d.min()), 1e-6) / time + 1e-9),
                      math.log(3.0), 0.0])
    found = least_squares(residual, start, method="lm", x_scale=1.0, max_nfev=4000)
    return model(found.x)
