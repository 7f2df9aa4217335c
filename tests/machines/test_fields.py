"""Exposure fields: layout, manifest positions and the field round trip of exposures."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import tifffile

from graylitho_cad.cli import main
from graylitho_cad.design.recipe import load_recipe
from graylitho_cad.errors import MachineError, RecipeError
from graylitho_cad.exposure.calibration.response import GrayResponse
from graylitho_cad.machines.fields import (
    field_exposure_sum,
    manifest_text,
    overlap_mask,
    plan_fields,
    split_fields,
)
from graylitho_cad.pipeline.render_recipe import render

MACHINE = """\
name: small-dmd
frame: {value: [64, 48], source: "test frame"}
objectives: {x20: {value: 0.5, source: "test objective"}}
bits: {value: 8, source: "test"}
formats: {value: [tiff], source: "test"}
"""

RECIPE = """\
canvas: {size: [70, 50], pixel: 0.5}
max_depth: 10
machine: small-dmd.yaml
fields: {overlap: 4}
shapes:
  - {type: ramp, at: [30, 25], size: [50, 30], height: 10}
  - {type: cone, at: [60, 40], radius: 6, height: 9}
"""

TABLE = GrayResponse(255, table=((0, 0), (60, 0.05), (180, 0.55), (255, 1)))


def test_layout_closed_form():
    grid = plan_fields((100, 140), (64, 48), overlap=4, pixel=0.5)
    assert grid.frame == (48, 64) and grid.overlap == 8 and grid.counts == (3, 3)
    # spans: rows 3 * 40 + 8 = 128 (origin -14), cols 3 * 56 + 8 = 176 (origin -18)
    assert grid.origin == (-14, -18)
    assert grid.centre(0, 0) == ((-18 + 32) * 0.5, 50 - (-14 + 24) * 0.5)
    w = grid.weights(1, 1)
    assert w[:8].tolist() == ((np.arange(8) + 0.5) / 8).tolist()
    assert np.allclose(grid.weights(1, 0)[-8:] + w[:8], 1.0)
    one = plan_fields((30, 50), (64, 48), overlap=0, pixel=0.5)
    assert one.counts == (1, 1) and one.origin == (-9, -7)


@pytest.mark.parametrize("overlap, message", [
    (0.3, r"overlap=0.3 µm must be >= 0 and a whole number of pixels"),
    (13, r"overlap=13 µm \(26 px\) must be at most half the 64 x 48 px frame"),
])
def test_bad_overlap(overlap, message):
    with pytest.raises(MachineError, match=message):
        plan_fields((100, 140), (64, 48), overlap=overlap, pixel=0.5)


@pytest.mark.parametrize("response", [GrayResponse(255), TABLE], ids=["linear", "table"])
@pytest.mark.parametrize("overlap", [0, 4, 12])
def test_split_round_trip(response, overlap):
    gray = np.random.default_rng(overlap).integers(0, 256, (100, 140)).astype(np.uint8)
    grid = plan_fields(gray.shape, (64, 48), overlap=overlap, pixel=0.5)
    fields = split_fields(gray, grid, response)
    assert all(f.gray.shape == (48, 64) and f.gray.dtype == np.uint8 for f in fields)
    total = field_exposure_sum(fields, grid, response)
    design = response.exposure(gray)
    shared = overlap_mask(grid)
    assert shared.any() == (overlap > 0)
    assert np.array_equal(total[~shared], design[~shared])  # exactly off the overlaps
    step = np.diff(response.levels()).max()
    worst = np.abs(total - design).max() / step
    assert worst <= 0.5 + 1e-9  # within half a level (one level is the acceptance)
    if response.is_linear:
        assert worst < 1e-9  # whole levels add up exactly


def test_black_fields_are_skipped_and_listed():
    gray = np.zeros((100, 140), dtype=np.uint8)
    gray[:10, :10] = 200
    grid = plan_fields(gray.shape, (64, 48), overlap=4, pixel=0.5)
    fields = split_fields(gray, grid, GrayResponse(255))
    text = manifest_text(fields, stem="die", suffix=".tif")
    rows = list(csv.DictReader(text.splitlines()))
    assert [r["file"] for r in rows] == ["die_r00_c00.tif"] + [""] * 8


def _write_inputs(tmp_path):
    (tmp_path / "small-dmd.yaml").write_text(MACHINE)
    (tmp_path / "die.yaml").write_text(RECIPE)
    return tmp_path / "die.yaml"


def test_field_round_trip_through_the_cli(tmp_path):
    recipe = _write_inputs(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    assert main(["render", str(recipe), "-o", str(out / "die.tif"), "-q"]) == 0
    design = render(load_recipe(recipe)).gray
    rows, cols = design.shape
    p = 0.5
    total = np.zeros(design.shape)
    covered = np.zeros(design.shape, dtype=int)
    manifest = list(csv.DictReader((out / "die.fields.csv").open()))
    assert len(manifest) == 9
    for entry in manifest:
        assert entry["field"] and entry["row"] and entry["col"]
        if not entry["file"]:
            continue
        assert entry["file"] == f"die_r{int(entry['row']):02d}_c{int(entry['col']):02d}.tif"
        image = tifffile.imread(out / entry["file"])
        assert image.shape == (48, 64)
        # Field pixel (0, 0) samples x = x_c + (0.5 - 32) p, y = y_c - (0.5 - 24) p.
        x0 = float(entry["x"]) + (0.5 - 64 / 2) * p
        y0 = float(entry["y"]) - (0.5 - 48 / 2) * p
        c0, r0 = round(x0 / p - 0.5), round((rows * p - y0) / p - 0.5)
        rr, cc = np.mgrid[r0:r0 + 48, c0:c0 + 64]
        inside = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
        assert not image[~inside].any()
        np.add.at(total, (rr[inside], cc[inside]), image[inside] / 255.0)
        np.add.at(covered, (rr[inside], cc[inside]), (image[inside] > 0).astype(int))
    exposure = design / 255.0
    assert np.abs(total - exposure).max() * 255 <= 1.0 + 1e-9
    grid = plan_fields(design.shape, (64, 48), overlap=4, pixel=0.5)
    shared = overlap_mask(grid)
    assert np.array_equal(total[~shared], exposure[~shared])
    assert shared.sum() > 0 and (covered > 1).any()
    import json

    sidecar = json.loads((out / "die.json").read_text())
    assert sidecar["fields"]["rows"] == 3 and sidecar["fields"]["overlap_um"] == 4
    assert sidecar["machine"]["name"] == "small-dmd"
    skipped = [e for e in manifest if not e["file"]]
    assert sorted(sidecar["fields"]["skipped_black"]) == sorted(
        f"die_r{int(e['row']):02d}_c{int(e['col']):02d}.tif" for e in skipped)
    # Reruns give the same bytes.
    again = tmp_path / "again"
    again.mkdir()
    assert main(["render", str(recipe), "-o", str(again / "die.tif"), "-q"]) == 0
    for path in sorted(out.iterdir()):
        assert (again / path.name).read_bytes() == path.read_bytes(), path.name


def test_fields_need_a_machine_with_a_frame(tmp_path, capsys):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE.replace("machine: small-dmd.yaml\n", ""))
    assert main(["render", str(recipe), "-o", str(tmp_path / "m.tif")]) == 2
    assert capsys.readouterr().err == (f"graylitho: error: {recipe}: fields: needs a machine "
                                       f"whose profile states its frame (machine: NAME in the "
                                       f"recipe, or machine=)\n")
    with pytest.raises(RecipeError, match=r"b.yaml, line 4: fields.blend='cosine' must be one "
                                          r"of 'linear'"):
        load_recipe(_bad_blend(tmp_path))


def _bad_blend(tmp_path):
    path = tmp_path / "b.yaml"
    path.write_text(RECIPE.replace("{overlap: 4}", "{overlap: 4, blend: cosine}"))
    return path


def test_existing_fields_are_not_overwritten(tmp_path):
    recipe = _write_inputs(tmp_path)
    (tmp_path / "die_r01_c01.tif").write_bytes(b"keep")
    assert main(["render", str(recipe), "-o", str(tmp_path / "die.tif")]) == 2
    assert (tmp_path / "die_r01_c01.tif").read_bytes() == b"keep"
    assert not (tmp_path / "die.fields.csv").exists()


def test_blended_levels_below_the_machine_range_are_refused(tmp_path, capsys):
    _write_inputs(tmp_path)
    (tmp_path / "small-dmd.yaml").write_text(MACHINE + "gray_range: {value: [40, 255], "
                                                       "source: test}\n")
    flat = RECIPE.replace("  - {type: ramp, at: [30, 25], size: [50, 30], height: 10}\n"
                          "  - {type: cone, at: [60, 40], radius: 6, height: 9}\n",
                          "  - {type: cube, at: [35, 25], size: [70, 50, 5]}\n")
    (tmp_path / "die.yaml").write_text(flat)
    assert main(["render", str(tmp_path / "die.yaml"), "-o", str(tmp_path / "die.tif")]) == 2
    err = capsys.readouterr().err
    assert "die.tif (the blended fields) breaks a limit of machine small-dmd: gray level " in err
    assert "is below the machine's lowest level 40" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["die.yaml", "small-dmd.yaml"]
