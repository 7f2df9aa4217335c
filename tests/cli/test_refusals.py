"""Every refusal points to the way that works, and the ways it points to work."""

from __future__ import annotations

import json

import numpy as np
import pytest
import tifffile
from PIL import Image

from graylitho_cad.cli import main

FLAT = """\
canvas: {size: [40, 40], pixel: 0.5}
max_depth: 10
polarity: mold
calibration: linear
shapes:
  - {type: cube, at: [20, 20], size: [20, 20, 5]}
"""


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture()
def recipe(tmp_path):
    path = tmp_path / "flat.yaml"
    path.write_text(FLAT, encoding="utf-8")
    return path


def test_an_option_given_twice_is_an_error(tmp_path, capsys, recipe):
    code, _, err = run(["render", recipe, "-o", tmp_path / "m.tif", "--relief",
                        tmp_path / "a.stl", "--relief", tmp_path / "b.glb"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "--relief is given 2 times; give it once" in err
    assert list(tmp_path.iterdir()) == [recipe]
    code, _, err = run(["render", recipe, "-o", tmp_path / "m.tif", "--preview=a.png",
                        "--preview", "b.png"], capsys)
    assert code == 2 and "--preview is given 2 times" in err


def test_a_halftone_mask_has_a_preview_of_its_fill_factors(tmp_path, capsys, recipe):
    """The cube develops 5 µm of the linear 10 µm: gray 128 of 255, exposure 128/255. Dots of
    2 µm cells open that fraction of each cell, so the preview's mean open fraction over the
    cube (its colour bar from 0 to 1) is 128/255 within a dot's rounding."""
    out = tmp_path / "chrome.tif"
    code, _, err = run(["render", recipe, "-o", out, "--halftone", "dots", "--cell", "2um",
                        "--min-feature", "0.25um", "--psf", "gaussian 1 um", "--preview",
                        tmp_path / "chrome.png"], capsys)
    assert code == 0, err
    sidecar = json.loads((tmp_path / "chrome.json").read_text())
    assert sidecar["preview_file"] == "chrome.png"
    with Image.open(tmp_path / "chrome.png") as image:
        assert image.format == "PNG" and image.width > 80
    # Written again without --force: refused, nothing changed.
    before = (tmp_path / "chrome.png").read_bytes()
    code, _, err = run(["render", recipe, "-o", tmp_path / "other.tif", "--halftone", "dots",
                        "--cell", "2um", "--min-feature", "0.25um", "--preview",
                        tmp_path / "chrome.png"], capsys)
    assert code == 2 and "--force" in err and not (tmp_path / "other.tif").exists()
    assert (tmp_path / "chrome.png").read_bytes() == before
    binary = tifffile.imread(out).astype(np.float64)
    per = binary.shape[0] // 80  # address units per 0.5 µm design pixel
    fill = binary.reshape(80, per, 80, per).mean(axis=(1, 3))
    assert fill[30:50, 30:50].mean() == pytest.approx(128 / 255, abs=0.03)


def test_a_machine_chip_error_names_the_option(tmp_path, capsys, monkeypatch):
    """generic-dmd-1080p states no pixel size: the CLI asks for --pixel, not pixel=."""
    monkeypatch.chdir(tmp_path)
    code, _, err = run(["chip", "--machine", "generic-dmd-1080p", "-o", "c.tif"], capsys)
    assert code == 2 and "give --pixel" in err and "pixel=" not in err
    code, _, err = run(["chip", "--machine", "generic-dmd-1080p", "-o", "c.tif", "--pixel",
                        "0.5"], capsys)
    assert code == 0, err


def test_a_missing_output_folder_says_mkdir(tmp_path, capsys, recipe):
    code, _, err = run(["render", recipe, "-o", tmp_path / "none" / "m.tif"], capsys)
    assert code == 2 and f"mkdir -p {tmp_path / 'none'}" in err
