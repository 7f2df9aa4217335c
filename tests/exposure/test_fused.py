"""The compiled heights -> gray -> error pass gives the numpy path's numbers exactly."""

from __future__ import annotations

import numba  # noqa: F401 (loaded: the compiled pass applies)
import numpy as np
import pytest

from graylitho_cad.errors import DepthError
from graylitho_cad.exposure import fused
from graylitho_cad.exposure.calibration.calibrations import (
    FittedCalibration,
    LinearCalibration,
    load_calibration,
)
from graylitho_cad.exposure.calibration.contrast import ContrastCurve, fit_curve
from graylitho_cad.exposure.forward import model as forward
from graylitho_cad.exposure.forward.model import ErrorSums, ForwardModel
from graylitho_cad.exposure.fused_kernels import pairwise_sum
from graylitho_cad.exposure.mask import depth_from_heights, gray_from_depth


def numpy_path(heights, *, max_depth, polarity, calibration, tone, model):
    depth = depth_from_heights(heights, max_depth=max_depth, polarity=polarity)
    gray = gray_from_depth(depth, calibration, tone=tone)
    score = ErrorSums(max_depth)
    score.add(model.predict(gray, blur=False), depth)
    return gray, depth, score


def calibrations():
    grays = np.arange(0, 256, 5)
    sharp = fit_curve(ContrastCurve.from_points(
        grays, np.where(grays > 30, 8.0 * (1 - np.exp(-(grays - 30) / 5.5)), 0.0)),
        model="pchip")
    return {"linear": LinearCalibration(10.0), "linear-16": LinearCalibration(10.0, g_max=4095),
            "illustrative": load_calibration("illustrative-thick-positive", max_depth=10.0),
            "sharp": FittedCalibration(sharp), "sharp-16-levels": FittedCalibration(sharp,
                                                                                    levels=16)}


def heights_for(max_depth: float, shape=(70, 301)) -> np.ndarray:
    rng = np.random.default_rng(5)
    h = rng.uniform(0, max_depth, shape)
    h[:5] = 0.0          # untouched
    h[5:9] = max_depth   # full height
    h[9, :50] = np.linspace(0, max_depth, 50)
    return h


@pytest.mark.parametrize("name", list(calibrations()))
@pytest.mark.parametrize("polarity, tone", [("resist", "positive"), ("mold", "positive"),
                                            ("resist", "negative")])
def test_the_compiled_pass_is_the_numpy_path(monkeypatch, name, polarity, tone):
    monkeypatch.setattr(forward, "SUM_BLOCK", 4096)  # several blocks and a partial one
    calibration = calibrations()[name]
    max_depth = min(10.0, calibration.max_reach)
    model = ForwardModel(calibration, 0.5, tone=tone)
    heights = heights_for(max_depth)
    assert fused.applies(calibration, model)
    gray, depth, clipped, score = fused.calibrate_window(
        heights, max_depth=max_depth, polarity=polarity, calibration=calibration, tone=tone,
        model=model, with_depth=True)
    want_gray, want_depth, want_score = numpy_path(heights, max_depth=max_depth,
                                                   polarity=polarity, calibration=calibration,
                                                   tone=tone, model=model)
    assert clipped == 0
    assert gray.dtype == want_gray.dtype and gray.tobytes() == want_gray.tobytes()
    assert depth.tobytes() == want_depth.tobytes()
    assert vars(score) == vars(want_score)  # the sum of squares to the last bit
    if name == "linear" and tone == "positive":  # and the closed form: round(255 d / D)
        assert np.array_equal(gray, np.floor(255 * want_depth / 10.0 + 0.5).astype(np.uint8))


def test_errors_are_the_numpy_paths():
    calibration = calibrations()["illustrative"]
    model = ForwardModel(calibration, 0.5)
    reach = calibration.max_reach
    tall = np.full((4, 4), 12.0)
    options = {"calibration": calibration, "tone": "positive", "model": model}
    with pytest.raises(DepthError, match=r"a height of 12 µm exceeds max_depth=10 µm"):
        fused.calibrate_window(tall, max_depth=10.0, polarity="resist", **options)
    deep = np.zeros((3, 3))  # max_depth beyond the curve's reach: every pixel too deep
    with pytest.raises(DepthError) as expected:
        numpy_path(deep, max_depth=reach + 5, polarity="resist", **options)
    with pytest.raises(DepthError) as got:
        fused.calibrate_window(deep, max_depth=reach + 5, polarity="resist", **options)
    assert str(got.value) == str(expected.value) and "beyond what" in str(got.value)
    # A model of another calibration object: not the compiled pass.
    assert not fused.applies(calibration, ForwardModel(LinearCalibration(10.0), 0.5))


@pytest.mark.parametrize("case", ["clip", "levels", "response", "no model"])
def test_where_it_does_not_apply_the_numpy_path_renders(case):
    calibration = {"clip": LinearCalibration(10.0, clip=True),
                   "levels": LinearCalibration(10.0, levels=8)}.get(case, LinearCalibration(10.0))
    model = None if case == "no model" else ForwardModel(calibration, 0.5)
    if case == "response":
        from graylitho_cad.exposure.calibration.response import GrayResponse

        model = ForwardModel(calibration, 0.5, response=GrayResponse(
            255, table=[(0, 0.0), (128, 0.3), (255, 1.0)]))
    assert not fused.applies(calibration, model)
    assert fused.calibrate_window(np.zeros((2, 2)), max_depth=10.0, polarity="resist",
                                  calibration=calibration, tone="positive", model=model) is None


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 127, 128, 129, 255, 1000, 4096, 32768, 32771])
def test_the_compiled_sum_is_numpys_sum_to_the_last_bit(n):
    values = np.random.default_rng(n).uniform(0, 1, n + 3) ** 2
    assert pairwise_sum(values, 0, n) == values[:n].sum()
    assert pairwise_sum(values, 3, n) == values[3:].sum()


def test_a_small_canvas_waits_for_the_compiled_pass_to_be_loaded(monkeypatch):
    import sys

    calibration = LinearCalibration(10.0)
    model = ForwardModel(calibration, 0.5)
    monkeypatch.delitem(sys.modules, "graylitho_cad.exposure.fused_kernels")
    assert not fused.applies(calibration, model, canvas_pixels=1920 * 1080)
    assert fused.applies(calibration, model, canvas_pixels=fused.FUSED_PIXELS)
    assert fused.calibrate_window(np.zeros((2, 2)), max_depth=10.0, polarity="resist",
                                  calibration=calibration, tone="positive", model=model) is None
