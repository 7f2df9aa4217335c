"""Error diffusion in depth: gray levels whose local mean depth matches the design.

Nearest-level quantization leaves a systematic error wherever the design falls between two
achievable depths (a slow ramp becomes visible terraces). Floyd-Steinberg error diffusion chooses,
pixel by pixel, the achievable level of nearest *depth* to the design depth plus the error carried
from the neighbours already quantized, and passes the new error on with the classic weights
7/16 (ahead), 3/16, 5/16, 1/16 (next row). The error is a depth in µm, never a gray difference,
so a non-linear contrast curve is diffused correctly.

Scan order is serpentine: even rows left to right, odd rows right to left (the weights mirror),
which avoids the diagonal "worm" artefacts of a raster scan. The result is deterministic.

Pixels whose design depth is exactly 0 stay gray 0 and swallow the error that reaches them, so
the unexposed background is never speckled. Elsewhere gray 0 (no light) is one of the choices, so
a shallow depth below the first level that removes material comes out as a sparse mix of gray 0
and that level whose mean matches the design.
"""

from __future__ import annotations

import numba
import numpy as np

from .calibration import Calibration, gray_dtype


@numba.njit(cache=True)
def _diffuse(depth, level_depth, serpentine):  # pragma: no cover - compiled
    rows, cols = depth.shape
    index = np.zeros((rows, cols), dtype=np.int64)
    err = np.zeros((2, cols + 2), dtype=np.float64)  # this row and the next, padded by 1
    n = level_depth.shape[0]
    for r in range(rows):
        cur = r % 2
        nxt = 1 - cur
        for k in range(cols + 2):
            err[nxt, k] = 0.0
        reverse = serpentine and (r % 2 == 1)
        step = -1 if reverse else 1
        for i in range(cols):
            c = cols - 1 - i if reverse else i
            d = depth[r, c]
            if d == 0.0:
                index[r, c] = 0
                continue
            want = d + err[cur, c + 1]
            # Nearest level by depth (binary search in the strictly increasing table).
            lo = 0
            hi = n - 1
            if want <= level_depth[0]:
                j = 0
            elif want >= level_depth[n - 1]:
                j = n - 1
            else:
                while hi - lo > 1:
                    mid = (lo + hi) // 2
                    if level_depth[mid] <= want:
                        lo = mid
                    else:
                        hi = mid
                j = hi if want - level_depth[lo] >= level_depth[hi] - want else lo
            index[r, c] = j
            e = want - level_depth[j]
            err[cur, c + 1 + step] += e * (7.0 / 16.0)
            err[nxt, c + 1 - step] += e * (3.0 / 16.0)
            err[nxt, c + 1] += e * (5.0 / 16.0)
            err[nxt, c + 1 + step] += e * (1.0 / 16.0)
    return index


def floyd_steinberg(depth: np.ndarray, calibration: Calibration, *,
                    serpentine: bool = True) -> np.ndarray:
    """Quantize a depth map to gray levels by Floyd-Steinberg error diffusion in depth.

    Parameters
    ----------
    depth : (rows, cols) ndarray of float
        Developed depth, µm, >= 0; row 0 is the top of the image.
    calibration : Calibration
        Supplies the achievable levels and their depths (:meth:`Calibration.level_table`),
        honouring ``levels=N``; depths beyond its reach raise DepthError (or are clipped when the
        calibration was made with ``clip=True``).
    serpentine : bool
        Alternate the scan direction row by row (default); False scans every row left to right.

    Returns
    -------
    (rows, cols) ndarray of uint8 or uint16
        Gray levels, dtype by ``calibration.g_max``. Where ``depth == 0`` exactly, gray 0.

    Examples
    --------
    >>> from graylitho_cad.exposure.calibration import LinearCalibration
    >>> ramp = np.tile(np.linspace(0.0, 1.0, 64), (4, 1))
    >>> gray = floyd_steinberg(ramp, LinearCalibration(10.0, levels=3))
    >>> sorted(set(gray.ravel().tolist()))
    [0, 128]
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"floyd_steinberg takes a 2-D depth map, not {depth.ndim}-D")
    depth = calibration._check_reach(depth)
    gray, level_depth = calibration.level_table()
    index = _diffuse(np.ascontiguousarray(depth), np.ascontiguousarray(level_depth),
                     bool(serpentine))
    return gray[index].astype(gray_dtype(calibration.g_max))
