"""Heights to gray levels and their predicted depth error in one compiled pass, for processes
that have loaded numba already (triangles, or arrays large enough to be stamped by the compiled
kernel): a large canvas then spends its time rasterizing, not in a dozen numpy passes over
every pixel.

:func:`calibrate_window` gives exactly what the numpy path gives (:func:`~graylitho_cad.exposure.
mask.depth_from_heights`, the calibration's ``depth_to_gray``, the tone, ``ForwardModel.predict``
without blur and :meth:`~graylitho_cad.exposure.forward.model.ErrorSums.add`): the same
floating-point
operations pixel by pixel, the same errors, the same sums. It answers None where it does not
apply (numba not loaded, a falling or clipping calibration, a restricted set of linear levels,
a measured gray response), and the caller takes the numpy path.
"""

from __future__ import annotations

import sys

import numpy as np

from .calibration.calibrations import Calibration, FittedCalibration, LinearCalibration, gray_dtype
from .forward import model as forward
from .forward.model import OFF_FRACTION, ErrorSums, ForwardModel
from .levels import LevelSearch
from .mask import Polarity, Tone, depth_from_heights

#: A canvas of fewer pixels takes the numpy path until the compiled pass is loaded in the
#: process (loading it costs more than it saves on a frame or two).
FUSED_PIXELS = 1 << 23


def applies(calibration: Calibration, model: ForwardModel | None, *,
            canvas_pixels: int | None = None, loading: bool = False) -> bool:
    """Whether :func:`calibrate_window` can render with these (numba loaded, or ``loading``: the
    render's heights will load it; a calibration and model it knows; and the compiled pass
    loaded already or a canvas of ``canvas_pixels`` >= :data:`FUSED_PIXELS`)."""
    if ("numba" not in sys.modules and not loading) or model is None or \
            not model.gray_response.is_linear:
        return False
    if f"{__package__}.fused_kernels" not in sys.modules and \
            (canvas_pixels is None or canvas_pixels < FUSED_PIXELS):
        return False
    if calibration.clip or model.calibration is not calibration:
        return False
    if isinstance(calibration, LinearCalibration):
        return calibration.levels is None
    return isinstance(calibration, FittedCalibration) and calibration.direction != "falling" \
        and calibration.level_table()[0].size >= 2


def calibrate_window(heights: np.ndarray, *, max_depth: float, polarity: Polarity,
                     calibration: Calibration, tone: Tone, model: ForwardModel | None,
                     with_depth: bool = False, canvas_pixels: int | None = None):
    """(gray, depth or None, 0 depths clipped, ErrorSums) of a window of heights (µm), or None
    where the compiled pass does not apply (see :func:`applies`; ``canvas_pixels`` is the size
    of the whole canvas the window belongs to)."""
    if not applies(calibration, model, canvas_pixels=canvas_pixels) or \
            polarity not in ("resist", "mold"):
        return None
    assert model is not None  # checked by applies
    from .fused_kernels import calibrate

    heights = np.ascontiguousarray(heights, dtype=np.float64)
    rows, cols = heights.shape
    gray = np.empty((rows, cols), dtype=gray_dtype(calibration.g_max))
    depth = np.empty((rows, cols) if with_depth else (0, 0))
    g_max = calibration.g_max
    if isinstance(calibration, LinearCalibration):
        linear, scale = True, g_max / calibration.max_depth
        table, crowded = np.zeros(1, dtype=np.intp), np.zeros(1, dtype=bool)
        padded, mids, level_gray = np.zeros(1), np.zeros(1), np.zeros(1, dtype=np.int64)
    else:
        level_gray, level_depth = calibration.level_table()
        search = LevelSearch((level_depth[:-1] + level_depth[1:]) / 2)
        if search.table is None:
            return None
        linear, scale = False, search.scale
        table, crowded, padded, mids = search.table, search.crowded, search.padded, search.mids
        level_gray = np.asarray(level_gray, dtype=np.int64)
    developed = np.ascontiguousarray(model.calibration.developed_table()[1], dtype=np.float64)
    top, low, read_max, largest, off, sq = calibrate(
        heights.reshape(-1), max_depth, polarity == "resist", linear, scale, g_max, table,
        crowded, padded, mids, level_gray, tone == "negative", model.tone == "negative",
        developed, OFF_FRACTION * max_depth, gray.reshape(-1), depth.reshape(-1),
        forward.SUM_BLOCK)
    if heights.size:
        # The numpy path's errors, in its order and words (the depth is monotone in the
        # height: its extremes are those of the extreme heights).
        depth_from_heights(np.array([top]), max_depth=max_depth, polarity=polarity)
        calibration._check_reach(depth_from_heights(np.array([low, top]), max_depth=max_depth,
                                                    polarity=polarity))
        model.predict(np.array([read_max if model.tone == "positive" else g_max - read_max]),
                      blur=False)
    score = ErrorSums(max_depth)
    score.add_sums(heights.size, sq=sq, largest=largest, off=off)
    return gray, depth if with_depth else None, 0, score


def load_in_background():
    """Start loading the compiled pass in a thread of its own (numba, and the kernel from its
    cache), for a process that renders again and again (``graylitho watch``): once it is
    loaded, the next renders take it (the same numbers, in one pass instead of a dozen).
    Returns the thread; where numba is missing or broken, the numpy path stays."""
    from ..processors import in_background

    def load() -> None:
        from .fused_kernels import calibrate

        one, none = np.zeros(1), np.zeros(0)
        for dtype in (np.uint8, np.uint16):  # 8-bit and deeper masks
            calibrate(one, 1.0, True, True, 1.0, 255, np.zeros(1, dtype=np.intp),
                      np.zeros(1, dtype=bool), one, one, np.zeros(1, dtype=np.int64), False,
                      False, np.zeros(256), 1.0, np.zeros(1, dtype=dtype), none,
                      forward.SUM_BLOCK)

    return in_background(load, "graylitho-load-compiled")
