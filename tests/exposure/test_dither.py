"""Floyd-Steinberg error diffusion in exposure."""

from __future__ import annotations

import numpy as np
import pytest

from graylitho_cad.errors import DepthError
from graylitho_cad.exposure.calibration.calibrations import FittedCalibration, LinearCalibration
from graylitho_cad.exposure.calibration.contrast import ContrastCurve, fit_curve
from graylitho_cad.exposure.forward.model import ForwardModel
from graylitho_cad.exposure.halftone.dither import floyd_steinberg


def block_means(a, n=8):
    rows, cols = (a.shape[0] // n) * n, (a.shape[1] // n) * n
    return a[:rows, :cols].reshape(rows // n, n, cols // n, n).mean(axis=(1, 3))


@pytest.fixture(scope="module")
def fitted():
    g = np.floor(np.linspace(1, 150, 50) + 0.5).astype(int)
    depth = np.where(g > 10, 25 * np.log(np.maximum(g, 1) / 10) / np.log(15), 0.0)
    return FittedCalibration(fit_curve(ContrastCurve.from_points(g, depth), model="hd", cv=False),
                             levels=16)


def slow_ramp(reach, rows=64, cols=512):
    return np.tile(np.linspace(0.0, reach, cols), (rows, 1))


@pytest.mark.slow
@pytest.mark.parametrize("make", [lambda: LinearCalibration(10.0, levels=6), "fitted"])
def test_local_mean_light_beats_nearest_rounding(make, fitted):
    # Light adds up: the depth a block of pixels develops together is f(mean exposure).
    cal = fitted if make == "fitted" else make()
    model = ForwardModel(cal, pixel=1.0)
    design = slow_ramp(cal.max_reach * 0.999)
    target = model.target_exposure(design)

    def developed(gray):
        return model.develop(block_means(model.exposure(gray)))

    fs = floyd_steinberg(design, cal)
    nearest = cal.depth_to_gray(design)
    want = model.develop(block_means(target))
    err_fs = np.sqrt(np.mean((developed(fs) - want) ** 2))
    err_nearest = np.sqrt(np.mean((developed(nearest) - want) ** 2))
    assert err_fs < 0.25 * err_nearest, (err_fs, err_nearest)
    # Every pixel is one of the levels around its target exposure (the error is bounded).
    light = model.exposure(cal.usable_levels())
    assert np.max(np.abs(model.exposure(fs) - target)) < np.max(np.diff(light)) * 1.5


def test_deterministic_and_only_achievable_levels(fitted):
    rng = np.random.default_rng(0)
    design = rng.uniform(0, fitted.max_reach, (40, 60))
    a, b = floyd_steinberg(design, fitted), floyd_steinberg(design.copy(), fitted)
    assert np.array_equal(a, b) and a.dtype == np.uint8
    assert set(np.unique(a).tolist()) <= set(fitted.usable_levels().tolist())


def test_zero_depth_stays_gray_zero():
    cal = LinearCalibration(10.0, levels=4)
    design = np.zeros((50, 50))
    design[10:40, 10:40] = 1.7  # between levels 0 and 3.33 µm: dithered inside only
    design[20:30, 20:30] = 0.0  # an unexposed island inside
    gray = floyd_steinberg(design, cal)
    assert np.all(gray[design == 0] == 0)
    inner = gray[10:40, 10:40][design[10:40, 10:40] > 0]
    assert 0.3 < np.mean(inner > 0) < 0.7  # about 1.7 / 3.33 of the pixels are lit


def test_scan_direction_matters_but_both_preserve_the_mean():
    cal = LinearCalibration(10.0, levels=3)
    design = np.full((32, 32), 2.0)
    serp = floyd_steinberg(design, cal)
    raster = floyd_steinberg(design, cal, serpentine=False)
    assert not np.array_equal(serp, raster)
    for gray in (serp, raster):
        assert cal.gray_to_depth(gray).mean() == pytest.approx(2.0, abs=0.1)


def test_sixteen_bit():
    cal = LinearCalibration(10.0, g_max=65535, levels=9)
    gray = floyd_steinberg(slow_ramp(10.0, rows=8, cols=64), cal)
    assert gray.dtype == np.uint16 and gray.max() == 65535


def test_reach_and_sign_are_checked(fitted):
    with pytest.raises(DepthError, match=r"deepest reachable depth"):
        floyd_steinberg(np.full((4, 4), fitted.max_reach + 1), fitted)
    with pytest.raises(DepthError, match=r"depth -1 µm is negative"):
        floyd_steinberg(np.full((4, 4), -1.0), fitted)
    with pytest.raises(ValueError, match=r"takes a 2-D depth map, not 1-D"):
        floyd_steinberg(np.zeros(4), fitted)
    clipped = FittedCalibration(fitted.fit, levels=16, clip=True)
    with pytest.warns(UserWarning, match=r"^16 depths beyond"):
        gray = floyd_steinberg(np.full((4, 4), fitted.max_reach + 1), clipped)
    assert np.all(gray == fitted.reach_gray)


def test_an_unmeasured_gray_response_is_a_warning_for_diffusion(tmp_path):
    """Error diffusion adds the exposures of different levels: through a response nobody
    measured (linear assumed) that is said; a profile with a measured table is not warned."""
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.pipeline.render_recipe import render

    body = ("canvas: {size: [40, 20], pixel: 0.5}\nmax_depth: 5\npolarity: mold\n"
            "calibration: linear\ndither: floyd-steinberg\nMACHINEshapes:\n"
            "  - {type: ramp, at: [20, 10], size: [30, 16], height: 5}\n")
    (tmp_path / "m.yaml").write_text(
        "name: m\nframe: {value: [1920, 1080], source: s}\n"
        "objectives: {a: {value: 0.5, source: s}}\ngray_range: {value: [0, 255], source: s}\n"
        "response: {value: [[0, 0], [128, 0.4], [255, 1]], source: measured with cells}\n")
    plain, measured = tmp_path / "plain.yaml", tmp_path / "measured.yaml"
    plain.write_text(body.replace("MACHINE", ""))
    measured.write_text(body.replace("MACHINE", "machine: m.yaml\n"))
    with pytest.warns(UserWarning, match=r"gray response is not measured .* error diffusion"):
        render(load_recipe(plain))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        done = render(load_recipe(measured))
    assert not any("gray response" in w for w in done.warnings)
