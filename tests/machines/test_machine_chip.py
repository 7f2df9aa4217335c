"""Calibration chips for a machine: each fits one frame, each square's printed level is its gray."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import tifffile

from graylitho_cad.cli import main
from graylitho_cad.errors import MachineError
from graylitho_cad.exposure.calibration.chip import level_glyphs
from graylitho_cad.machines.chip import machine_chips
from graylitho_cad.machines.profile import load_machine


def read_level(image: np.ndarray, r0: int, c0: int, stroke: int, digits: int) -> str:
    """The digits drawn (gray 0) at (r0, c0), matched against the font's bitmaps."""
    width = digits * 6 - 1
    block = image[r0:r0 + 7 * stroke, c0:c0 + width * stroke]
    dots = block[stroke // 2::stroke, stroke // 2::stroke] == 0
    text = ""
    for k in range(digits):
        cell = dots[:, 6 * k:6 * k + 5]
        match = [d for d in "0123456789" if np.array_equal(level_glyphs(d), cell)]
        assert len(match) == 1, f"digit {k} at ({r0}, {c0}) matches {match}"
        text += match[0]
    return text


def test_default_chip_fits_the_frame_and_prints_each_level(tmp_path, capsys):
    out = tmp_path / "chip.tif"
    assert main(["chip", "--machine", "smartprint-uv-x10", "-o", str(out), "--preview",
                 str(tmp_path / "chip.png")]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["chip_1.csv", "chip_1.json", "chip_1.png", "chip_1.tif", "chip_2.csv",
                     "chip_2.json", "chip_2.png", "chip_2.tif"]
    seen = []
    for k in (1, 2):
        image = tifffile.imread(tmp_path / f"chip_{k}.tif")
        assert image.shape == (1080, 1920) and image.dtype == np.uint8  # one frame exactly
        sidecar = json.loads((tmp_path / f"chip_{k}.json").read_text())
        stroke = sidecar["labels"]["stroke_px"]
        assert stroke == 4 and sidecar["machine"]["name"] == "smartprint-uv-x10"
        rows = list(csv.DictReader((tmp_path / f"chip_{k}.csv").open()))
        assert [int(r["gray"]) for r in rows] == [s["gray"] for s in sidecar["squares"]]
        for row in rows:
            gray, size = int(row["gray"]), float(row["size_um"])
            # Square's top-left pixel from its centre (x, y), µm, pixel 0.5 µm.
            c0 = round((float(row["x_um"]) - size / 2) / 0.5)
            r0 = round((540 - float(row["y_um"]) - size / 2) / 0.5)
            square = image[r0:r0 + 200, c0:c0 + 200]
            assert set(np.unique(square).tolist()) == {0, gray}
            assert square[100, 100] == gray  # the middle stays flat
            text = read_level(image, r0 + 2 * stroke, c0 + 2 * stroke, stroke, len(str(gray)))
            assert int(text) == gray
            seen.append(gray)
    assert sorted(seen) == sorted(set(seen)) and len(seen) == 50
    assert min(seen) == 1 and max(seen) == 150


def test_machine_chip_reruns_are_identical(tmp_path):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        assert main(["chip", "--machine", "smartprint-uv-x10", "--levels", "5,50,200", "-o",
                     str(tmp_path / folder / "c.tif"), "--preview",
                     str(tmp_path / folder / "c.png")]) == 0
    for name in ("c.tif", "c.csv", "c.json", "c.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_levels_above_the_range_are_refused_before_writing(tmp_path, capsys):
    profile = tmp_path / "m.yaml"
    profile.write_text("name: m\nframe: {value: [800, 600], source: s}\n"
                       "objectives: {a: {value: 0.5, source: s}}\n"
                       "gray_range: {value: [0, 200], source: s}\n")
    assert main(["chip", "--machine", str(profile), "--levels", "10,250", "-o",
                 str(tmp_path / "c.tif")]) == 2
    assert "level 250 is outside 1..200" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.yaml"]
    chips = machine_chips(load_machine(str(profile)), count=40)
    assert [len(c.squares) for c in chips] == [5] * 8  # 3 x 2 cells a frame, less the mark


def test_template_chip_refused():
    with pytest.raises(MachineError, match="is a template"):
        machine_chips(load_machine("template-direct-laser-writer"))
