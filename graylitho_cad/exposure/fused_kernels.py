"""The compiled kernel of :mod:`graylitho_cad.exposure.fused`: heights to gray levels and the
predicted depth error in one pass. Imported only by a process that has loaded numba already."""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _leaf_sum(a, lo, n):  # pragma: no cover (jit)
    """numpy's sum of at most 128 values: eight running sums, combined pairwise."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    end = n - n % 8
    while i < end:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@numba.njit(cache=True, nogil=True)
def pairwise_sum(a, lo, n):  # pragma: no cover (jit)
    """numpy's pairwise sum of ``a[lo:lo + n]`` (``np.add.reduce`` of a contiguous float64
    array: leaves of at most 128 values, each longer run split in two halves whose sums are
    added, left + right), to the last bit; the recursion unrolled on a stack."""
    starts = np.empty(128, dtype=np.int64)
    sizes = np.empty(128, dtype=np.int64)
    joins = np.empty(128, dtype=np.bool_)
    sums = np.empty(128)
    tasks = 1
    starts[0], sizes[0], joins[0] = lo, n, False
    done = 0
    while tasks:
        tasks -= 1
        start, size = starts[tasks], sizes[tasks]
        if joins[tasks]:
            done -= 1
            sums[done - 1] = sums[done - 1] + sums[done]
        elif size <= 128:
            sums[done] = _leaf_sum(a, start, size)
            done += 1
        else:
            half = size // 2
            half -= half % 8
            # Popped in reverse: the left half, the right half, then their sum.
            starts[tasks], sizes[tasks], joins[tasks] = start, size, True
            starts[tasks + 1], sizes[tasks + 1], joins[tasks + 1] = start + half, size - half, \
                False
            starts[tasks + 2], sizes[tasks + 2], joins[tasks + 2] = start, half, False
            tasks += 3
    return sums[0]


@numba.njit(cache=True, nogil=True)
def _calibrate(heights, max_depth, resist, linear, scale, g_max, table, crowded, padded, mids,
               level_gray, mask_negative, model_negative, developed, limit, gray, depth,
               block):  # pragma: no cover (jit)
    """Each pixel as the numpy path computes it, with the same floating-point operations.

    depth = clip(max_depth − h or h, 0, max_depth); the level: ``linear`` clip(floor(depth ·
    scale + 0.5), 0, g_max), else the nearest level through the bucket table of
    :class:`~graylitho_cad.exposure.levels.LevelSearch` (0 where depth <= 0); ``mask_negative``
    writes g_max − level. The predicted depth is ``developed`` at the written level (read back
    through ``model_negative``); |predicted − depth|² is summed as ErrorSums.add sums it (numpy's
    pairwise sum of each ``block`` of pixels in C order, the blocks' sums one after the other).
    ``heights``, ``gray`` and ``depth`` are the window's pixels in C order; ``depth`` is written
    when it has their size. Returns the tallest and lowest heights, the largest level read back,
    the largest |error| (0 at least), the count of errors beyond ``limit`` and the sum of
    squares.
    """
    n = heights.shape[0]
    keep_depth = depth.shape[0] == n
    low = math.inf
    top = -math.inf
    read_max = 0
    largest = 0.0
    off = 0
    last = float(table.shape[0] - 1)
    top_level = developed.shape[0] - 1
    squares = np.empty(block)
    sq = 0.0
    k = 0
    # The last pixel's results: a run of equal heights (the flat ground between shapes) is
    # computed once.
    last_h = math.nan
    d = a = 0.0
    written = read = 0
    for p in range(n):
        h = heights[p]
        if h != last_h:  # always true for NaN
            last_h = h
            top = max(top, h)
            low = min(low, h)
            d = max_depth - h if resist else h
            # np.clip(d, 0, max_depth) as numpy computes it: max then min, NaN kept, -0 -> +0.
            if not math.isnan(d):
                d = d if d > 0.0 else 0.0
                d = d if d < max_depth else max_depth
            if linear:
                t = np.floor(d * scale + 0.5)
                t = t if t > 0.0 else 0.0
                level = int(t if t < g_max else g_max)
            elif d > 0:
                b = d * scale
                b = b if b < last else last
                bucket = int(b)
                index = table[bucket]
                if d >= padded[index]:
                    index += 1
                if crowded[bucket]:
                    lo, hi = 0, mids.shape[0]
                    while lo < hi:
                        mid = (lo + hi) // 2
                        if mids[mid] <= d:
                            lo = mid + 1
                        else:
                            hi = mid
                    index = lo
                level = level_gray[index]
            else:
                level = 0
            written = g_max - level if mask_negative else level
            read = g_max - written if model_negative else written
            read_max = max(read_max, read)
            predicted = developed[read] if 0 <= read <= top_level else 0.0
            a = abs(predicted - d)
            largest = max(largest, a)
        if keep_depth:
            depth[p] = d
        gray[p] = written
        off += a > limit
        squares[k] = a * a
        k += 1
        if k == block:
            sq += 0.0 + pairwise_sum(squares, 0, k)
            k = 0
    if k:
        sq += 0.0 + pairwise_sum(squares, 0, k)
    return top, low, read_max, largest, off, sq


def calibrate(heights, max_depth, resist, linear, scale, g_max, table, crowded, padded, mids,
              level_gray, mask_negative, model_negative, developed, limit, gray, depth,
              block):
    """Run :func:`_calibrate` (the arguments typed as it is compiled for)."""
    return _calibrate(heights, float(max_depth), bool(resist), bool(linear), float(scale),
                      int(g_max), table, crowded, padded, mids, level_gray, bool(mask_negative),
                      bool(model_negative), developed, float(limit), gray, depth, int(block))
