"""One machine model for every command that reads or predicts exposure; a dose drift applied on
exposure; a damped recalibration; ``--psf`` as a recipe's ``psf:``.

Judged by closed forms: a gray response table read back, a Gaussian sum that is the weighted sum
of its terms (light adds up), a delta kernel that blurs nothing, f_old(k e) through a gamma.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from graylitho_cad.cli import main

GAMMA = 2.0
CUBE = """\
canvas: {size: [120, 40], pixel: 1}
max_depth: 10
polarity: mold
calibration: linear
shapes:
  - {type: cube, at: [60, 20], size: [60, 40, 5]}
"""


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def machine(folder, *, psf="gaussian 1.5 um"):
    grays = np.linspace(0, 255, 18).round().astype(int)
    table = ", ".join(f"[{g}, {(g / 255) ** GAMMA:.8f}]" for g in grays)
    path = folder / "dmd.yaml"
    path.write_text(f"name: gamma-dmd\nkind: dmd\nbits: {{value: 8, source: test}}\n"
                    f"response: {{value: [{table}], source: measured}}\n"
                    f"psf: {{value: {psf}, source: fitted}}\n", encoding="utf-8")
    return path


def flat_scan(path, *, depth):
    """A scan of the cube 0.9 times as deep as designed (120 µm line, cube at 30..90)."""
    x = np.arange(0.0, 120.0, 0.25)
    z = np.where((x > 30) & (x < 90), -depth, 0.0)
    path.write_text("x (um),z (um)\n" + "".join(f"{a:.3f},{b:.4f}\n" for a, b in zip(x, z)),
                    encoding="utf-8")
    return path


def test_compare_predicts_through_the_machine_and_names_it(tmp_path, capsys):
    recipe = tmp_path / "cube.yaml"
    recipe.write_text(CUBE)
    profile = machine(tmp_path)
    scan = flat_scan(tmp_path / "scan.csv", depth=4.5)
    out = tmp_path / "r.json"
    code, _, err = run(["compare", scan, "--design", recipe, "--line", "0,20,120,20",
                        "--machine", profile, "--calibration", "linear", "-o", out,
                        "--fit-dose", "--reference", "0:20,100:120"], capsys)
    assert code == 0, err
    report = json.loads(out.read_text())
    assert report["machine"]["name"] == "gamma-dmd" and report["machine"]["file"] == "dmd.yaml"
    assert report["response"]["kind"] == "table"
    assert report["psf"] == {"kind": "gaussian", "sigma": 1.5}
    assert report["sign"].startswith("error = measured depth - designed")
    # The exposure read in the cube's middle is the level's through the gamma (128 of 255).
    profile_u = np.asarray(report["profile"]["u"])
    exposure = np.asarray(report["profile"]["exposure"])
    middle = np.abs(profile_u - 60) < 10
    assert exposure[middle] == pytest.approx((128 / 255) ** GAMMA, abs=2e-3)
    # 4.5 µm where level 128 develops 10 * 128 / 255: too shallow, a negative error.
    residual = np.asarray(report["profile"]["residual"])
    assert residual[middle] == pytest.approx(4.5 - 10 * 128 / 255, abs=1e-3)
    assert report["mean_error"] < 0
    # One flat level: a dose scale is a depth scale there, and it is said.
    assert report["dose_fit"]["separable"] is False
    assert "cannot be told from an error of the curve" in err


def _compare_flat_cube(tmp_path, capsys):
    """The report of ``compare`` (no machine, 1 µm Gaussian) of a flat 5 µm scan of CUBE."""
    recipe = tmp_path / "cube.yaml"
    recipe.write_text(CUBE)
    out = tmp_path / "r.json"
    code, _, err = run(["compare", flat_scan(tmp_path / "s.csv", depth=5.0), "--design",
                        recipe, "--line", "0,20,120,20", "--psf", "gaussian 1 um", "-o", out],
                       capsys)
    assert code == 0, err
    return out


def test_recalibrate_refuses_reports_read_through_another_response(tmp_path, capsys):
    out = _compare_flat_cube(tmp_path, capsys)
    code, _, err = run(["recalibrate", out, "-o", tmp_path / "new.yaml", "--machine",
                        machine(tmp_path)], capsys)
    assert code == 2 and "went through a linear gray response, not the table one" in err
    assert "compare the scan again with --machine" in err
    assert not (tmp_path / "new.yaml").exists()


def test_without_a_machine_the_report_says_the_response_is_linear(tmp_path, capsys):
    out = _compare_flat_cube(tmp_path, capsys)
    report = json.loads(out.read_text())
    assert report["machine"]["name"] is None and "linear" in report["machine"]["note"]
    assert report["response"] == {"g_max": 255, "kind": "linear"}


def _simulate(tmp_path, capsys, *extra):
    import tifffile

    from graylitho_cad.io.tiff import write_tiff

    gray = np.zeros((24, 48), dtype=np.uint8)
    gray[:, 24:] = 200
    mask = tmp_path / "mask.tif"
    if not mask.exists():
        write_tiff(mask, gray, pixel=1.0)
    out = tmp_path / f"p{len(list(tmp_path.glob('p*.tif')))}.tif"
    code, _, err = run(["simulate", mask, "--calibration", "linear", "--max-depth", 10, "-o",
                        out, *extra], capsys)
    assert code == 0, err
    return tifffile.imread(out)[12].astype(np.float64), json.loads(
        out.with_suffix(".json").read_text())


def test_psf_option_takes_every_psf_a_recipe_takes(tmp_path, capsys):
    one, _ = _simulate(tmp_path, capsys, "--psf", "gaussian 1.3 um")
    two, _ = _simulate(tmp_path, capsys, "--psf", "{kind: gaussian, sigma: 4}")
    both, report = _simulate(tmp_path, capsys, "--psf",
                             "{kind: sum, terms: [{weight: 0.85, kind: gaussian, sigma: 1.3}, "
                             "{weight: 0.15, kind: gaussian, sigma: 4.0}]}")
    assert report["psf"]["kind"] == "sum"
    # Light adds up: with a linear calibration the depth is linear in exposure.
    assert both == pytest.approx(0.85 * one + 0.15 * two, abs=1e-4)
    assert not np.allclose(one, two)
    lorentz, report = _simulate(tmp_path, capsys, "--psf",
                                "{kind: lorentzian, gamma: 0.8, radius: 6}")
    assert report["psf"]["kind"] == "lorentzian" and lorentz[20] < lorentz[28]
    # A measured kernel of one cell blurs nothing; from a YAML file, relative to the file.
    from graylitho_cad.io.tiff import write_tiff

    (tmp_path / "k").mkdir()
    write_tiff(tmp_path / "k" / "kernel.tif", np.ones((1, 1), dtype=np.float32), pixel=1.0)
    (tmp_path / "k" / "psf.yaml").write_text("psf: {kind: image, file: kernel.tif, pixel: 1}\n")
    sharp, report = _simulate(tmp_path, capsys, "--psf", tmp_path / "k" / "psf.yaml")
    assert report["psf"]["kind"] == "image"
    assert sharp == pytest.approx(np.where(np.arange(48) >= 24, 10 * 200 / 255, 0.0), abs=1e-5)


@pytest.mark.parametrize("psf, message", [
    ("{kind: sum, terms: [{kind: gaussian, sigma: 1}]}",
     "--psf.terms[0]: each term is a mapping with a weight and a kind"),
    ("{kind: gauss, sigma: 1}", "--psf: kind='gauss' must be one of gaussian, lorentzian"),
    ("{kind: [", "is not a YAML mapping"),
    ("nothing.yaml", "psf file nothing.yaml does not exist"),
])
def test_a_bad_psf_option_is_one_sentence(tmp_path, capsys, psf, message):
    from graylitho_cad.io.tiff import write_tiff

    write_tiff(tmp_path / "mask.tif", np.zeros((8, 8), dtype=np.uint8), pixel=1.0)
    argv = ["simulate", tmp_path / "mask.tif", "--calibration", "linear", "--max-depth", 10,
            "-o", tmp_path / "p.tif", "--psf", psf]
    try:
        code, _, err = run(argv, capsys)
    except SystemExit as stop:  # refused by the parser: usage, then the sentence
        code, err = stop.code, capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err
    assert not (tmp_path / "p.tif").exists()


def test_simulate_uses_the_machine_response_and_psf(tmp_path, capsys):
    profile = machine(tmp_path, psf="gaussian 2 um")
    depth, report = _simulate(tmp_path, capsys, "--machine", profile)
    assert report["machine"]["name"] == "gamma-dmd"
    assert report["response"]["kind"] == "table" and report["psf"]["sigma"] == 2.0
    # Far from the edge a level develops its own depth, whatever the response.
    assert depth[36] == pytest.approx(10 * 200 / 255, abs=1e-4)
    # Next to the edge the first lit pixel receives Phi(0.5 / sigma) of e(200) (a kernel
    # integrated over pixels), and the linear calibration, a straight line in gray, reads that
    # exposure back through the response: 10 * r^-1(Phi(0.25) e(200)) / 255 µm.
    from scipy.special import ndtr

    share = float(ndtr(0.25))
    assert depth[24] == pytest.approx(10 * np.sqrt(share * (200 / 255) ** GAMMA), abs=0.02)
    linear, _ = _simulate(tmp_path, capsys, "--psf", "gaussian 2 um")
    assert linear[24] == pytest.approx(10 * share * 200 / 255, abs=1e-3)


def _fake_report(path, *, scale, separable=True):
    grays = np.linspace(0, 255, 18).round().astype(int)
    report = {"format": "graylitho-compare", "version": 1, "g_max": 255,
              "scan": {"file": path.stem + ".csv"},
              "response": {"g_max": 255, "kind": "table",
                           "table": [[int(g), (g / 255) ** GAMMA] for g in grays]},
              "dose_fit": {"scale": scale, "separable": separable}}
    path.write_text(json.dumps(report))
    return path


def _old_depth(e):
    """A base curve in exposure: threshold 0.05, saturating."""
    return np.where(e > 0.05, 9.0 * (1.0 - np.exp(-(e - 0.05) / 0.6)), 0.0)


@pytest.mark.parametrize("scale", [0.95, 1.05])
def test_a_dose_scale_acts_on_exposure(tmp_path, capsys, scale):
    from graylitho_cad.exposure.calibration.contrast import read_fit

    gray = np.arange(0, 256, 5)
    base = tmp_path / "base.csv"
    base.write_text("gray,depth_um\n" + "".join(
        f"{g},{d:.6f}\n" for g, d in zip(gray, _old_depth((gray / 255) ** GAMMA))))
    report = _fake_report(tmp_path / "r.json", scale=scale,
                          separable=scale < 1)
    new = tmp_path / "new.yaml"
    code, out, err = run(["recalibrate", report, "-o", new, "--base", base], capsys)
    assert code == 0, err
    assert "f_new(e) = f_old(k e)" in out
    fit = read_fit(new)
    g = np.array([60, 120, 180, 230])
    # Level g now develops what k times its exposure developed before.
    assert fit.evaluate(g) == pytest.approx(_old_depth(scale * (g / 255) ** GAMMA), abs=0.01)
    ends = fit.metadata["refitted"]["gray"][1]
    if scale > 1:  # k e(g) > 1 beyond 255 / k^(1/gamma): the curve ends there, said so
        assert ends == int(np.floor(255 / scale ** (1 / GAMMA)))
        assert f"warning: above gray {ends} k e leaves what base.csv measured" in err
        assert "cannot tell the dose scale k from an error of the curve" in err
    else:  # a base that reaches g_max is no longer read beyond it
        assert ends == 255 and "warning" not in err


def test_the_damped_update_moves_within_the_trust_region(tmp_path):
    from graylitho_cad.measure.recalibrate import damped_update

    gray = np.arange(0, 256, 5)
    base = tmp_path / "base.csv"
    base.write_text("gray,depth_um\n" + "".join(f"{g},{g / 25:.6f}\n" for g in gray))
    old = np.array([2.0, 4.0, 6.0, 8.0])
    wanted = old + np.array([0.05, 3.0, 0.2, -0.2])
    std = np.array([0.002, 0.02, 0.2, 0.02])
    new, info = damped_update(str(base), [50, 100, 150, 200], wanted.tolist(), std.tolist())
    # A small step its points agree on is taken whole; a large one stops at the trust region
    # (a tenth of the old depth, 0.4 µm, plus a hundredth of the 10.2 µm reach: 4.502 µm); one
    # as large as the spread of its points, half way.
    assert new[0] == pytest.approx(2.05, abs=1e-3)
    assert new[1] == pytest.approx(4.502, abs=2e-3)
    assert new[2] == pytest.approx(6.0 + 0.1, abs=2e-3)
    assert new[3] == pytest.approx(8.0 - 0.2 * 0.04 / (0.04 + 0.0004), abs=2e-3)
    assert info["limited_gray"] == [100]


def test_view_and_optics_name_the_machine_of_their_prediction(tmp_path, capsys):
    import re

    recipe = tmp_path / "g.yaml"
    recipe.write_text("canvas: {size: [80, 10], pixel: 0.5}\nmax_depth: 2\npolarity: mold\n"
                      "shapes:\n  - {type: blazed_grating, at: [40, 5], size: [80, 10], "
                      "period: 20, wavelength: 633 nm, refractive_index: 1.5, steps: 8}\n",
                      encoding="utf-8")
    profile = machine(tmp_path)
    out = tmp_path / "o.json"
    assert main(["optics", str(recipe), "--wavelength", "633nm", "--index", "1.5", "-o",
                 str(out), "--machine", str(profile), "--window", "0,0,80,10", "-q"]) == 0
    report = json.loads(out.read_text())
    assert report["exposure"]["machine"] == "gamma-dmd"
    assert report["exposure"]["response"]["kind"] == "table"
    assert report["exposure"]["psf"] == {"kind": "gaussian", "sigma": 1.5}
    # The 1.5 µm blur rounds the 2.5 µm wide steps: less light than designed in order 1.
    assert report["predicted"]["orders"]["1"] < report["design"]["orders"]["1"] - 0.05
    page = tmp_path / "v.html"
    assert main(["view", str(recipe), "-o", str(page), "--machine", str(profile), "-q"]) == 0
    text = page.read_text("utf-8")
    assert re.search(r"gray response.{0,8}table of 18 levels \(measured\)", text)
    assert "gamma-dmd" in text
