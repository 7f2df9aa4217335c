"""Thin-element optics against textbook closed forms: a plano-convex lens focuses at
f = R / (n − 1); a parabolic asphere has no spherical aberration where a sphere of the same sag
has; a blazed grating puts its power in order 1, an N-level staircase sinc²(1/N) of it; a Fresnel
lens focuses where its refractive lens does. The reliefs are rendered from recipes by the real
pipeline, on small canvases."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from graylitho_cad import Recipe, render
from graylitho_cad.cli import main
from graylitho_cad.optics import analyse

LAMBDA, N = 0.633, 1.5


def heights_of(shape: dict, size: float, pixel: float = 0.5, depth: float = 12.0) -> np.ndarray:
    recipe = Recipe.create(size=(size, size) if np.isscalar(size) else size, pixel=pixel,
                           max_depth=depth, polarity="mold", shapes=[shape])
    return render(recipe).heights


def test_a_spherical_microlens_focuses_at_r_over_n_minus_1():
    radius = (40 ** 2 + 5.46 ** 2) / (2 * 5.46)  # diameter 80, sag 5.46: R = 149.3 µm
    h = heights_of({"type": "lens", "at": [42, 42], "diameter": 80, "sag": 5.46}, 84)
    report = analyse(h, pixel=0.5, wavelength=LAMBDA, index=N, z_range=(100, 500)).report
    f = radius / (N - 1)
    na = 40 / f
    depth_of_focus = LAMBDA / na ** 2  # ±λ / (2 NA²) about the focus
    assert abs(report["focal_length_um"] - f) <= depth_of_focus / 2, (report, f)
    assert report["focus_xy_um"] == pytest.approx([42, 42], abs=0.5)
    # The diffraction-limited spot of a uniformly lit aperture: FWHM 0.514 λ / NA.
    assert report["spot_fwhm_um"] == pytest.approx(0.514 * LAMBDA / na, rel=0.1)
    assert report["strehl"] == pytest.approx(1.0, abs=0.03)
    assert report["orders"] is None


def test_the_search_range_comes_from_the_paraxial_focus_of_the_phase_curvature():
    """A thin spherical lens of sag s over radius a has R = (a² + s²) / (2 s) and paraxial
    focus R / (n − 1): the estimate from the phase curvature at its vertex, which sets the
    default range to 2.5 times it."""
    a, sag = 40.0, 5.46
    radius = (a * a + sag * sag) / (2 * sag)
    h = heights_of({"type": "lens", "at": [42, 42], "diameter": 2 * a, "sag": sag}, 84)
    report = analyse(h, pixel=0.5, wavelength=LAMBDA, index=N).report
    assert report["paraxial_focus_um"] == pytest.approx(radius / (N - 1), rel=0.005)
    z0, z1 = report["sampling"]["z_range_um"]
    assert z0 == pytest.approx(LAMBDA) and z1 >= 2 * radius / (N - 1)
    assert report["note"] is None


@pytest.mark.parametrize("step", [0.02, 0.05])
def test_the_paraxial_focus_of_a_quantised_lens_is_its_curvature_not_its_flat_top(step):
    """A gray mask's relief is quantised: a paraboloid z = s − ρ² / (2 R), written here point
    by point and rounded to levels of ``step`` µm, is flat over its top few pixels, but its
    paraxial focus is still R / (n − 1) (the curvature of the whole cap, not of one pixel's
    neighbours); and the axial maximum lies within the depth of focus of it."""
    pixel, a, big_r = 0.25, 15.0, 25.0
    n_px = 160
    x = (np.arange(n_px) + 0.5) * pixel - n_px * pixel / 2
    rho2 = x[None, :] ** 2 + x[:, None] ** 2
    sag = a * a / (2 * big_r)
    h = np.where(rho2 <= a * a, sag - rho2 / (2 * big_r), 0.0)
    h = np.round(h / step) * step
    report = analyse(h, pixel=pixel, wavelength=LAMBDA, index=N).report
    f = big_r / (N - 1)
    assert report["paraxial_focus_um"] == pytest.approx(f, rel=0.02)
    assert report["note"] is None
    assert abs(report["focal_length_um"] - f) <= LAMBDA / (a / f) ** 2


def test_a_slow_lens_focuses_where_the_closed_form_axial_intensity_peaks(tmp_path, capsys):
    """D 100 µm, sag 5 µm, n 1.5: f = R / (n − 1) = 505 µm lies beyond 4 canvas sides. A
    uniformly lit aperture of radius a with the phase −k ρ² / (2 f) has on its axis
    I(z) = (k / z)² (a² / 2)² sinc²(α a² / 2), α = k (1 / z − 1 / f) / 2, whose maximum lies
    short of f (the focal shift of a low Fresnel number); the reported focus is that axial
    maximum, and the command says it."""
    a, sag = 50.0, 5.0
    f = (a * a + sag * sag) / (2 * sag) / (N - 1)
    k = 2 * math.pi / LAMBDA
    z = np.linspace(0.5 * f, 1.5 * f, 200001)
    alpha = k / 2 * (1 / z - 1 / f)
    closed = (k / z) ** 2 * (a * a / 2) ** 2 * np.sinc(alpha * a * a / 2 / math.pi) ** 2
    peak_z = float(z[np.argmax(closed)])
    assert peak_z < f - 5  # the focal shift is real at this Fresnel number
    recipe = tmp_path / "slow.yaml"
    recipe.write_text("canvas: {size: [110, 110], pixel: 0.5}\nmax_depth: 6\npolarity: mold\n"
                      "shapes:\n  - {type: lens, at: [55, 55], diameter: 100, sag: 5}\n",
                      encoding="utf-8")
    out = tmp_path / "r.json"
    assert main(["optics", str(recipe), "--wavelength", "633nm", "--index", "1.5", "-o",
                 str(out)]) == 0
    report = json.loads(out.read_text())["design"]
    depth_of_focus = LAMBDA / (a / f) ** 2
    assert abs(report["focal_length_um"] - peak_z) <= depth_of_focus / 10, (report, peak_z)
    assert report["peak_intensity"] == pytest.approx(closed.max(), rel=0.05)
    printed = capsys.readouterr().out
    assert f"focus at {report['focal_length_um']:.4g} µm" in printed and "no focus" not in printed
    # A range that stops short of it: no focus, and the reason with the way out; also where
    # the range's brightest point is a side lobe (at 368 µm, the closed form's first one).
    lobe = z[(z < 400) & (z > 300)][np.argmax(closed[(z < 400) & (z > 300)])]
    assert closed[np.abs(z - lobe) < 1].max() >= 10  # bright enough to pass for a focus
    for end in (450, 400):
        assert main(["optics", str(recipe), "--wavelength", "633nm", "--index", "1.5", "-o",
                     str(out), "--z-range", f"100,{end}", "--force"]) == 0
        report = json.loads(out.read_text())["design"]
        assert report["focal_length_um"] is None
        message = (f"the intensity still rises at the end of the range (z = {end} µm); give "
                   f"--z-range")
        assert report["note"] == message
        assert message in capsys.readouterr().out


@pytest.mark.parametrize("extra, message", [
    (["--padding", "-5"], r"--padding -5 must be >= 0 pixels"),
    (["--padding", "20000"], r"padded by 20000 px .* needs about [0-9.]+ GiB, more than the 4 "
                             r"GiB an analysis may use; give a smaller --padding"),
])
def test_an_analysis_too_large_or_a_negative_padding_is_refused_up_front(tmp_path, capsys,
                                                                          extra, message):
    import re

    recipe = tmp_path / "l.yaml"
    recipe.write_text("canvas: {size: [20, 20], pixel: 0.5}\nmax_depth: 2\npolarity: mold\n"
                      "shapes:\n  - {type: lens, at: [10, 10], diameter: 16, sag: 1}\n",
                      encoding="utf-8")
    status = main(["optics", str(recipe), "--wavelength", "633nm", "--index", "1.5", "-o",
                   str(tmp_path / "r.json"), *extra])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and re.search(message, err), err
    assert not (tmp_path / "r.json").exists()


@pytest.mark.slow
def test_a_parabolic_asphere_has_no_spherical_aberration_where_a_sphere_has():
    f = 100.0
    a = f * 0.3 / math.sqrt(1 - 0.09)  # NA 0.3
    rp = f * (N - 1)
    sag = a * a / (2 * rp)
    size = 2 * math.ceil(a) + 4
    centre = [size / 2, size / 2]
    parabolic = heights_of({"type": "asphere", "at": centre, "diameter": 2 * a,
                            "radius_of_curvature": rp, "conic": -1}, size)
    sphere = heights_of({"type": "lens", "at": centre, "diameter": 2 * a, "sag": sag}, size)
    kw = dict(pixel=0.5, wavelength=LAMBDA, index=N, z_range=(40, 200))
    p, s = analyse(parabolic, **kw).report, analyse(sphere, **kw).report
    print(f"\nStrehl: parabolic {p['strehl']:.3f}, sphere of the same sag {s['strehl']:.3f}")
    assert p["strehl"] >= 0.95
    assert s["strehl"] <= p["strehl"] - 0.05
    assert abs(p["focal_length_um"] - f) <= LAMBDA / 0.3 ** 2  # the depth of focus


@pytest.mark.parametrize("steps, expected", [(None, 1.0), (4, 0.8106), (8, 0.9496)])
def test_blazed_grating_orders_are_sinc_squared(steps, expected):
    shape = {"type": "blazed_grating", "at": [32, 8], "size": [64, 16], "period": 8,
             "wavelength": "633 nm", "refractive_index": N}
    if steps:
        shape["steps"] = steps
    h = heights_of(shape, (64, 16), pixel=0.25, depth=2)
    report = analyse(h, pixel=0.25, wavelength=LAMBDA, index=N).report
    orders = report["orders"]
    assert set(orders) == {"-2", "-1", "0", "1", "2"}
    assert report["grating_period_um"] == pytest.approx(8)
    if steps:
        assert expected == pytest.approx(math.sin(math.pi / steps) ** 2
                                         / (math.pi / steps) ** 2, abs=1e-4)
    # Sampled at 32 px a period, the staircase's efficiency is sinc²(1/N) / sinc²(1/32).
    assert orders["1"] == pytest.approx(expected, abs=0.005)
    assert sum(orders.values()) <= 1 + 1e-9
    assert report["focal_length_um"] is None


def test_the_grating_vector_follows_the_direction():
    shape = {"type": "blazed_grating", "at": [8, 32], "size": [16, 64], "period": 8,
             "depth": LAMBDA / (N - 1), "direction": "+y"}
    report = analyse(heights_of(shape, (16, 64), pixel=0.25, depth=2), pixel=0.25,
                     wavelength=LAMBDA, index=N).report
    assert report["orders"]["1"] == pytest.approx(1.0, abs=1e-6)


def test_a_fresnel_lens_focuses_where_its_refractive_lens_does():
    lens = {"type": "asphere", "diameter": 60, "radius_of_curvature": 50, "conic": -1}
    kw = dict(pixel=0.5, wavelength=LAMBDA, index=N, z_range=(40, 200))
    refractive = analyse(heights_of({**lens, "at": [32, 32]}, 64), **kw).report
    fresnel = analyse(heights_of({"type": "fresnel", "at": [32, 32], "lens": lens,
                                  "wavelength": "633 nm", "refractive_index": N}, 64),
                      **kw).report
    depth_of_focus = LAMBDA / (30 / 100) ** 2
    assert abs(refractive["focal_length_um"] - 100) <= depth_of_focus
    assert abs(fresnel["focal_length_um"] - refractive["focal_length_um"]) <= depth_of_focus / 2
    assert fresnel["strehl"] >= 0.8


def test_the_command_writes_the_report_and_refuses_to_overwrite(tmp_path, capsys):
    recipe = tmp_path / "g.yaml"
    recipe.write_text("canvas: {size: [32, 8], pixel: 0.25}\nmax_depth: 2\npolarity: mold\n"
                      "shapes:\n  - {type: blazed_grating, at: [16, 4], size: [32, 8], "
                      "period: 8, wavelength: 633 nm, refractive_index: 1.5, steps: 4}\n",
                      encoding="utf-8")
    out, plot = tmp_path / "r.json", tmp_path / "r.png"
    args = ["optics", str(recipe), "--wavelength", "633nm", "--index", "1.5", "-o", str(out),
            "--plot", str(plot), "-q"]
    assert main(args) == 0
    report = json.loads(out.read_text())
    assert report["wavelength_um"] == pytest.approx(0.633)
    assert "thin element, scalar" in report["model"]
    assert report["sampling"]["padding_px"] == 64 and report["sampling"]["pixel_um"] == 0.25
    assert report["design"]["orders"]["1"] == pytest.approx(0.8132, abs=0.005)
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    before = out.read_bytes()
    assert main(args) == 2
    assert "exists" in capsys.readouterr().err
    assert out.read_bytes() == before


@pytest.mark.parametrize("extra, message", [
    (["--wavelength", "633 furlongs", "--index", "1.5"], r"furlongs"),
    (["--wavelength", "633nm", "--index", "0.9"], r"index 0.9 must exceed the medium's 1"),
    (["--wavelength", "633nm", "--index", "1.5", "--z-range", "5"], r"--z-range '5' must be"),
])
def test_bad_optics_options_are_one_sentence(tmp_path, capsys, extra, message):
    import re

    recipe = tmp_path / "g.yaml"
    recipe.write_text("canvas: {size: [16, 8], pixel: 0.25}\nmax_depth: 2\nshapes:\n"
                      "  - {type: cube, at: [8, 4], size: [4, 4, 1]}\n", encoding="utf-8")
    status = main(["optics", str(recipe), "-o", str(tmp_path / "r.json"), *extra])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and re.search(message, err), err
    assert not (tmp_path / "r.json").exists()


def test_the_predicted_relief_of_a_blurred_staircase_diffracts_less_into_order_1(tmp_path):
    """With a calibration and a PSF the report has a predicted relief: a 1.5 µm Gaussian blur
    rounds 2.5 µm steps, so less light than designed goes to order 1, and the design's numbers
    stay those of the design."""
    recipe = tmp_path / "g.yaml"
    recipe.write_text("canvas: {size: [80, 10], pixel: 0.5}\nmax_depth: 2\npolarity: mold\n"
                      "shapes:\n  - {type: blazed_grating, at: [40, 5], size: [80, 10], "
                      "period: 20, wavelength: 633 nm, refractive_index: 1.5, steps: 8}\n",
                      encoding="utf-8")
    out = tmp_path / "r.json"
    assert main(["optics", str(recipe), "--wavelength", "633nm", "--index", "1.5", "-o",
                 str(out), "--psf", "gaussian 1.5 um", "--window", "0,0,80,10", "-q"]) == 0
    report = json.loads(out.read_text())
    assert report["window_um"] == [0, 0, 80, 10]
    design, predicted = report["design"]["orders"], report["predicted"]["orders"]
    sampled = (math.sin(math.pi / 8) / (math.pi / 8)) ** 2 / \
        (math.sin(math.pi / 40) / (math.pi / 40)) ** 2  # 40 px a period
    assert design["1"] == pytest.approx(sampled, abs=1e-3)
    assert predicted["1"] < design["1"] - 0.05


@pytest.mark.parametrize("kind", ["height", "resist"])
def test_a_tiff_relief_gives_the_orders_of_the_grating_it_holds(tmp_path, kind):
    """A float TIFF of heights (or, with --depth-of resist, of the depth D − h) in µm with its
    resolution tags is analysed as it is."""
    from graylitho_cad.io.tiff import write_tiff

    x = (np.arange(128) + 0.5) * 0.25  # 32 µm: 4 periods of 8 µm, 4 levels
    h = np.tile(np.floor(4 * np.mod(x / 8, 1.0)) / 4 * LAMBDA / (N - 1), (16, 1))
    image = h if kind == "height" else 2.0 - h
    path = tmp_path / "relief.tif"
    write_tiff(path, image.astype(np.float32), pixel=0.25)
    out = tmp_path / "r.json"
    extra = [] if kind == "height" else ["--depth-of", "resist"]
    assert main(["optics", str(path), "--wavelength", "0.633 um", "--index", "1.5", "-o",
                 str(out), "-q", *extra]) == 0
    report = json.loads(out.read_text())
    assert report["sampling"]["pixel_um"] == pytest.approx(0.25)
    assert report["design"]["orders"]["1"] == pytest.approx(0.8132, abs=0.005)
