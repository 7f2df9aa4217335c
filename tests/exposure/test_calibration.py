"""Contrast curves: reading, validation, monotone fits, inversion, storage and lookup."""

from __future__ import annotations

import argparse
import re
import shutil

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from graylitho_cad.cli import main
from graylitho_cad.cli.calibrate import register as register_calibrate
from graylitho_cad.errors import CalibrationError, DepthError, InputFileError, OutputExistsError
from graylitho_cad.exposure.calibration import contrast
from graylitho_cad.exposure.calibration.calibrations import (
    BUNDLED_DIR,
    DEPTH_RESOLUTION,
    FittedCalibration,
    LinearCalibration,
    allowed_levels,
    load_calibration,
)
from graylitho_cad.exposure.calibration.chip import make_chip, manifest_text
from graylitho_cad.exposure.calibration.contrast import (
    ContrastCurve,
    fit_curve,
    read_curve,
    read_fit,
)

GRAYS = np.floor(np.linspace(1, 150, 50) + 0.5).astype(int)


def known_curve(g):
    """Ground truth of the acceptance test: a thick positive resist that absorbs without bleaching.

    The dose reaching depth d falls as exp(-d / L) and the resist clears where it exceeds the
    threshold dose, so d = L ln(g / g0): threshold at gray 10, 25 µm at gray 150.
    """
    g = np.asarray(g, dtype=np.float64)
    return np.where(g > 10, 25.0 * np.log(np.maximum(g, 1e-9) / 10) / np.log(15), 0.0)


def saturating_curve(g):
    """A threshold at gray 12, then a saturating exponential rise: none of the model families."""
    g = np.asarray(g, dtype=np.float64)
    return np.where(g > 12, 29.0 * (1 - np.exp(-(g - 12) / 72.0)), 0.0)


def noisy_curve(truth, *, seed=7, noise=0.3) -> ContrastCurve:
    rng = np.random.default_rng(seed)
    return ContrastCurve.from_points(GRAYS, truth(GRAYS) + rng.normal(0, noise, GRAYS.size))


@pytest.fixture(scope="module")
def acceptance_fit():
    return fit_curve(noisy_curve(known_curve), model="auto", name="known")


# --- linear ------------------------------------------------------------------------------------


def test_linear_rule_is_unchanged():
    cal = LinearCalibration(15.0)
    depth = np.linspace(0, 15, 1001)
    assert np.array_equal(cal.depth_to_gray(depth), np.floor(depth * 17 + 0.5).astype(np.uint8))
    with pytest.raises(DepthError, match=r"beyond what the linear calibration .* reaches"):
        cal.depth_to_gray(np.array([15.1]))


def test_linear_levels_restricts_to_evenly_spaced_levels():
    cal = LinearCalibration(10.0, levels=5)
    gray = cal.depth_to_gray(np.linspace(0, 10, 101))
    assert set(np.unique(gray).tolist()) == {0, 64, 128, 191, 255}
    assert cal.depth_to_gray(np.array([1.2, 1.3]))[0] == 0  # 1.2 < 1.255, half of 2.51
    assert cal.depth_to_gray(np.array([1.3]))[0] == 64


@pytest.mark.parametrize("levels", [1, 257, 2.5, True])
def test_levels_out_of_range(levels):
    with pytest.raises(CalibrationError, match=r"levels=.* must be an integer in 2\.\.256"):
        allowed_levels(255, levels)


def test_linear_clip_counts_and_warns():
    cal = LinearCalibration(10.0, clip=True)
    depth = np.array([5.0, 11.0, 12.0])
    assert cal.count_beyond_reach(depth) == 2
    with pytest.warns(UserWarning, match=r"^2 depths beyond the deepest reachable depth 10 µm"):
        gray = cal.depth_to_gray(depth)
    assert gray.tolist() == [128, 255, 255]


# --- reading and validation --------------------------------------------------------------------


def write(tmp_path, text, name="curve.csv", mode="w"):
    path = tmp_path / name
    if mode == "w":
        path.write_text(text, encoding="utf-8")
    else:
        path.write_bytes(text)
    return path


GOOD = "gray,depth_um\n" + "".join(f"{g},{g / 10}\n" for g in range(10, 100, 10))


def test_reads_points_sorted_with_hash(tmp_path):
    text = "# measured 2025-01-01\ngray,depth_um,std_um\n30,3.0,0.1\n\n10,1.0,\n20,2.0,0.2\n"
    path = write(tmp_path, text)
    curve = read_curve(path)
    assert curve.gray.tolist() == [10, 20, 30]
    assert curve.depth.tolist() == [1.0, 2.0, 3.0]
    assert np.isnan(curve.std[0]) and curve.std[1:].tolist() == [0.2, 0.1]
    import hashlib

    assert curve.sha256 == hashlib.sha256(text.encode()).hexdigest()
    # A row without std takes the median std as weight.
    assert curve.weights.tolist() == pytest.approx([1 / 0.15**2, 1 / 0.04, 1 / 0.01])


@pytest.mark.parametrize("body, message", [
    ("gray,depth_um\n1,abc\n", r"curve\.csv line 2: depth_um='abc' is not a number"),
    ("gray,depth_um\nx,1\n", r"curve\.csv line 2: gray='x' is not a number"),
    ("gray,depth_um\n1,1\n2,nan\n", r"curve\.csv line 3: depth_um='nan' is not a finite number"),
    ("gray,depth_um\n1,inf\n", r"line 2: depth_um='inf' is not a finite number"),
    ("gray,depth_um\n5,1\n6,2\n5,3\n", r"curve\.csv line 4: gray=5 repeats line 2"),
    ("gray,depth_um\n300,1\n", r"line 2: gray=300 is outside the machine's range 0\.\.255"),
    ("gray,depth_um\n-1,1\n", r"line 2: gray=-1 is outside the machine's range 0\.\.255"),
    ("gray,depth_um\n2.5,1\n", r"line 2: gray=2\.5 is not an integer level"),
    ("gray,width\n1,1\n", r"curve\.csv line 1: unknown column 'width'; the header must be "),
    ("gray,std_um\n1,1\n", r"line 1: missing column 'depth_um'"),
    ("depth_um\n1\n", r"line 1: missing column 'gray'"),
    ("gray,depth_um,gray\n1,1,1\n", r"line 1: unknown column|repeated column"),
    ("", r"curve\.csv is empty: expected a header gray,depth_um"),
    ("# only a comment\n", r"curve\.csv is empty"),
    ("gray,depth_um\n", r"curve\.csv has a header but no data rows"),
    ("id,gray,x_um,y_um,size_um,depth_um\n1,10,5,5,1,\n",
     r"line 2: depth_um is empty \(fill in the measured depth or delete the line\)"),
    ("gray,depth_um\n1,-3\n", r"line 2: depth -3 µm is negative beyond measurement noise"),
    ("gray,depth_um,std_um\n1,1,0\n", r"line 2: std_um=0 must be > 0"),
    ("gray,depth_um,std_um\n1,1,-0.2\n", r"line 2: std_um=-0\.2 must be > 0"),
    ("gray,depth_um\n1,1,3\n", r"line 2: 3 values where the header has 2 columns"),
    ("gray,depth_um\n1,0\n2,-0.1\n", r"no gray level developed any depth"),
])
def test_bad_csv_names_file_line_and_rule(tmp_path, body, message):
    path = write(tmp_path, body)
    with pytest.raises(CalibrationError, match=message):
        read_curve(path)


def test_gray_range_follows_g_max(tmp_path):
    path = write(tmp_path, "gray,depth_um\n1000,1\n")
    assert read_curve(path, g_max=4095).gray.tolist() == [1000]
    with pytest.raises(CalibrationError, match=r"gray=1000 is outside the machine's range "
                                               r"0\.\.255"):
        read_curve(path)


def test_not_utf8(tmp_path):
    path = write(tmp_path, b"gray,depth_um\n1,\xff\xfe\n", mode="b")
    with pytest.raises(CalibrationError, match=r"curve\.csv is not a UTF-8 text file"):
        read_curve(path)


def test_unreadable_file(tmp_path):
    with pytest.raises(InputFileError, match=r"^contrast curve .*missing\.csv does not exist$"):
        read_curve(tmp_path / "missing.csv")
    with pytest.raises(InputFileError, match=r"^contrast curve .* is a folder, not a regular "
                                             r"file$"):
        read_curve(tmp_path)  # a folder


@pytest.mark.parametrize("model, n, need", [("hd", 3, 4), ("sigmoid", 4, 5), ("poly", 6, 7),
                                            ("pchip", 3, 4)])
def test_too_few_points_for_model(model, n, need):
    curve = ContrastCurve.from_points(np.arange(1, n + 1) * 10, np.arange(1, n + 1) * 1.0)
    with pytest.raises(CalibrationError, match=rf"{n} points are too few for the {model} model "
                                               rf"\(it needs at least {need}\)"):
        fit_curve(curve, model=model)


def test_too_few_points_for_auto():
    curve = ContrastCurve.from_points([10, 20, 30, 40], [1.0, 2.0, 3.0, 4.0])
    with pytest.raises(CalibrationError, match=r"4 points are too few for the auto model "
                                               r"\(it needs at least 5\)"):
        fit_curve(curve)


def test_unknown_model_suggests():
    curve = ContrastCurve.from_points(GRAYS, known_curve(GRAYS))
    with pytest.raises(CalibrationError, match=r"unknown model 'sigmoidal' \(did you mean "
                                               r"'sigmoid'\? known: auto, hd"):
        fit_curve(curve, model="sigmoidal")


def test_filled_manifest_is_a_curve(tmp_path):
    chip = make_chip(count=12, levels=list(range(10, 130, 10)), pixel=5.0)
    lines = manifest_text(chip).splitlines()
    filled = [lines[0]] + [f"{line}{float(line.split(',')[1]) / 5:.2f}" for line in lines[1:]]
    path = write(tmp_path, "\n".join(filled) + "\n", name="chip.csv")
    curve = read_curve(path)
    assert curve.gray.tolist() == list(range(10, 130, 10))
    assert curve.depth.tolist() == pytest.approx([g / 5 for g in range(10, 130, 10)])


# --- metadata ----------------------------------------------------------------------------------


def test_sidecar_metadata_is_read_and_stored(tmp_path):
    csv = write(tmp_path, GOOD)
    (tmp_path / "curve.meta.yaml").write_text(
        "resist: AZ 4562\nthickness: 0.02 mm\ndate: 2025-03-04\nexposure_time: 2.5\n"
        "notes: first try\n", encoding="utf-8")
    curve = read_curve(csv)
    assert curve.metadata == {"resist": "AZ 4562", "thickness": 20.0, "date": "2025-03-04",
                              "exposure_time": 2.5, "notes": "first try"}
    fit = fit_curve(curve, model="pchip")
    assert fit.to_dict()["metadata"]["resist"] == "AZ 4562"


@pytest.mark.parametrize("text, message", [
    ("resist: x\nresit: y\n", r"meta\.yaml line 2: unknown metadata key 'resit' \(did you mean "
                              r"'resist'\? known: name, "),
    ("thickness: 3 inch\n", r"meta\.yaml line 1: thickness: .*unknown unit 'inch'"),
    ("illustrative: maybe\n", r"line 1: illustrative='maybe' must be true or false"),
    ("notes: [a, b]\n", r"line 1: notes=\['a', 'b'\] must be a number or a string"),
    ("- a\n- b\n", r"meta\.yaml: metadata must be a mapping"),
    ("resist: [unclosed\n", r"meta\.yaml line \d+: not valid YAML"),
])
def test_bad_metadata(tmp_path, text, message):
    meta = write(tmp_path, text, name="meta.yaml")
    with pytest.raises(CalibrationError, match=message):
        read_curve(write(tmp_path, GOOD), meta=meta)


# --- fits --------------------------------------------------------------------------------------


@pytest.mark.parametrize("model, truth, tol", [
    ("hd", lambda g: np.where(g > 10, 20 * np.log10(np.maximum(g, 1) / 10), 0.0), 0.12),
    ("sigmoid", lambda g: 30 / (1 + (60 / np.maximum(g, 1e-9)) ** 2.5), 0.15),
    ("poly", saturating_curve, 0.25),
    ("pchip", saturating_curve, 0.45),
])
def test_each_model_recovers_a_curve_of_its_family(model, truth, tol):
    curve = noisy_curve(truth, seed=3, noise=0.2)
    fit = fit_curve(curve, model=model, cv=False)
    g = np.arange(1, 151)
    assert np.max(np.abs(fit.evaluate(g) - truth(g))) < tol * 3
    assert np.sqrt(np.mean((fit.evaluate(g) - truth(g)) ** 2)) < tol


def test_auto_chooses_by_cross_validation_and_reports_it():
    truth = lambda g: np.where(g > 10, 20 * np.log10(np.maximum(g, 1) / 10), 0.0)  # noqa: E731
    fit = fit_curve(noisy_curve(truth), model="auto")
    scores = fit.cv["models"]
    assert set(scores) == {"hd", "sigmoid", "poly", "pchip"}
    assert fit.model == min(scores, key=lambda k: scores[k]["rms_um"]) == "hd"
    assert fit.cv["chosen"] == "hd" and fit.cv["selected_by"] == "auto"
    assert 0.2 < scores["hd"]["rms_um"] < 0.45  # about the 0.3 µm noise


def test_fit_stores_residuals_and_ranges(acceptance_fit):
    d = acceptance_fit.to_dict()
    assert d["measured_gray"] == [1, 150]
    assert d["valid_gray"][1] == 150 and 9 <= d["valid_gray"][0] <= 12
    assert d["depth_range_um"][1] == pytest.approx(known_curve(150), abs=0.3)
    res = np.asarray(d["points"]["residual_um"])
    assert len(res) == 50 and d["residuals"]["rms_um"] == pytest.approx(
        np.sqrt(np.mean(res**2)), abs=1e-6)
    assert d["source"]["sha256"] and d["cv"]["method"].startswith("leave-one-out")


# --- acceptance: developed masks against the best any 8-bit mask can do --------------------


def design_maps(n=200, reach=24.0):
    yy, xx = np.mgrid[0:n, 0:n] + 0.5
    ramp = np.broadcast_to(xx / n * reach, (n, n))
    sinus = 12.0 + 10.0 * np.sin(2 * np.pi * xx / 80) * np.sin(2 * np.pi * yy / 64)
    # A 4 x 4 array of spherical caps (diameter 48 px, sag 20) in resist polarity: d = D - h.
    pitch, radius_px, sag = 50.0, 24.0, 20.0
    curv = (radius_px**2 + sag**2) / (2 * sag)
    cx, cy = (xx % pitch) - pitch / 2, (yy % pitch) - pitch / 2
    r2 = cx**2 + cy**2
    h = np.where(r2 < radius_px**2, np.sqrt(np.maximum(curv**2 - r2, 0)) - (curv - sag), 0.0)
    lens = reach - h
    return {"ramp": ramp, "sinusoid": sinus, "lens array": lens}


def develop_against_optimum(fit, truth, design):
    """(RMS error, RMS error of the best 8-bit mask, max error), µm, developing with ``truth``."""
    cal = FittedCalibration(fit)
    assert design.max() <= cal.max_reach
    developed = truth(cal.depth_to_gray(design))
    # The best any 8-bit mask can do with the true curve: nearest achievable depth per pixel.
    levels = np.unique(truth(np.arange(256)))
    best = levels[np.searchsorted((levels[:-1] + levels[1:]) / 2, design)]
    return (np.sqrt(np.mean((developed - design) ** 2)), np.sqrt(np.mean((best - design) ** 2)),
            np.max(np.abs(developed - design)))


@pytest.mark.parametrize("name", ["ramp", "sinusoid", "lens array"])
def test_acceptance_masks_develop_close_to_optimum(acceptance_fit, name):
    assert acceptance_fit.model == "hd"
    rms, rms_best, worst = develop_against_optimum(acceptance_fit, known_curve,
                                                   design_maps()[name])
    assert rms <= 2 * rms_best, (rms, rms_best)
    assert worst <= 1.0


@pytest.mark.slow
def test_curve_outside_the_model_families_mostly_within_twice_the_optimum():
    # With 0.3 µm noise on 50 points a flexible fit is itself uncertain by about 0.1 µm, as much
    # as the quantization error, so a single draw can exceed 2x; the median over draws must not.
    ratios = []
    for seed in range(7, 12):
        fit = fit_curve(noisy_curve(saturating_curve, seed=seed), model="auto")
        for design in design_maps(n=100).values():
            rms, rms_best, worst = develop_against_optimum(fit, saturating_curve, design)
            ratios.append(rms / rms_best)
            assert worst <= 1.0
    assert np.median(ratios) <= 2.0 and max(ratios) <= 2.5, ratios


# --- inversion ---------------------------------------------------------------------------------


def test_round_trip_identity_on_valid_range(acceptance_fit):
    cal = FittedCalibration(acceptance_fit)
    g = np.arange(cal.threshold_gray, cal.reach_gray + 1)
    assert cal.level_table()[0][1:].tolist() == g.tolist()  # every level in range is usable
    assert np.array_equal(cal.depth_to_gray(cal.gray_to_depth(g)), g)


def test_depth_zero_threshold_and_reach(acceptance_fit):
    cal = FittedCalibration(acceptance_fit)
    first = cal.gray_to_depth(np.array([cal.threshold_gray]))[0]
    gray = cal.depth_to_gray(np.array([0.0, 1e-6, first / 3, first * 0.51, first]))
    assert gray.tolist() == [0, 0, 0] + [cal.threshold_gray] * 2
    assert cal.gray_to_depth(np.arange(cal.threshold_gray)).max() == 0.0
    with pytest.raises(DepthError, match=rf"depth 30 µm is beyond what calibration 'known' "
                                         rf"reaches \(deepest reachable depth "
                                         rf"{cal.max_reach:.4g} µm\)"):
        cal.depth_to_gray(np.array([1.0, 30.0]))
    with pytest.raises(DepthError, match=r"depth -1 µm is negative"):
        cal.depth_to_gray(np.array([-1.0]))
    with pytest.raises(CalibrationError, match=r"gray level 200 is outside the measured range "
                                               r"0\.\.150 of calibration 'known'"):
        cal.gray_to_depth(np.array([200]))


def test_clip_option(acceptance_fit):
    cal = FittedCalibration(acceptance_fit, clip=True)
    with pytest.warns(UserWarning, match=r"^3 depths beyond the deepest reachable depth"):
        gray = cal.depth_to_gray(np.array([5.0, 40.0, 41.0, 42.0]))
    assert gray.tolist()[1:] == [150, 150, 150]


def test_nearest_level_is_exact(acceptance_fit):
    cal = FittedCalibration(acceptance_fit)
    grays, depths = cal.level_table()
    d = np.random.default_rng(0).uniform(1e-3, cal.max_reach, 5000)
    chosen = cal.depth_to_gray(d).astype(int)
    brute = grays[np.argmin(np.abs(d[:, None] - depths[None, :]), axis=1)]
    assert np.array_equal(chosen, brute)


def sharp_curve(g):
    """A high-contrast resist: nothing below gray 30, then a fast rise that saturates near
    8 µm (gray 36 already develops about 5.4 µm)."""
    g = np.asarray(g, dtype=np.float64)
    return np.where(g > 30, 8.0 * (1 - np.exp(-(g - 30) / 5.5)), 0.0)


@pytest.mark.parametrize("levels", [4, 8])
def test_rounding_takes_the_nearest_developed_depth_gray_zero_included(levels):
    # The judge: the hidden curve itself and a brute-force search over the machine's levels.
    grays = np.arange(1, 256)
    fit = fit_curve(ContrastCurve.from_points(grays, sharp_curve(grays)), model="pchip")
    cal = FittedCalibration(fit, levels=levels)
    allowed = allowed_levels(255, levels)
    developed = sharp_curve(allowed)
    # A lens array's depths: every depth from 0 to the full sag, most of them shallow.
    r = np.linspace(0, 1, 4001)
    depth = 7.5 * (1 - np.sqrt(1 - r**2 * 0.99))
    chosen = cal.depth_to_gray(depth).astype(int)
    best = allowed[np.argmin(np.abs(depth[:, None] - developed[None, :]), axis=1)]
    rms = float(np.sqrt(np.mean((sharp_curve(chosen) - depth) ** 2)))
    optimum = float(np.sqrt(np.mean((sharp_curve(best) - depth) ** 2)))
    assert rms <= optimum + 0.02, (rms, optimum)
    shallow = depth < developed[1] / 2 - 0.05
    assert shallow.any() and np.all(chosen[shallow] == 0)


def test_levels_for_fitted(acceptance_fit):
    cal = FittedCalibration(acceptance_fit, levels=16)
    gray = cal.depth_to_gray(np.linspace(0, cal.max_reach, 500))
    allowed = set(allowed_levels(255, 16).tolist())
    assert set(np.unique(gray).tolist()) <= allowed
    assert cal.reach_gray == 136  # the highest of the 16 levels within the measured 1..150


def test_sixteen_bit_from_eight_bit_fit(acceptance_fit):
    cal8 = FittedCalibration(acceptance_fit)
    cal16 = FittedCalibration(acceptance_fit, g_max=65535)
    g = np.arange(20, 151)
    assert np.allclose(cal16.gray_to_depth(g * 257), cal8.gray_to_depth(g))
    out = cal16.depth_to_gray(np.array([0.0, 10.0, 20.0]))
    assert out.dtype == np.uint16 and out[0] == 0
    assert np.allclose(cal16.gray_to_depth(out), [0.0, 10.0, 20.0], atol=1e-3)


noisy_depths = st.lists(st.floats(min_value=-0.5, max_value=30.0, allow_nan=False), min_size=8,
                        max_size=40)


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(depths=noisy_depths, model=st.sampled_from(["pchip", "hd", "sigmoid", "poly"]))
@example(depths=[0.0] * 6 + [0.5, -0.5], model="pchip")  # noise that pools to nothing
def test_monotone_for_any_noisy_input(depths, model):
    if max(depths) <= 0:
        depths[0] = 1.0
    grays = np.floor(np.linspace(1, 200, len(depths)) + 0.5).astype(int)
    try:
        fit = fit_curve(ContrastCurve.from_points(grays, depths), model=model, cv=False)
    except CalibrationError as error:
        # Noise monotone in neither direction is no contrast curve: refused, with its reason.
        assert "monotone in neither direction within their noise" in str(error)
        return
    table = fit.evaluate(np.arange(0, 201))
    assert np.all(np.isfinite(table))
    if fit.direction == "falling":
        assert table[0] == pytest.approx(fit.top_depth) and np.all(np.diff(table) <= 0)
        cal = FittedCalibration(fit)
        g, d = cal.level_table()
        assert np.array_equal(cal.depth_to_gray(d), g)
        return
    assert table[0] == 0.0 and np.all(np.diff(table) >= 0)
    if table.max() <= DEPTH_RESOLUTION:
        # The noise pooled to nothing developed: such a curve is refused, with its reason.
        with pytest.raises(CalibrationError, match="no usable gray level removes material"):
            FittedCalibration(fit)
        return
    cal = FittedCalibration(fit)
    g, d = cal.level_table()
    assert np.array_equal(cal.depth_to_gray(d), g)


# --- storage and lookup ------------------------------------------------------------------------


def test_yaml_round_trip_gives_the_same_table(tmp_path, acceptance_fit):
    path = contrast.write_fit(acceptance_fit, tmp_path / "known.yaml")
    back = read_fit(path)
    a, b = FittedCalibration(acceptance_fit), FittedCalibration(back)
    assert np.array_equal(a.level_table()[1], b.level_table()[1])
    assert a.describe()["sha256"] == b.describe()["sha256"]
    with pytest.raises(OutputExistsError, match=r"known\.yaml exists; pass force=True"):
        contrast.write_fit(acceptance_fit, path)


@pytest.mark.parametrize("text, message", [
    ("a: 1\n", r"bad\.yaml: not a fitted calibration"),
    ("format: graylitho-calibration\nversion: 9\n", r"version=9 is not supported"),
    ("format: graylitho-calibration\nmodel: hd\n", r"the field 'parameters' is missing"),
    ("format: graylitho-calibration\nmodel: spline\nparameters: {}\ng_max: 255\n"
     "measured_gray: [1, 150]\n", r"unknown model 'spline'"),
    ("format: graylitho-calibration\nmodel: hd\nparameters: {slope: 1}\ng_max: 255\n"
     "measured_gray: [1, 150]\n", r"parameters of the hd model are malformed"),
    ("format: graylitho-calibration\nmodel: hd\nparameters: {threshold_gray: 5, "
     "depth_per_decade: -2}\ng_max: 255\nmeasured_gray: [1, 150]\n", r"is not monotone"),
    ("format: graylitho-calibration\nmodel: hd\nparameters: {}\ng_max: 255\n"
     "measured_gray: [1, 300]\n", r"measured_gray=\[1, 300\] must lie in 1\.\.g_max=255"),
    ("format: [\n", r"bad\.yaml line \d+: not valid YAML"),
])
def test_bad_fitted_yaml(tmp_path, text, message):
    with pytest.raises(CalibrationError, match=message):
        read_fit(write(tmp_path, text, name="bad.yaml"))


def test_bundled_yaml_is_the_fit_of_the_bundled_csv():
    csv = BUNDLED_DIR / "illustrative-thick-positive.csv"
    stored = (BUNDLED_DIR / "illustrative-thick-positive.yaml").read_text(encoding="utf-8")
    fit = fit_curve(read_curve(csv), name="illustrative-thick-positive")
    refit = contrast.dump_fit(fit)
    # The text is the same but for the last digits a scipy release may move in the fitted
    # numbers (1e-12 relative); the structure and every other value are exact.
    number = re.compile(r"-?\d+\.\d+(?:e[-+]?\d+)?")
    assert number.sub("#", refit) == number.sub("#", stored)
    assert np.allclose([float(x) for x in number.findall(refit)],
                       [float(x) for x in number.findall(stored)], rtol=1e-10, atol=0)
    assert "ILLUSTRATIVE, NOT MEASURED" in stored


def test_load_bundled_by_name():
    cal = load_calibration("illustrative-thick-positive", max_depth=20)
    assert isinstance(cal, FittedCalibration)
    desc = cal.describe()
    assert desc["kind"] == "fitted" and desc["illustrative"] is True and len(desc["sha256"]) == 64
    assert 24 < cal.max_reach < 27 and cal.reach_gray == 150


def test_load_linear_and_unknown_name(tmp_path):
    assert load_calibration("linear", max_depth=10, levels=4).levels == 4
    with pytest.raises(CalibrationError, match=r"unknown calibration 'ilustrative-thick-positive'"
                                               r" \(did you mean 'illustrative-thick-positive'\?"):
        load_calibration("ilustrative-thick-positive", max_depth=10, base_dir=tmp_path)
    with pytest.raises(CalibrationError, match=r"calibration file .*nope\.yaml does not exist"):
        load_calibration("nope.yaml", max_depth=10, base_dir=tmp_path)


@pytest.mark.slow
def test_lookup_order_and_csv_on_the_fly(tmp_path):
    local = tmp_path / "calibrations"
    local.mkdir()
    rng = np.random.default_rng(1)
    depth = saturating_curve(GRAYS) * 0.5 + rng.normal(0, 0.1, GRAYS.size)
    (local / "mine.csv").write_text("gray,depth_um\n" + "".join(
        f"{g},{d:.3f}\n" for g, d in zip(GRAYS, depth)), encoding="utf-8")
    cal = load_calibration("mine", max_depth=10, base_dir=tmp_path)
    assert isinstance(cal, FittedCalibration) and 11 < cal.max_reach < 14
    same = load_calibration("calibrations/mine.csv", max_depth=10, base_dir=tmp_path)
    assert np.array_equal(cal.level_table()[1], same.level_table()[1])
    # A local file of the bundled name wins over the bundled one.
    shutil.copy(local / "mine.csv", local / "illustrative-thick-positive.csv")
    shadow = load_calibration("illustrative-thick-positive", max_depth=10, base_dir=tmp_path)
    assert shadow.max_reach == pytest.approx(cal.max_reach)


# --- the calibrate command ---------------------------------------------------------------------


def run_calibrate(argv):
    parser = argparse.ArgumentParser()
    register_calibrate(parser.add_subparsers())
    args = parser.parse_args(["calibrate", *argv])
    return args.func(args)


def test_calibrate_command_writes_yaml_and_plot(tmp_path, capsys):
    csv = tmp_path / "m.csv"
    shutil.copy(BUNDLED_DIR / "illustrative-thick-positive.csv", csv)
    out, plot = tmp_path / "m.yaml", tmp_path / "m.png"
    assert run_calibrate([str(csv), "-o", str(out), "--plot", str(plot), "--model", "pchip"]) == 0
    printed = capsys.readouterr().out
    assert "model pchip (CV RMS" in printed and "reach" in printed and "valid gray" in printed
    assert read_fit(out).model == "pchip"
    from PIL import Image

    with Image.open(plot) as im:  # 11 x 7.6 in at 110 dpi
        assert im.size == (1210, 836) and im.mode in ("RGB", "RGBA")
    first = plot.read_bytes()
    assert run_calibrate([str(csv), "-o", str(out), "--plot", str(plot), "--model", "pchip",
                          "--force"]) == 0
    assert plot.read_bytes() == first  # deterministic
    with pytest.raises(OutputExistsError, match=r"m\.yaml exists; pass force=True"):
        run_calibrate([str(csv), "-o", str(out)])


def test_calibrate_command_bad_input(tmp_path):
    csv = write(tmp_path, "gray,depth_um\n1,x\n")
    with pytest.raises(CalibrationError, match=r"line 2: depth_um='x' is not a number"):
        run_calibrate([str(csv), "-o", str(tmp_path / "o.yaml")])
    with pytest.raises(CalibrationError, match=r"unknown model 'hdd'"):
        run_calibrate([str(csv), "-o", str(tmp_path / "o.yaml"), "--model", "hdd"])
    assert not (tmp_path / "o.yaml").exists()


@pytest.mark.parametrize("threshold, rise", [(12, 72.0), (31, 6.0)])
def test_pchip_threshold_is_where_removal_starts(threshold, rise):
    """A hidden curve with nothing removed up to ``threshold``: the fitted curve removes nothing
    up to the last gray measured at depth 0 (before, removal began at the zero block's mean
    gray, 5-6 for a threshold at 12)."""
    def truth(g):
        g = np.asarray(g, dtype=np.float64)
        return np.where(g > threshold, 20.0 * (1 - np.exp(-(g - threshold) / rise)), 0.0)

    grays = np.arange(1, 151, 3)
    rng = np.random.default_rng(4)
    depth = np.maximum(truth(grays) + rng.normal(0, 0.02, grays.size), 0.0)
    depth[grays <= threshold] = 0.0  # no resist removed: the profilometer reads 0
    fit = fit_curve(ContrastCurve.from_points(grays, depth), model="pchip")
    cal = FittedCalibration(fit)
    last_zero = int(grays[grays <= threshold].max())
    first_removed = int(grays[grays > threshold].min())
    assert last_zero < cal.threshold_gray <= first_removed
    g = np.arange(0, 151)
    assert np.all(cal.gray_to_depth(g[g <= last_zero]) == 0.0)


# --- lab files as labs write them ----------------------------------------------------------------


def lab_truth(g):
    """The hidden curve of the lab files: threshold at gray 20, saturating near 9 µm."""
    g = np.asarray(g, dtype=np.float64)
    return np.where(g > 20, 9.0 * (1 - np.exp(-(g - 20) / 60.0)), 0.0)


def test_a_lab_file_with_a_commented_header_and_dark_loss(tmp_path, capsys):
    """128 rows '#greylevel,thickness', the thickness change in µm, negative where resist was
    removed, 0.15 µm lost already at gray 0."""
    g = np.arange(0, 256, 2)
    rng = np.random.default_rng(9)
    change = -(0.15 + lab_truth(g)) + rng.normal(0, 0.01, g.size)
    path = tmp_path / "lab.csv"
    path.write_text("#greylevel,thickness\n" + "".join(f"{a},{b:.4f}\n" for a, b in zip(g, change)))
    curve = read_curve(path)
    assert curve.metadata["dark_loss_um"] == pytest.approx(0.15, abs=0.02)
    assert "commented header" in curve.read_as and "negative where resist was removed" \
        in curve.read_as and "dark loss" in curve.read_as
    cal = FittedCalibration(fit_curve(curve, model="pchip"))
    levels = np.arange(0, 255)
    assert np.max(np.abs(cal.gray_to_depth(levels) - lab_truth(levels))) < 0.08
    assert cal.describe()["dark_loss_um"] == pytest.approx(0.15, abs=0.02)
    out = tmp_path / "lab.yaml"
    assert main(["calibrate", str(path), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("calibrate: read lab.csv: commented header greylevel,thickness")
    assert read_fit(out).metadata["dark_loss_um"] == pytest.approx(0.15, abs=0.02)


@pytest.mark.parametrize("text, unit", [
    ("{g}\t{d}\n", 1.0),                                  # headerless, tab separated
    ("# exported 2024-05-01\n{g} {d}\n", 1.0),            # a comment, then bare numbers
    ("Grey level;Height (nm)\n{g};{r}\n", 1e-3),          # thickness left, nm, semicolons
    ("level,depth [nm]\n{g},{n}\n", 1e-3),                # depth in nm
    ("Gray, Thickness change (um)\n{g}, {c}\n", 1.0),    # a change, negative
])
def test_lab_files_of_every_usual_form(tmp_path, text, unit):
    g = np.arange(0, 200, 5)
    d = lab_truth(g)
    head, row = text.rsplit("\n", 2)[0], text.rsplit("\n", 2)[1]
    if "{g}" in head:
        head, row = "", head
    body = "".join(row.format(g=a, d=f"{b:.5f}", r=f"{(12.0 - b) / unit:.3f}",
                              n=f"{b / unit:.3f}", c=f"{-b:.5f}") + "\n"
                   for a, b in zip(g, d))
    path = tmp_path / "lab.csv"
    path.write_text((head + "\n" if head else "") + body)
    curve = read_curve(path)
    assert curve.gray.tolist() == g.tolist()
    assert curve.depth == pytest.approx(d, abs=2e-3)
    assert curve.read_as


def test_unknown_lab_columns_are_named():
    with pytest.raises(CalibrationError, match=r"unknown column 'width \(um\)'"):
        contrast._parse_csv(b"gray,width (um)\n1,2\n", source="x.csv", g_max=255, metadata={},
                            label="line")
