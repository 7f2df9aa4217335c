"""Calibration chips: squares at their gray levels and positions, the mark, the manifest."""

from __future__ import annotations

import argparse
import csv
import hashlib
from pathlib import Path

import numpy as np
import pytest
import tifffile
from hypothesis import given, settings
from hypothesis import strategies as st

from graylitho_cad.cli.chip import parse_levels
from graylitho_cad.cli.chip import register as register_chip
from graylitho_cad.errors import CalibrationError, CanvasError, OutputExistsError
from graylitho_cad.exposure.calibration.chip import (
    DEFAULT_CANVAS,
    MANIFEST_COLUMNS,
    default_levels,
    make_chip,
    manifest_text,
    write_chip,
)


def pixel_of(chip, x, y):
    """(row, col) of the pixel whose centre is nearest (x, y), by the SPEC convention."""
    height = chip.canvas[1]
    return int(np.floor((height - y) / chip.pixel)), int(np.floor(x / chip.pixel))


def check_squares(chip):
    """Every square holds exactly its level over exactly its footprint; nothing else is lit."""
    lit = np.zeros(chip.image.shape, dtype=bool)
    for sq in chip.squares:
        half = sq.size / 2
        r0, c0 = pixel_of(chip, sq.x - half + chip.pixel / 2, sq.y + half - chip.pixel / 2)
        n = round(sq.size / chip.pixel)
        block = chip.image[r0:r0 + n, c0:c0 + n]
        assert block.shape == (n, n) and np.all(block == sq.gray), sq
        rows, cols = np.nonzero(chip.image == sq.gray)
        # Pixel centres of the square's pixels average to the manifest's centre.
        assert (cols.mean() + 0.5) * chip.pixel == pytest.approx(sq.x)
        assert chip.canvas[1] - (rows.mean() + 0.5) * chip.pixel == pytest.approx(sq.y)
        assert rows.size == n * n
        lit[r0:r0 + n, c0:c0 + n] = True
    mark = chip.image == chip.g_max
    assert np.all(chip.image[~(lit | mark)] == 0)


def test_default_chip():
    chip = make_chip()
    assert len(chip.squares) == 50
    assert [s.gray for s in chip.squares] == default_levels(50)
    assert chip.squares[0].gray == 1 and chip.squares[-1].gray == 150
    assert np.all(np.diff([s.gray for s in chip.squares]) >= 3)
    assert {s.size for s in chip.squares} == {100.0}
    # 50 squares and the mark do not fit in 960 x 540 µm: the canvas grew, and stayed whole pixels.
    assert chip.canvas[0] >= DEFAULT_CANVAS[0] and chip.canvas[1] >= DEFAULT_CANVAS[1]
    assert chip.image.shape == (round(chip.canvas[1] / 0.5), round(chip.canvas[0] / 0.5))
    assert chip.image.dtype == np.uint8
    check_squares(chip)


def test_small_chip_uses_the_default_canvas():
    chip = make_chip(count=20)
    assert chip.canvas == DEFAULT_CANVAS and chip.image.shape == (1080, 1920)
    check_squares(chip)


def test_squares_are_in_reading_order():
    chip = make_chip(count=12, pixel=2.0)
    keys = [(-s.y, s.x) for s in chip.squares]
    assert keys == sorted(keys)


def mark_mask(chip):
    return chip.image == chip.g_max


def test_orientation_mark_is_an_asymmetric_l_in_the_top_left():
    chip = make_chip(count=20, pixel=1.0)
    mask = mark_mask(chip)
    rows, cols = np.nonzero(mask)
    box = mask[rows.min():rows.max() + 1, cols.min():cols.max() + 1]
    # Not a square: the bounding box is not square and the mark fills well under half of it.
    assert box.shape[0] != box.shape[1]
    assert mask.sum() < 0.5 * box.size
    # An L: the top row and the left column are full, the bottom-right corner is empty.
    assert box[0].all() and box[:, 0].all() and not box[-1, -1]
    # No rotation or mirror image of the mark is the mark itself, so the chip's orientation is
    # unambiguous.
    variants = [np.rot90(box, k) for k in range(1, 4)] + [np.rot90(box.T, k) for k in range(4)]
    assert not any(v.shape == box.shape and np.array_equal(v, box) for v in variants)
    # It is in the top-left corner, above and left of every square.
    h, w = chip.image.shape
    assert rows.max() < h / 2 and cols.max() < w / 2
    x0, y0, x1, y1 = chip.mark
    assert x0 < min(s.x for s in chip.squares) and y1 > max(s.y for s in chip.squares)
    # Its bounding box in µm matches the pixels.
    assert (cols.min() * chip.pixel, (cols.max() + 1) * chip.pixel) == (x0, x1)
    assert (chip.canvas[1] - (rows.max() + 1) * chip.pixel, chip.canvas[1] - rows.min()) == (y0, y1)


def test_orders():
    levels = [10, 20, 30, 40, 50]
    down = make_chip(levels=levels, order="descending", pixel=2.0)
    assert [s.gray for s in down.squares] == levels[::-1]
    a = make_chip(levels=levels, order="shuffled", seed=3, pixel=2.0)
    b = make_chip(levels=levels, order="shuffled", seed=3, pixel=2.0)
    c = make_chip(levels=levels, order="shuffled", seed=4, pixel=2.0)
    assert [s.gray for s in a.squares] == [s.gray for s in b.squares]
    assert sorted(s.gray for s in a.squares) == levels
    assert [s.gray for s in a.squares] != [s.gray for s in c.squares]
    check_squares(a)


@pytest.mark.parametrize("kwargs, error, message", [
    ({"levels": [5, 5, 6]}, CalibrationError, r"chip: level 5 is given twice"),
    ({"levels": [0, 5]}, CalibrationError, r"chip: level 0 is outside 1\.\.255 \(0 is the "
                                           r"background\)"),
    ({"levels": [5, 300]}, CalibrationError, r"chip: level 300 is outside 1\.\.255"),
    ({"levels": [5, 6], "count": 3}, CalibrationError, r"count=3 does not match the 2 levels"),
    ({"count": 0}, CalibrationError, r"chip: count=0 must be >= 1"),
    ({"count": 200}, CalibrationError, r"count=200 distinct levels do not fit in 1\.\.150"),
    ({"order": "random"}, CalibrationError, r"order='random' must be one of ascending, "),
    ({"size": 100.25}, CanvasError, r"chip: size=100\.25 µm is not a whole number of pixels "
                                    r"\(pixel=0\.5 µm\)"),
    ({"gap": -1}, CanvasError, r"chip: gap=-1 must be >= 0"),
    ({"size": 0}, CanvasError, r"chip: size=0 must be > 0"),
    ({"pixel": 0}, CanvasError, r"chip: pixel=0 must be > 0"),
    ({"canvas": (500, 300)}, CanvasError, r"chip: canvas 500 x 300 µm holds 8 cells of 100 µm "
                                          r"with gap 20 µm, but 50 squares and the mark need 51"),
])
def test_bad_chip_parameters(kwargs, error, message):
    with pytest.raises(error, match=message):
        make_chip(**kwargs)


def test_sixteen_bit_chip():
    chip = make_chip(levels=[1000, 30000, 60000], g_max=65535, pixel=4.0)
    assert chip.image.dtype == np.uint16 and chip.image.max() == 65535
    check_squares(chip)


@settings(max_examples=20, deadline=None, derandomize=True)
@given(count=st.integers(1, 30), size=st.integers(4, 40), gap=st.integers(0, 12),
       pixel=st.sampled_from([1.0, 2.0]))
def test_any_layout_holds_its_levels(count, size, gap, pixel):
    chip = make_chip(count=count, size=size * pixel, gap=gap * pixel, pixel=pixel,
                     canvas=None)
    check_squares(chip)
    assert mark_mask(chip).sum() > 0


def test_manifest_matches_the_image(tmp_path):
    chip = make_chip(count=7, pixel=1.0, order="shuffled")
    tif, manifest = write_chip(chip, tmp_path / "chip.tif")
    assert manifest == tmp_path / "chip.csv"
    with open(manifest, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(MANIFEST_COLUMNS)
    image = tifffile.imread(tif)
    assert np.array_equal(image, chip.image)
    for row in rows:
        assert row["depth_um"] == ""
        r, c = pixel_of(chip, float(row["x_um"]), float(row["y_um"]))
        assert image[r, c] == int(row["gray"])
    assert [int(r["id"]) for r in rows] == list(range(1, 8))


def test_written_files_are_deterministic_and_not_overwritten(tmp_path):
    chip = make_chip(count=5, pixel=2.0)
    write_chip(chip, tmp_path / "a.tif", manifest=tmp_path / "a-manifest.csv")
    write_chip(make_chip(count=5, pixel=2.0), tmp_path / "b.tif")
    digest = [hashlib.sha256((tmp_path / n).read_bytes()).hexdigest() for n in ("a.tif", "b.tif")]
    assert digest[0] == digest[1]
    assert (tmp_path / "a-manifest.csv").read_text() == (tmp_path / "b.csv").read_text()
    with tifffile.TiffFile(tmp_path / "a.tif") as t:
        page = t.pages[0]
        assert page.tags["XResolution"].value == (5000, 1)  # 2 µm pixels: 5000 px/cm
    with pytest.raises(OutputExistsError, match=r"b\.tif exists; pass force=True"):
        write_chip(chip, tmp_path / "b.tif")
    # The manifest is checked before the mask is written.
    (tmp_path / "c.csv").write_text("keep")
    with pytest.raises(OutputExistsError, match=r"c\.csv exists"):
        write_chip(chip, tmp_path / "c.tif")
    assert not (tmp_path / "c.tif").exists()
    write_chip(chip, tmp_path / "c.tif", force=True)
    assert (tmp_path / "c.csv").read_text() == manifest_text(chip)


def test_manifest_numbers_are_plain():
    chip = make_chip(levels=[7], size=1.5, gap=0.5, pixel=0.5)
    line = manifest_text(chip).splitlines()[1]
    assert line.startswith("1,7,") and line.endswith(",1.5,")
    assert "e" not in line


# --- the chip command --------------------------------------------------------------------------


def run_chip(argv):
    parser = argparse.ArgumentParser()
    register_chip(parser.add_subparsers())
    args = parser.parse_args(["chip", *argv])
    return args.func(args)


def test_chip_command(tmp_path, capsys):
    out = tmp_path / "chip.tif"
    assert run_chip(["-o", str(out), "--count", "10", "--levels", "20:200", "--size", "0.05 mm",
                     "--gap", "10 um", "--pixel", "1", "--canvas", "400", "300"]) == 0
    printed = capsys.readouterr().out
    assert "10 squares of 50 µm, gray 20..200" in printed and "L at gray 255" in printed
    with open(tmp_path / "chip.csv", encoding="utf-8") as manifest:
        rows = list(csv.DictReader(manifest))
    assert [int(r["gray"]) for r in rows] == default_levels(10, 20, 200)
    assert tifffile.imread(out).shape == (300, 400)


@pytest.mark.parametrize("argv, error, message", [
    (["--levels", "1:x"], CalibrationError, r"--levels: 'x' is not a gray level"),
    (["--levels", "9:3"], CalibrationError, r"--levels 9:3: the range must rise"),
    (["--levels", "1,2.5"], CalibrationError, r"--levels: 2\.5 is not an integer gray level"),
    (["--pixel", "1 inch"], Exception, r"unknown unit 'inch'"),
    (["--canvas", "100", "100"], CanvasError, r"chip: canvas 100 x 100 µm holds 0 cells"),
])
def test_chip_command_bad_input(tmp_path, argv, error, message):
    with pytest.raises(error, match=message):
        run_chip(["-o", str(tmp_path / "c.tif"), *argv])
    assert not (tmp_path / "c.tif").exists()


def test_parse_levels_list():
    assert parse_levels("3, 9,27", count=None) == [3, 9, 27]


def test_plain_chip_fits_the_default_machine_and_has_a_preview(tmp_path, capsys):
    """Without --machine or --canvas the chip is sized to the bundled machine's frame (read here
    from its profile file), one frame a chip, and --preview works."""
    import yaml

    from graylitho_cad.cli import main

    profile = yaml.safe_load((Path(__file__).resolve().parents[2] / "graylitho_cad" / "machines"
                              / "profiles" / "smartprint-uv-x10.yaml").read_text())
    cols, rows = profile["frame"]["value"]
    out = tmp_path / "chip.tif"
    assert main(["chip", "-o", str(out), "--preview", str(tmp_path / "chip.png")]) == 0
    printed = capsys.readouterr()
    assert "one frame of smartprint-uv-x10" in printed.out and "warning" not in printed.err
    masks = sorted(tmp_path.glob("chip*.tif"))
    assert masks and all(tifffile.imread(m).shape == (rows, cols) for m in masks)
    assert sorted(tmp_path.glob("chip*.png")) and sorted(tmp_path.glob("chip*.csv"))
    grays = sorted(int(r["gray"]) for m in masks
                   for r in csv.DictReader(m.with_suffix(".csv").open(encoding="utf-8")))
    assert grays == default_levels(50, 1, 150)
    # A free layout larger than that frame is said to be.
    big = tmp_path / "big.tif"
    assert main(["chip", "-o", str(big), "--canvas", "1200", "800", "--preview",
                 str(tmp_path / "big.png")]) == 0
    err = capsys.readouterr().err
    assert f"larger than the {cols} x {rows} px frame of smartprint-uv-x10" in err
    assert (tmp_path / "big.png").stat().st_size > 0


def test_the_manifests_of_several_chips_calibrate_together(tmp_path, capsys):
    from graylitho_cad.cli import main
    from graylitho_cad.exposure.calibration.contrast import read_fit

    assert main(["chip", "-o", str(tmp_path / "chip.tif")]) == 0
    filled = []
    for path in sorted(tmp_path.glob("chip_*.csv")):
        rows = list(csv.DictReader(path.open(encoding="utf-8")))
        for row in rows:  # a hidden curve: nothing below gray 12, then a saturating rise
            g = int(row["gray"])
            row["depth_um"] = f"{max(0.0, 20 * (1 - np.exp(-(g - 12) / 70))):.4f}"
        with path.open("w", encoding="utf-8", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        filled.append(str(path))
    assert len(filled) == 2
    out = tmp_path / "fit.yaml"
    assert main(["calibrate", *filled, "-o", str(out), "--model", "pchip"]) == 0
    fit = read_fit(out)
    assert fit.measured_gray == (1, 150) and len(fit.points["gray"]) == 50
    code = main(["calibrate", filled[0], filled[0], "-o", str(tmp_path / "b.yaml")])
    assert code == 2 and "is measured in more than one of" in capsys.readouterr().err
