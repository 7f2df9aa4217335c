"""Calibrations: developed depth (µm) <-> gray level.

A calibration is a value object. ``depth_to_gray`` maps a depth map to integer levels,
``gray_to_depth`` maps levels back to the depth they develop. Depth 0 maps to gray 0 (no light).

Two kinds exist:

- :class:`LinearCalibration` (``calibration: linear``): ``g = round(g_max · d / max_depth)``.
- :class:`FittedCalibration`: a fitted, monotone contrast curve (see
  :mod:`graylitho_cad.exposure.calibration.contrast`) inverted exactly through a lookup table of
  every usable
  level.

Both take ``levels=N`` (a machine that only takes N evenly spaced levels
``round(k · g_max / (N - 1))``, k = 0..N-1) and ``clip=True`` (depths beyond the reach are clipped
to it, with a warning that counts them, instead of raising :class:`DepthError`).

:func:`load_calibration` resolves what a recipe's ``calibration:`` names: ``linear``, a name in a
``calibrations/`` folder, a fitted YAML or a raw CSV (fitted on the fly with the ``auto`` model).
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import CalibrationError, DepthError
from ...hints import key_hint
from ..levels import DEPTH_RESOLUTION, allowed_levels, distinct_levels, gray_dtype, nearest_level  # noqa: F401 (re-exported)
from . import contrast

#: The calibrations bundled with the package (graylitho_cad/calibrations).
BUNDLED_DIR = Path(__file__).resolve().parents[2] / "calibrations"

#: File suffixes a calibration name may resolve to, in order of preference.
CALIBRATION_SUFFIXES = (".yaml", ".yml", ".csv")


class Calibration(ABC):
    """Maps developed depth (µm) to gray levels 0..g_max and back."""

    #: Largest gray level the machine takes (255 for 8 bits).
    g_max: int
    #: Number of evenly spaced levels the machine takes, or None for all of 0..g_max.
    levels: int | None = None
    #: Clip depths beyond the reach (with a warning) instead of raising DepthError.
    clip: bool = False

    @property
    @abstractmethod
    def max_reach(self) -> float:
        """Deepest depth, µm, that some gray level develops."""

    @abstractmethod
    def gray_to_depth(self, gray: np.ndarray) -> np.ndarray:
        """Depth, µm, developed by each gray level (float64)."""

    @abstractmethod
    def depth_to_gray(self, depth: np.ndarray) -> np.ndarray:
        """Nearest gray level for each depth (µm); uint8 or uint16 by ``g_max``."""

    @abstractmethod
    def describe(self) -> dict:
        """JSON-ready description for the sidecar: kind, name, parameters and ``sha256``."""

    @property
    def direction(self) -> str:
        """``rising`` (positive resist: more light, deeper) or ``falling`` (negative resist)."""
        return "rising"

    def developed_table(self) -> tuple[np.ndarray, np.ndarray]:
        """(gray, depth) of every level 0..the highest usable one, whatever ``levels`` allows:
        the knots of the continuous curve that the forward model interpolates in exposure."""
        gray = np.arange(self.g_max + 1, dtype=np.int64)
        return gray, self.gray_to_depth(gray)

    def usable_levels(self) -> np.ndarray:
        """Gray levels the machine takes and the calibration may use, ascending (int64)."""
        return allowed_levels(self.g_max, self.levels)

    def level_table(self) -> tuple[np.ndarray, np.ndarray]:
        """The achievable (gray, depth) pairs, depth strictly increasing, starting at (0, 0).

        Of several levels that develop the same depth only the lowest is kept; levels that
        remove no material (below the exposure threshold) are dropped. This is the table that
        nearest-level quantization and dithering choose from.
        """
        gray = self.usable_levels()
        return distinct_levels(gray, self.gray_to_depth(gray))

    def count_beyond_reach(self, depth: np.ndarray) -> int:
        """Number of depths (µm) deeper than :attr:`max_reach`."""
        depth = np.asarray(depth, dtype=np.float64)
        return int(np.count_nonzero(depth > self.max_reach * (1 + 1e-9)))

    def _label(self) -> str:
        return "the calibration"

    def _check_reach(self, depth: np.ndarray) -> np.ndarray:
        """Refuse negative depths; refuse (or with ``clip`` clip and count) depths too deep."""
        if depth.size and float(np.min(depth)) < 0:
            raise DepthError(f"depth {float(np.min(depth)):.4g} µm is negative")
        deepest = float(np.max(depth)) if depth.size else 0.0
        if deepest > self.max_reach * (1 + 1e-9):
            if not self.clip:
                raise DepthError(
                    f"depth {deepest:.4g} µm is beyond what {self._label()} reaches "
                    f"(deepest reachable depth {self.max_reach:.4g} µm)"
                )
            count = self.count_beyond_reach(depth)
            warnings.warn(f"{count} depths beyond the deepest reachable depth "
                          f"{self.max_reach:.4g} µm of {self._label()} were clipped to it "
                          f"(deepest {deepest:.4g} µm)", stacklevel=3)
            return np.minimum(depth, self.max_reach)
        return depth


def _linear_levels(depth, scale, g_max, out):
    """out = clip(floor(depth · scale + 0.5), 0, g_max), in bands that stay in cache."""
    band = 1 << 16
    for k in range(0, depth.shape[0], band):
        level = depth[k:k + band] * scale
        level += 0.5
        np.floor(level, out=level)
        np.clip(level, 0, g_max, out=level)
        out[k:k + band] = level


def _sha256_of(payload: dict) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class LinearCalibration(Calibration):
    """``g = round(g_max · d / max_depth)``, rounding halves up.

    Parameters
    ----------
    max_depth : float, > 0
        Depth, µm, that gray level ``g_max`` develops.
    g_max : int, 1..65535
        Largest gray level, 255 by default.
    levels : int, 2..g_max+1, optional
        Only N evenly spaced levels are usable; each depth takes the level of nearest depth.
    clip : bool
        Clip depths beyond ``max_depth`` (with a warning) instead of raising DepthError.

    >>> LinearCalibration(15.0).depth_to_gray(np.array([0.0, 7.5, 15.0]))
    array([  0, 128, 255], dtype=uint8)
    """

    max_depth: float
    g_max: int = 255
    levels: int | None = None
    clip: bool = False

    def __post_init__(self) -> None:
        if not self.max_depth > 0:
            raise CalibrationError(f"linear calibration: max_depth={self.max_depth} must be > 0")
        if not 1 <= self.g_max <= 65535:
            raise CalibrationError(f"linear calibration: g_max={self.g_max} must be in 1..65535")
        allowed_levels(self.g_max, self.levels)

    @property
    def max_reach(self) -> float:
        return self.max_depth

    def gray_to_depth(self, gray: np.ndarray) -> np.ndarray:
        return np.asarray(gray, dtype=np.float64) * (self.max_depth / self.g_max)

    def depth_to_gray(self, depth: np.ndarray) -> np.ndarray:
        depth = self._check_reach(np.asarray(depth, dtype=np.float64))
        if self.levels is not None:
            gray, level_depth = self.level_table()
            # Halves up, like the unrestricted rule; depth 0 is level 0.
            mids = (level_depth[:-1] + level_depth[1:]) / 2
            index = np.searchsorted(mids, depth, side="right")
            return gray[index].astype(gray_dtype(self.g_max))
        out = np.empty(depth.shape, dtype=gray_dtype(self.g_max))
        _linear_levels(depth.reshape(-1), self.g_max / self.max_depth, self.g_max,
                       out.reshape(-1))
        return out

    def level_table(self) -> tuple[np.ndarray, np.ndarray]:
        gray = self.usable_levels()
        return gray, self.gray_to_depth(gray)

    def _label(self) -> str:
        return f"the linear calibration (max_depth {self.max_depth:.4g} µm)"

    def describe(self) -> dict:
        payload = {"kind": "linear", "name": "linear", "max_depth": self.max_depth,
                   "g_max": self.g_max}
        if self.levels is not None:
            payload["levels"] = self.levels
        if self.clip:
            payload["clip"] = True
        return {**payload, "sha256": _sha256_of(payload)}



class FittedCalibration(Calibration):
    """A fitted contrast curve, inverted exactly through a lookup table.

    Parameters
    ----------
    fit : contrast.CurveFit
        The fitted curve (from :func:`graylitho_cad.exposure.calibration.contrast.fit_curve` or a
        fitted YAML).
    g_max : int, 1..65535, optional
        Largest gray level of the machine the mask is for; the fit's own ``g_max`` by default. A
        different value rescales gray levels as fractions of full scale (a curve measured at
        8 bits drives a 16-bit mask through ``g · fit.g_max / g_max``).
    levels : int, optional
        Only N evenly spaced levels are usable (see :func:`allowed_levels`).
    clip : bool
        Clip depths beyond the reach (warning with their count) instead of raising DepthError.

    Notes
    -----
    Usable levels are 0 and the allowed levels up to the highest measured gray (the curve is not
    extrapolated). ``depth_to_gray`` is the exact nearest-depth inverse over those levels:

    - depth 0 -> gray 0;
    - otherwise the level of nearest developed depth, level 0 (depth 0) included, halves to the
      deeper level: a depth shallower than half of what the first level that removes material
      develops stays at gray 0; of levels that develop the same depth the lowest is used;
    - a depth beyond the deepest reachable one -> :class:`DepthError` naming it (or clipped).
    """

    def __init__(self, fit: contrast.CurveFit, *, g_max: int | None = None,
                 levels: int | None = None, clip: bool = False) -> None:
        self.fit = fit
        self.g_max = int(fit.g_max if g_max is None else g_max)
        if not 1 <= self.g_max <= 65535:
            raise CalibrationError(f"calibration {fit.name!r}: g_max={g_max} must be in 1..65535")
        self.levels = levels
        self.clip = bool(clip)
        self._table, self._gray, self._depth = contrast.level_table(fit, g_max=self.g_max,
                                                                    levels=levels)
        self.top_gray = len(self._table) - 1
        if self._gray.size < 2:
            raise CalibrationError(f"calibration {fit.name!r}: no usable gray level removes "
                                   f"material (levels={levels}, highest measured gray "
                                   f"{fit.measured_gray[1]})")

    @property
    def name(self) -> str:
        return self.fit.name

    @property
    def direction(self) -> str:
        return self.fit.direction

    @property
    def max_reach(self) -> float:
        return float(np.max(self._depth))

    @property
    def min_reach(self) -> float:
        """Shallowest depth, µm, some level develops (0 for a positive resist)."""
        return float(np.min(self._depth))

    @property
    def reach_gray(self) -> int:
        """The lowest level that develops the deepest reachable depth."""
        return int(self._gray[-1])

    @property
    def threshold_gray(self) -> int:
        """The smallest usable level that removes material."""
        return int(self._gray[1])

    def _label(self) -> str:
        return f"calibration {self.name!r}"

    def level_table(self) -> tuple[np.ndarray, np.ndarray]:
        return self._gray.copy(), self._depth.copy()

    def developed_table(self) -> tuple[np.ndarray, np.ndarray]:
        return np.arange(self.top_gray + 1, dtype=np.int64), self._table.copy()

    def gray_to_depth(self, gray: np.ndarray) -> np.ndarray:
        """Depth, µm, of each gray level; levels above the highest measured one are errors."""
        gray = np.asarray(gray)
        if gray.size and (np.min(gray) < 0 or np.max(gray) > self.top_gray):
            bad = int(np.max(gray)) if np.max(gray) > self.top_gray else int(np.min(gray))
            raise CalibrationError(f"gray level {bad} is outside the measured range 0.."
                                   f"{self.top_gray} of {self._label()}")
        return self._table[np.asarray(np.rint(gray), dtype=np.int64)]

    def depth_to_gray(self, depth: np.ndarray) -> np.ndarray:
        depth = self._check_reach(np.asarray(depth, dtype=np.float64))
        if self.direction == "falling":
            depth = self._check_shallow(depth)
            order = np.argsort(self._depth, kind="stable")
            level_depth, gray = self._depth[order], self._gray[order]
            mids = (level_depth[:-1] + level_depth[1:]) / 2
            index = np.searchsorted(mids, depth, side="right")
            return gray[index].astype(gray_dtype(self.g_max))
        return nearest_level(depth, self._gray, self._depth).astype(gray_dtype(self.g_max))

    def _check_shallow(self, depth: np.ndarray) -> np.ndarray:
        """A falling curve keeps some resist at every level: shallower depths are refused (or
        clipped)."""
        shallow = self.min_reach
        if depth.size and float(np.min(depth)) < shallow - 1e-9 * max(shallow, 1.0):
            if not self.clip:
                raise DepthError(f"depth {float(np.min(depth)):.4g} µm is shallower than "
                                 f"{self._label()} develops at any level (shallowest "
                                 f"{shallow:.4g} µm)")
            return np.maximum(depth, shallow)
        return depth

    def describe(self) -> dict:
        payload = {"kind": "fitted", "name": self.name, "model": self.fit.model,
                   **({"direction": "falling", "top_depth": self.fit.top_depth}
                      if self.direction == "falling" else {}),
                   "parameters": self.fit.params, "fit_g_max": self.fit.g_max,
                   "measured_gray": list(self.fit.measured_gray), "g_max": self.g_max,
                   "levels": self.levels, "clip": self.clip,
                   "source_sha256": self.fit.source.get("sha256", ""),
                   "illustrative": bool(self.fit.metadata.get("illustrative", False)),
                   **({"dark_loss_um": self.fit.metadata["dark_loss_um"]}
                      if self.fit.metadata.get("dark_loss_um") else {})}
        return {**payload, "max_reach": self.max_reach, "sha256": _sha256_of(payload)}


def known_calibrations(*, base_dir: str | os.PathLike | None = None) -> list[str]:
    """Names :func:`load_calibration` finds: ``linear`` and the files in the search folders."""
    names = {"linear"}
    for folder in _search_dirs(base_dir)[::2]:  # the calibrations/ folders, not the recipe's
        if folder.is_dir():
            names.update(p.stem for p in folder.iterdir()
                         if p.suffix in CALIBRATION_SUFFIXES and not p.name.endswith(".meta.yaml"))
    return sorted(names)


def _search_dirs(base_dir) -> list[Path]:
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    return [base / "calibrations", base, BUNDLED_DIR]


def resolve_calibration(spec: str, *, base_dir: str | os.PathLike | None = None) -> Path:
    """The file a calibration name or path refers to.

    A spec with a folder or a ``.yaml``/``.yml``/``.csv`` suffix is a path (relative to
    ``base_dir``, the recipe's folder, or the current folder). A bare name is looked up as
    ``NAME.yaml``, ``NAME.yml`` then ``NAME.csv`` in ``base_dir/calibrations``, ``base_dir`` and
    the bundled :data:`BUNDLED_DIR`, in that order.
    """
    path = Path(spec)
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    if path.suffix in CALIBRATION_SUFFIXES or len(path.parts) > 1 or path.is_absolute():
        full = path if path.is_absolute() else base / path
        if full.exists():  # the reader refuses a folder or device with its own sentence
            return full
        raise CalibrationError(f"calibration file {full} does not exist")
    for folder in _search_dirs(base_dir):
        for suffix in CALIBRATION_SUFFIXES:
            candidate = folder / f"{spec}{suffix}"
            if candidate.is_file():
                return candidate
    known = known_calibrations(base_dir=base_dir)
    hint = key_hint(spec, known)[2:]
    hint = f"{hint} " if hint else ""
    raise CalibrationError(f"unknown calibration {spec!r} ({hint}known: {', '.join(known)})")


def load_calibration(spec: str, *, max_depth: float, g_max: int = 255, levels: int | None = None,
                     base_dir: str | os.PathLike | None = None, clip: bool = False,
                     dose=None, response=None) -> Calibration:
    """The calibration a recipe names.

    Parameters
    ----------
    spec : str
        ``linear``; a name in a ``calibrations/`` folder (see :func:`resolve_calibration`); a
        path to a fitted YAML; or a path to a measured CSV, fitted on the fly with ``auto``.
    max_depth : float, > 0
        Designed relief depth D, µm; used by ``linear`` (gray g_max develops D). A fitted curve
        has its own reach and ignores it.
    g_max : int
        Largest gray level of the mask (255 for 8 bits, 65535 for 16).
    levels : int, optional
        Only N evenly spaced levels are usable.
    base_dir : path, optional
        Folder relative paths and names are looked up in first (the recipe's folder).
    clip : bool
        Clip depths beyond the reach (with a warning) instead of raising DepthError.
    dose, response : DoseScale, GrayResponse, optional
        The machine's irradiance and time and gray response, for a measured CSV of dose.
    """
    if spec == "linear":
        return LinearCalibration(max_depth=max_depth, g_max=g_max, levels=levels, clip=clip)
    path = resolve_calibration(spec, base_dir=base_dir)
    if path.suffix == ".csv":
        fit = contrast.fit_curve(contrast.read_curve(path, g_max=g_max, dose=dose,
                                                     response=response), model="auto")
    else:
        fit = contrast.read_fit(path)
    return FittedCalibration(fit, g_max=g_max, levels=levels, clip=clip)
