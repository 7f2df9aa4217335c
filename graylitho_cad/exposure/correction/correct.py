"""Proximity correction: the levels whose blurred, developed relief is closest to the design.

Light spreads sideways (the PSF), so a mask that is an exact rendering of the design develops
rounded edges, shallow narrow features and deep wide ones. Correction chooses the exposure of
every pixel to minimise the summed squared error of the predicted depth against the design::

    min over 0 <= x <= e_top of   sum (f(K ⊛ x) − d)²

with the exact gradient ``K^T ⊛ (2 (f(K ⊛ x) − d) · f'(K ⊛ x))`` (the blur by separable or FFT
convolution, f piecewise linear between levels) by a projected quasi-Newton method (L-BFGS
directions, projection on the bounds), started from the uncorrected mask's exposure, until the
RMS error gains less than a tolerance (by 0.2 % of itself over 50 iterations by default) or a
time budget runs out; then each pixel is rounded to the machine level of nearest exposure.
Where the design asks for more than light can give (a sharp step beside unexposed resist: the
exposure cannot go below 0 around it), the optimum still errs; those pixels are counted.

Only pixels within reach of a predicted error of the exact exposure are free (a flat stretch
blurred is itself); large canvases are corrected window by window with a halo of twice the
kernel's reach plus a margin, so that every pixel is optimised with the light of its neighbours
present (those of windows already corrected with their new exposure).

Under a Gaussian PSF (or a sum of them) the objective and the vector work of each iteration are
compiled (:mod:`.correct_kernels`, numba, loaded only here): one call blurs the pixels within
reach of the free ones, develops, compares and blurs back. Windows that touch no unfinished
earlier window run in two threads when a processor is idle, and a large window that runs alone
there is blurred in two bands of rows at once; neither changes a bit of the result.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ... import processors
from ...errors import CalibrationError
from ...progress import meter
from ..forward.model import OFF_FRACTION, ForwardModel, depth_error

#: The projected gradient stops when the RMS depth error of a window improved by less than
#: this fraction of itself over the last :data:`PATIENCE` iterations ... (Seconds against the
#: RMS of the lens-array frame: 0.2 % stops about a fifth sooner than 0.1 % at 0.5 % more
#: error, 0.993 of the reduction a long run reaches; shorter patience or a rule on each
#: window's share of the error trade seconds for error along the same line.)
TOLERANCE = 2e-3
PATIENCE = 50
#: ... or when the whole correction has run this many seconds (a note says so) ...
TIME_BUDGET = 600.0
#: ... or, as a guard only, after this many iterations of a window (each costs about two blurs).
MAX_ITERATIONS = 20000
#: Windows are at most this many pixels a side (plus halos) when correcting in pieces.
WINDOW = 2048
#: ... and this many when their active pixels fill less than half of their box (a frame's
#: border, a sparse layout), so that each is blurred over little more than its own pixels.
SPARSE_WINDOW = 256


@dataclass
class Correction:
    """A corrected mask and how much it gained.

    ``before`` / ``after`` / ``unrounded``: :func:`depth_error` of the uncorrected mask, the
    corrected levels and the optimiser's continuous exposure, all with blur.
    """

    gray: np.ndarray
    before: dict
    after: dict
    unrounded: dict
    iterations: int
    out_of_reach: int
    notes: list[str] = field(default_factory=list)
    #: Why the optimiser stopped: converged, tolerance, time budget or iterations.
    stopped: str = "converged"
    tolerance: float = 0.0

    def describe(self) -> dict:
        gain = (self.before["rms_um"] / self.after["rms_um"]) if self.after["rms_um"] > 0 \
            else None
        return {"method": "projected L-BFGS on f(K * e), exact gradient, then nearest level",
                "iterations": self.iterations, "stopped": self.stopped,
                "tolerance": self.tolerance,
                "before": self.before, "after": self.after,
                "unrounded": self.unrounded,
                "gain": None if gain is None else round(gain, 4),
                "out_of_reach_pixels": self.out_of_reach, "notes": list(self.notes)}


def nearest_levels(exposure: np.ndarray, gray: np.ndarray, light: np.ndarray) -> np.ndarray:
    """The level of nearest exposure for each pixel (halves to the brighter level)."""
    mids = (light[:-1] + light[1:]) / 2
    return gray[np.searchsorted(mids, exposure, side="right")]


#: A window of at least this many pixels within reach of its free ones is blurred in two
#: bands of rows at once.
BAND_PIXELS = 1 << 17

#: Pairs of steps and gradient changes the quasi-Newton direction remembers.
MEMORY = 4


class _Curve:
    """f and f' of the forward model's curve, fast: ``np.interp`` for the depth and, when the
    knots are evenly spaced in exposure (a linear gray response), the segment of each pixel by
    arithmetic instead of a search."""

    def __init__(self, model: ForwardModel) -> None:
        e, d = model._e, model._d
        self.e, self.d, self.negative = e, d, model.tone == "negative"
        self.slopes = np.diff(d) / np.diff(e)
        step = np.diff(e)
        self.even = bool(len(e) > 2 and np.allclose(step, step[0], rtol=1e-9, atol=0.0))
        self.inverse_step = 1.0 / float(step[0]) if self.even else 0.0

    def develop_with_slope(self, exposure: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = 1.0 - exposure if self.negative else exposure
        e = self.e
        depth = np.interp(x, e, self.d)
        if self.even:
            index = ((x - e[0]) * self.inverse_step).astype(np.intp)
        else:
            index = np.searchsorted(e, x, side="right") - 1
        np.clip(index, 0, len(self.slopes) - 1, out=index)
        slope = self.slopes[index]
        slope[(x < e[0]) | (x > e[-1])] = 0.0
        return depth, (np.negative(slope, out=slope) if self.negative else slope)


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """a · b by numpy's own loop, not a threaded BLAS: the same sum on every machine, and no
    threads waking up for every product of a busy machine."""
    return float(np.einsum("i,i->", a, b))


def _symmetric_terms(model: ForwardModel) -> tuple[np.ndarray, np.ndarray] | None:
    """``(kernels, weights)`` of a PSF that is a weighted sum of symmetric separable terms
    (Gaussians and sums of them): the compiled objective's blur; else None."""
    assert model.psf is not None
    sep = model.psf.separable(model.pixel)
    if sep is None or len({k.size for _, k in sep}) != 1 or \
            not all(np.array_equal(k, k[::-1]) for _, k in sep):
        return None
    return (np.ascontiguousarray([k for _, k in sep], dtype=np.float64),
            np.array([w for w, _ in sep], dtype=np.float64))


def _blur(model: ForwardModel, exposure: np.ndarray) -> np.ndarray:
    """K ⊛ e of the whole canvas, by the compiled blur where the objective uses it (the
    model's values within rounding: the taps are added in another order)."""
    terms = _symmetric_terms(model)
    if terms is None:
        return model.blur(exposure)
    from . import kernels as compiled

    e = np.ascontiguousarray(exposure, dtype=np.float64)
    out, tmp = np.empty_like(e), np.empty_like(e)
    compiled.blur(e, *terms, tmp, out, 0, e.shape[0], 0, e.shape[1])
    return out


def _objective(design: np.ndarray, exposure: np.ndarray, index: np.ndarray,
               model: ForwardModel, pool=None):
    """``objective(x, grad) -> value``: the mean squared depth error of the window with its
    free pixels (``index``, flat) at ``x``, their gradient written to ``grad``; ``exposure``
    (the window's, float64) holds the others and is updated in place. With a ``pool``
    (an executor of one thread), a large window is blurred in two bands of rows at once."""
    curve = _Curve(model)
    n = design.size
    terms = _symmetric_terms(model)
    if terms is not None:
        from . import kernels as compiled

        kernels, weights = terms
        knots, depths = np.ascontiguousarray(curve.e), np.ascontiguousarray(curve.d)
        slopes = np.ascontiguousarray(curve.slopes)
        scratch = [np.zeros(design.shape) for _ in range(4)]
        sums = np.zeros(design.shape[0])
        # The free pixels' bounding box, and the pixels within reach of it: the others keep
        # their error whatever the free pixels do.
        rows, cols = design.shape
        reach = (kernels.shape[1] - 1) // 2
        r_free, c_free = np.divmod(index, cols)
        free_box = np.array([r_free.min(), r_free.max() + 1, c_free.min(), c_free.max() + 1])
        box = np.array([max(0, free_box[0] - reach), min(rows, free_box[1] + reach),
                        max(0, free_box[2] - reach), min(cols, free_box[3] + reach)])
        curve_args = (knots, depths, slopes, curve.even, curve.inverse_step, curve.negative)
        outside = compiled.squared_error_outside(exposure, design, kernels, weights,
                                                 *curve_args, scratch[0], scratch[1],
                                                 scratch[2], sums, box)

        if pool is None or box[1] - box[0] < 64 or \
                (box[1] - box[0]) * (box[3] - box[2]) < BAND_PIXELS:
            evaluate: Any = compiled.evaluate  # a numba dispatcher

            def fused(x: np.ndarray, grad: np.ndarray) -> float:
                return float(evaluate(x, index, exposure, design, kernels, weights, *curve_args,
                                      *scratch, sums, grad, box, free_box, outside))
            return fused
        # Two bands of rows, the second in the pool's thread: each value is computed as in
        # one piece, so the result is the same.
        blurred, tmp, residual, back = scratch
        tmp2 = np.zeros(design.shape)
        mid = (box[0] + box[1]) // 2
        free_mid = min(max(mid, free_box[0]), free_box[1])
        k_mid = int(np.searchsorted(index, free_mid * cols))
        args = (design, kernels, weights, *curve_args, blurred)

        def banded(x: np.ndarray, grad: np.ndarray) -> float:
            compiled.scatter(x, index, exposure)
            other = pool.submit(compiled.forward, exposure, *args, tmp2, residual, sums, box,
                                mid, box[1])
            compiled.forward(exposure, *args, tmp, residual, sums, box, box[0], mid)
            other.result()
            other = pool.submit(compiled.adjoint, residual, kernels, weights, tmp2, back,
                                free_box, free_mid, free_box[1], index, k_mid, index.size, grad)
            compiled.adjoint(residual, kernels, weights, tmp, back, free_box, free_box[0],
                             free_mid, index, 0, k_mid, grad)
            other.result()
            return float(compiled.mean_error(sums, box[0], box[1], outside, design.size))
        return banded
    flat = exposure.reshape(-1)

    def general(x: np.ndarray, grad: np.ndarray) -> float:
        flat[index] = x
        depth, slope = curve.develop_with_slope(model.blur(exposure))
        residual = depth - design
        value = _dot(residual.ravel(), residual.ravel()) / n
        residual *= slope
        residual *= 2.0 / n
        grad[:] = model.blur(residual, transpose=True).ravel()[index]
        return value
    return general


def _optimise(design: np.ndarray, start: np.ndarray, free: np.ndarray, model: ForwardModel,
              bounds, *, max_iterations: int, tolerance: float, deadline: float,
              steps=None, bands: bool = False) -> tuple[np.ndarray, int, str]:
    """Minimise the squared depth error over the ``free`` pixels, the others held at ``start``
    (with ``bands``, a large window's blur in two bands of rows at once, the second in a
    thread of its own: the same bits).

    A projected quasi-Newton method (L-BFGS directions on the pixels not held at a bound by
    their gradient, projection on the bounds, an Armijo search along the projected path):
    each iteration costs one evaluation (two blurs) unless the step is shortened, and a few
    vector operations per remembered pair (compiled, :mod:`.correct_kernels`). Stops when the
    projected step vanishes, when the RMS error gained less than ``tolerance`` of itself over
    the last :data:`PATIENCE` iterations, at ``deadline`` (``time.perf_counter``) or after
    ``max_iterations``; returns why (``converged``, ``tolerance``, ``time budget``,
    ``iterations``).
    """
    from concurrent.futures import ThreadPoolExecutor

    design = np.ascontiguousarray(design, dtype=np.float64)
    index = np.flatnonzero(free.ravel())
    exposure = np.array(start, dtype=np.float64, order="C")

    pool = ThreadPoolExecutor(max_workers=1) if bands else None
    try:
        objective = _objective(design, exposure, index, model, pool)
        return _iterate(objective, exposure, index, bounds, max_iterations=max_iterations,
                        tolerance=tolerance, deadline=deadline, steps=steps)
    finally:
        if pool is not None:
            pool.shutdown()


def _iterate(objective, exposure: np.ndarray, index: np.ndarray, bounds, *,
             max_iterations: int, tolerance: float, deadline: float,
             steps=None) -> tuple[np.ndarray, int, str]:
    """The iterations of :func:`_optimise` on ``objective``."""
    import time

    from . import kernels as compiled

    lo, hi = bounds
    size = index.size
    # MEMORY pairs of steps and gradient changes, and a slot for the candidate pair; y·y of
    # each pair (from its change) for the scale of the direction.
    steps_s = np.empty((MEMORY + 1, size))
    changes = np.empty((MEMORY + 1, size))
    rho, squares = np.zeros(MEMORY + 1), np.zeros(MEMORY + 1)
    pairs: list[int] = []  # slots in use, oldest first
    x = np.clip(exposure.reshape(-1)[index], lo, hi)
    grad, trial, trial_grad = np.empty(size), np.empty(size), np.empty(size)
    direction, held = np.empty(size), np.empty(size, dtype=bool)
    alphas = np.empty(MEMORY)
    value = objective(x, grad)
    best = [value]
    iterations = 0
    reason = "iterations"
    for iterations in range(1, max_iterations + 1):  # noqa: B007 (the count is reported after)
        if steps is not None:
            steps.step()
        # Pixels at a bound that the gradient pushes against it stay there this step.
        top = compiled.held_gradient(x, grad, lo, hi, direction, held)
        if not top > 1e-9:
            reason = "converged"
            break
        if len(best) > PATIENCE and \
                np.sqrt(best[-PATIENCE - 1]) - np.sqrt(best[-1]) < tolerance * np.sqrt(best[-1]):
            reason = "tolerance"
            break
        if time.perf_counter() > deadline:
            reason = "time budget"
            break
        descent = compiled.direction_from(direction, held, grad, steps_s, changes, rho, squares,
                                          np.array(pairs, dtype=np.intp),
                                          1.0 / max(top, 1e-12), alphas)
        if not descent < 0:  # not a descent: start the memory afresh
            pairs.clear()
            compiled.held_gradient(x, grad, lo, hi, direction, held)
            compiled.direction_from(direction, held, grad, steps_s, changes, rho, squares,
                                    np.zeros(0, dtype=np.intp), 1.0 / max(top, 1e-12), alphas)
        slot = min(set(range(MEMORY + 1)) - set(pairs))
        lam = 1.0
        for _ in range(20):
            compiled.trial_point(x, lam, direction, lo, hi, trial)
            trial_value = objective(trial, trial_grad)
            if trial_value <= value + 1e-4 * compiled.step_dot(grad, trial, x, steps_s[slot]):
                break
            lam *= 0.5
        else:  # no step along it lowers the error: steepest descent, else done
            if pairs:
                pairs.clear()
                continue
            reason = "converged"
            break
        sy, yy = compiled.change(trial_grad, grad, changes[slot], steps_s[slot])
        if sy > 1e-12 * yy and sy > 0:
            rho[slot], squares[slot] = 1.0 / sy, yy
            pairs.append(slot)
            if len(pairs) > MEMORY:
                pairs.pop(0)
        x, trial = trial, x
        grad, trial_grad = trial_grad, grad
        value = trial_value
        best.append(min(best[-1], value))
    exposure.reshape(-1)[index] = x
    return exposure, iterations, reason


def _dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    """Pixels within ``radius`` (square) of a True pixel."""
    from scipy.ndimage import maximum_filter1d

    out = maximum_filter1d(mask.astype(np.uint8), 2 * radius + 1, axis=0, mode="constant")
    return maximum_filter1d(out, 2 * radius + 1, axis=1, mode="constant").astype(bool)


def _pieces(active: np.ndarray, reach: int, window: int) -> list[tuple]:
    """The windows to optimise one after the other: ``(r0, r1, c0, c1, free)``, ``free`` the
    window's own active pixels.

    Groups of active pixels farther apart than twice the kernel's ``reach`` never share light,
    so each is a problem of its own, optimised alone on its bounding box: an array in the
    middle of a frame is not blurred together with the frame's edges. A group that fills less
    than half of its box (a frame's border) or is wider than ``window`` is cut into windows of
    at most ``window`` (:data:`SPARSE_WINDOW` for a sparse one) a side.
    """
    from scipy import ndimage

    labels, count = ndimage.label(_dilate(active, reach), structure=np.ones((3, 3)))
    pieces = []
    for number, box in enumerate(ndimage.find_objects(labels), start=1):
        if box is None:
            continue
        rows, cols = box
        own = (labels[box] == number) & active[box]
        side = window if own.mean() >= 0.5 else min(window, SPARSE_WINDOW)
        for r0 in range(rows.start, rows.stop, side):
            for c0 in range(cols.start, cols.stop, side):
                r1, c1 = min(rows.stop, r0 + side), min(cols.stop, c0 + side)
                mine = own[r0 - rows.start:r1 - rows.start, c0 - cols.start:c1 - cols.start]
                if mine.any():
                    pieces.append((r0, r1, c0, c1, mine))
    return pieces


class _Job:
    """One window to optimise: ``window`` (rows a0:a1, columns b0:b1) read with its halo,
    ``own`` (r0:r1, c0:c1) written, ``free`` its free pixels within the window."""

    def __init__(self, design: np.ndarray, halo: int, piece: tuple) -> None:
        r0, r1, c0, c1, mine = piece
        rows, cols = design.shape
        # Shrink the window to its active pixels' bounding box (plus the halo).
        rr = np.flatnonzero(mine.any(axis=1)) + r0
        cc = np.flatnonzero(mine.any(axis=0)) + c0
        r0b, r1b, c0b, c1b = int(rr[0]), int(rr[-1]) + 1, int(cc[0]), int(cc[-1]) + 1
        a0, b0 = max(0, r0 - halo, r0b - halo), max(0, c0 - halo, c0b - halo)
        a1, b1 = min(rows, r1 + halo, r1b + halo), min(cols, c1 + halo, c1b + halo)
        free = np.zeros((a1 - a0, b1 - b0), dtype=bool)
        free[r0b - a0:r1b - a0, c0b - b0:c1b - b0] = mine[r0b - r0:r1b - r0, c0b - c0:c1b - c0]
        self.window, self.own, self.free = (a0, a1, b0, b1), (r0b, r1b, c0b, c1b), free

    def touches(self, other: _Job) -> bool:
        """Whether either window reads what the other writes."""
        def overlap(a: tuple, b: tuple) -> bool:
            return a[0] < b[1] and b[0] < a[1] and a[2] < b[3] and b[2] < a[3]
        return overlap(self.window, other.own) or overlap(other.window, self.own)


#: Windows optimised at once, in threads of their own (at most the machine's processors, and
#: only those the load average leaves idle: on a busy machine threads only share one).
THREADS = 2


def _run_in_order(jobs: list[_Job], run, progress, workers: int) -> list:
    """``run(job)`` for every job, as if one after the other in their order: a job starts only
    when every earlier job whose window it touches (:meth:`_Job.touches`) is done, so it reads
    exactly what it would read in order, and jobs that touch no unfinished earlier one run in
    ``workers`` threads meanwhile (the largest first). The results come back in the jobs'
    order; none of them depends on the threads' timing or number."""
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

    workers = max(1, min(workers, len(jobs)))
    if workers == 1:
        out = []
        for job in jobs:
            out.append(run(job))
            if progress is not None:
                progress.step()
        return out
    after = [[i for i in range(j) if jobs[i].touches(jobs[j])] for j in range(len(jobs))]
    results: dict[int, object] = {}
    waiting = list(range(len(jobs)))
    running: dict = {}
    with ThreadPoolExecutor(max_workers=workers) as pool:
        while waiting or running:
            ready = [j for j in waiting if all(i in results for i in after[j])]
            ready.sort(key=lambda j: (-int(jobs[j].free.sum()), j))
            for j in ready[:workers - len(running)]:
                waiting.remove(j)
                running[pool.submit(run, jobs[j])] = j
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                results[running.pop(future)] = future.result()
                if progress is not None:
                    progress.step()
    return [results[j] for j in range(len(jobs))]


def correct(design: np.ndarray, model: ForwardModel, *, max_depth: float,
            start: np.ndarray | None = None, max_iterations: int = MAX_ITERATIONS,
            window: int = WINDOW, tolerance: float | None = None,
            time_budget: float = TIME_BUDGET) -> Correction:
    """Proximity-corrected gray levels for a design depth map.

    Parameters
    ----------
    design : (rows, cols) ndarray, µm
        The design depth (row 0 at the top, before ``mirror``).
    model : ForwardModel
        Calibration, PSF, gray response and tone; it must have a PSF.
    max_depth : float, > 0
        The design's thickness D, µm (errors beyond 5 % of it count as off).
    start : (rows, cols) ndarray of levels, optional
        The uncorrected mask (its nearest levels by default).
    max_iterations : int
        Most projected-gradient iterations per window (a guard; the optimiser stops on the
        tolerance first).
    tolerance : float, optional
        Stop when the RMS depth error gained less than this fraction of itself over the last
        :data:`PATIENCE` iterations (:data:`TOLERANCE` by default).
    time_budget : float, s
        Stop the whole correction after this many seconds (noted in the result: the mask then
        depends on the machine's speed).
    window : int
        Largest window side, pixels; larger canvases are corrected in windows with halos.

    Returns
    -------
    Correction
    """
    if model.psf is None:
        raise CalibrationError("correction needs a psf (e.g. psf: gaussian 1.5 um)")
    design = np.asarray(design, dtype=np.float64)
    design = model.calibration._check_reach(design)
    gray, light = model.levels()
    if start is None:
        start = nearest_levels(model.target_exposure(design), gray, light)
    start = np.asarray(start)
    x0 = model.exposure(start)
    bounds = (float(light[0]), float(light[-1]))
    rows, cols = design.shape
    halo = model.halo * 2 + 8
    # Only where the blur moves the depth of the exact (continuous) exposure, and within reach
    # of it, is there work to do: a flat stretch blurred is itself, and there the nearest level
    # of the optimum is the uncorrected one.
    exact = model.target_exposure(design)
    wrong = np.abs(model.develop(_blur(model, exact)) - design) > 1e-9 * max_depth
    active = _dilate(wrong, halo)
    exposure = x0.copy()
    iterations = 0
    import time

    deadline = time.perf_counter() + time_budget
    tol = TOLERANCE if tolerance is None else float(tolerance)
    reasons = set()
    jobs = [_Job(design, halo, piece) for piece in _pieces(active, model.halo, window)]
    # Windows in threads where processors are idle; a window alone blurs in two bands instead.
    idle = processors.idle()
    workers = max(1, min(THREADS, idle, len(jobs)))
    bands = workers == 1 and min(THREADS, idle) > 1
    # One window: its iterations are the progress; several: the windows.
    with meter("correcting windows" if len(jobs) > 1 else "correcting (iterations)",
               len(jobs) if len(jobs) > 1 else max_iterations) as progress:
        def run(job: _Job) -> tuple[int, str]:
            # Windows already corrected lend their new exposure to this one's halo.
            a0, a1, b0, b1 = job.window
            part, nit, why = _optimise(design[a0:a1, b0:b1], exposure[a0:a1, b0:b1], job.free,
                                       model, bounds, max_iterations=max_iterations,
                                       tolerance=tol, deadline=deadline,
                                       steps=progress if len(jobs) == 1 else None,
                                       bands=bands)
            r0, r1, c0, c1 = job.own
            exposure[r0:r1, c0:c1] = part[r0 - a0:r1 - a0, c0 - b0:c1 - b0]
            return nit, why

        for nit, why in _run_in_order(jobs, run, progress if len(jobs) > 1 else None,
                                      workers):
            iterations = max(iterations, nit)
            reasons.add(why)
    corrected = nearest_levels(exposure, gray, light).astype(start.dtype)
    before = depth_error(model.predict(start), design, max_depth=max_depth)
    unrounded = depth_error(model.develop(_blur(model, exposure)), design, max_depth=max_depth)
    predicted = model.predict(corrected)
    after = depth_error(predicted, design, max_depth=max_depth)
    off = int(np.count_nonzero(np.abs(predicted - design) > OFF_FRACTION * max_depth))
    notes = []
    if "time budget" in reasons:
        notes.append(f"stopped by the time budget of {time_budget:g} s before converging: the "
                     f"levels depend on the machine's speed")
    if "iterations" in reasons:
        notes.append(f"stopped after {max_iterations} iterations before converging")
    if after["rms_um"] > before["rms_um"]:
        # Rounding can undo a tiny gain; never hand back a worse mask.
        corrected, after = start.copy(), before
        notes.append("the corrected levels predicted no better than the uncorrected mask, "
                     "which is kept")
    stop = ("time budget" if "time budget" in reasons else "iterations" if "iterations" in
            reasons else "tolerance" if "tolerance" in reasons else "converged")
    return Correction(gray=corrected, before=before, after=after, unrounded=unrounded,
                      iterations=iterations, out_of_reach=off, notes=notes, stopped=stop,
                      tolerance=tol)
