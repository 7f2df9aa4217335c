"""Contrast-curve models: each a small class whose ``fit`` returns a curve you call.

Like numpy's polynomial package (``Polynomial.fit(x, y, deg)`` returns an object ``p`` with
``p(x)``), :meth:`Curve.fit` takes measured :class:`Points` and returns a :class:`Curve`:
``curve(gray)`` is the depth, µm, ``curve.inverse(depth)`` the lowest gray level that develops
it, and ``to_dict``/``from_dict`` are the ``parameters`` of a fitted calibration file.

Every model is monotone non-decreasing in ``g`` whatever the noise:

``pchip``
    Weighted isotonic regression (pool adjacent violators), one knot per pooled block, then a
    monotone piecewise-cubic Hermite interpolant (PCHIP) through the knots and ``(0, 0)``.
``hd``
    Hurter-Driffield, log-linear with a threshold: ``d = depth_per_decade * log10(g / g0)`` for
    ``g > g0``, else 0.
``sigmoid``
    A sigmoid in log dose (Hill form): ``d = amplitude / (1 + (half_gray / g) ** steepness)``.
``poly``
    0 up to a threshold ``g0``, then a degree-4 polynomial in Bernstein form on
    ``[g0, highest measured gray]`` with non-negative, non-decreasing coefficients (non-negative
    least squares, the threshold by a grid search), which makes it monotone.

Gray levels are in the units of the measured curve (0..its ``g_max``).

>>> curve = HurterDriffield(threshold_gray=10.0, depth_per_decade=6.0)
>>> float(curve(np.array([100.0]))[0]), float(curve.inverse(np.array([6.0]))[0])
(6.0, 100.0)
>>> Curve.from_dict("hd", curve.to_dict()) == curve
True
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np
from pydantic import BaseModel, ConfigDict, StrictFloat, StrictInt, ValidationError

from ...errors import CalibrationError, shorten
from ...hints import key_hint

#: Highest polynomial degree a fitted calibration may carry.
MAX_POLY_DEGREE = 32

#: A number as a fitted file gives it (an int stays an int: the sidecar echoes it as written).
Number = StrictInt | StrictFloat


class Points(NamedTuple):
    """Measured points a model is fitted to: gray levels ascending, depths (µm), weights."""

    gray: np.ndarray
    depth: np.ndarray
    weight: np.ndarray


def isotonic(y: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Weighted least-squares non-decreasing fit of ``y`` (pool adjacent violators)."""
    from scipy.optimize import isotonic_regression

    return np.asarray(isotonic_regression(y, weights=weight, increasing=True).x)


class Curve(ABC):
    """A fitted monotone contrast curve: depth, µm, as a function of gray level.

    Subclasses are frozen dataclasses of their parameters, registered in :data:`MODELS` under
    :attr:`name`.
    """

    #: Name of the model (``model:`` of a fitted calibration file).
    name: ClassVar[str] = ""
    #: Fewest points a fit needs.
    min_points: ClassVar[int] = 4
    #: One line on the model (``model_summary:`` of a fitted calibration file).
    summary: ClassVar[str] = ""
    #: The pydantic model of :meth:`to_dict`'s mapping.
    Parameters: ClassVar[type[BaseModel]]

    @classmethod
    @abstractmethod
    def fit(cls, points: Points) -> Curve:
        """The curve of this model that fits ``points`` best (weighted least squares)."""

    @abstractmethod
    def __call__(self, gray: np.ndarray) -> np.ndarray:
        """Depth, µm, at gray levels ``gray`` (floats allowed)."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """The parameters, as a fitted calibration file stores them."""

    @property
    def top_gray(self) -> float:
        """The gray level beyond which the curve is flat (or ``inf``)."""
        return math.inf

    def inverse(self, depth: np.ndarray) -> np.ndarray:
        """The lowest gray level >= 0 that develops at least ``depth`` (µm); NaN for a depth
        the curve never reaches. Bisection on the monotone curve, to 1e-9 gray."""
        d = np.asarray(depth, dtype=np.float64)
        hi_gray = self.top_gray if math.isfinite(self.top_gray) else 1e9
        with np.errstate(all="ignore"):
            reach = float(self(np.array([hi_gray]))[0])
            lo, hi = np.zeros(d.shape), np.full(d.shape, hi_gray)
            for _ in range(200):
                mid = (lo + hi) / 2
                deep = self(mid) >= d
                hi, lo = np.where(deep, mid, hi), np.where(deep, lo, mid)
                if float(np.max(hi - lo, initial=0.0)) < 1e-9:
                    break
        out = np.where(d <= float(self(np.zeros(1))[0]), 0.0, hi)
        return np.where(d <= reach, out, np.nan)

    @classmethod
    def from_dict(cls, model: str, params: Any) -> Curve:
        """The curve of ``model`` with the ``parameters`` a fitted file gives.

        Raises
        ------
        CalibrationError
            For an unknown model or parameters it does not take (the message has no file).
        """
        kind = get_model(model)
        if isinstance(params, dict):
            kind.check_bounds(params)
        try:
            values = kind.Parameters.model_validate(params)
        except ValidationError as error:
            raise CalibrationError(f"parameters of the {kind.name} model are malformed "
                                   f"({_parameter_problem(kind, error)})") from None
        return kind(**dict(values))

    @classmethod
    def check_bounds(cls, params: dict[str, Any]) -> None:
        """Refuse parameters whose size alone would make evaluating the curve costly (none
        by default)."""
        return None


def _parameter_problem(kind: type[Curve], error: ValidationError) -> str:
    first = error.errors()[0]
    key = ".".join(str(p) for p in first["loc"][:1])
    if first["type"] == "extra_forbidden":
        return f"unknown key {key!r}{key_hint(key, kind.Parameters.model_fields)}"
    if first["type"] == "missing":
        return f"the field {key!r} is missing"
    if not first["loc"]:
        return "parameters must be a mapping of names to numbers"
    path = key + "".join(f"[{p}]" for p in first["loc"][1:] if isinstance(p, int))
    what = "a list of numbers" if first["type"] == "list_type" else "a number"
    return f"{path}={shorten(repr(first['input']))} must be {what}"


class _Parameters(BaseModel):
    # Built on first use: a calibration validates the parameters of its one model.
    model_config = ConfigDict(extra="forbid", frozen=True, defer_build=True)


class _PchipParameters(_Parameters):
    gray: list[Number]
    depth_um: list[Number]


@dataclass(frozen=True)
class Pchip(Curve):
    """Monotone PCHIP through knots ``(gray, depth_um)``, flat beyond the outer knots."""

    name: ClassVar[str] = "pchip"
    min_points: ClassVar[int] = 4
    summary: ClassVar[str] = "isotonic regression, then monotone PCHIP through the pooled blocks"
    Parameters: ClassVar[type[BaseModel]] = _PchipParameters

    gray: list[float]
    depth_um: list[float]

    @classmethod
    def fit(cls, points: Points) -> Pchip:
        gray, weight = points.gray, points.weight
        fitted = np.maximum(isotonic(points.depth, weight), 0.0)
        knots_g: list[float] = []
        knots_d: list[float] = []
        start = 0
        for i in range(1, len(fitted) + 1):
            if i == len(fitted) or fitted[i] != fitted[start]:
                w = weight[start:i]
                if fitted[start] <= 0:
                    # Nothing is removed up to the block's last gray: the threshold lies past
                    # it, not at the block's mean (which would start removal far too early).
                    knots_g.append(float(gray[i - 1]))
                else:
                    knots_g.append(float(np.sum(w * gray[start:i]) / np.sum(w)))
                knots_d.append(float(fitted[start]))
                start = i
        if knots_g[0] > 0:
            knots_g.insert(0, 0.0)
            knots_d.insert(0, 0.0)
        return cls(gray=knots_g, depth_um=knots_d)

    @property
    def top_gray(self) -> float:
        return float(self.gray[-1])

    def __call__(self, gray: np.ndarray) -> np.ndarray:
        from scipy.interpolate import PchipInterpolator

        kg = np.asarray(self.gray, dtype=np.float64)
        kd = np.asarray(self.depth_um, dtype=np.float64)
        g = np.clip(np.asarray(gray, dtype=np.float64), kg[0], kg[-1])
        if len(kg) == 1:
            return np.full_like(g, kd[0])
        return PchipInterpolator(kg, kd, extrapolate=False)(g)

    def to_dict(self) -> dict[str, Any]:
        return {"gray": list(self.gray), "depth_um": list(self.depth_um)}


class _HdParameters(_Parameters):
    threshold_gray: Number
    depth_per_decade: Number


@dataclass(frozen=True)
class HurterDriffield(Curve):
    """``d = depth_per_decade * log10(g / threshold_gray)`` above the threshold, else 0."""

    name: ClassVar[str] = "hd"
    min_points: ClassVar[int] = 4
    summary: ClassVar[str] = ("log-linear with threshold: d = depth_per_decade * "
                              "log10(g / threshold_gray)")
    Parameters: ClassVar[type[BaseModel]] = _HdParameters

    threshold_gray: float
    depth_per_decade: float

    @staticmethod
    def _slope(gray, depth, weight, g0):
        x = np.log10(np.maximum(gray / g0, 1.0))
        sxx = np.sum(weight * x * x, axis=-1)
        slope = np.where(sxx > 0, np.sum(weight * x * depth, axis=-1) / np.where(sxx > 0, sxx, 1),
                         0.0)
        slope = np.maximum(slope, 0.0)
        sse = np.sum(weight * (depth - slope[..., None] * x) ** 2, axis=-1)
        return slope, sse

    @classmethod
    def fit(cls, points: Points) -> HurterDriffield:
        from scipy.optimize import minimize_scalar

        gray, depth, weight = points.gray.astype(np.float64), points.depth, points.weight
        hi = float(gray[-1])
        # g0 must leave at least two points above it.
        top = float(gray[-2]) * (1 - 1e-9)
        grid = np.geomspace(max(hi * 1e-3, 1e-3), top, 160)
        _, sse = cls._slope(gray[None, :], depth[None, :], weight[None, :], grid[:, None])
        best = int(np.argmin(sse))
        lo_b, hi_b = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]

        def objective(log_g0):
            return float(cls._slope(gray, depth, weight, 10.0**log_g0)[1])

        res = minimize_scalar(objective, bounds=(math.log10(lo_b), math.log10(hi_b)),
                              method="bounded", options={"xatol": 1e-10})
        g0 = float(10.0**res.x) if res.fun <= sse[best] else float(grid[best])
        slope = float(cls._slope(gray, depth, weight, g0)[0])
        return cls(threshold_gray=g0, depth_per_decade=slope)

    def __call__(self, gray: np.ndarray) -> np.ndarray:
        g = np.asarray(gray, dtype=np.float64)
        with np.errstate(divide="ignore"):
            x = np.log10(np.maximum(g / self.threshold_gray, 1.0))
        return self.depth_per_decade * x

    def inverse(self, depth: np.ndarray) -> np.ndarray:
        d = np.asarray(depth, dtype=np.float64)
        with np.errstate(all="ignore"):
            gray = self.threshold_gray * 10.0 ** (d / self.depth_per_decade)
        return np.where(d <= 0, 0.0, np.where(self.depth_per_decade > 0, gray, np.nan))

    def to_dict(self) -> dict[str, Any]:
        return {"threshold_gray": self.threshold_gray, "depth_per_decade": self.depth_per_decade}


class _SigmoidParameters(_Parameters):
    amplitude: Number
    half_gray: Number
    steepness: Number


@dataclass(frozen=True)
class Sigmoid(Curve):
    """``d = amplitude / (1 + (half_gray / g) ** steepness)`` (Hill form, a sigmoid in log g)."""

    name: ClassVar[str] = "sigmoid"
    min_points: ClassVar[int] = 5
    summary: ClassVar[str] = ("sigmoid in log dose: d = amplitude / (1 + (half_gray / g) ** "
                              "steepness)")
    Parameters: ClassVar[type[BaseModel]] = _SigmoidParameters

    amplitude: float
    half_gray: float
    steepness: float

    #: Most residual evaluations of one start of the fit. A well-posed fit of the three
    #: parameters converges in tens of them (about 110 for a straight line); readings no
    #: sigmoid follows (a level far off the others) keep it wandering in a flat valley, where
    #: each start would otherwise spend 2000, and the cross-validation repeats it for every
    #: held-out level.
    MAX_EVALUATIONS: ClassVar[int] = 400

    @classmethod
    def fit(cls, points: Points) -> Sigmoid:
        from scipy.optimize import least_squares

        g, depth, weight = points.gray.astype(np.float64), points.depth, points.weight
        sw = np.sqrt(weight)
        top = float(np.max(depth))
        iso = isotonic(depth, weight)
        half = float(g[np.searchsorted(iso, iso[-1] / 2)]) if iso[-1] > 0 else float(g[len(g) // 2])
        half = max(half, 1e-3)

        def residual(p):
            amp, g50, k = np.exp(p)
            return sw * (amp / (1.0 + (g50 / np.maximum(g, 1e-12)) ** k) - depth)

        best = None
        for k0 in (1.0, 3.0, 8.0):
            x0 = np.log([max(top, 1e-6) * 1.05, half, k0])
            res = least_squares(residual, x0, method="trf", x_scale=1.0,
                                max_nfev=cls.MAX_EVALUATIONS,
                                bounds=(np.log([1e-6, 1e-6, 0.05]), np.log([1e6, 1e7, 200.0])))
            if best is None or res.cost < best.cost:
                best = res
        assert best is not None
        amp, g50, k = (float(v) for v in np.exp(best.x))
        return cls(amplitude=amp, half_gray=g50, steepness=k)

    def __call__(self, gray: np.ndarray) -> np.ndarray:
        g = np.asarray(gray, dtype=np.float64)
        with np.errstate(divide="ignore", over="ignore"):
            ratio = np.where(g > 0, self.half_gray / np.where(g > 0, g, 1.0), np.inf)
            return self.amplitude / (1.0 + ratio ** self.steepness)

    def inverse(self, depth: np.ndarray) -> np.ndarray:
        d = np.asarray(depth, dtype=np.float64)
        inside = (d > 0) & (d < self.amplitude)
        with np.errstate(all="ignore"):
            gray = self.half_gray * (np.where(inside, d, 1.0)
                                     / (self.amplitude - np.where(inside, d, 0.0))) \
                ** (1.0 / self.steepness)
        return np.where(d <= 0, 0.0, np.where(inside, gray, np.nan))

    def to_dict(self) -> dict[str, Any]:
        return {"amplitude": self.amplitude, "half_gray": self.half_gray,
                "steepness": self.steepness}


class _PolyParameters(_Parameters):
    threshold_gray: Number
    degree: StrictInt
    gray_scale: Number
    coefficients: list[Number]


def _bernstein(t: np.ndarray, n: int) -> np.ndarray:
    from math import comb

    k = np.arange(n + 1)
    coef = np.array([comb(n, j) for j in k], dtype=np.float64)
    return coef * t[:, None] ** k * (1 - t[:, None]) ** (n - k)


@dataclass(frozen=True)
class Poly(Curve):
    """0 up to ``threshold_gray``, then a Bernstein polynomial of ``coefficients`` on
    ``[threshold_gray, gray_scale]``, flat beyond."""

    name: ClassVar[str] = "poly"
    degree_of_fit: ClassVar[int] = 4
    min_points: ClassVar[int] = 7
    summary: ClassVar[str] = ("0 up to threshold_gray, then a degree-4 Bernstein polynomial with "
                              "non-negative, non-decreasing coefficients (non-negative least "
                              "squares)")
    Parameters: ClassVar[type[BaseModel]] = _PolyParameters

    threshold_gray: float
    degree: int
    gray_scale: float
    coefficients: list[float]

    @classmethod
    def check_bounds(cls, params: dict[str, Any]) -> None:
        degree = params.get("degree", 1)
        if isinstance(degree, bool) or not isinstance(degree, int) or \
                not 1 <= degree <= MAX_POLY_DEGREE:
            raise CalibrationError(f"parameters: degree={shorten(repr(degree))} must be a whole "
                                   f"number in 1..{MAX_POLY_DEGREE}")

    @staticmethod
    def _solve(gray, depth, sw, g0, scale, n):
        from scipy.optimize import nnls

        t = np.clip((gray - g0) / (scale - g0), 0.0, 1.0)
        basis = _bernstein(t, n)
        # b_0 = 0 (continuous at the threshold), b_k = c_1 + ... + c_k with c >= 0: the design
        # columns are suffix sums of the basis.
        design = np.cumsum(basis[:, ::-1], axis=1)[:, ::-1][:, 1:]
        c, norm = nnls(design * sw[:, None], depth * sw, maxiter=50 * (n + 1))
        return np.concatenate([[0.0], np.cumsum(c)]), norm

    @classmethod
    def fit(cls, points: Points) -> Poly:
        n = cls.degree_of_fit
        gray, depth = points.gray.astype(np.float64), points.depth
        scale = float(gray[-1])
        sw = np.sqrt(points.weight)
        # The threshold leaves at least degree points above it.
        top = float(gray[-n]) if len(gray) > n else float(gray[0])
        grid = np.concatenate([[0.0], np.linspace(float(gray[0]) * 0.5, top, 120)])
        grid = grid[grid < top] if top > 0 else grid[:1]
        best = None
        for g0 in grid:
            coefficients, norm = cls._solve(gray, depth, sw, g0, scale, n)
            if best is None or norm < best[2] - 1e-12:
                best = (g0, coefficients, norm)
        assert best is not None
        g0, coefficients, _ = best
        return cls(threshold_gray=float(g0), degree=n, gray_scale=scale,
                   coefficients=[float(v) for v in coefficients])

    @property
    def top_gray(self) -> float:
        return float(self.gray_scale)

    def __call__(self, gray: np.ndarray) -> np.ndarray:
        g = np.asarray(gray, dtype=np.float64)
        g0, scale = self.threshold_gray, self.gray_scale
        t = np.clip((g - g0) / (scale - g0), 0.0, 1.0)
        basis = _bernstein(t.ravel(), int(self.degree))
        return (basis @ np.asarray(self.coefficients, dtype=np.float64)).reshape(t.shape)

    def to_dict(self) -> dict[str, Any]:
        return {"threshold_gray": self.threshold_gray, "degree": self.degree,
                "gray_scale": self.gray_scale, "coefficients": list(self.coefficients)}


#: The registry of models, in the order ``auto`` prefers on an exact tie.
MODELS: dict[str, type[Curve]] = {m.name: m for m in (HurterDriffield, Sigmoid, Poly, Pchip)}


def get_model(name: str) -> type[Curve]:
    """The model registered under ``name``; a clear error with suggestions otherwise."""
    if name not in MODELS:
        hint = key_hint(name, MODELS)[2:]
        raise CalibrationError(f"unknown model {name!r} ({hint + ' ' if hint else ''}known: "
                               f"auto, {', '.join(MODELS)})")
    return MODELS[name]
