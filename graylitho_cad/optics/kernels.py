"""The compiled passes of the optics: over an angular spectrum the phase rate of its waves, the
transfer to a plane, the field at one point, the axial spectrum binned by k_z and the brightest
pixel of a plane; over an aperture the part of it about a point.

Each kernel takes a band of rows [r0, r1) of the (padded) spectrum, runs in the calling thread
and releases the interpreter's lock, so bands may run in threads of their own; the callers add
the bands' sums in a fixed order, the same on any number of threads.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def phase_rate(spectrum, ky, kx, k, out, r0, r1):  # pragma: no cover (jit)
    """out = k_z − k = −(k_x² + k_y²) / (k + k_z) where the wave propagates (the phase per µm
    after the common exp(i k z), which no intensity sees); the spectrum of the other, evanescent
    waves is set to 0."""
    n1 = spectrum.shape[1]
    k2 = k * k
    for i in range(r0, r1):
        ky2 = ky[i] * ky[i]
        for j in range(n1):
            lateral = ky2 + kx[j] * kx[j]
            if lateral < k2:
                out[i, j] = -lateral / (k + math.sqrt(k2 - lateral))
            else:
                out[i, j] = 0.0
                spectrum[i, j] = 0.0


@numba.njit(cache=True, nogil=True)
def combine(spectrum, cos, sin, out, r0, r1):  # pragma: no cover (jit)
    """out = spectrum (cos + i sin) over rows [r0, r1)."""
    n1 = spectrum.shape[1]
    for i in range(r0, r1):
        for j in range(n1):
            out[i, j] = spectrum[i, j] * complex(cos[i, j], sin[i, j])


@numba.njit(cache=True, nogil=True)
def point(spectrum, rate, z, er, ec, r0, r1):  # pragma: no cover (jit)
    """Σ spectrum exp(i z rate) er[i] ec[j] over rows [r0, r1): the inverse transform at one
    point (er, ec its phase factors along rows and columns), times the number of samples."""
    n1 = spectrum.shape[1]
    total = 0j
    for i in range(r0, r1):
        row = 0j
        for j in range(n1):
            phase = z * rate[i, j]
            row += spectrum[i, j] * ec[j] * complex(math.cos(phase), math.sin(phase))
        total += row * er[i]
    return total


@numba.njit(cache=True, nogil=True)
def axial_bins(spectrum, rate, k, er, ec, dq, out, r0, r1):  # pragma: no cover (jit)
    """Add spectrum er[i] ec[j] of every wave of rows [r0, r1) to ``out`` at its k_z / dq
    (k_z = k + rate), shared linearly between the two neighbouring bins: the field at that
    point is then Σ_b out[b] exp(i b dq z) (to second order in dq z)."""
    n1 = spectrum.shape[1]
    for i in range(r0, r1):
        row = er[i]
        for j in range(n1):
            a = spectrum[i, j]
            if a.real == 0.0 and a.imag == 0.0:
                continue
            b = (k + rate[i, j]) / dq
            lo = int(b)
            f = b - lo
            a = a * ec[j] * row
            out[lo] += (1.0 - f) * a
            out[lo + 1] += f * a


@numba.njit(cache=True, nogil=True)
def brightest(plane, r0, r1):  # pragma: no cover (jit)
    """(largest |plane|², its flat index) over rows [r0, r1); the first of equals."""
    n1 = plane.shape[1]
    best = -1.0
    where = r0 * n1
    for i in range(r0, r1):
        for j in range(n1):
            v = plane[i, j]
            p = v.real * v.real + v.imag * v.imag
            if p > best:
                best = p
                where = i * n1 + j
    return best, where


@numba.njit(cache=True, nogil=True)
def polynomial(coefficients, w):  # pragma: no cover (jit)
    """Σ_b coefficients[b] w^b by Horner's rule (stable for |w| = 1)."""
    total = 0j
    for b in range(len(coefficients) - 1, -1, -1):
        total = total * w + coefficients[b]
    return total


@numba.njit(cache=True, nogil=True)
def region(mask, row, col):  # pragma: no cover (jit)
    """The 4-connected part of ``mask`` holding (row, col), and its bounding box (r0, r1, c0,
    c1); an empty part when mask[row, col] is False."""
    rows, cols = mask.shape
    part = np.zeros((rows, cols), np.bool_)
    if not mask[row, col]:
        return part, 0, 0, 0, 0
    stack = np.empty(rows * cols, np.int64)
    stack[0] = row * cols + col
    part[row, col] = True
    top = 1
    r0, r1, c0, c1 = row, row + 1, col, col + 1
    while top:
        top -= 1
        r, c = divmod(stack[top], cols)
        r0, r1, c0, c1 = min(r0, r), max(r1, r + 1), min(c0, c), max(c1, c + 1)
        for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            nr, nc = r + dr, c + dc
            if 0 <= nr < rows and 0 <= nc < cols and mask[nr, nc] and not part[nr, nc]:
                part[nr, nc] = True
                stack[top] = nr * cols + nc
                top += 1
    return part, r0, r1, c0, c1


@numba.njit(cache=True, nogil=True)
def rebin(bins, factor):  # pragma: no cover (jit)
    """The bins shared linearly into bins ``factor`` times wider (bin b at b / factor)."""
    out = np.zeros(len(bins) // factor + 2, np.complex128)
    for b in range(len(bins)):
        lo = b // factor
        f = (b - lo * factor) / factor
        out[lo] += (1.0 - f) * bins[b]
        out[lo + 1] += f * bins[b]
    return out
