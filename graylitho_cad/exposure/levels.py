"""Gray levels: their dtype, the usable ones, and quantizing depths through a level table.

The exposure stage's shared vocabulary, imported by the contrast-curve fits and the calibrations
alike.
"""

from __future__ import annotations

import numpy as np

from ..errors import CalibrationError

#: Depths, µm, closer than this are the same depth; a level removes material if it develops more.
DEPTH_RESOLUTION = 1e-6

def gray_dtype(g_max: int) -> np.dtype:
    """The smallest unsigned dtype that holds levels 0..g_max (uint8 or uint16)."""
    if g_max <= 255:
        return np.dtype(np.uint8)
    if g_max <= 65535:
        return np.dtype(np.uint16)
    raise CalibrationError(f"g_max={g_max} needs more than 16 bits")


def allowed_levels(g_max: int, levels: int | None) -> np.ndarray:
    """Levels 0..g_max, or with ``levels=N`` the N evenly spaced ``round(k·g_max/(N-1))``.

    >>> allowed_levels(255, 5)
    array([  0,  64, 128, 191, 255])
    """
    if levels is None:
        return np.arange(g_max + 1, dtype=np.int64)
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) \
            or not 2 <= levels <= g_max + 1:
        raise CalibrationError(f"levels={levels!r} must be an integer in 2..{g_max + 1} "
                               f"(g_max={g_max})")
    k = np.arange(levels, dtype=np.float64)
    return np.unique(np.floor(k * g_max / (levels - 1) + 0.5).astype(np.int64))


def distinct_levels(gray: np.ndarray, depth: np.ndarray, *,
                    falling: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Keep (0, 0) and the lowest gray of each distinct depth (depth non-decreasing).

    A level is kept when it develops more than :data:`DEPTH_RESOLUTION` beyond the last level
    kept, so levels below the exposure threshold and levels on a saturated plateau drop out.
    ``falling`` (a negative resist, depth non-increasing): keep level 0 with its depth and then
    the lowest gray of each shallower depth.
    """
    gray = np.asarray(gray, dtype=np.int64)
    depth = np.asarray(depth, dtype=np.float64)
    if falling:
        keep_gray, keep_depth = [int(gray[0])], [float(depth[0])]
        for g, d in zip(gray[1:].tolist(), depth[1:].tolist()):
            if d < keep_depth[-1] - DEPTH_RESOLUTION:
                keep_gray.append(g)
                keep_depth.append(d)
        return np.asarray(keep_gray, dtype=np.int64), np.asarray(keep_depth, dtype=np.float64)
    keep_gray, keep_depth = [0], [0.0]
    last = 0.0
    for g, d in zip(gray.tolist(), depth.tolist()):
        if g > 0 and d > last + DEPTH_RESOLUTION:
            keep_gray.append(g)
            keep_depth.append(d)
            last = d
    return np.asarray(keep_gray, dtype=np.int64), np.asarray(keep_depth, dtype=np.float64)


def nearest_level(depth: np.ndarray, gray: np.ndarray, level_depth: np.ndarray) -> np.ndarray:
    """Quantize depths (µm, >= 0) through a level table from :meth:`Calibration.level_table`.

    Each depth takes the level of nearest developed depth, level 0 (depth 0) included; halves go
    to the deeper level. A depth shallower than half of what the first level that removes
    material develops is closer to the untouched surface and stays at gray 0.

    >>> nearest_level(np.array([0.0, 3.2, 3.3, 7.0]), np.array([0, 36, 73]),
    ...               np.array([0.0, 6.6, 9.0]))
    array([ 0,  0, 36, 36])
    """
    depth = np.asarray(depth, dtype=np.float64)
    if gray.size < 2:
        return np.zeros(depth.shape, dtype=np.int64)
    mids = (level_depth[:-1] + level_depth[1:]) / 2
    index = np.searchsorted(mids, depth, side="right")
    return np.where(depth > 0, gray[index], 0)
