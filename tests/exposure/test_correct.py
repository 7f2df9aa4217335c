"""Proximity correction split into groups that share no light, judged by a forward model written
here (an FFT convolution with a pixel-integrated Gaussian from the formula, np.interp of the
level table) and against a long run of the whole canvas as one problem."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import erf

from graylitho_cad import Recipe, Shape, render
from graylitho_cad.exposure.calibration.calibrations import FittedCalibration
from graylitho_cad.exposure.calibration.contrast import ContrastCurve, fit_curve
from graylitho_cad.exposure.correction import correct as correction
from graylitho_cad.exposure.forward.model import ForwardModel
from graylitho_cad.exposure.psf.spread import parse_psf

PIXEL, SIGMA = 0.5, 1.5


@pytest.fixture(scope="module")
def curve():
    g = np.floor(np.linspace(1, 150, 50) + 0.5).astype(int)
    depth = np.where(g > 12, 30.0 * (1 - np.exp(-(g - 12) / 80.0)), 0.0)
    return FittedCalibration(fit_curve(ContrastCurve.from_points(g, depth), model="pchip",
                                       cv=False))


def prediction(gray, calibration):
    r = math.ceil(4 * SIGMA / PIXEL)
    edges = (np.arange(-r, r + 2) - 0.5) * PIXEL / (SIGMA * math.sqrt(2))
    k1 = np.diff(erf(edges))
    k1 /= k1.sum()
    e = np.asarray(gray, dtype=np.float64) / calibration.g_max
    shape = (e.shape[0] + 2 * r, e.shape[1] + 2 * r)
    blurred = np.fft.irfft2(np.fft.rfft2(e, shape) * np.fft.rfft2(np.outer(k1, k1), shape),
                            shape)[r:r + e.shape[0], r:r + e.shape[1]]
    levels, depth = calibration.developed_table()
    return np.interp(blurred, levels / calibration.g_max, depth)


def rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)))


def test_groups_farther_apart_than_twice_the_reach_are_pieces_of_their_own():
    active = np.zeros((100, 300), dtype=bool)
    active[10:30, 10:30] = True      # alone
    active[10:30, 200:220] = True    # 25 px (> 2 x 12) from the next one: alone
    active[10:30, 245:260] = True
    active[50:70, 10:30] = True      # 20 px (< 2 x 12) below the first: with it
    pieces = correction._pieces(active, 12, 2048)
    assert len(pieces) == 3
    covered = np.zeros_like(active, dtype=int)
    for r0, r1, c0, c1, mine in pieces:
        covered[r0:r1, c0:c1] += mine
    assert np.array_equal(covered, active.astype(int))  # every active pixel exactly once
    # A sparse group (a frame's border) is cut into windows of SPARSE_WINDOW a side.
    border = np.ones((600, 700), dtype=bool)
    border[40:-40, 40:-40] = False
    pieces = correction._pieces(border, 12, 2048)
    assert len(pieces) > 4
    assert all(r1 - r0 <= correction.SPARSE_WINDOW and c1 - c0 <= correction.SPARSE_WINDOW
               for r0, r1, c0, c1, _ in pieces)


@pytest.mark.slow
def test_correction_in_pieces_gains_what_a_long_run_of_the_whole_canvas_gains(curve,
                                                                               monkeypatch):
    """A resist-polarity lens array: the array and the frame's border (dark outside the
    canvas) are corrected apart, the border in windows; judged here, the gain is within 5 % of
    a long run (tolerance 1e-5) of the whole canvas as one problem."""
    recipe = Recipe.create(size=(150, 90), pixel=PIXEL, max_depth=15, polarity="resist",
                           shapes=[Shape.of("lens_array", lens={"diameter": 10, "sag": 4},
                                            pitch=12, count=[4, 2], at=(75, 45))])
    rendering = render(recipe, calibration=curve)
    model = ForwardModel(curve, PIXEL, psf=parse_psf(f"gaussian {SIGMA} um"))
    quick = correction.correct(rendering.depth, model, max_depth=15, start=rendering.gray,
                               window=128)
    assert quick.stopped in ("tolerance", "converged")
    with monkeypatch.context() as patch:
        patch.setattr(correction, "_pieces",
                      lambda active, reach, window: [(0, active.shape[0], 0, active.shape[1],
                                                      active)])
        long = correction.correct(rendering.depth, model, max_depth=15, start=rendering.gray,
                                  tolerance=1e-5)
    before = rms(prediction(rendering.gray, curve), rendering.depth)
    gains = [before / rms(prediction(c.gray, curve), rendering.depth) for c in (quick, long)]
    assert gains[1] > 2.0, gains
    assert gains[0] >= 0.95 * gains[1], gains
    assert quick.after["rms_um"] == pytest.approx(before / gains[0], abs=1e-6)


def test_windows_in_threads_read_exactly_what_they_would_read_one_after_the_other(monkeypatch):
    """Each job sums what its window holds and writes it, plus one, over its own pixels; jobs
    sleep so that a later one would overtake an earlier one if it were let. The result must be
    that of a plain loop in order."""
    import time

    def job(r0, r1, c0, c1, halo=3):
        mine = np.ones((r1 - r0, c1 - c0), dtype=bool)
        return correction._Job(np.zeros((40, 60)), halo, (r0, r1, c0, c1, mine))

    jobs = [job(0, 10, 0, 10), job(0, 10, 12, 22), job(30, 40, 40, 60), job(0, 10, 24, 34),
            job(14, 20, 0, 10), job(30, 40, 0, 20)]

    def sweep(grid, order_log, delay):
        def run(j):
            a0, a1, b0, b1 = j.window
            seen = float(grid[a0:a1, b0:b1].sum())
            time.sleep(delay(j))
            r0, r1, c0, c1 = j.own
            grid[r0:r1, c0:c1] = seen + 1
            order_log.append(j.own)
            return seen
        return run

    expected_grid = np.zeros((40, 60))
    expected = [sweep(expected_grid, [], lambda j: 0.0)(j) for j in jobs]
    grid, log = np.zeros((40, 60)), []
    seen = correction._run_in_order(jobs, sweep(grid, log, lambda j: 0.05 if j is jobs[0]
                                                else 0.0), None, 2)
    assert seen == expected
    assert np.array_equal(grid, expected_grid)
    assert log != [j.own for j in jobs]  # the threads did run out of order


def test_the_corrected_mask_does_not_depend_on_the_threads(curve, monkeypatch):
    """An array and the frame's border in windows: in two threads as in one."""
    recipe = Recipe.create(size=(120, 70), pixel=PIXEL, max_depth=15, polarity="resist",
                           shapes=[Shape.of("lens_array", lens={"diameter": 10, "sag": 4},
                                            pitch=12, count=[3, 2], at=(60, 35))])
    rendering = render(recipe, calibration=curve)
    model = ForwardModel(curve, PIXEL, psf=parse_psf(f"gaussian {SIGMA} um"))
    monkeypatch.setattr(correction.processors, "idle", lambda: 2)
    counts = []
    in_order = correction._run_in_order
    monkeypatch.setattr(correction, "_run_in_order",
                        lambda jobs, run, progress, workers: counts.append((len(jobs), workers))
                        or in_order(jobs, run, progress, workers))
    results = []
    for threads in (2, 1):
        monkeypatch.setattr(correction, "THREADS", threads)
        results.append(correction.correct(rendering.depth, model, max_depth=15,
                                          start=rendering.gray, window=64))
    assert np.array_equal(results[0].gray, results[1].gray)
    assert results[0].describe() == results[1].describe()
    assert results[0].after["rms_um"] < 0.8 * results[0].before["rms_um"]
    assert counts[0][0] > 4  # windows of the border and the array's
    assert [workers for _, workers in counts] == [2, 1]


def fft_squared_error(kernel: np.ndarray, curve):
    """The mean squared depth error of exposure e against a design: e blurred by ``kernel``
    (odd square, by FFT, 0 outside), developed through ``curve``'s level table by np.interp."""
    r = (kernel.shape[0] - 1) // 2
    levels, depth = curve.developed_table()

    def squared_error(e, design):
        shape = (e.shape[0] + 2 * r, e.shape[1] + 2 * r)
        blurred = np.fft.irfft2(np.fft.rfft2(e, shape) * np.fft.rfft2(kernel, shape),
                                shape)[r:r + e.shape[0], r:r + e.shape[1]]
        return float(np.mean((np.interp(blurred, levels / curve.g_max, depth) - design) ** 2))

    return squared_error


def assert_objective_is(squared_error, model, design, exposure, index, x, samples):
    """The correction's objective at free pixels ``index`` set to ``x``: its value is
    ``squared_error`` there, its gradient at the ``samples`` that error's central differences.
    Returns the gradient."""
    grad = np.empty(index.size)
    value = correction._objective(design, exposure.copy(), index, model)(x, grad)
    e = exposure.copy()
    e.ravel()[index] = x
    assert value == pytest.approx(squared_error(e, design), rel=1e-9)
    h = 1e-6
    for k in samples:
        up, down = e.copy(), e.copy()
        up.ravel()[index[k]] += h
        down.ravel()[index[k]] -= h
        numeric = (squared_error(up, design) - squared_error(down, design)) / (2 * h)
        assert grad[k] == pytest.approx(numeric, rel=1e-4, abs=1e-9)
    return grad


@pytest.mark.parametrize("psf", ["gaussian 1.5 um",
                                 {"kind": "sum", "terms": [{"weight": 3, "kind": "gaussian",
                                                            "sigma": 1.0},
                                                           {"weight": 1, "kind": "gaussian",
                                                            "sigma": 2.0}]}])
def test_the_compiled_objective_is_the_squared_error_of_a_model_written_here(curve, psf):
    """Mean squared error and its gradient on a window whose free pixels fill only part of
    it, with errors outside their reach too: judged by an FFT convolution of the kernel from
    the formula, np.interp of the level table and central differences."""
    sigmas, weights = ((SIGMA,), (1.0,)) if isinstance(psf, str) else ((1.0, 2.0), (0.75, 0.25))
    r = math.ceil(4 * max(sigmas) / PIXEL)
    kernel = 0
    for sigma, w in zip(sigmas, weights):
        k1 = np.diff(erf((np.arange(-r, r + 2) - 0.5) * PIXEL / (sigma * math.sqrt(2))))
        kernel = kernel + w * np.outer(k1 / k1.sum(), k1 / k1.sum())
    squared_error = fft_squared_error(kernel, curve)

    rng = np.random.default_rng(7)
    design = rng.uniform(0, 20, (70, 90))
    exposure = rng.uniform(0.1, 0.5, (70, 90))
    free = np.zeros((70, 90), dtype=bool)
    free[30:45, 20:50] = rng.random((15, 30)) < 0.7
    index = np.flatnonzero(free.ravel())
    x = rng.uniform(0.1, 0.5, index.size)
    model = ForwardModel(curve, PIXEL, psf=parse_psf(psf))
    assert correction._symmetric_terms(model) is not None  # the compiled path
    grad = assert_objective_is(squared_error, model, design, exposure, index, x,
                               rng.choice(index.size, 8, replace=False))
    assert np.abs(grad).max() > 1e-6


def test_a_large_window_blurred_in_two_bands_of_rows_gives_the_same_bits(curve):
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(3)
    side = 420
    assert (side - 80) * side >= correction.BAND_PIXELS
    design = rng.uniform(0, 20, (side, side))
    exposure = rng.uniform(0.1, 0.5, (side, side))
    free = rng.random((side, side)) < 0.5
    free[:40], free[-40:] = False, False
    index = np.flatnonzero(free.ravel())
    x = rng.uniform(0.1, 0.5, index.size)
    model = ForwardModel(curve, PIXEL, psf=parse_psf(f"gaussian {SIGMA} um"))
    grads = [np.empty(index.size), np.empty(index.size)]
    with ThreadPoolExecutor(max_workers=1) as pool:
        banded = correction._objective(design, exposure.copy(), index, model, pool)
        values = [banded(x, grads[0])]
    values.append(correction._objective(design, exposure.copy(), index, model)(x, grads[1]))
    assert banded.__name__ == "banded"
    assert values[0] == values[1]
    assert np.array_equal(grads[0], grads[1])
    assert np.abs(grads[0]).max() > 1e-6


def test_the_objective_under_a_psf_that_is_not_separable(curve):
    """A Lorentzian takes the FFT path of the forward model: the objective is the squared
    error of an FFT convolution here with its kernel, the gradient its central differences."""
    model = ForwardModel(curve, PIXEL, psf=parse_psf({"kind": "lorentzian", "gamma": 0.8,
                                                       "radius": 3}))
    assert correction._symmetric_terms(model) is None
    kernel = model.psf.kernel(PIXEL)
    squared_error = fft_squared_error(kernel, curve)

    rng = np.random.default_rng(11)
    design = rng.uniform(0, 20, (40, 50))
    exposure = rng.uniform(0.1, 0.5, (40, 50))
    index = np.flatnonzero((rng.random((40, 50)) < 0.3).ravel())
    x = rng.uniform(0.1, 0.5, index.size)
    assert_objective_is(squared_error, model, design, exposure, index, x,
                        rng.choice(index.size, 6, replace=False))


@pytest.mark.parametrize("shape", [(37, 53), (5, 90), (60, 7)])
def test_the_compiled_blur_is_the_convolution_with_nothing_outside_the_canvas(curve, shape):
    """Every pixel up to the canvas's edges (canvases narrower and shorter than the kernel
    too): the compiled blur against an FFT convolution with the kernel from the formula, the
    exposure 0 beyond the canvas."""
    r = math.ceil(4 * SIGMA / PIXEL)
    k1 = np.diff(erf((np.arange(-r, r + 2) - 0.5) * PIXEL / (SIGMA * math.sqrt(2))))
    kernel = np.outer(k1 / k1.sum(), k1 / k1.sum())
    e = np.random.default_rng(5).uniform(0, 1, shape)
    padded = (shape[0] + 2 * r, shape[1] + 2 * r)
    expected = np.fft.irfft2(np.fft.rfft2(e, padded) * np.fft.rfft2(kernel, padded),
                             padded)[r:r + shape[0], r:r + shape[1]]
    model = ForwardModel(curve, PIXEL, psf=parse_psf(f"gaussian {SIGMA} um"))
    assert correction._symmetric_terms(model) is not None  # the compiled blur
    blurred = correction._blur(model, e)
    assert np.abs(blurred - expected).max() < 1e-12
