"""First arrival times by fast marching on a regular grid, compiled with numba.

:func:`travel_time` solves the eikonal equation |∇T| = 1 / F for the time T at which a front,
starting on the zero contour of ``phi`` and moving at the local speed F > 0 along its normal,
first reaches each node of a 1-, 2- or 3-D grid of spacing (h₀, h₁, h₂). Used by the Mack
development model (:mod:`graylitho_cad.exposure.forward.development`), which imports this module
(and so
numba) only when a front is marched.

The method (Sethian's fast marching):

1. nodes beside the contour (a neighbour of the other sign of ``phi``) get the distance to it
   by linear interpolation of ``phi`` along each axis, d = h · φᵢ / (φᵢ − φⱼ), combined over the
   axes as 1 / d² = Σ 1 / dₐ², over their own speed: T = d / F; nodes where φ = 0 get T = 0;
2. the other nodes are reached in order of increasing T from a binary heap. The time of a node
   not yet reached is recomputed whenever a neighbour, or at second order the node beyond one,
   is reached (so the result does not hang on the order of equal times). It solves
   Σₐ cₐ (T − bₐ)² = 1 / F² over the axes with a reached neighbour, the upwind difference of
   each axis of second order, cₐ = 9 / (4 hₐ²), bₐ = (4 T₁ − T₂) / 3, where the node beyond
   is reached and not later (T₂ ≤ T₁ to rounding; across the contour with its sign), else of
   first order, cₐ = 1 / hₐ², bₐ = T₁. Where that has no real root (a kink of T between the
   nodes), every axis is taken at first order, and failing that the axes enter in increasing
   T₁ while the root exceeds it (a causal update).

T is signed like ``phi``: negative on the side where φ < 0 (the time before the front passes
there), so T increases across the contour. A node of speed <= 0 is never reached (T = +∞ on
either side), nor is a node walled off by such nodes.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ...errors import CalibrationError

#: States of a node in the march.
_FAR, _TRIAL, _FROZEN, _BLOCKED = 0, 1, 2, 3


def travel_time(phi: np.ndarray, speed: np.ndarray, spacing: tuple[float, ...] | float, *,
                order: int = 2) -> np.ndarray:
    """First arrival time of the front from the zero contour of ``phi`` at every node.

    Parameters
    ----------
    phi : (n₀[, n₁[, n₂]]) array
        The front starts on its zero contour (linear between nodes); the sign of T follows it.
    speed : array of the shape of ``phi``
        Speed of the front at each node (length per time); <= 0 is never reached.
    spacing : float or one float per axis
        Node spacing along each axis, in the length unit of ``speed``.
    order : 1 or 2
        Order of the upwind differences (2: first order where the second is not available).

    Returns
    -------
    ndarray of float64, the shape of ``phi``
        Signed arrival time, in the time unit of ``speed``.

    >>> travel_time([-1.0, -1.0, -1.0, 1.0, 1.0, 1.0], [2.0] * 6, 1.0).tolist()
    [-1.25, -0.75, -0.25, 0.25, 0.75, 1.25]
    """
    p = np.asarray(phi, dtype=np.float64)
    f = np.asarray(speed, dtype=np.float64)
    if p.ndim not in (1, 2, 3) or p.size == 0:
        raise CalibrationError(f"fast marching: phi must be a non-empty 1-, 2- or 3-D array, not "
                               f"of shape {p.shape}")
    if f.shape != p.shape:
        raise CalibrationError(f"fast marching: speed of shape {f.shape} must have the shape of "
                               f"phi {p.shape}")
    given = np.asarray(spacing, dtype=np.float64)
    h = (float(given),) * p.ndim if given.ndim == 0 else tuple(float(v) for v in given.ravel())
    if len(h) != p.ndim or not all(math.isfinite(v) and v > 0 for v in h):
        raise CalibrationError(f"fast marching: spacing {h} must be one length > 0 per axis "
                               f"({p.ndim})")
    if order not in (1, 2):
        raise CalibrationError(f"fast marching: order={order!r} must be 1 or 2")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(f))):
        raise CalibrationError("fast marching: phi and speed must be finite")
    shape3 = (1,) * (3 - p.ndim) + p.shape
    h3 = np.array((1.0,) * (3 - p.ndim) + h)
    out = np.empty(shape3)
    _march(np.ascontiguousarray(p).reshape(shape3), np.ascontiguousarray(f).reshape(shape3),
           h3, order, out)
    return out.reshape(p.shape)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _sift_up(heap, keys, pos, at):  # pragma: no cover (jit)
    """Move the entry at ``at`` (node ``heap[at]``, time ``keys[at]``) up to its place."""
    node = heap[at]
    key = keys[at]
    while at > 0:
        parent = (at - 1) >> 1
        if keys[parent] <= key:
            break
        heap[at] = heap[parent]
        keys[at] = keys[parent]
        pos[heap[at]] = at
        at = parent
    heap[at] = node
    keys[at] = key
    pos[node] = at


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _sift_down(heap, keys, pos, at, size):  # pragma: no cover (jit)
    """Move the entry at ``at`` down to its place among the ``size`` entries."""
    node = heap[at]
    key = keys[at]
    while True:
        child = 2 * at + 1
        if child >= size:
            break
        if child + 1 < size and keys[child + 1] < keys[child]:
            child += 1
        if keys[child] >= key:
            break
        heap[at] = heap[child]
        keys[at] = keys[child]
        pos[heap[at]] = at
        at = child
    heap[at] = node
    keys[at] = key
    pos[node] = at


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _pop(heap, keys, pos, size):  # pragma: no cover (jit)
    """The earliest node; the heap then holds ``size − 1`` entries."""
    top = heap[0]
    pos[top] = -1
    size -= 1
    if size > 0:
        heap[0] = heap[size]
        keys[0] = keys[size]
        pos[heap[0]] = 0
        _sift_down(heap, keys, pos, 0, size)
    return top


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _upwind(t, state, node, at, size, stride, order):  # pragma: no cover (jit)
    """Along one axis: the earlier reached neighbour T₁ and the one beyond it, T₂ (∞: none)."""
    best = np.inf
    second = np.inf
    for step in (-1, 1):
        q = at + step
        if q < 0 or q >= size:
            continue
        nb = node + step * stride
        if state[nb] != _FROZEN:
            continue
        v = t[nb]
        if not v < best:
            continue
        best = v
        second = np.inf
        r = q + step
        if order == 2 and 0 <= r < size:
            nb2 = nb + step * stride
            # Earlier, or level to rounding (a flat direction: b = T₁ either way).
            if state[nb2] == _FROZEN and t[nb2] <= v + 1e-12 * abs(v):
                second = t[nb2]
    return best, second


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _update(i, j, k, shape, t, state, speed, h, order):  # pragma: no cover (jit)
    """The arrival time at node (i, j, k) from its reached neighbours (module doc, step 2);
    ``t``, ``state`` and ``speed`` are flat."""
    n0, n1, n2 = shape
    node = (i * n1 + j) * n2 + k
    b0, s0 = _upwind(t, state, node, i, n0, n1 * n2, order)
    b1, s1 = _upwind(t, state, node, j, n1, n2, order)
    b2, s2 = _upwind(t, state, node, k, n2, 1, order)
    rhs = 1.0 / (speed[node] * speed[node])
    # Every axis at its best order; failing that (the front crosses a kink of T between the
    # nodes: no real root), every axis at first order; failing that, the causal root.
    qa = 0.0  # Σ c, Σ c b, Σ c b² at the best order ...
    qb = 0.0
    qc = 0.0
    fa = 0.0  # ... and at first order
    fb = 0.0
    fc = 0.0
    for axis in range(3):
        best = b0 if axis == 0 else (b1 if axis == 1 else b2)
        second = s0 if axis == 0 else (s1 if axis == 1 else s2)
        if best == np.inf:
            continue
        c = 1.0 / (h[axis] * h[axis])
        fa += c
        fb += c * best
        fc += c * best * best
        if second < np.inf:
            c2 = 2.25 * c
            b = (4.0 * best - second) / 3.0
            qa += c2
            qb += c2 * b
            qc += c2 * b * b
        else:
            qa += c
            qb += c * best
            qc += c * best * best
    if qa == 0.0:
        return np.inf
    disc = qb * qb - qa * (qc - rhs)
    if disc >= 0.0:
        return (qb + math.sqrt(disc)) / qa
    disc = fb * fb - fa * (fc - rhs)
    if disc >= 0.0:
        return (fb + math.sqrt(disc)) / fa
    # Axes in increasing T₁, each entering while the root so far exceeds its T₁.
    v0, v1, v2 = b0, b1, b2
    c0, c1, c2 = 1.0 / (h[0] * h[0]), 1.0 / (h[1] * h[1]), 1.0 / (h[2] * h[2])
    if v1 < v0:
        v0, v1, c0, c1 = v1, v0, c1, c0
    if v2 < v1:
        v1, v2, c1, c2 = v2, v1, c2, c1
    if v1 < v0:
        v0, v1, c0, c1 = v1, v0, c1, c0
    root = v0 + math.sqrt(rhs / c0)
    fa, fb, fc = c0, c0 * v0, c0 * v0 * v0
    for axis in range(1, 3):
        v = v1 if axis == 1 else v2
        c = c1 if axis == 1 else c2
        if root <= v:
            break
        fa += c
        fb += c * v
        fc += c * v * v
        disc = fb * fb - fa * (fc - rhs)
        if disc < 0.0:  # not once sorted; keep the root of the axes before
            break
        root = (fb + math.sqrt(disc)) / fa
    return root


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _march(phi, speed, h, order, t):  # pragma: no cover (jit)
    """Fill ``t`` with the signed arrival times (module doc): each side of the contour in turn."""
    n0, n1, n2 = phi.shape
    band = np.full(phi.shape, np.inf)
    # 1. The nodes beside the contour: their distance to it over their speed, signed.
    for i in range(n0):
        for j in range(n1):
            for k in range(n2):
                t[i, j, k] = np.inf
                v = phi[i, j, k]
                if speed[i, j, k] <= 0.0:
                    continue
                if v == 0.0:
                    band[i, j, k] = 0.0
                    continue
                inv2 = 0.0
                for axis in range(3):
                    size_a = n0 if axis == 0 else (n1 if axis == 1 else n2)
                    at = i if axis == 0 else (j if axis == 1 else k)
                    d = np.inf
                    for step in (-1, 1):
                        q = at + step
                        if q < 0 or q >= size_a:
                            continue
                        if axis == 0:
                            w = phi[q, j, k]
                        elif axis == 1:
                            w = phi[i, q, k]
                        else:
                            w = phi[i, j, q]
                        if v * w < 0.0:
                            d = min(d, h[axis] * v / (v - w))
                    if d < np.inf:
                        inv2 += 1.0 / (d * d)
                if inv2 > 0.0:
                    band[i, j, k] = math.copysign(1.0 / math.sqrt(inv2) / speed[i, j, k], v)
    state = np.empty(phi.shape, dtype=np.int8)
    pos = np.full(phi.size, -1, dtype=np.int32)
    heap = np.empty(phi.size, dtype=np.int32)
    keys = np.empty(phi.size)  # the times of the heap's entries, beside them
    work = np.empty(phi.shape)
    flat = work.reshape(-1)
    flat_state = state.reshape(-1)
    flat_speed = speed.reshape(-1)
    shape = (n0, n1, n2)
    for side in (1.0, -1.0):
        # 2. March the nodes of this side (times of the other side's band negated with it, so
        # the second-order differences run straight across the contour).
        for i in range(n0):
            for j in range(n1):
                for k in range(n2):
                    if band[i, j, k] < np.inf:
                        work[i, j, k] = side * band[i, j, k]
                        state[i, j, k] = _FROZEN
                    else:
                        work[i, j, k] = np.inf
                        state[i, j, k] = _FAR if side * phi[i, j, k] > 0.0 else _BLOCKED
        size = 0
        for i in range(n0):
            for j in range(n1):
                for k in range(n2):
                    if state[i, j, k] == _FROZEN and work[i, j, k] >= 0.0:
                        size = _visit(i, j, k, shape, flat, flat_state, pos, heap, keys, size,
                                      flat_speed, h, order)
        while size > 0:
            node = _pop(heap, keys, pos, size)
            size -= 1
            i = node // (n1 * n2)
            j = (node // n2) % n1
            k = node % n2
            flat_state[node] = _FROZEN
            size = _visit(i, j, k, shape, flat, flat_state, pos, heap, keys, size, flat_speed, h,
                          order)
        for i in range(n0):
            for j in range(n1):
                for k in range(n2):
                    if side * phi[i, j, k] > 0.0 or (side > 0 and phi[i, j, k] == 0.0):
                        t[i, j, k] = side * work[i, j, k] if work[i, j, k] < np.inf else np.inf


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _visit(i, j, k, shape, t, state, pos, heap, keys, size, speed, h,
           order):  # pragma: no cover (jit)
    """Update the unreached neighbours of the node just reached (flat arrays), and at second
    order the nodes beyond them, to which it may be T₂; the new heap size."""
    n0, n1, n2 = shape
    for axis in range(3):
        at = i if axis == 0 else (j if axis == 1 else k)
        n = n0 if axis == 0 else (n1 if axis == 1 else n2)
        stride = n1 * n2 if axis == 0 else (n2 if axis == 1 else 1)
        here = (i * n1 + j) * n2 + k
        for step in (-1, 1):
            for reach in (1, 2):
                if reach == 2 and order == 1:
                    break
                q = at + reach * step
                if q < 0 or q >= n:
                    break
                node = here + reach * step * stride
                if state[node] >= _FROZEN or speed[node] <= 0.0:
                    continue
                # The node beyond takes this one as T₂ only if it is not later than T₁.
                if reach == 2 and (state[node] != _TRIAL or
                                   state[here + step * stride] != _FROZEN or
                                   t[here] > t[here + step * stride] * (1 + 1e-12)):
                    continue
                a, b, c = i, j, k
                if axis == 0:
                    a = q
                elif axis == 1:
                    b = q
                else:
                    c = q
                value = _update(a, b, c, shape, t, state, speed, h, order)
                if state[node] == _FAR:
                    t[node] = value
                    state[node] = _TRIAL
                    heap[size] = node
                    keys[size] = value
                    size += 1
                    _sift_up(heap, keys, pos, size - 1)
                elif value != t[node]:  # earlier, or later by a second-order stencil since
                    t[node] = value
                    slot = pos[node]
                    keys[slot] = value
                    _sift_up(heap, keys, pos, slot)
                    _sift_down(heap, keys, pos, pos[node], size)
    return size
