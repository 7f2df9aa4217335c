"""Recalibration and PSF fitting from scans of known masks.

The scans are simulated: the real rendered mask of a ramp (16 levels) exposed through a known
contrast curve and a known Gaussian PSF with the forward model, sampled along a line with a
shift, tilt, offset and noise, and written as Dektak exports.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from graylitho_cad.cli import main
from graylitho_cad.errors import MeasurementError
from graylitho_cad.measure.profile import parse_line, sample_bilinear
from graylitho_cad.measure.recalibrate import level_points

RAMP = """\
canvas: {size: [400, 30], pixel: 1}
max_depth: 10
polarity: mold
calibration: linear
levels: 16
shapes:
  - {type: ramp, at: [200, 15], size: [300, 30], height: 10}
"""
LINE = "20,15,380,15"
PIXEL = 1.0


def true_depth(gray):
    """The curve the resist really follows: threshold at gray 10, saturating towards 12 µm."""
    g = np.asarray(gray, dtype=np.float64)
    return np.where(g > 10, 12.0 * (1.0 - np.exp(-(g - 10.0) / 90.0)), 0.0)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.exposure.calibration.calibrations import FittedCalibration
    from graylitho_cad.exposure.calibration.contrast import ContrastCurve, fit_curve, write_fit
    from graylitho_cad.pipeline.render_recipe import render

    folder = tmp_path_factory.mktemp("ramp")
    recipe = folder / "ramp.yaml"
    recipe.write_text(RAMP)
    gray = np.arange(0, 256, 5)
    fit = fit_curve(ContrastCurve.from_points(gray, true_depth(gray)), model="pchip",
                    name="true")
    write_fit(fit, folder / "true.yaml")
    rendering = render(load_recipe(recipe), keep=("depth",))
    return folder, recipe, rendering, FittedCalibration(fit)


def ramp_compare_report(folder):
    """The path of a real compare report, written in ``folder``: the ramp's mask exposed
    through the pchip fit of :func:`true_depth` and a 1.5 µm Gaussian by the forward model,
    scanned along :data:`LINE` (shift 0.3 µm, 10 nm noise) and compared with its recipe (for
    the hand-edited reports of the hardening and fuzz tests)."""
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.exposure.calibration.calibrations import FittedCalibration
    from graylitho_cad.exposure.calibration.contrast import ContrastCurve, fit_curve
    from graylitho_cad.pipeline.render_recipe import render

    recipe = folder / "ramp.yaml"
    recipe.write_text(RAMP)
    gray = np.arange(0, 256, 5)
    fit = fit_curve(ContrastCurve.from_points(gray, true_depth(gray)), model="pchip",
                    name="true")
    setup = (folder, recipe, render(load_recipe(recipe), keep=("depth",)),
             FittedCalibration(fit))
    scan = simulate(setup, "s.csv", sigma=1.5, shift=0.3, tilt=0.0, offset=0.0, noise=0.01,
                    seed=1)
    out = folder / "r.json"
    assert main(["compare", str(scan), "--design", str(recipe), "--line", LINE, "-o", str(out),
                 "-q", "--psf", "gaussian 1.5 um"]) == 0
    return out


def simulate(setup, name, *, sigma, shift, tilt, offset, noise, seed):
    """Write a Dektak export of the ramp exposed through the true curve with a PSF."""
    from graylitho_cad.exposure.forward.model import ForwardModel
    from graylitho_cad.exposure.psf.spread import parse_psf

    folder, _, rendering, true_cal = setup
    model = ForwardModel(true_cal, PIXEL, psf=parse_psf(f"gaussian {sigma} um"))
    predicted = model.predict(rendering.gray)
    line = parse_line(LINE)
    fine = np.linspace(0.0, line.length, int(line.length / 0.02) + 1)
    surface = -sample_bilinear(predicted, PIXEL, line, fine)
    x = np.arange(0.0, line.length + shift, 0.2)
    u = x - shift
    on = (u >= 0) & (u <= line.length)
    rng = np.random.default_rng(seed)
    z = np.interp(u[on], fine, surface) + offset + tilt * u[on] + rng.normal(0, noise, on.sum())
    path = folder / name
    rows = [f"{a:.4f},{b * 1e4:.2f}" for a, b in zip(x[on], z)]
    path.write_text("Lateral (µm),Total Profile (Å)\n" + "\n".join(rows) + "\n",
                    encoding="utf-8")
    return path


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_recalibration_recovers_the_curve(setup, capsys):
    folder, recipe, _, _ = setup
    scan = simulate(setup, "ramp-1.csv", sigma=1.5, shift=-3.7, tilt=-1e-3, offset=0.4,
                    noise=0.02, seed=2)
    report = folder / "ramp-1.json"
    code, _, err = run(["compare", scan, "--design", recipe, "--line", LINE, "-o", report],
                       capsys)
    assert code == 0, err
    new = folder / "new.yaml"
    code, stdout, err = run(["recalibrate", report, "-o", new, "--psf", "gaussian 1.5 um",
                             "--plot", folder / "new.png"], capsys)
    assert code == 0, err
    assert "margin 4.5 µm from edges" in stdout
    # Without --base, what the scans could not measure is said to be lost.
    assert "warning: the scans measured gray 17..238 only: without --base" in err

    from graylitho_cad.exposure.calibration.calibrations import FittedCalibration
    from graylitho_cad.exposure.calibration.contrast import read_fit

    fit = read_fit(new)
    cal = FittedCalibration(fit)
    gray = np.arange(cal.threshold_gray, cal.reach_gray + 1)
    error = fit.evaluate(gray) - true_depth(gray)
    rms = float(np.sqrt(np.mean(error**2)))
    assert rms < 0.2
    assert rms < 0.05  # measured: about 0.005 µm
    # Every level of the ramp but the last (too narrow once 4.5 µm are left at each edge).
    assert fit.points["gray"] == list(range(17, 255, 17))
    assert cal.reach_gray >= 238
    source = fit.metadata["recalibrated_from"][0]
    assert source["scan"] == "ramp-1.csv" and source["report"] == "ramp-1.json"
    assert len(source["scan_sha256"]) == 64 and source["margin_um"] == 4.5
    # Masks made with it develop what they ask for through the true curve.
    asked = np.array([2.0, 5.0, 9.0])
    assert true_depth(cal.depth_to_gray(asked)) == pytest.approx(asked, abs=0.1)


def test_recalibration_keeps_an_old_curve_beyond_the_scanned_levels(setup, capsys):
    folder, recipe, _, _ = setup
    scan = simulate(setup, "ramp-2.csv", sigma=1.5, shift=0.5, tilt=0.0, offset=0.0,
                    noise=0.02, seed=7)
    report = folder / "ramp-2.json"
    assert run(["compare", scan, "--design", recipe, "--line", LINE, "-o", report, "-q",
                "--psf", "gaussian 1.5 um"], capsys)[0] == 0
    new = folder / "merged.yaml"
    code, stdout, err = run(["recalibrate", report, "-o", new, "--base", folder / "true.yaml"],
                            capsys)
    assert code == 0, err
    assert "kept 7 levels of true.yaml outside the measured range 17..238" in stdout

    from graylitho_cad.exposure.calibration.contrast import read_fit

    fit = read_fit(new)
    assert fit.metadata["base"]["kept_gray"] == [5, 10, 15, 240, 245, 250, 255]
    assert fit.metadata["refitted"]["gray"] == [17, 238] and "warning" not in err
    # The base's levels between the measured ones stay, moved with their neighbours' steps.
    assert fit.points["gray"] == sorted(set(range(5, 256, 5)) | set(range(17, 255, 17)))
    update = fit.metadata["update"]
    assert update["moved_base_gray"] == [g for g in range(20, 238, 5) if g % 17]
    # Read through the true curve, the steps are within the noise of the scan.
    assert update["largest_step_um"] < 0.05
    assert fit.measured_gray == (5, 255)
    # The margin came from the report's PSF (3 x 1.5 µm).
    assert fit.metadata["recalibrated_from"][0]["margin_um"] == 4.5


def test_psf_fit_recovers_sigma(setup, capsys):
    folder, recipe, _, _ = setup
    for sigma in (1.5, 3.0):
        scan = simulate(setup, f"psf-{sigma}.csv", sigma=sigma, shift=2.2, tilt=5e-4,
                        offset=-0.3, noise=0.02, seed=int(sigma * 10))
        report = folder / f"psf-{sigma}.json"
        code, stdout, err = run(["compare", scan, "--design", recipe, "--line", LINE, "-o",
                                 report, "--calibration", folder / "true.yaml", "--fit-psf",
                                 "gaussian"], capsys)
        assert code == 0, err
        fitted = json.loads(report.read_text())["psf_fit"]
        assert fitted["sigma"] == pytest.approx(sigma, rel=0.10)
        assert fitted["sigma"] == pytest.approx(sigma, rel=0.03)  # measured: within 1 %
        assert fitted["psf"].startswith("gaussian ") and not fitted["at_search_limit"]
        assert fitted["rms"] < fitted["rms_without_blur"]
        assert "PSF fit: gaussian" in stdout
        entry = fitted["machine_profile"]
        assert entry["psf"] == {"kind": "gaussian", "sigma": round(fitted["sigma"], 4)}
        assert f"scan psf-{sigma}.csv sha256" in entry["source"]


def test_prediction_from_a_depth_tiff_and_its_mask(setup, tmp_path, capsys):
    """--design DEPTH.tif --mask MASK.tif --psf gives the recipe's prediction and alignment."""
    from graylitho_cad.io.tiff import write_tiff

    folder, recipe, rendering, _ = setup
    scan = simulate(setup, "tif.csv", sigma=1.5, shift=1.3, tilt=0.0, offset=0.0, noise=0.01,
                    seed=5)
    write_tiff(tmp_path / "depth.tif", rendering.depth.astype(np.float32), pixel=PIXEL)
    write_tiff(tmp_path / "mask.tif", rendering.gray, pixel=PIXEL)
    reports = []
    for design in (["--design", recipe],
                   ["--design", tmp_path / "depth.tif", "--mask", tmp_path / "mask.tif"]):
        out = tmp_path / f"r{len(reports)}.json"
        code, _, err = run(["compare", scan, *design, "--line", LINE, "-o", out,
                            "--calibration", folder / "true.yaml", "--psf", "gaussian 1.5 um"],
                           capsys)
        assert code == 0, err
        reports.append(json.loads(out.read_text()))
    a, b = reports
    assert a["expected"] == b["expected"] == "predicted"
    assert a["shift"] == pytest.approx(1.3, abs=0.01) and b["shift"] == a["shift"]
    assert a["rms"] == pytest.approx(0.01, rel=0.2)
    # The recipe is sampled itself, the depth TIFF through its pixels: the top found differs.
    assert b["rms"] == pytest.approx(a["rms"], rel=0.01)
    assert a["profile"]["gray"] == b["profile"]["gray"]
    names = ["top 1", "ramp 1 1/3", "ramp 1 2/3", "ramp 1 3/3", "top 2"]
    assert [s["name"] for s in a["segments"]] == names
    # The ramp runs from x = 50 to 350 µm: u = 30 to 330 along the line from x = 20.
    ramp = a["segments"][1:4]
    assert ramp[0]["start"] == pytest.approx(30, abs=PIXEL)
    assert ramp[2]["stop"] == pytest.approx(330, abs=PIXEL)
    assert [s["design_depth_mid"] for s in ramp] == pytest.approx([10 / 6, 5, 50 / 6], abs=0.1)


def test_recalibrate_errors(setup, tmp_path, capsys):
    folder, recipe, rendering, _ = setup
    from graylitho_cad.io.tiff import write_tiff

    scan = simulate(setup, "e.csv", sigma=1.5, shift=0.0, tilt=0.0, offset=0.0, noise=0.01,
                    seed=1)
    write_tiff(tmp_path / "depth.tif", rendering.depth.astype(np.float32), pixel=PIXEL)
    no_gray = tmp_path / "no-gray.json"
    assert run(["compare", scan, "--design", tmp_path / "depth.tif", "--line", LINE, "-o",
                no_gray, "-q"], capsys)[0] == 0
    code, _, err = run(["recalibrate", no_gray, "-o", tmp_path / "n.yaml", "--margin", 3],
                       capsys)
    assert code == 2
    assert "no-gray.json: the report has no gray levels along the line" in err
    plain = tmp_path / "plain.json"
    assert run(["compare", scan, "--design", recipe, "--line", LINE, "-o", plain, "-q"],
               capsys)[0] == 0
    code, _, err = run(["recalibrate", plain, "-o", tmp_path / "n.yaml"], capsys)
    assert code == 2 and "no PSF is known for the margin from edges; give --psf or --margin" \
        in err
    code, _, err = run(["recalibrate", plain, "-o", tmp_path / "n.yaml", "--margin", 40],
                       capsys)
    assert code == 2 and "only 0 gray levels have 5 or more points farther than 40 µm" in err
    (tmp_path / "bad.json").write_text("{\n  \"format\": 1,\n")
    code, _, err = run(["recalibrate", tmp_path / "bad.json", "-o", tmp_path / "n.yaml"], capsys)
    assert code == 2 and "bad.json line 3: not valid JSON" in err
    assert not (tmp_path / "n.yaml").exists()
    code, _, err = run(["compare", scan, "--design", tmp_path / "depth.tif", "--line", LINE,
                        "-o", tmp_path / "f.json", "--fit-psf", "gaussian"], capsys)
    assert code == 2 and "--fit-psf needs the mask's gray levels and its calibration" in err


def test_level_points_keep_only_constant_regions():
    u = np.arange(0.0, 100.0, 0.5)
    gray = np.where(u < 40, 0, np.where(u < 70, 100, 0))
    edge = np.minimum(np.abs(u - 40), np.abs(u - 70))
    z = np.where(gray > 0, -5.0, 0.0) + 0.1 + 0.001 * u  # tilted, offset scan
    report = {"length": 100.0, "profile": {
        "u": u.tolist(), "z": z.tolist(), "gray": gray.tolist(), "edge_distance": edge.tolist(),
        "depth": (-z).tolist()}}
    g, d = level_points(report, margin=4.5, where="r.json")
    assert set(g.tolist()) == {100}
    assert g.size == np.count_nonzero((u > 44.5) & (u < 65.5))
    assert d == pytest.approx(5.0)  # levelled again on the top surface
    with pytest.raises(MeasurementError, match="r.json: the report has no gray levels"):
        level_points({"profile": {"u": []}}, margin=1, where="r.json")


def test_margin_is_three_sigma_and_the_tip_radius():
    from graylitho_cad.measure.recalibrate import recalibration_points

    u = np.arange(0.0, 100.0, 0.5)
    gray = np.select([u < 20, u < 50, u < 80], [0, 50, 100], 0)
    edge = np.min(np.abs(u[:, None] - np.array([20.0, 50.0, 80.0])[None, :]), axis=1)
    depth = gray / 20.0
    report = {"length": 100.0, "psf": {"kind": "gaussian", "sigma": 1.0}, "profile": {
        "u": u.tolist(), "z": (-depth).tolist(), "gray": gray.tolist(),
        "edge_distance": edge.tolist(), "depth": depth.tolist()}}
    points = recalibration_points([("r.json", report)])
    assert points["margin"] == 3.0 and points["gray"] == [50, 100]
    assert points["depth"] == pytest.approx([2.5, 5.0])
    assert points["count"] == [np.count_nonzero((u > 23) & (u < 47))] * 2
    # The blur reaches 3 sigma past an edge; a 6 µm tip standing closer than 6 µm to where
    # the surface starts to rise rests on it: 3 + 6 µm.
    tipped = recalibration_points([("r.json", {**report, "tip_radius": 6.0})])
    assert tipped["margin"] == 9.0
    assert tipped["count"] == [np.count_nonzero((u > 29) & (u < 41))] * 2


def test_a_level_read_beyond_ten_thicknesses_is_refused_before_the_fit():
    """Without the design's max_depth the thickness is the deepest expected depth (5 µm): a
    level read at 50.5 µm (beyond 50) is refused, one at 49.5 µm is a row."""
    from graylitho_cad.measure.recalibrate import recalibration_points

    u = np.arange(0.0, 100.0, 0.5)
    gray = np.select([u < 20, u < 50, u < 80], [0, 50, 100], 0)
    edge = np.min(np.abs(u[:, None] - np.array([20.0, 50.0, 80.0])[None, :]), axis=1)
    expected = gray / 20.0
    for deep, refused in ((49.5, False), (50.5, True)):
        depth = np.where(gray == 100, deep, expected)
        report = {"length": 100.0, "psf": {"kind": "gaussian", "sigma": 1.0}, "profile": {
            "u": u.tolist(), "z": (-depth).tolist(), "gray": gray.tolist(),
            "edge_distance": edge.tolist(), "depth": depth.tolist(),
            "expected_depth": expected.tolist()}}
        if refused:
            with pytest.raises(MeasurementError, match=r"^r.json: gray 100 reads a depth of "
                                                       r"50.5 µm, beyond ±50 µm \(10 times the "
                                                       r"relief's thickness of 5 µm\)"):
                recalibration_points([("r.json", report)])
        else:
            assert recalibration_points([("r.json", report)])["depth"] == \
                pytest.approx([2.5, 49.5])


CORRECTED = """\
canvas: {size: [240, 24], pixel: 1}
max_depth: 10
polarity: mold
calibration: true.yaml
psf: gaussian 1.5 um
shapes:
  - {type: ramp, at: [120, 12], size: [200, 24], height: 10}
"""
CORRECTED_LINE = "10,12,230,12"


@pytest.mark.slow
@pytest.mark.parametrize("margin", [[], ["--margin", 0]])
def test_recalibration_from_a_corrected_mask(setup, tmp_path, capsys, margin):
    """A corrected mask changes level from pixel to pixel: its points are read at their
    blurred exposure. Judged by a model written here: the true curve of exposure, a Gaussian
    filter on the pixel grid, dark outside the canvas."""
    import shutil

    import tifffile
    from scipy.ndimage import gaussian_filter

    folder = setup[0]
    shutil.copy(folder / "true.yaml", tmp_path / "true.yaml")
    recipe = tmp_path / "corrected.yaml"
    recipe.write_text(CORRECTED)
    mask = tmp_path / "corrected.tif"
    assert run(["render", recipe, "-o", mask, "--correct", "-q"], capsys)[0] == 0
    gray = tifffile.imread(mask)
    assert np.unique(gray).size > 60  # levels everywhere, few regions of one level
    # The pixel is a uniform square emitter: a point-sampled Gaussian of variance
    # sigma^2 + 1/12 px^2 is the Gaussian integrated over it, to well within the noise.
    light = gaussian_filter(gray / 255.0, np.sqrt(1.5 ** 2 + 1 / 12), mode="constant",
                            truncate=5.0)
    developed = true_depth(255.0 * light)
    line = parse_line(CORRECTED_LINE)
    fine = np.linspace(0.0, line.length, int(line.length / 0.02) + 1)
    surface = -sample_bilinear(developed, PIXEL, line, fine)
    x = np.arange(0.0, line.length, 0.2)
    z = np.interp(x, fine, surface) + 0.2 + 2e-4 * x \
        + np.random.default_rng(11).normal(0, 0.01, x.size)
    scan = tmp_path / "corrected.csv"
    scan.write_text("Lateral (µm),Total Profile (Å)\n" + "\n".join(
        f"{a:.4f},{b * 1e4:.2f}" for a, b in zip(x, z)) + "\n", encoding="utf-8")
    report = tmp_path / "scan.json"
    code, _, err = run(["compare", scan, "--design", recipe, "--mask", mask, "--line",
                        CORRECTED_LINE, "-o", report, "-q"], capsys)
    assert code == 0, err
    new = tmp_path / "new.yaml"
    code, stdout, err = run(["recalibrate", report, "-o", new, *margin], capsys)
    assert code == 0, err  # before: "only 0 gray levels", or "monotone in neither direction"
    assert "scan.json: too few regions of constant level" in stdout

    from graylitho_cad.exposure.calibration.calibrations import FittedCalibration
    from graylitho_cad.exposure.calibration.contrast import read_fit

    fit = read_fit(new)
    cal = FittedCalibration(fit)
    assert fit.metadata["recalibrated_from"][0]["read_from"] == "blurred exposure"
    assert cal.reach_gray >= 150
    g = np.arange(12, cal.reach_gray + 1)
    error = fit.evaluate(g) - true_depth(g)
    assert np.sqrt(np.mean(error ** 2)) < 0.05  # measured: about 0.01 µm
    assert np.abs(error).max() < 0.15


def test_a_base_the_scans_disagree_with_points_to_fit_dose(setup, capsys):
    """The lamp brightened: the scans develop the true curve, the base is 0.6 times as deep
    (its points above gray 238, about 6.8 µm, lie below the scans' 10.2 µm at 238). Together
    they are monotone in neither direction: the refusal names --fit-dose, the way that works."""
    from graylitho_cad.exposure.calibration.contrast import ContrastCurve, fit_curve, write_fit

    folder, recipe, _, _ = setup
    gray = np.arange(0, 256, 5)
    shallow = fit_curve(ContrastCurve.from_points(gray, 0.6 * true_depth(gray)), model="pchip",
                        name="shallow")
    write_fit(shallow, folder / "shallow.yaml")
    scan = simulate(setup, "ramp-3.csv", sigma=1.5, shift=0.5, tilt=0.0, offset=0.0,
                    noise=0.02, seed=9)
    report = folder / "ramp-3.json"
    assert run(["compare", scan, "--design", recipe, "--line", LINE, "-o", report, "-q",
                "--psf", "gaussian 1.5 um"], capsys)[0] == 0
    code, _, err = run(["recalibrate", report, "-o", folder / "m3.yaml", "--base",
                        folder / "shallow.yaml"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "monotone in neither direction" in err
    assert "compare --fit-dose" in err and "--base" in err
    assert not (folder / "m3.yaml").exists()
