"""A gray mask is never a height map by accident: every command that reads a TIFF tells a mask
(8-bit, or named by its render sidecar) from a map of heights or depths (float, µm)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import tifffile

from graylitho_cad.cli import main

N = 1.5
RADIUS = 25.0  # paraboloid z = r² / (2 R): thin-lens focus f = R / (n - 1) = 50 µm
LENS = f"""\
canvas: {{size: [40, 40], pixel: 0.25}}
max_depth: 5
polarity: mold
calibration: linear
shapes:
  - {{type: asphere, at: [20, 20], diameter: 30, radius_of_curvature: {RADIUS}, conic: -1}}
"""


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def lens(tmp_path_factory):
    folder = tmp_path_factory.mktemp("lens")
    recipe = folder / "lens.yaml"
    recipe.write_text(LENS, encoding="utf-8")
    assert main(["render", str(recipe), "-o", str(folder / "lens.tif"), "--depth",
                 str(folder / "lens-depth.tif")]) == 0
    return folder


def _focus(path):
    return json.loads(path.read_text())["design"]["focal_length_um"]


def test_optics_of_a_mask_refuses_without_a_calibration(lens, capsys):
    code, _, err = run(["optics", lens / "lens.tif", "--wavelength", "633nm", "--index", N,
                        "-o", lens / "o.json"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "lens.tif is a gray mask" in err and "--calibration linear" in err
    assert not (lens / "o.json").exists()


def test_optics_of_a_mask_through_its_calibration_finds_the_lens_focus(lens, capsys):
    """Through the linear calibration the mask develops the paraboloid (to a level's 5/255 µm):
    its focus is the recipe's, and within 4 % of the thin lens's R / (n − 1) = 50 µm. Read as
    heights in µm (the gray levels up to 230), the lens would be 50 times as strong."""
    code, out, err = run(["optics", lens / "lens.tif", "--wavelength", "633nm", "--index", N,
                          "--calibration", "linear", "--z-range", "20,90",
                          "-o", lens / "mask.json"], capsys)
    assert code == 0, err
    assert "lens.tif is a gray mask: its relief is the depth it develops through linear" in out
    assert run(["optics", lens / "lens.yaml", "--wavelength", "633nm", "--index", N,
                "--z-range", "20,90", "-o", lens / "recipe.json"], capsys)[0] == 0
    f = RADIUS / (N - 1)
    assert _focus(lens / "mask.json") == pytest.approx(f, rel=0.04)
    assert _focus(lens / "mask.json") == pytest.approx(_focus(lens / "recipe.json"), rel=0.01)


def test_an_8_bit_tiff_without_a_sidecar_is_a_mask(tmp_path, capsys):
    path = tmp_path / "gray.tif"
    tifffile.imwrite(path, np.full((16, 16), 100, np.uint8), resolution=(1e4, 1e4),
                     resolutionunit="CENTIMETER")
    code, _, err = run(["optics", path, "--wavelength", "633nm", "--index", N,
                        "-o", tmp_path / "o.json"], capsys)
    assert code == 2 and "gray.tif is a gray mask" in err and "--calibration NAME" in err


def test_compare_refuses_a_mask_as_scan_or_design(lens, capsys):
    for scan, design in (("lens.tif", "lens-depth.tif"), ("lens-depth.tif", "lens.tif")):
        code, _, err = run(["compare", lens / scan, "--design", lens / design, "--line",
                            "0,20,40,20", "-o", lens / "c.json"], capsys)
        assert code == 2 and "lens.tif is a gray mask" in err and "--mask MASK.tif" in err


@pytest.mark.parametrize("command", ["view", "simulate"])
def test_a_depth_map_is_not_taken_for_a_mask(lens, capsys, command):
    code, _, err = run([command, lens / "lens-depth.tif", "--calibration", "linear",
                        "--max-depth" if command == "view" else "--pixel", "5" if command ==
                        "view" else "0.25", "-o", lens / ("v.html" if command == "view" else
                                                          "p.tif")], capsys)
    assert code == 2
    assert "lens-depth.tif holds float32 values, a map of heights or depths" in err
    assert "render -o MASK.tif" in err
