"""Error diffusion in exposure: gray levels whose local mean *light* matches the design.

Nearest-level quantization leaves a systematic error wherever the design falls between two
achievable levels (a slow ramp becomes visible terraces). Floyd-Steinberg error diffusion chooses,
pixel by pixel, the level whose relative exposure e(g) is nearest to the exposure the design depth
needs (the inverse of the contrast curve, :meth:`ForwardModel.target_exposure`) plus the error
carried from the neighbours already quantized, and passes the new error on with the classic weights
7/16 (ahead), 3/16, 5/16, 1/16 (next row). The error is an exposure: light adds up in the resist
(the projection blurs neighbouring pixels together) and depth does not, so diffusing exposure
keeps the blurred mean depth right even near the exposure threshold, where a curve is most
non-linear and diffusing depth would err by micrometres.

Scan order is serpentine: even rows left to right, odd rows right to left (the weights mirror),
which avoids the diagonal "worm" artefacts of a raster scan. The result is deterministic.

Pixels whose design depth is exactly 0 stay gray 0 and swallow the error that reaches them, so
the unexposed background is never speckled. Every level the machine takes is a choice, including
levels below the threshold that develop nothing alone: their light still adds to the neighbours'.
"""
from __future__ import annotations

import numba
import numpy as np

from ..calibration.calibrations import Calibration
from ..calibration.response import GrayResponse
from ..levels import gray_dtype


@numba.njit(cache=True)
def _diffuse(want_map, zero, level_value, serpentine):  # pragma: no cover - compiled
    rows, cols = want_map.shape
    index = np.zeros((rows, cols), dtype=np.int64)
    err = np.zeros((2, cols + 2), dtype=np.float64)  # this row and the next, padded by 1
    n = level_value.shape[0]
    for r in range(rows):
        cur = r % 2
        nxt = 1 - cur
        for k in range(cols + 2):
            err[nxt, k] = 0.0
        reverse = serpentine and (r % 2 == 1)
        step = -1 if reverse else 1
        for i in range(cols):
            c = cols - 1 - i if reverse else i
            if zero[r, c]:
                index[r, c] = 0
                continue
            want = want_map[r, c] + err[cur, c + 1]
            # Nearest level by exposure (binary search in the strictly increasing table).
            lo = 0
            hi = n - 1
            if want <= level_value[0]:
                j = 0
            elif want >= level_value[n - 1]:
                j = n - 1
            else:
                while hi - lo > 1:
                    mid = (lo + hi) // 2
                    if level_value[mid] <= want:
                        lo = mid
                    else:
                        hi = mid
                j = hi if want - level_value[lo] >= level_value[hi] - want else lo
            index[r, c] = j
            e = want - level_value[j]
            err[cur, c + 1 + step] += e * (7.0 / 16.0)
            err[nxt, c + 1 - step] += e * (3.0 / 16.0)
            err[nxt, c + 1] += e * (5.0 / 16.0)
            err[nxt, c + 1 + step] += e * (1.0 / 16.0)
    return index


def floyd_steinberg(depth: np.ndarray, calibration: Calibration, *,
                    response: GrayResponse | None = None, tone: str = "positive",
                    serpentine: bool = True) -> np.ndarray:
    """Quantize a depth map to gray levels by Floyd-Steinberg error diffusion in exposure.

    Parameters
    ----------
    depth : (rows, cols) ndarray of float
        Developed depth, µm, >= 0; row 0 is the top of the image.
    calibration : Calibration
        Supplies the depth each level develops and the usable levels (honouring ``levels=N``);
        depths beyond its reach raise DepthError (or are clipped when the calibration was made
        with ``clip=True``).
    response : GrayResponse, optional
        The machine's gray response (linear by default).
    tone : positive or negative
        ``negative`` reads the linear curve at 1 − e (the levels come out inverted).
    serpentine : bool
        Alternate the scan direction row by row (default); False scans every row left to right.

    Returns
    -------
    (rows, cols) ndarray of uint8 or uint16
        Gray levels, dtype by ``calibration.g_max``. Where ``depth == 0`` exactly, the level that
        leaves the resist untouched (gray 0 for a positive tone).

    Examples
    --------
    >>> from graylitho_cad.exposure.calibration.calibrations import LinearCalibration
    >>> ramp = np.tile(np.linspace(0.0, 1.0, 64), (4, 1))
    >>> gray = floyd_steinberg(ramp, LinearCalibration(10.0, levels=3))
    >>> sorted(set(gray.ravel().tolist()))
    [0, 128]
    """
    from ..forward.model import ForwardModel

    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"floyd_steinberg takes a 2-D depth map, not {depth.ndim}-D")
    depth = calibration._check_reach(depth)
    model = ForwardModel(calibration, pixel=1.0, response=response, tone=tone)
    gray, value = model.levels()
    want = model.target_exposure(depth)
    untouched = int(np.argmin(np.abs(value - float(model.target_exposure(np.zeros(1))[0]))))
    index = _diffuse(np.ascontiguousarray(want), np.ascontiguousarray(depth == 0.0),
                     np.ascontiguousarray(value), bool(serpentine))
    if untouched:
        index[depth == 0.0] = untouched
    return gray[index].astype(gray_dtype(calibration.g_max))
