"""The exposure model: point spreads, the forward model, prediction on every render, simulate,
proximity correction, error diffusion in exposure and negative (falling) contrast curves.

Correction and diffusion are judged by a forward model written here, independently of the
package's: an FFT convolution with a kernel built from the formula, and np.interp of the level
table in exposure.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import tifffile

from graylitho_cad import Recipe, Shape, render
from graylitho_cad.cli import main
from graylitho_cad.errors import CalibrationError, GrayLithoError
from graylitho_cad.exposure.calibration.calibrations import FittedCalibration, LinearCalibration
from graylitho_cad.exposure.calibration.contrast import ContrastCurve, fit_curve, level_table
from graylitho_cad.exposure.calibration.response import DoseScale, GrayResponse
from graylitho_cad.exposure.correction.correct import correct
from graylitho_cad.exposure.forward.model import ForwardModel, depth_error
from graylitho_cad.exposure.forward.simulate import predict
from graylitho_cad.exposure.halftone.dither import floyd_steinberg
from graylitho_cad.exposure.psf.spread import parse_psf

PIXEL = 0.5
SIGMA = 1.5


@pytest.fixture(scope="module")
def curve():
    """A nonlinear, thresholded positive-resist curve reaching about 25 µm at gray 150."""
    g = np.floor(np.linspace(1, 150, 50) + 0.5).astype(int)
    depth = np.where(g > 12, 30.0 * (1 - np.exp(-(g - 12) / 80.0)), 0.0)
    return FittedCalibration(fit_curve(ContrastCurve.from_points(g, depth), model="pchip",
                                       cv=False))


def integrated_gaussian(sigma, pixel, r):
    """The test's own pixel-integrated Gaussian: quadrature of the density over each pixel."""
    from scipy.integrate import quad

    density = lambda t: np.exp(-t * t / (2 * sigma**2))  # noqa: E731
    k = np.array([quad(density, (i - 0.5) * pixel, (i + 0.5) * pixel)[0]
                  for i in range(-r, r + 1)])
    return k / k.sum()


def independent_prediction(gray, calibration, sigma=SIGMA, pixel=PIXEL):
    """f(K * e): K a Gaussian integrated over each pixel of the same grid, applied by FFT with
    zero padding."""
    r = int(np.ceil(4 * sigma / pixel))
    k1 = integrated_gaussian(sigma, pixel, r)
    k = np.outer(k1, k1)
    e = np.asarray(gray, dtype=np.float64) / calibration.g_max
    rows, cols = e.shape
    shape = (rows + 2 * r, cols + 2 * r)
    blurred = np.fft.irfft2(np.fft.rfft2(e, shape) * np.fft.rfft2(k, shape), shape)
    blurred = blurred[r:r + rows, r:r + cols]
    levels, depth = calibration.developed_table()
    return np.interp(blurred, levels / calibration.g_max, depth)


def rms(a, b):
    return float(np.sqrt(np.mean((np.asarray(a) - b) ** 2)))


# --- point spreads ------------------------------------------------------------------------------


@pytest.mark.parametrize("spec", ["gaussian 1.5 um", {"kind": "gaussian", "sigma": "1500 nm"},
                                  {"kind": "lorentzian", "gamma": 0.8, "radius": 5},
                                  {"kind": "sum", "terms": [
                                      {"weight": 0.8, "kind": "gaussian", "sigma": 1},
                                      {"weight": 0.2, "kind": "gaussian", "sigma": 4}]}])
def test_kernels_are_normalised_symmetric_and_centred(spec):
    k = parse_psf(spec).kernel(PIXEL)
    assert k.shape[0] == k.shape[1] and k.shape[0] % 2 == 1
    assert k.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(k, k[::-1, ::-1]) and np.allclose(k, k.T)
    c = k.shape[0] // 2
    assert k[c, c] == k.max()


def test_gaussian_kernel_matches_its_formula_and_blur_matches_convolution():
    psf = parse_psf("gaussian 1.5 um")
    k = psf.kernel(PIXEL)
    r = k.shape[0] // 2
    assert r == 12  # 4 sigma = 6 µm = 12 pixels
    k1 = integrated_gaussian(1.5, PIXEL, r)
    assert np.allclose(k, np.outer(k1, k1), rtol=0, atol=1e-13)
    e = np.zeros((41, 41))
    e[20, 20] = 1.0
    assert np.allclose(psf.blur(e, PIXEL)[20 - r:21 + r, 20 - r:21 + r], k, atol=1e-15)


def test_measured_kernel_image(tmp_path):
    x = np.arange(-8, 9) * 0.25
    image = np.exp(-(x[:, None] ** 2 + x[None, :] ** 2) / (2 * 0.75**2)).astype(np.float32)
    tifffile.imwrite(tmp_path / "psf.tif", image)
    psf = parse_psf({"kind": "image", "file": "psf.tif", "pixel": 0.25}, base_dir=tmp_path)
    k = psf.kernel(0.5)  # each pixel holds 2 x 2 cells of the image
    assert k.shape == (11, 11)
    # The test's own area binning: the image as cells 0.025 µm apart, summed over each pixel.
    fine = np.kron(image.astype(np.float64), np.ones((10, 10)))  # 170 x 170 cells
    padded = np.pad(fine, 25)  # 220 = 11 pixels of 20 cells, the image's centre at the middle
    truth = padded.reshape(11, 20, 11, 20).sum(axis=(1, 3))
    assert np.allclose(k, truth / truth.sum(), atol=1e-7)


def integrated_blur(exposure, density, pixel, reach, n=41):
    """The test's own blur: every pixel a uniform square emitter, the density integrated over it
    by an n x n midpoint rule, summed over the emitters (the exposure 0 outside)."""
    r = int(np.ceil(reach / pixel))
    sub = (np.arange(n) - (n - 1) / 2) * (pixel / n)
    offsets = (np.arange(-r, r + 1)[:, None] * pixel + sub[None, :]).reshape(-1)
    weights = density(offsets[:, None], offsets[None, :])
    side = 2 * r + 1
    k = weights.reshape(side, n, side, n).sum(axis=(1, 3))
    k /= k.sum()
    rows, cols = exposure.shape
    out = np.zeros((rows + 2 * r, cols + 2 * r))
    for i in range(rows):
        for j in range(cols):
            out[i:i + side, j:j + side] += exposure[i, j] * k
    return out[r:r + rows, r:r + cols]


@pytest.mark.parametrize("spec, density, reach", [
    ("gaussian 0.25 um", lambda x, y: np.exp(-(x**2 + y**2) / (2 * 0.25**2)), 1.0),
    ("gaussian 0.5 um", lambda x, y: np.exp(-(x**2 + y**2) / (2 * 0.5**2)), 2.0),
    ({"kind": "lorentzian", "gamma": 0.3, "radius": 2},
     lambda x, y: np.where(x**2 + y**2 <= 4, 1 / (1 + (x**2 + y**2) / 0.09), 0.0), 2.0),
])
@pytest.mark.slow
def test_psf_is_integrated_over_the_pixel(spec, density, reach):
    """A PSF narrower than a pixel: sampled at pixel centres it was a delta (σ 0.25 µm) or a
    spike; integrated over each pixel it blurs as a uniform pixel through that PSF does."""
    exposure = np.random.default_rng(1).integers(0, 2, (14, 14)).astype(np.float64)
    truth = integrated_blur(exposure, density, PIXEL, reach)
    blurred = parse_psf(spec).blur(exposure, PIXEL)
    # In depth through a linear 15 µm resist: within 0.01 µm.
    assert 15 * np.max(np.abs(blurred - truth)) < 0.01


@pytest.mark.parametrize("spec, message", [
    ("gauss 1", r"must read 'gaussian SIGMA'"),
    ("gaussian -1 um", r"sigma=.* must be > 0"),
    ({"kind": "airy"}, r"kind='airy' must be one of gaussian, lorentzian, sum, image"),
    ({"kind": "lorentzian", "gamma": 1}, r"a lorentzian psf needs radius"),
    ({"kind": "gaussian", "sigma": 1, "radius": 2}, r"unknown key 'radius' for a gaussian"),
    ({"kind": "sum", "terms": [{"kind": "gaussian", "sigma": 1}]}, r"terms\[0\]: each term"),
    ({"kind": "image", "file": "missing.tif", "pixel": 1}, r"does not exist"),
    ("gaussian 1 furlong", r"unit"),
])
def test_bad_psf_is_one_clear_error(spec, message):
    with pytest.raises(CalibrationError, match=message):
        parse_psf(spec)


# --- the forward model ----------------------------------------------------------------------------


def test_without_psf_each_level_develops_exactly_its_depth(curve):
    model = ForwardModel(curve, PIXEL)
    gray = np.arange(0, 151, dtype=np.uint8).reshape(1, -1)
    assert np.array_equal(model.predict(gray), curve.gray_to_depth(gray))


def test_forward_model_matches_the_independent_one(curve):
    rng = np.random.default_rng(3)
    gray = rng.integers(0, 150, (60, 90)).astype(np.uint8)
    model = ForwardModel(curve, PIXEL, psf=parse_psf("gaussian 1.5 um"))
    assert np.allclose(model.predict(gray), independent_prediction(gray, curve), atol=1e-9)


def test_target_exposure_inverts_the_curve(curve):
    model = ForwardModel(curve, PIXEL)
    depth = np.linspace(0, curve.max_reach, 200)
    assert np.allclose(model.develop(model.target_exposure(depth)), depth, atol=1e-9)
    assert model.target_exposure(np.zeros(1))[0] == 0.0


def test_gray_response_table_and_dose():
    response = GrayResponse(255, table=((0, 0), (128, 0.25), (255, 1)))
    assert response.exposure(np.array([128, 255])).tolist() == [0.25, 1.0]
    with pytest.raises(CalibrationError, match=r"must run from \[0, 0\] to \[255, 1\]"):
        GrayResponse(255, table=((0, 0), (255, 0.9)))
    with pytest.raises(CalibrationError, match=r"must not fall"):
        GrayResponse(255, table=((0, 0), (100, 0.5), (200, 0.4), (255, 1)))
    dose = DoseScale(irradiance=1920.0, time=5.0)
    assert dose.full_dose == 9600.0 and dose.exposure(np.array([4800.0]))[0] == 0.5
    with pytest.raises(CalibrationError, match=r"is beyond any dose"):
        DoseScale(irradiance=1e300, time=1e300)
    with pytest.raises(CalibrationError, match=r"time=0 must be a number > 0"):
        DoseScale(irradiance=1.0, time=0)


def test_simulate_in_tiles_equals_one_piece(curve):
    rng = np.random.default_rng(5)
    gray = rng.integers(0, 150, (150, 230)).astype(np.uint8)
    for spec in ("gaussian 1.5 um", {"kind": "lorentzian", "gamma": 1, "radius": 4}):
        model = ForwardModel(curve, PIXEL, psf=parse_psf(spec))
        whole = predict(gray, model)
        tiled = predict(gray, model, tile=64)
        if spec == "gaussian 1.5 um":
            assert np.array_equal(tiled, whole)  # direct separable sums: the same to the bit
        else:
            assert np.max(np.abs(tiled - whole)) < 1e-12  # FFT rounding only


# --- prediction on every render ----------------------------------------------------------------


def ramp_recipe(**options):
    return Recipe.create(size=(120, 40), pixel=PIXEL, max_depth=15, polarity="mold",
                         shapes=[Shape.of("ramp", size=[100, 30], height=15, at=(60, 20))],
                         **options)


def test_every_render_predicts_its_error_and_warns_when_far():
    good = render(ramp_recipe())
    stats = good.prediction.without_blur
    assert stats.rms < 0.05 and stats.fraction_off == 0.0
    assert good.prediction.with_blur is None and good.warnings == []
    flat = render(ramp_recipe(calibration="illustrative-thick-positive", levels=4))
    stats = flat.prediction.without_blur
    # Four levels of a curve reaching 25 µm: the ramp collapses to two terraces below 15 µm.
    assert stats.rms > 0.05 * 15
    assert any("far from the design" in w for w in flat.warnings)
    blurred = render(ramp_recipe(psf="gaussian 1.5 um"), keep=("depth", "predicted"))
    with_blur = blurred.prediction.with_blur
    # Blur rounds the ramp's edges: its error exceeds that of the levels alone.
    assert with_blur.rms > 10 * good.prediction.without_blur.rms
    assert with_blur.pixels == 240 * 80
    assert np.allclose(blurred.predicted, independent_prediction(blurred.gray,
                                                                 blurred.calibration))
    assert depth_error(blurred.predicted, blurred.depth, max_depth=15) == with_blur.to_dict()


@pytest.mark.slow
def test_cli_predicted_file_and_sidecar(tmp_path, capsys):
    recipe = tmp_path / "ramp.yaml"
    recipe.write_text("canvas: {size: [120, 40], pixel: 0.5}\nmax_depth: 15\npolarity: mold\n"
                      "calibration: illustrative-thick-positive\npsf: gaussian 1.5 um\n"
                      "shapes:\n  - {type: ramp, at: [60, 20], size: [100, 30], height: 15}\n")
    out = tmp_path / "m.tif"
    assert main(["render", str(recipe), "-o", str(out), "--predicted",
                 str(tmp_path / "p.tif")]) == 0
    printed = capsys.readouterr().out
    assert "ILLUSTRATIVE" in printed and "predicted depth error: as written RMS" in printed
    side = json.loads((tmp_path / "m.json").read_text())
    assert side["prediction"]["psf"] == {"kind": "gaussian", "sigma": 1.5}
    assert side["predicted_file"] == "p.tif"
    predicted = tifffile.imread(tmp_path / "p.tif")
    gray = tifffile.imread(out)
    assert predicted.dtype == np.float32
    cal = render(Recipe.create(size=(120, 40), pixel=0.5, max_depth=15, polarity="mold",
                               calibration="illustrative-thick-positive",
                               shapes=[Shape.of("cube", size=1, at=(5, 5))])).calibration
    assert np.allclose(predicted, independent_prediction(gray, cal), atol=1e-5)
    # simulate of that mask with the recipe gives the same map, and its error per shape
    assert main(["simulate", str(out), "--recipe", str(recipe), "-o",
                 str(tmp_path / "s.tif")]) == 0
    assert np.array_equal(tifffile.imread(tmp_path / "s.tif"), predicted)
    report = json.loads((tmp_path / "s.json").read_text())
    assert report["shapes"][0]["shape"].endswith("shapes[0] (ramp)")
    assert report["error"]["rms_um"] == pytest.approx(side["prediction"]["with_blur"]["rms_um"],
                                                      abs=1e-6)


def test_simulate_without_psf_returns_each_levels_depth(tmp_path):
    gray = np.tile(np.arange(0, 256, dtype=np.uint8), (4, 1))
    tifffile.imwrite(tmp_path / "m.tif", gray, resolution=(2e4, 2e4), resolutionunit="CENTIMETER")
    assert main(["simulate", str(tmp_path / "m.tif"), "--calibration", "linear", "--max-depth",
                 "15", "-o", str(tmp_path / "p.tif"), "-q"]) == 0
    out = tifffile.imread(tmp_path / "p.tif")
    assert np.array_equal(out, (LinearCalibration(15.0).gray_to_depth(gray)).astype(np.float32))
    assert json.loads((tmp_path / "p.json").read_text())["pixel_um"] == 0.5


@pytest.mark.parametrize("argv, message", [
    (["--calibration", "linear"], r"the linear calibration needs --max-depth"),
    (["--calibration", "linear", "--max-depth", "15", "--tile", "10"], r"multiple of 16"),
    (["--calibration", "linear", "--max-depth", "15", "--error", "e.tif"], r"give --recipe"),
])
def test_simulate_bad_input(tmp_path, capsys, argv, message):
    gray = np.zeros((4, 4), dtype=np.uint8)
    tifffile.imwrite(tmp_path / "m.tif", gray, resolution=(2e4, 2e4), resolutionunit="CENTIMETER")
    argv = [a if a != "e.tif" else str(tmp_path / "e.tif") for a in argv]
    assert main(["simulate", str(tmp_path / "m.tif"), "-o", str(tmp_path / "p.tif"),
                 *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and pytest.importorskip("re").search(message, err)


# --- proximity correction -----------------------------------------------------------------------


def corrected_gain(shape, curve, polarity="mold"):
    recipe = Recipe.create(size=(100, 60), pixel=PIXEL, max_depth=15, polarity=polarity,
                           shapes=[shape])
    rendering = render(recipe, calibration=curve)
    model = ForwardModel(curve, PIXEL, psf=parse_psf("gaussian 1.5 um"))
    # A cut at 150 iterations keeps it quick; the gain is there long before convergence.
    result = correct(rendering.depth, model, max_depth=15, start=rendering.gray,
                     max_iterations=150)
    before = rms(independent_prediction(rendering.gray, curve), rendering.depth)
    after = rms(independent_prediction(result.gray, curve), rendering.depth)
    assert result.before["rms_um"] == pytest.approx(before, abs=1e-6)
    assert result.after["rms_um"] == pytest.approx(after, abs=1e-6)
    # Rounding to levels keeps within 10 % of what the optimiser reached unrounded.
    assert after <= result.unrounded["rms_um"] * 1.10
    assert set(np.unique(result.gray).tolist()) <= set(curve.usable_levels().tolist())
    return before / after


@pytest.mark.slow
def test_correction_of_five_level_stairs(curve):
    gain = corrected_gain(Shape.of("stairs", size=[60, 40], steps=5, height=15, at=(50, 30)),
                          curve)
    assert gain >= 1.3, gain  # the ceiling is about 1.5: no light below 0 beside the stairs


@pytest.mark.slow
def test_correction_of_a_lens_array(curve):
    gain = corrected_gain(Shape.of("lens_array", lens={"diameter": 10, "sag": 4}, pitch=12,
                                   count=[5, 3], at=(50, 30)), curve)
    assert gain >= 3.0, gain


def test_correction_stops_on_its_tolerance_not_a_fixed_count(curve):
    """Judged by the test's own blur and curve: the default run goes on past 150 iterations
    while it still gains, and ends better than a cut at 150; a time budget of 0 stops it at
    once, and says so."""
    recipe = Recipe.create(size=(40, 30), pixel=PIXEL, max_depth=15, polarity="mold",
                           shapes=[Shape.of("lens_array", lens={"diameter": 10, "sag": 4},
                                            pitch=12, count=[3, 2], at=(20, 15))])
    rendering = render(recipe, calibration=curve)
    model = ForwardModel(curve, PIXEL, psf=parse_psf("gaussian 1.5 um"))
    cut = correct(rendering.depth, model, max_depth=15, start=rendering.gray,
                  max_iterations=150, tolerance=0.0)
    done = correct(rendering.depth, model, max_depth=15, start=rendering.gray)
    assert cut.stopped == "iterations" and done.stopped in ("tolerance", "converged")
    assert done.iterations > 150 and done.describe()["stopped"] == done.stopped
    judged = [rms(independent_prediction(c.gray, curve), rendering.depth) for c in (cut, done)]
    assert judged[1] < 0.98 * judged[0], judged
    hurried = correct(rendering.depth, model, max_depth=15, start=rendering.gray,
                      time_budget=0.0)
    assert hurried.stopped == "time budget"
    assert any("time budget of 0 s" in note for note in hurried.notes)


@pytest.mark.slow
def test_render_correct_needs_a_psf_and_reports_the_gain(tmp_path, capsys):
    with pytest.raises(GrayLithoError, match=r"correction needs a psf"):
        render(ramp_recipe(correction=True))
    done = render(ramp_recipe(psf="gaussian 1.5 um", calibration="illustrative-thick-positive",
                              correction=True))
    c = done.prediction.correction
    assert c is done.correction and c.after.rms < c.before.rms
    assert done.prediction.with_blur.rms == pytest.approx(c.after.rms)


# --- error diffusion in exposure ----------------------------------------------------------------


def diffuse_in_depth(depth, calibration):
    """Day-one error diffusion, in depth (the reference the exposure version must beat)."""
    gray, level_depth = calibration.level_table()
    rows, cols = depth.shape
    out = np.zeros((rows, cols), dtype=np.int64)
    err = np.zeros((rows + 1, cols + 2))
    for r in range(rows):
        rev = r % 2 == 1
        step = -1 if rev else 1
        for i in range(cols):
            c = cols - 1 - i if rev else i
            if depth[r, c] == 0:
                continue
            want = depth[r, c] + err[r, c + 1]
            j = int(np.argmin(np.abs(level_depth - want)))
            out[r, c] = j
            e = want - level_depth[j]
            err[r, c + 1 + step] += e * 7 / 16
            err[r + 1, c + 1 - step] += e * 3 / 16
            err[r + 1, c + 1] += e * 5 / 16
            err[r + 1, c + 1 + step] += e * 1 / 16
    return gray[out]


def test_diffusion_in_exposure_keeps_the_blurred_mean_depth(curve):
    coarse = FittedCalibration(curve.fit, levels=9)  # levels 32 gray apart
    # A slow ramp over the first micrometres, across the curve's threshold.
    design = np.tile(np.linspace(0.05, 6.0, 400), (80, 1))
    interior = (slice(20, 60), slice(20, 380))

    def bias(gray):
        """The blurred depth's mean error in blocks of 40 rows x 10 columns (5 µm of ramp)."""
        error = (independent_prediction(gray, coarse) - design)[interior]
        return error.reshape(40, 36, 10).mean(axis=(0, 2))

    in_exposure = bias(floyd_steinberg(design, coarse))
    in_depth = bias(diffuse_in_depth(design, coarse))
    assert np.abs(in_exposure).max() < 0.1, np.abs(in_exposure).max()
    assert np.abs(in_depth).max() > 1.0, np.abs(in_depth).max()


# --- negative resists -----------------------------------------------------------------------------


def falling_curve(noise=0.2, seed=1):
    rng = np.random.default_rng(seed)
    g = np.floor(np.linspace(1, 150, 50) + 0.5).astype(int)
    kept = np.where(g > 20, 20 * (1 - np.exp(-(g - 20) / 40.0)), 0.0)
    return g, 20.0 - kept + rng.normal(0, noise, g.size)


def test_negative_resist_curve_round_trips():
    g, depth = falling_curve()
    fit = fit_curve(ContrastCurve.from_points(g, depth))
    assert fit.direction == "falling" and fit.top_depth == pytest.approx(20, abs=0.3)
    table = fit.evaluate(np.arange(151))
    assert np.all(np.diff(table) <= 0)
    cal = FittedCalibration(fit)
    design = np.linspace(cal.min_reach, cal.max_reach, 300).reshape(10, 30)
    gray = cal.depth_to_gray(design)
    predicted = ForwardModel(cal, PIXEL).predict(gray)
    steps = np.abs(np.diff(cal.level_table()[1]))
    assert np.max(np.abs(predicted - design)) <= steps.max() / 2 + 1e-9
    assert gray[0, 0] > gray[-1, -1]  # the deepest depth is the least light
    with pytest.raises(GrayLithoError, match=r"shallower than"):
        cal.depth_to_gray(np.array([cal.min_reach / 2]))
    # The fitted file keeps the direction.
    again = FittedCalibration(fit_curve(ContrastCurve.from_points(g, depth)))
    assert np.array_equal(again.level_table()[1], cal.level_table()[1])
    _, lv_gray, lv_depth = level_table(fit, g_max=255)
    assert np.all(np.diff(lv_depth) < 0)


def test_negative_curve_with_tone_negative_is_refused():
    g, depth = falling_curve()
    cal = FittedCalibration(fit_curve(ContrastCurve.from_points(g, depth)))
    with pytest.raises(GrayLithoError, match=r"already describes a negative resist"):
        render(ramp_recipe(tone="negative"), calibration=cal)


def test_curve_monotone_in_neither_direction_is_refused():
    g = np.floor(np.linspace(1, 150, 50) + 0.5).astype(int)
    hump = np.concatenate([np.linspace(0, 10, 25), np.linspace(10, 0, 25)])
    hump += np.random.default_rng(2).normal(0, 0.2, 50)
    with pytest.raises(CalibrationError, match=r"monotone in neither direction within their "
                                               r"noise"):
        fit_curve(ContrastCurve.from_points(g, hump))


# --- curves measured against dose -----------------------------------------------------------------


def dose_csv(path, dose, depth):
    path.write_text("dose_mJ_cm2,depth_um\n" + "".join(f"{float(a)!r},{float(b)!r}\n"
                                                     for a, b in zip(dose, depth)))
    return path


def test_a_curve_measured_against_dose_converts_through_the_machine(tmp_path):
    from graylitho_cad.exposure.calibration.contrast import read_curve

    g = np.floor(np.linspace(1, 150, 40) + 0.5)
    depth = np.where(g > 12, 30.0 * (1 - np.exp(-(g - 12) / 80.0)), 0.0)
    scale = DoseScale(irradiance=1920.0, time=5.0)
    path = dose_csv(tmp_path / "dose.csv", g / 255 * scale.full_dose, depth)
    by_dose = read_curve(path, dose=scale)
    assert np.allclose(by_dose.gray, g, atol=1e-6)
    assert by_dose.metadata["measured_against"] == "dose_mJ_cm2"
    by_gray = ContrastCurve.from_points(g.astype(int), depth)
    a = FittedCalibration(fit_curve(by_dose, model="pchip", cv=False))
    b = FittedCalibration(fit_curve(by_gray, model="pchip", cv=False))
    assert np.allclose(a.developed_table()[1], b.developed_table()[1], atol=1e-6)
    # Through a gamma-like response, the same doses are other gray levels.
    response = GrayResponse(255, table=((0, 0), (128, 0.25), (255, 1)))
    gamma = read_curve(path, dose=scale, response=response)
    assert np.allclose(response.exposure(gamma.gray), g / 255, atol=1e-9)
    with pytest.raises(CalibrationError, match=r"measured against dose .* needs the machine's "
                                               r"irradiance and exposure time"):
        read_curve(path)
    beyond = dose_csv(tmp_path / "beyond.csv", [0.0, 20000.0], [0.0, 5.0])
    with pytest.raises(CalibrationError, match=r"line 3: dose_mJ_cm2=20000.0 is outside the "
                                               r"machine's range 0..9600"):
        read_curve(beyond, dose=scale)


def test_a_dose_curve_of_another_exposure_time_is_refused(tmp_path):
    """The chip was exposed 5 s; a machine profile that says 10 s would halve every gray level
    through reciprocity. The metadata's exposure_time, or gray and dose columns together, show
    it."""
    from graylitho_cad.exposure.calibration.contrast import read_curve

    g = np.floor(np.linspace(1, 150, 20) + 0.5)
    depth = np.where(g > 12, 30.0 * (1 - np.exp(-(g - 12) / 80.0)), 0.0)
    chip = DoseScale(irradiance=1920.0, time=5.0)
    profile = DoseScale(irradiance=1920.0, time=10.0)
    path = dose_csv(tmp_path / "dose.csv", g / 255 * chip.full_dose, depth)
    (tmp_path / "dose.meta.yaml").write_text("exposure_time: 5 s\n")
    assert read_curve(path, dose=chip).gray == pytest.approx(g, abs=1e-6)
    with pytest.raises(CalibrationError, match=r"measured with exposure_time 5 s, but the "
                                               r"machine exposes 10 s: .* by 0\.5"):
        read_curve(path, dose=profile)
    both = tmp_path / "both.csv"
    both.write_text("gray,dose_mJ_cm2,depth_um\n" + "".join(
        f"{int(a)},{a / 255 * chip.full_dose:.6f},{b:.6f}\n" for a, b in zip(g, depth)))
    assert read_curve(both, dose=chip).gray.tolist() == g.astype(int).tolist()
    with pytest.raises(CalibrationError, match=r"doses are 0\.5 times what the machine's 1920 "
                                               r"mW/cm² x 10 s gives"):
        read_curve(both, dose=profile)


def test_calibrate_command_takes_irradiance_and_time(tmp_path, capsys):
    g = np.floor(np.linspace(1, 150, 30) + 0.5)
    depth = np.where(g > 12, 30.0 * (1 - np.exp(-(g - 12) / 80.0)), 0.0)
    path = dose_csv(tmp_path / "dose.csv", g / 255 * 9600.0, depth)
    out = tmp_path / "fit.yaml"
    assert main(["calibrate", str(path), "-o", str(out), "--irradiance", "1920"]) == 2
    assert "--irradiance and --exposure-time go together" in capsys.readouterr().err
    assert main(["calibrate", str(path), "-o", str(out), "--irradiance", "1920",
                 "--exposure-time", "5"]) == 0
    assert "full_dose_mJ_cm2: 9600.0" in out.read_text()


@pytest.mark.slow
def test_correction_in_windows_with_halos_still_corrects(curve):
    recipe = Recipe.create(size=(100, 60), pixel=PIXEL, max_depth=15, polarity="mold",
                           shapes=[Shape.of("lens_array", lens={"diameter": 10, "sag": 4},
                                            pitch=12, count=[7, 4], at=(50, 30))])
    rendering = render(recipe, calibration=curve)
    model = ForwardModel(curve, PIXEL, psf=parse_psf("gaussian 1.5 um"))
    whole = correct(rendering.depth, model, max_depth=15, start=rendering.gray,
                    max_iterations=150)
    windows = correct(rendering.depth, model, max_depth=15, start=rendering.gray, window=64,
                      max_iterations=150)
    before = rms(independent_prediction(rendering.gray, curve), rendering.depth)
    after = rms(independent_prediction(windows.gray, curve), rendering.depth)
    assert before / after >= 3.0, before / after  # 64 px windows: 6 of them, with halos
    assert after <= 2.0 * whole.after["rms_um"]
