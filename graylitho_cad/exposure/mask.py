"""From heights to the mask: polarity (resist or mold), depth checks, depth -> gray, tone,
mirror."""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..errors import DepthError
from .calibration.calibrations import Calibration

Polarity = Literal["resist", "mold"]
Tone = Literal["positive", "negative"]
Mirror = Literal["none", "x", "y"]


def depth_from_heights(heights: np.ndarray, *, max_depth: float,
                       polarity: Polarity = "resist") -> np.ndarray:
    """Developed depth, µm: ``max_depth − h`` for ``resist`` (the model is the resist left),
    ``h`` for ``mold`` (the model is the part cast from the resist).

    Heights above ``max_depth`` are an error; check each shape first with
    :func:`check_heights` to name the one at fault.
    """
    top = float(heights.max()) if heights.size else 0.0
    if top > max_depth * (1 + 1e-9):
        raise DepthError(f"a height of {top:.4g} µm exceeds max_depth={max_depth:g} µm")
    if polarity == "resist":
        depth = np.subtract(max_depth, heights, dtype=np.float64)
    elif polarity == "mold":
        depth = heights.astype(np.float64, copy=True)
    else:
        raise ValueError(f"polarity={polarity!r} must be 'resist' or 'mold'")
    return np.clip(depth, 0.0, max_depth, out=depth)


def check_heights(items, *, max_depth: float) -> None:
    """Refuse any scene item taller than ``max_depth``: its depth would fall outside [0, D]."""
    for item in items:
        top = item.top()
        if top > max_depth * (1 + 1e-9):
            raise DepthError(f"{item.label}: its top at {top:.4g} µm is above "
                             f"max_depth={max_depth:g} µm, so its depth would be negative")


def gray_from_depth(depth: np.ndarray, calibration: Calibration, *, tone: Tone = "positive",
                    dither: str | None = None, response=None) -> np.ndarray:
    """Gray levels of a depth map (µm) through ``calibration``.

    Parameters
    ----------
    depth : (rows, cols) ndarray, µm
    calibration : Calibration
    tone : positive or negative
        ``negative`` inverts the levels (g_max − g) for negative resists.
    dither : None or "floyd-steinberg"
        Error diffusion in exposure instead of nearest-level rounding.
    response : GrayResponse, optional
        The machine's gray response, which error diffusion works through (linear by default).
    """
    if dither is None or dither == "none":
        gray = calibration.depth_to_gray(depth)
    elif dither == "floyd-steinberg":
        from .halftone.dither import floyd_steinberg

        return floyd_steinberg(depth, calibration, response=response, tone=tone)
    else:
        raise ValueError(f"dither={dither!r} must be 'none' or 'floyd-steinberg'")
    if tone == "negative":
        gray = (calibration.g_max - gray.astype(np.int64)).astype(gray.dtype)
    return gray


def mirrored(image: np.ndarray, mirror: Mirror = "none") -> np.ndarray:
    """The image as written: ``x`` mirrors left-right (x -> W − x), ``y`` top-bottom."""
    if mirror == "x":
        return image[:, ::-1]
    if mirror == "y":
        return image[::-1, :]
    return image
