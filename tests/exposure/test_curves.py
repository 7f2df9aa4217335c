"""Contrast-curve models as objects (fit returns a curve you call, invert and serialize) and the
fitted calibration file read through its schema model."""

from __future__ import annotations

import hashlib
import math
import re

import numpy as np
import pytest
from pydantic import ValidationError

from graylitho_cad.errors import CalibrationError
from graylitho_cad.exposure.calibration.calibrations import BUNDLED_DIR
from graylitho_cad.exposure.calibration.curves import (
    MODELS,
    Curve,
    HurterDriffield,
    Pchip,
    Points,
    Poly,
    Sigmoid,
)
from graylitho_cad.exposure.calibration.fit_file import CalibrationFile, parse_file, read_fit
from graylitho_cad.exposure.calibration.points import ContrastCurve

GRAY = np.arange(5.0, 256.0, 10.0)
FITTED = (BUNDLED_DIR / "illustrative-thick-positive.yaml").read_text(encoding="utf-8")


def points(depth: np.ndarray) -> Points:
    return Points(GRAY, np.asarray(depth, dtype=np.float64), np.ones(GRAY.size))


# ------------------------------------------------------------------------ curves as objects


def test_hd_fit_returns_the_curve_of_exact_data():
    # d = 6 log10(g / 20) above gray 20, written here from the closed form.
    depth = np.where(GRAY > 20, 6.0 * np.log10(np.maximum(GRAY, 20) / 20), 0.0)
    curve = HurterDriffield.fit(points(depth))
    assert isinstance(curve, HurterDriffield)
    assert curve.threshold_gray == pytest.approx(20, rel=1e-4)
    assert curve.depth_per_decade == pytest.approx(6, rel=1e-4)
    assert curve(GRAY) == pytest.approx(depth, abs=1e-4)


def test_sigmoid_fit_returns_the_curve_of_exact_data():
    depth = 12.0 / (1 + (90.0 / GRAY) ** 4)
    curve = Sigmoid.fit(points(depth))
    assert (curve.amplitude, curve.half_gray, curve.steepness) == pytest.approx(
        (12.0, 90.0, 4.0), rel=1e-4)


def test_sigmoid_fit_of_readings_no_sigmoid_follows_is_bounded(monkeypatch):
    """A ramp's levels read through a saturating resist, the last one hand-edited 14 µm too
    deep (and so of no spread, the heaviest by far): each start of the fit once wandered for
    2000 evaluations (and the cross-validation repeated it for every held-out level); now each
    stops within 400. A straight line, the slowest well-posed fit met, converges in about
    110, the same fit as before."""
    import scipy.optimize

    spent = []
    least_squares = scipy.optimize.least_squares

    def counted(*args, **kwargs):
        result = least_squares(*args, **kwargs)
        spent.append(result.nfev)
        return result

    monkeypatch.setattr(scipy.optimize, "least_squares", counted)
    gray = np.array([17, 51, 68, 85, 102, 119, 136, 153, 170, 187, 204, 221, 238, 255], float)
    depth = np.array([0.896, 4.386, 5.698, 6.784, 7.683, 8.423, 9.041, 9.551, 9.971, 10.319,
                      10.61, 10.851, 11.047, 25.001])
    # Each level weighted by its inverse variance: the edited one, a constant, weighs 7e10.
    weight = np.array([3249.4, 6209.1, 6119.5, 5826.7, 7743.6, 8956.1, 10167.1, 9378.8, 8913.7,
                       9225.8, 7635.7, 9811.6, 9480.8, 7.18e10])
    curve = Sigmoid.fit(Points(gray, depth, weight))
    assert len(spent) == 3 and max(spent) == Sigmoid.MAX_EVALUATIONS == 400
    assert math.isfinite(curve.amplitude)
    spent.clear()
    line = Sigmoid.fit(points(GRAY / 255 * 10))
    assert len(spent) == 3 and 50 < max(spent) < 200
    assert line(GRAY) == pytest.approx(GRAY / 255 * 10, abs=0.5)


def test_poly_and_pchip_fit_a_straight_line_exactly():
    depth = 0.05 * GRAY  # a straight line through (0, 0): every monotone model holds it
    for model in (Poly, Pchip):
        curve = model.fit(points(depth))
        assert curve(GRAY) == pytest.approx(depth, abs=1e-6), model.name


@pytest.mark.parametrize("curve, depth, gray", [
    # closed forms of each model solved for g by hand
    (HurterDriffield(threshold_gray=20.0, depth_per_decade=6.0), [0.0, 6.0, 12.0],
     [0.0, 200.0, 2000.0]),
    (Sigmoid(amplitude=12.0, half_gray=90.0, steepness=4.0), [6.0, 12 / 17, 12 * 16 / 17],
     [90.0, 45.0, 180.0]),
    # knots on one line: PCHIP is that line, d = g / 20 on [0, 200]
    (Pchip(gray=[0.0, 100.0, 200.0], depth_um=[0.0, 5.0, 10.0]), [0.0, 2.5, 7.5, 10.0],
     [0.0, 50.0, 150.0, 200.0]),
    # Bernstein coefficients k/4 * 8 make the linear t -> 8 t on [40, 240]
    (Poly(threshold_gray=40.0, degree=4, gray_scale=240.0,
          coefficients=[0.0, 2.0, 4.0, 6.0, 8.0]), [0.0, 2.0, 4.0, 8.0],
     [0.0, 90.0, 140.0, 240.0]),
])
def test_inverse_is_the_lowest_gray_that_develops_a_depth(curve, depth, gray):
    assert curve.inverse(np.array(depth)) == pytest.approx(gray, abs=1e-6)
    assert curve(curve.inverse(np.array(depth))) == pytest.approx(depth, abs=1e-6)


@pytest.mark.parametrize("curve, beyond", [
    (Sigmoid(amplitude=12.0, half_gray=90.0, steepness=4.0), 12.0),
    (Pchip(gray=[0.0, 100.0, 200.0], depth_um=[0.0, 5.0, 10.0]), 10.5),
    (Poly(threshold_gray=40.0, degree=4, gray_scale=240.0,
          coefficients=[0.0, 2.0, 4.0, 6.0, 8.0]), 8.5),
])
def test_a_depth_a_curve_never_reaches_has_no_gray(curve, beyond):
    assert math.isnan(float(curve.inverse(np.array([beyond]))[0]))


@pytest.mark.parametrize("name", sorted(MODELS))
def test_every_model_round_trips_through_its_parameters(name):
    model = MODELS[name]
    depth = 20 * (1 - np.exp(-np.maximum(GRAY - 15, 0) / 70))
    curve = model.fit(points(depth))
    again = Curve.from_dict(name, curve.to_dict())
    assert again == curve and type(again) is model
    assert np.array_equal(again(GRAY), curve(GRAY))
    assert np.all(np.diff(curve(np.linspace(0, 255, 512))) >= -1e-9)


def test_parameters_keep_the_numbers_as_written():
    # an int stays an int: the sidecar echoes the parameters as the file gives them
    curve = Curve.from_dict("hd", {"threshold_gray": 5, "depth_per_decade": 2.5})
    assert curve.to_dict() == {"threshold_gray": 5, "depth_per_decade": 2.5}
    assert type(curve.to_dict()["threshold_gray"]) is int


@pytest.mark.parametrize("model, params, message", [
    ("hd", {"slope": 1}, r"^parameters of the hd model are malformed \(the field "
                         r"'threshold_gray' is missing\)$"),
    ("hd", {"threshold_gray": 5, "depth_per_decade": 2, "degre": 1},
     r"malformed \(unknown key 'degre'\)$"),
    ("sigmoid", {"amplitude": "x", "half_gray": 1, "steepness": 1},
     r"malformed \(amplitude='x' must be a number\)$"),
    ("pchip", {"gray": [0, "a"], "depth_um": [0, 1]}, r"malformed \(gray\[1\]='a' must be a "
                                                        r"number\)$"),
    ("poly", {"threshold_gray": 0, "degree": 4, "gray_scale": 1, "coefficients": 5},
     r"malformed \(coefficients=5 must be a list of numbers\)$"),
    ("poly", {"threshold_gray": 0, "degree": 40, "gray_scale": 1, "coefficients": [0]},
     r"^parameters: degree=40 must be a whole number in 1\.\.32$"),
    ("spline", {}, r"^unknown model 'spline' \(known: auto, hd, sigmoid, poly, pchip\)$"),
    ("pchp", {}, r"did you mean 'pchip'\?"),
])
def test_parameters_a_model_does_not_take_are_one_sentence(model, params, message):
    with pytest.raises(CalibrationError, match=message):
        Curve.from_dict(model, params)


def test_fit_curve_holds_a_curve_object():
    from graylitho_cad.exposure.calibration.fitting import fit_curve

    curve = ContrastCurve.from_points(GRAY.astype(int), 0.05 * GRAY)
    fit = fit_curve(curve, model="hd", cv=False)
    assert isinstance(fit.curve, HurterDriffield) and fit.model == "hd"
    assert fit.params == fit.curve.to_dict()
    assert fit(np.array([100.0])) == pytest.approx(fit.curve(np.array([100.0])))


def test_points_from_arrays_carry_the_digest_of_their_csv_form():
    gray, depth, std = [0, 50, 100, 150], [0.0, 4.5, 9.0, 12.25], [0.1, float("nan"), 0.2, 0.1]
    curve = ContrastCurve.from_points(gray, depth, std)
    text = "gray,depth_um,std_um\n0,0.0,0.1\n50,4.5,\n100,9.0,0.2\n150,12.25,0.1\n"
    assert curve.sha256 == hashlib.sha256(text.encode()).hexdigest()
    assert curve.gray.tolist() == gray and curve.depth.tolist() == depth
    assert np.isnan(curve.std[1]) and curve.std[[0, 2, 3]].tolist() == [0.1, 0.2, 0.1]


@pytest.mark.parametrize("gray, depth, message", [
    ([1, 2, 2], [1, 2, 3], r"^<points> line 4: gray=2 repeats line 3 "),
    ([1, 2, 3], [1, float("nan"), 3], r"^<points> line 3: depth_um='nan' is not a finite number$"),
    ([1.5, 2, 3], [1, 2, 3], r"^<points> line 2: gray=1.5 is not an integer level$"),
    ([1, 2, 300], [1, 2, 3], r"^<points> line 4: gray=300 is outside the machine's range "
                             r"0\.\.255$"),
])
def test_points_from_arrays_are_checked_like_rows_of_a_file(gray, depth, message):
    with pytest.raises(CalibrationError, match=message):
        ContrastCurve.from_points(gray, depth)


# ------------------------------------------------------------------ the fitted file's model


def line_of(text: str, start: str) -> int:
    return next(n for n, line in enumerate(text.splitlines(), 1) if line.startswith(start))


def test_an_unknown_key_is_named_at_its_line_with_a_hint(tmp_path):
    text = FITTED.replace("residuals:", "metdata: {}\nresiduals:")
    path = tmp_path / "fit.yaml"
    path.write_text(text, encoding="utf-8")
    line = line_of(text, "metdata:")
    assert line > 10  # a key far below the top of a many-line file
    with pytest.raises(CalibrationError) as error:
        read_fit(path)
    assert str(error.value) == (
        f"{path}, line {line}: unknown key 'metdata'; did you mean 'metadata'? (known: "
        f"{', '.join(CalibrationFile.model_fields)})")


def test_a_section_of_the_wrong_type_is_named_at_its_line(tmp_path):
    text = FITTED.replace("source:\n", "source: [a, b]\nxsource:\n")
    text = re.sub(r"^xsource:\n(  .*\n)+", "", text, flags=re.M)
    path = tmp_path / "fit.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(CalibrationError, match=rf"^{re.escape(str(path))}, line "
                                               rf"{line_of(text, 'source:')}: source=\['a', "
                                               rf"'b'\] must be a mapping$"):
        read_fit(path)


def test_the_model_is_frozen_and_reads_the_bundled_file():
    import yaml

    model = parse_file(yaml.safe_load(FITTED), where="x")
    assert model.model == "poly" and model.measured_gray == (1, 150)
    with pytest.raises(ValidationError):
        model.g_max = 65535
    fit = read_fit(BUNDLED_DIR / "illustrative-thick-positive.yaml")
    assert isinstance(fit.curve, Poly) and fit.curve.degree == 4


def test_the_json_schema_takes_what_the_reader_takes(tmp_path):
    import jsonschema
    import yaml

    from graylitho_cad.exposure.calibration.calibration_reference import calibration_schema
    from graylitho_cad.exposure.calibration.fitting import fit_curve

    validator = jsonschema.Draft202012Validator(calibration_schema())
    g = np.arange(0, 200, 10)
    falling = fit_curve(ContrastCurve.from_points(g, 20 - 0.1 * g), model="pchip").to_dict()
    for data in (yaml.safe_load(FITTED), falling):
        assert [e.message for e in validator.iter_errors(data)] == []
        parse_file(data, where="x")
    bad = {**falling, "metdata": {}}
    assert [e.message for e in validator.iter_errors(bad)] == [
        "Additional properties are not allowed ('metdata' was unexpected)"]
    with pytest.raises(CalibrationError, match=r"^x: unknown key 'metdata'; did you mean "):
        parse_file(bad, where="x")
