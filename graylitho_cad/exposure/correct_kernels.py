"""The compiled steps of :mod:`graylitho_cad.exposure.correct`: the objective f(K ⊛ x) − d and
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
def _blur_rows(src, taps, out, row):  # pragma: no cover (jit)
    """One row of the 1-D blur along the columns, 0 outside (``row`` a buffer of
    cols + 2 r)."""
    cols = src.shape[0]
    r = (taps.size - 1) // 2
    row[:r] = 0.0
    row[r:r + cols] = src
    row[r + cols:] = 0.0
    c0 = taps[r]
    for c in range(cols):
        out[c] = c0 * row[c + r]
    for j in range(r):
        k = taps[j]
        for c in range(cols):
            out[c] += k * (row[c + j] + row[c + 2 * r - j])


@numba.njit(cache=True, nogil=True)
def blur(src, kernels, weights, tmp, out):  # pragma: no cover (jit)
    """out = Σ_t w_t (k_t ⊗ k_t) ⊛ src, exposure 0 outside, each ``k_t`` (a row of
    ``kernels``) symmetric; ``tmp`` a scratch array of src's shape (and ``out`` with more
    than one term)."""
    rows, cols = src.shape
    terms, side = kernels.shape
    r = (side - 1) // 2
    for t in range(terms):
        taps = kernels[t]
        w = weights[t]
        for i in range(rows):
            row = np.empty(cols + 2 * r)
            _blur_rows(src[i], taps, tmp[i], row)
        for i in range(rows):
            acc = np.empty(cols)
            c0 = taps[r]
            line = tmp[i]
            for c in range(cols):
                acc[c] = c0 * line[c]
            for j in range(r):
                a, b = i - r + j, i + r - j
                k = taps[j]
                if a >= 0 and b < rows:
                    la, lb = tmp[a], tmp[b]
                    for c in range(cols):
                        acc[c] += k * (la[c] + lb[c])
                elif a >= 0:
                    la = tmp[a]
                    for c in range(cols):
                        acc[c] += k * la[c]
                elif b < rows:
                    lb = tmp[b]
                    for c in range(cols):
                        acc[c] += k * lb[c]
            target = out[i]
            if terms == 1:
                for c in range(cols):
                    target[c] = acc[c]
            elif t == 0:
                for c in range(cols):
                    target[c] = w * acc[c]
            else:
                for c in range(cols):
                    target[c] += w * acc[c]


@numba.njit(cache=True, nogil=True)
def _residual(blurred, design, knots, depths, slopes, even, inverse_step, negative, scale,
              out, sums):  # pragma: no cover (jit)
    """out = 2/n (f(b) − d) f'(b) for each pixel and sums[i] the squared error of row i."""
    rows, cols = blurred.shape
    last = slopes.size - 1
    e0, e1 = knots[0], knots[-1]
    for i in range(rows):
        s0 = s1 = s2 = s3 = 0.0
        for c in range(cols):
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
def evaluate(x, index, exposure, design, kernels, weights, knots, depths, slopes, even,
             inverse_step, negative, blurred, tmp, residual, back, sums,
             grad):  # pragma: no cover (jit)
    """The mean squared depth error of the window with its free pixels (``index``, flat) at
    ``x``; their gradient is written to ``grad``. ``exposure`` (the window's, held pixels
    included) is updated in place; the others are scratch arrays of the window's shape
    (``sums`` one value a row)."""
    flat = exposure.reshape(-1)
    for k in range(index.size):
        flat[index[k]] = x[k]
    blur(exposure, kernels, weights, tmp, blurred)
    n = design.size
    _residual(blurred, design, knots, depths, slopes, even, inverse_step, negative, 2.0 / n,
              residual, sums)
    total = 0.0
    for i in range(sums.size):
        total += sums[i]
    blur(residual, kernels, weights, tmp, back)
    flat_back = back.reshape(-1)
    for k in range(index.size):
        grad[k] = flat_back[index[k]]
    return total / n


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
def direction_from(direction, held, grad, steps, changes, rho, pairs, first_scale,
                   alphas):  # pragma: no cover (jit)
    """The L-BFGS direction −H g (two-loop recursion over the remembered ``pairs``, slots of
    ``steps`` / ``changes`` oldest first; the initial H scaled by s·y / y·y of the newest),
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
    newest = changes[pairs[m - 1]]
    gamma = 1.0 / (rho[pairs[m - 1]] * _serial_dot(newest, newest))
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
