"""The compiled steps of an error-diffused halftone (:mod:`graylitho_cad.exposure.halftone.binary`):
the
mean exposure of each element and the open fraction of each design pixel, both read straight
from the coarser grid they come from instead of from the address grid filled out in memory.

The sums are of at most an element's or a pixel's address units, in double precision, of values
that are float32 (exposures) or 0/1: exact (so in any order the same as numpy's sums over the
filled-out grid) while the exposures' binary exponents span less than 2^25.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _overlaps(units, fine, coarse):  # pragma: no cover (jit)
    """For blocks of ``coarse`` units over blocks of ``fine`` units along an axis of ``units``
    units: for coarse block b, the fine blocks first[b]..first[b] + count[b] − 1 it overlaps,
    each by share[b, k] units."""
    blocks = -(-units // coarse)
    most = coarse // fine + 2
    first = np.empty(blocks, np.int64)
    count = np.empty(blocks, np.int64)
    share = np.zeros((blocks, most), np.int64)
    for b in range(blocks):
        u0, u1 = b * coarse, min((b + 1) * coarse, units)
        f0, f1 = u0 // fine, (u1 - 1) // fine
        first[b], count[b] = f0, f1 - f0 + 1
        for k in range(f1 - f0 + 1):
            f = f0 + k
            share[b, k] = min(u1, (f + 1) * fine) - max(u0, f * fine)
    return first, count, share


@numba.njit(cache=True, nogil=True)
def _block_sums(values, fine, coarse, rows, cols):  # pragma: no cover (jit)
    """Σ of each coarse x coarse block of the address grid (rows x cols units, unit u holding
    values[u // fine]), as float64, and the units in each block."""
    rf, rn, rs = _overlaps(rows, fine, coarse)
    cf, cn, cs = _overlaps(cols, fine, coarse)
    out_r, out_c = len(rf), len(cf)
    strip = np.zeros((out_r, values.shape[1]), np.float64)
    for i in range(out_r):
        for k in range(rn[i]):
            weight = np.float64(rs[i, k])
            src = values[rf[i] + k]
            for q in range(values.shape[1]):
                strip[i, q] += weight * np.float64(src[q])
    out = np.zeros((out_r, out_c), np.float64)
    units = np.empty((out_r, out_c), np.int64)
    for i in range(out_r):
        for j in range(out_c):
            total = 0.0
            n = 0
            for k in range(cn[j]):
                total += np.float64(cs[j, k]) * strip[i, cf[j] + k]
                n += cs[j, k]
            out[i, j] = total
            m = 0
            for k in range(rn[i]):
                m += rs[i, k]
            units[i, j] = n * m
    return out, units


@numba.njit(cache=True, nogil=True)
def element_means(exposure, per_pixel, per_cell, rows, cols):  # pragma: no cover (jit)
    """Mean of each per_cell x per_cell block of the address grid (rows x cols units, unit u
    holding exposure[u // per_pixel]), from the top-left; partial blocks at the right and bottom
    edges averaged over their part."""
    sums, units = _block_sums(exposure, per_pixel, per_cell, rows, cols)
    return sums / units


@numba.njit(cache=True, nogil=True)
def pixel_fill(index, per_cell, per_pixel, rows, cols):  # pragma: no cover (jit)
    """Open fraction of each per_pixel x per_pixel block of the address grid (rows x cols units,
    unit u open where index[u // per_cell] is 1)."""
    sums, units = _block_sums(index, per_cell, per_pixel, rows, cols)
    return sums / units
