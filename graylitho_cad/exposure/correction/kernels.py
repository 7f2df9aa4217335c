"""The compiled steps of :mod:`graylitho_cad.exposure.correction.correct`: the objective f(K ⊛ x) −
d and
its gradient in one pass (a separable, symmetric kernel: Gaussians and sums of them), and the
vector work of the projected L-BFGS iteration. Imported only by the correction.

Each kernel runs in the calling thread and releases the interpreter's lock (windows that share
no light may be optimised in threads of their own); every sum is taken in a fixed order (eight
running sums over each chunk, the chunks' sums added in order), the same on every run.
"""

from __future__ import annotations

import numba
import numpy as np

#: Values summed per block (a fixed partition: the same sums on any number of threads).
BLOCK = 4096


@numba.njit(cache=True, nogil=True, inline="always")
def _block_dot(a, b, lo, hi):  # pragma: no cover (jit)
    """Σ a[i] b[i] over lo <= i < hi, eight running sums then combined pairwise."""
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
    i = lo
    end = lo + (hi - lo) // 8 * 8
    while i < end:
        s0 += a[i] * b[i]
        s1 += a[i + 1] * b[i + 1]
        s2 += a[i + 2] * b[i + 2]
        s3 += a[i + 3] * b[i + 3]
        s4 += a[i + 4] * b[i + 4]
        s5 += a[i + 5] * b[i + 5]
        s6 += a[i + 6] * b[i + 6]
        s7 += a[i + 7] * b[i + 7]
        i += 8
    while i < hi:
        s0 += a[i] * b[i]
        i += 1
    return ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))


@numba.njit(cache=True, nogil=True)
def dot(a, b):  # pragma: no cover (jit)
    """a · b, by fixed blocks (see the module doc)."""
    n = a.size
    blocks = (n + BLOCK - 1) // BLOCK
    part = np.empty(blocks)
    for k in range(blocks):
        part[k] = _block_dot(a, b, k * BLOCK, min(n, (k + 1) * BLOCK))
    total = 0.0
    for k in range(blocks):
        total += part[k]
    return total


@numba.njit(cache=True, nogil=True)
def _blur_along_rows(src, taps, tmp, i0, i1, j0, j1):  # pragma: no cover (jit)
    """tmp[i, j] = Σ_t taps[t] src[i, j + t − r] for i0 <= i < i1, j0 <= j < j1, src 0 outside
    its columns; ``taps`` symmetric (the pairs j ± t are added first).

    Row by row over contiguous values (the row copied into a buffer padded with the zeros
    beyond its ends): each tap is one pass over the row that the compiler vectorises, twice
    as fast as blurring eight rows side by side in a transposed buffer, with the same sums
    in the same order."""
    cols = src.shape[1]
    r = (taps.size - 1) // 2
    width = j1 - j0
    line = np.zeros(width + 2 * r)
    acc = np.empty(width)
    lo, hi = max(0, j0 - r), min(cols, j1 + r)
    centre = taps[r]
    for i in range(i0, i1):
        row = src[i]
        for j in range(lo, hi):
            line[j - j0 + r] = row[j]
        for c in range(width):
            acc[c] = centre * line[c + r]
        for t in range(r):
            k = taps[t]
            left = line[t:t + width]
            right = line[2 * r - t:2 * r - t + width]
            for c in range(width):
                acc[c] += k * (left[c] + right[c])
        target = tmp[i]
        for c in range(width):
            target[j0 + c] = acc[c]


@numba.njit(cache=True, nogil=True)
def blur(src, kernels, weights, tmp, out, i0, i1, j0, j1):  # pragma: no cover (jit)
    """out = Σ_t w_t (k_t ⊗ k_t) ⊛ src over rows i0:i1 and columns j0:j1 (the exposure 0
    outside src), each ``k_t`` (a row of ``kernels``) symmetric; ``tmp`` a scratch array of
    src's shape. Each value is that of the blur of the whole array."""
    rows = src.shape[0]
    terms, side = kernels.shape
    r = (side - 1) // 2
    width = j1 - j0
    for t in range(terms):
        taps = kernels[t]
        w = weights[t]
        _blur_along_rows(src, taps, tmp, max(0, i0 - r), min(rows, i1 + r), j0, j1)
        centre = taps[r]
        for i in range(i0, i1):
            acc = np.empty(width)
            line = tmp[i, j0:j1]
            for c in range(width):
                acc[c] = centre * line[c]
            for j in range(r):
                a, b = i - r + j, i + r - j
                k = taps[j]
                if a >= 0 and b < rows:
                    la, lb = tmp[a, j0:j1], tmp[b, j0:j1]
                    for c in range(width):
                        acc[c] += k * (la[c] + lb[c])
                elif a >= 0:
                    la = tmp[a, j0:j1]
                    for c in range(width):
                        acc[c] += k * la[c]
                elif b < rows:
                    lb = tmp[b, j0:j1]
                    for c in range(width):
                        acc[c] += k * lb[c]
            target = out[i, j0:j1]
            if terms == 1:
                for c in range(width):
                    target[c] = acc[c]
            elif t == 0:
                for c in range(width):
                    target[c] = w * acc[c]
            else:
                for c in range(width):
                    target[c] += w * acc[c]


@numba.njit(cache=True, nogil=True)
def _residual(blurred, design, knots, depths, slopes, even, inverse_step, negative, scale,
              out, sums, i0, i1, j0, j1):  # pragma: no cover (jit)
    """out = scale (f(b) − d) f'(b) for each pixel of rows i0:i1, columns j0:j1, and sums[i]
    the squared error (f(b) − d)² of row i there."""
    last = slopes.size - 1
    e0, e1 = knots[0], knots[-1]
    for i in range(i0, i1):
        s0 = s1 = s2 = s3 = 0.0
        for c in range(j0, j1):
            b = blurred[i, c]
            x = 1.0 - b if negative else b
            if even:
                j = int((x - e0) * inverse_step)
            else:
                j = np.searchsorted(knots, x, side="right") - 1
            j = min(max(j, 0), last)
            if x <= e0:
                depth = depths[0]
            elif x >= e1:
                depth = depths[-1]
            else:
                depth = slopes[j] * (x - knots[j]) + depths[j]
            slope = slopes[j] if e0 <= x <= e1 else 0.0
            if negative:
                slope = -slope
            res = depth - design[i, c]
            sq = res * res
            if c % 4 == 0:
                s0 += sq
            elif c % 4 == 1:
                s1 += sq
            elif c % 4 == 2:
                s2 += sq
            else:
                s3 += sq
            out[i, c] = res * slope * scale
        sums[i] = (s0 + s1) + (s2 + s3)


@numba.njit(cache=True, nogil=True)
def squared_error_outside(exposure, design, kernels, weights, knots, depths, slopes, even,
                          inverse_step, negative, blurred, tmp, residual, sums,
                          box):  # pragma: no cover (jit)
    """Σ (f(K ⊛ e) − d)² over the window's pixels outside ``box`` (rows box[0]:box[1],
    columns box[2]:box[3]): the part of the error that the pixels within reach of the free
    ones leave unchanged."""
    rows, cols = design.shape
    f0, f1, g0, g1 = box[0], box[1], box[2], box[3]
    blur(exposure, kernels, weights, tmp, blurred, 0, rows, 0, cols)
    total = 0.0
    for i0, i1, j0, j1 in ((0, f0, 0, cols), (f0, f1, 0, g0), (f0, f1, g1, cols),
                           (f1, rows, 0, cols)):
        _residual(blurred, design, knots, depths, slopes, even, inverse_step, negative, 0.0,
                  residual, sums, i0, i1, j0, j1)
        for i in range(i0, i1):
            total += sums[i]
    return total


@numba.njit(cache=True, nogil=True)
def scatter(x, index, exposure):  # pragma: no cover (jit)
    """The free pixels (``index``, flat) of the window's exposure set to ``x``."""
    flat = exposure.reshape(-1)
    for k in range(index.size):
        flat[index[k]] = x[k]


@numba.njit(cache=True, nogil=True)
def forward(exposure, design, kernels, weights, knots, depths, slopes, even, inverse_step,
            negative, blurred, tmp, residual, sums, box, i0, i1):  # pragma: no cover (jit)
    """Rows i0:i1 (within ``box``) of the blurred exposure, then of the residual
    2/n (f(b) − d) f'(b) and the squared error of each row (``sums``)."""
    blur(exposure, kernels, weights, tmp, blurred, i0, i1, box[2], box[3])
    _residual(blurred, design, knots, depths, slopes, even, inverse_step, negative,
              2.0 / design.size, residual, sums, i0, i1, box[2], box[3])


@numba.njit(cache=True, nogil=True)
def adjoint(residual, kernels, weights, tmp, back, free_box, i0, i1, index, k0, k1,
            grad):  # pragma: no cover (jit)
    """Rows i0:i1 (within ``free_box``) of the adjoint blur of the residual, and the gradient
    of the free pixels k0:k1 (those of these rows)."""
    blur(residual, kernels, weights, tmp, back, i0, i1, free_box[2], free_box[3])
    flat = back.reshape(-1)
    for k in range(k0, k1):
        grad[k] = flat[index[k]]


@numba.njit(cache=True, nogil=True)
def mean_error(sums, i0, i1, outside, n):  # pragma: no cover (jit)
    """(outside + Σ sums[i0:i1]) / n, added in order."""
    total = outside
    for i in range(i0, i1):
        total += sums[i]
    return total / n


@numba.njit(cache=True, nogil=True)
def evaluate(x, index, exposure, design, kernels, weights, knots, depths, slopes, even,
             inverse_step, negative, blurred, tmp, residual, back, sums, grad, box, free_box,
             outside):  # pragma: no cover (jit)
    """The mean squared depth error of the window with its free pixels (``index``, flat) at
    ``x``; their gradient is written to ``grad``. ``exposure`` (the window's, held pixels
    included) is updated in place; the others are scratch arrays of the window's shape
    (``sums`` one value a row).

    Only the pixels within reach of the free ones (``box``, rows box[0]:box[1], columns
    box[2]:box[3]) are blurred, developed and compared, their error added to ``outside``
    (:func:`squared_error_outside`); the adjoint blur only over ``free_box``, the free
    pixels' bounding box. (The same as :func:`forward` and :func:`adjoint` over bands of
    rows.)"""
    scatter(x, index, exposure)
    forward(exposure, design, kernels, weights, knots, depths, slopes, even, inverse_step,
            negative, blurred, tmp, residual, sums, box, box[0], box[1])
    adjoint(residual, kernels, weights, tmp, back, free_box, free_box[0], free_box[1], index,
            0, index.size, grad)
    return mean_error(sums, box[0], box[1], outside, design.size)


#: Values updated at once before their products are summed (in the first level cache).
CHUNK = 512


@numba.njit(cache=True, nogil=True, fastmath={"nnan", "ninf", "reassoc", "nsz"})
def _largest(a, lo, hi):  # pragma: no cover (jit)
    """max(a[lo:hi], 0) (a maximum is the same in any order)."""
    top = 0.0
    for i in range(lo, hi):
        top = max(top, a[i])
    return top


@numba.njit(cache=True, nogil=True)
def held_gradient(x, grad, lo, hi, direction, held):  # pragma: no cover (jit)
    """The gradient with the pixels held at a bound zeroed (``held`` marks them: at a bound
    that the gradient pushes against) into ``direction``; returns the largest projected
    step |clip(x − g) − x|."""
    n = x.size
    step = np.empty(CHUNK)
    top = 0.0
    for start in range(0, n, CHUNK):
        stop = min(n, start + CHUNK)
        for i in range(start, stop):
            g = grad[i]
            xi = x[i]
            step[i - start] = abs(min(max(xi - g, lo), hi) - xi)
            h = (xi <= lo and g > 0) or (xi >= hi and g < 0)
            held[i] = h
            direction[i] = 0.0 if h else g
        top = max(top, _largest(step, 0, stop - start))
    return top


@numba.njit(cache=True, nogil=True)
def _update_dot(direction, a, y, scale, s):  # pragma: no cover (jit)
    """direction = (direction + a y) scale, then returns s · direction, by chunks."""
    n = direction.size
    total = 0.0
    for start in range(0, n, CHUNK):
        stop = min(n, start + CHUNK)
        for i in range(start, stop):
            direction[i] = (direction[i] + a * y[i]) * scale
        total += _block_dot(s, direction, start, stop)
    return total


@numba.njit(cache=True, nogil=True)
def _final(direction, a, s, held, grad):  # pragma: no cover (jit)
    """direction = −(direction + a s), 0 where held; returns direction · grad."""
    n = direction.size
    total = 0.0
    for start in range(0, n, CHUNK):
        stop = min(n, start + CHUNK)
        for i in range(start, stop):
            direction[i] = 0.0 if held[i] else -(direction[i] + a * s[i])
        total += _block_dot(grad, direction, start, stop)
    return total


@numba.njit(cache=True, nogil=True)
def _serial_dot(a, b):  # pragma: no cover (jit)
    total = 0.0
    for start in range(0, a.size, CHUNK):
        total += _block_dot(a, b, start, min(a.size, start + CHUNK))
    return total


@numba.njit(cache=True, nogil=True)
def direction_from(direction, held, grad, steps, changes, rho, squares, pairs, first_scale,
                   alphas):  # pragma: no cover (jit)
    """The L-BFGS direction −H g (two-loop recursion over the remembered ``pairs``, slots of
    ``steps`` / ``changes`` oldest first; the initial H scaled by s·y / y·y of the newest,
    ``1 / rho`` and ``squares``),
    0 on the ``held`` pixels; with no pairs, −g scaled by ``first_scale``. ``direction``
    holds the gradient with the held pixels zeroed on entry and the direction on return.
    Returns direction · grad.

    Each pass over the vectors applies one update and takes the product the next one needs
    (by chunks of :data:`CHUNK`, each summed in eight running sums: the same on every run)."""
    m = pairs.size
    if m == 0:
        return _final_scaled(direction, first_scale, grad)
    # Backward: a_k = rho_k s_k · d; d -= a_k y_k, newest first.
    alphas[m - 1] = rho[pairs[m - 1]] * _serial_dot(steps[pairs[m - 1]], direction)
    for j in range(m - 2, -1, -1):
        alphas[j] = rho[pairs[j]] * _update_dot(direction, -alphas[j + 1],
                                                 changes[pairs[j + 1]], 1.0, steps[pairs[j]])
    # d = gamma (d - a_0 y_0), gamma = s·y / y·y of the newest pair; then b_0 = rho_0 y_0 · d.
    gamma = 1.0 / (rho[pairs[m - 1]] * squares[pairs[m - 1]])
    y = changes[pairs[0]]
    b = rho[pairs[0]] * _update_dot(direction, -alphas[0], y, gamma, y)
    # Forward: d += (a_k - b_k) s_k, oldest first, with b_{k+1} = rho y_{k+1} · d.
    for j in range(m - 1):
        b = rho[pairs[j + 1]] * _update_dot(direction, alphas[j] - b, steps[pairs[j]], 1.0,
                                            changes[pairs[j + 1]])
    return _final(direction, alphas[m - 1] - b, steps[pairs[m - 1]], held, grad)


@numba.njit(cache=True, nogil=True)
def _final_scaled(direction, scale, grad):  # pragma: no cover (jit)
    """direction = −scale direction (held pixels are 0 already); returns direction · grad."""
    n = direction.size
    total = 0.0
    for start in range(0, n, CHUNK):
        stop = min(n, start + CHUNK)
        for i in range(start, stop):
            direction[i] = -(direction[i] * scale)
        total += _block_dot(grad, direction, start, stop)
    return total


@numba.njit(cache=True, nogil=True)
def trial_point(x, lam, direction, lo, hi, out):  # pragma: no cover (jit)
    """out = clip(x + lam direction, lo, hi)."""
    for i in range(x.size):
        out[i] = min(max(x[i] + lam * direction[i], lo), hi)


@numba.njit(cache=True, nogil=True)
def step_dot(grad, trial, x, step):  # pragma: no cover (jit)
    """grad · (trial − x) (the Armijo term), ``step`` set to trial − x."""
    n = x.size
    total = 0.0
    for start in range(0, n, CHUNK):
        stop = min(n, start + CHUNK)
        for i in range(start, stop):
            step[i] = trial[i] - x[i]
        total += _block_dot(grad, step, start, stop)
    return total


@numba.njit(cache=True, nogil=True)
def change(new, old, out, step):  # pragma: no cover (jit)
    """out = new − old; returns (step · out, out · out)."""
    n = new.size
    sy = yy = 0.0
    for start in range(0, n, CHUNK):
        stop = min(n, start + CHUNK)
        for i in range(start, stop):
            out[i] = new[i] - old[i]
        sy += _block_dot(step, out, start, stop)
        yy += _block_dot(out, out, start, stop)
    return sy, yy
