"""The cost of too few gray levels: a structure whose slope needs more levels than its mask uses.

A calibration's levels are spaced by the depth one gray step develops; where a structure is
shallow against the curve's reach (a 1.3 µm grating on a 25 µm curve), its many designed depths
fall on a few levels. :func:`quantisation_warning` says so when a structure's designed depths
(continuous, or more than its levels) land on fewer than :data:`MIN_LEVELS` lit levels, with
its cost without blur:

- the RMS depth error of the levels against the design over the structure (the bounding box
  of its depths > 0), µm;
- for an optical element (a shape with ``wavelength`` and ``refractive_index``), the share of
  the design's focused or diffracted power the quantised relief keeps,
  ``η = |⟨exp(i Δφ)⟩|²`` with ``Δφ = 2π (n − 1) Δd / λ`` over the structure (the Maréchal
  form: the power that stays in the design's wave).
"""

from __future__ import annotations

import numpy as np

#: Fewer lit levels than this over a structure that needs more is warned about.
MIN_LEVELS = 8
#: Depths closer than this, µm, are one designed depth.
DEPTH_RESOLUTION = 1e-6


def optical_shapes(shapes) -> tuple[float, float] | None:
    """(wavelength, refractive index) of the first shape that states both, or None."""
    for shape in shapes:
        params = getattr(shape, "params", None)
        wavelength = getattr(params, "wavelength", None)
        index = getattr(params, "refractive_index", None)
        if wavelength and index:
            return float(wavelength), float(index)
    return None


def level_depths(calibration) -> np.ndarray:
    """The depth, µm, each level 0..g_max develops without blur (levels above the highest
    measured one develop its depth)."""
    gray, depth = calibration.developed_table()
    table = np.full(int(calibration.g_max) + 1, float(depth[-1]) if depth.size else 0.0)
    table[:depth.size] = depth[:table.size]
    return table


def kept_power(error: np.ndarray, *, wavelength: float, index: float) -> float:
    """``|⟨exp(i 2π (n − 1) error / λ)⟩|²``: the share of power a depth error (µm) keeps in the
    design's wave.

    >>> round(kept_power(np.array([0.0, 0.0]), wavelength=0.633, index=1.5), 6)
    1.0
    >>> # a uniform error over one step of a 4-level staircase of one wave: sinc²(1/4)
    >>> e = (np.arange(4000) / 4000 % 0.25 - 0.125) * 1.266
    >>> round(kept_power(e, wavelength=0.633, index=1.5), 3)
    0.811
    """
    phase = 2 * np.pi * (index - 1.0) * np.asarray(error, dtype=np.float64) / wavelength
    return float(np.abs(np.mean(np.exp(1j * phase))) ** 2)


def quantisation_warning(depth: np.ndarray, gray: np.ndarray, level_depth: np.ndarray, *,
                         optics: tuple[float, float] | None = None,
                         calibration: str = "the calibration") -> str | None:
    """The warning of a structure that uses fewer than :data:`MIN_LEVELS` lit levels where its
    designed depths need more, or None.

    Parameters
    ----------
    depth : (rows, cols) ndarray
        Designed depth, µm.
    gray : (rows, cols) ndarray of int
        The mask's levels on the same grid.
    level_depth : (g_max + 1,) ndarray
        The depth each level develops, µm (no blur).
    optics : (wavelength, index), optional
        For the power an optical element keeps (module doc).
    calibration : str
        The calibration's name, for the message.
    """
    rows, cols = np.nonzero(depth > DEPTH_RESOLUTION)
    if not rows.size:
        return None
    # The structure's bounding box: its steps at depth 0 (a grating's first) are part of it.
    box = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
    designed = np.asarray(depth[box], dtype=np.float64).ravel()
    used = np.asarray(gray[box]).ravel().astype(np.int64)
    levels = np.unique(used)
    lit = levels[levels > 0]
    distinct = np.unique(np.round(designed / DEPTH_RESOLUTION)).size - 1  # besides depth 0
    if lit.size >= MIN_LEVELS or distinct <= lit.size:
        return None
    error = np.asarray(level_depth, dtype=np.float64)[used] - designed
    rms = float(np.sqrt(np.mean(error ** 2)))
    deepest = float(designed.max())
    many = "a continuum of" if distinct > 256 else f"{distinct}"
    message = (f"the structure's {many} designed depths below the top (up to {deepest:.4g} µm) "
               f"fall on only "
               f"{lit.size} lit level{'s' if lit.size != 1 else ''} (gray "
               f"{', '.join(str(int(g)) for g in lit)}) of {calibration}: quantisation alone "
               f"costs {rms:.3g} µm RMS ({rms / deepest:.0%} of its depth)")
    if optics is not None:
        kept = kept_power(error, wavelength=optics[0], index=optics[1])
        message += (f", and keeps about {kept:.0%} of the design's focused or diffracted power "
                    f"(|<exp(i Δφ)>|² at {optics[0] * 1000:.0f} nm, n {optics[1]:g})")
    return message + ("; a calibration with more levels over this depth (a lower dose, a "
                      "shallower curve) or more bits gives it the levels it needs")
