"""A rendering a user can keep: ``Rendering.mask`` and ``.write``, the typed results, and the
halftone, machine and wafer renders as Python calls, each against the command line's files."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import tifffile

import graylitho_cad as gc
from graylitho_cad import Recipe, Shape, load_recipe, render
from graylitho_cad.cli import main
from graylitho_cad.errors import OutputExistsError, UsageError
from graylitho_cad.pipeline.results import DepthError, Prediction, Sidecar

# A 40 x 20 µm canvas of 1 µm pixels; a full-depth cube of 6 x 4 µm whose edges lie on pixel
# edges: x 7..13, y 6..10 (off centre, so that a mirror moves it).
CUBE = dict(size=[6, 4, 5], at=(10, 8))

RECIPE = """\
canvas: {size: [30, 20], pixel: 0.5}
max_depth: 5
mirror: x
shapes:
  - {type: cone, radius: 6, height: 4, at: [10, 10]}
  - {type: cube, size: [8, 6, 5], at: [23, 7]}
"""


def cube_recipe(mirror: str) -> Recipe:
    return Recipe.create(size=(40, 20), pixel=1, max_depth=5, polarity="mold", mirror=mirror,
                         shapes=[Shape.of("cube", **CUBE)])


def expected_cube(mirror: str) -> np.ndarray:
    """Where the written mask is 255: pixel centres x = c + 0.5, y = 20 - (r + 0.5) inside
    the cube, then column c written at 39 - c (mirror x) or row r at 19 - r (mirror y)."""
    r, c = np.mgrid[0:20, 0:40]
    x, y = c + 0.5, 20 - (r + 0.5)
    if mirror == "x":
        x = 40 - x
    if mirror == "y":
        y = 20 - y
    return (x > 7) & (x < 13) & (y > 6) & (y < 10)


@pytest.mark.parametrize("mirror", ["none", "x", "y"])
def test_mask_is_the_image_as_written(tmp_path, mirror):
    rendering = render(cube_recipe(mirror), cache=False)
    mask = rendering.mask
    assert mask.dtype == np.uint8 and mask.shape == (20, 40)
    assert ((mask == 255) == expected_cube(mirror)).all()
    assert (mask[~expected_cube(mirror)] == 0).all()
    # gray stays the design orientation, whatever the mirror.
    assert ((rendering.gray == 255) == expected_cube("none")).all()
    with pytest.raises(ValueError):
        mask[0, 0] = 1  # a view of gray: read-only
    rendering.write(tmp_path / "m.tif")
    assert np.array_equal(tifffile.imread(tmp_path / "m.tif"), mask)


def test_mask_of_a_mirrored_cube_moves_it():
    # Mirror x: x 7..13 is written at 27..33, columns 27..32.
    mask = render(cube_recipe("x"), cache=False).mask
    assert sorted(set(np.nonzero(mask)[1].tolist())) == list(range(27, 33))
    assert sorted(set(np.nonzero(mask)[0].tolist())) == list(range(10, 14))


def files_of(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture
def recipe_file(tmp_path) -> Path:
    path = tmp_path / "r.yaml"
    path.write_text(RECIPE)
    return path


def cli_files(tmp_path: Path, recipe: Path, name: str, *options: str) -> dict[str, bytes]:
    """The files ``graylitho render`` writes, in a folder of their own."""
    folder = tmp_path / "cli"
    folder.mkdir(exist_ok=True)
    assert main(["render", str(recipe), "-o", str(folder / name), *options, "-q",
                 "--no-cache"]) == 0
    return files_of(folder)


def test_write_gives_the_command_lines_bytes(tmp_path, recipe_file):
    ours = tmp_path / "py"
    ours.mkdir()
    rendering = render(load_recipe(recipe_file), cache=False)
    side = rendering.write(ours / "m.tif", depth=ours / "d.tif", preview=ours / "p.png")
    assert isinstance(side, Sidecar) and side.path == ours / "m.json"
    theirs = cli_files(tmp_path, recipe_file, "m.tif", "--depth",
                       str(tmp_path / "cli" / "d.tif"), "--preview",
                       str(tmp_path / "cli" / "p.png"))
    assert sorted(theirs) == ["d.tif", "m.json", "m.tif", "p.png"]
    assert files_of(ours) == theirs
    # The sidecar returned is the file's JSON, key for key.
    assert json.loads((ours / "m.json").read_text()) == side.to_dict()


def test_write_gds_is_the_flat_mask_and_refuses_existing_outputs(tmp_path, recipe_file):
    ours = tmp_path / "py"
    ours.mkdir()
    rendering = render(load_recipe(recipe_file), cache=False)
    rendering.write(ours / "m.gds")
    assert files_of(ours) == cli_files(tmp_path, recipe_file, "m.gds", "--flat")
    before = files_of(ours)
    with pytest.raises(OutputExistsError, match=r"m\.gds exists; pass force=True"):
        rendering.write(ours / "m.gds")
    assert files_of(ours) == before
    rendering.write(ours / "m.gds", force=True)
    assert files_of(ours) == before


def test_prediction_and_sidecar_are_typed(tmp_path):
    # A mold ramp 0..5 µm over 20 µm on the linear calibration: level g is 5 g / 255 µm deep.
    recipe = Recipe.create(size=(24, 4), pixel=0.5, max_depth=5, polarity="mold",
                           shapes=[Shape.of("ramp", size=[20, 4], height=5, at=(12, 2))])
    rendering = render(recipe, cache=False)
    prediction = rendering.prediction
    assert isinstance(prediction, Prediction) and rendering.correction is None
    error = rendering.gray.astype(float) * 5 / 255 - rendering.depth
    stats = prediction.without_blur
    assert stats.pixels == 48 * 8
    assert stats.rms == pytest.approx(math.sqrt(np.mean(error**2)), abs=1e-6)
    assert stats.max_abs == pytest.approx(np.abs(error).max(), abs=1e-6)
    # Nearest of 256 levels: never more than half a level (5 / 510 µm) off, no pixel off by 5 %.
    assert stats.max_abs <= 5 / 510 + 1e-9 and stats.fraction_off == 0.0
    assert prediction.with_blur is None and prediction.psf is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        stats.rms = 0.0  # type: ignore[misc]
    side = rendering.write(tmp_path / "m.tif")
    written = json.loads((tmp_path / "m.json").read_text())
    assert written["prediction"] == prediction.to_dict()
    assert Prediction.from_dict(written["prediction"]) == prediction
    assert side.prediction == prediction and side.warnings == ()
    image = side.image
    assert (image.rows, image.cols, image.bits, image.pixel) == (8, 48, 8, 0.5)
    assert (image.gray_min, image.gray_max) == (int(rendering.mask.min()),
                                                int(rendering.mask.max()))
    assert DepthError.from_dict(written["prediction"]["without_blur"]) == stats


def test_render_tiled_returns_the_sidecar_written(tmp_path):
    from graylitho_cad.pipeline import render_tiled

    side = render_tiled(cube_recipe("x"), tmp_path / "t.tif", tile=16, cache=False)
    assert json.loads((tmp_path / "t.json").read_text()) == side.to_dict()
    assert side.image.layout == "tiled BigTIFF, 16 x 16 px tiles"
    assert np.array_equal(tifffile.imread(tmp_path / "t.tif") == 255, expected_cube("x"))


def test_render_halftone_gives_the_command_lines_files(tmp_path, recipe_file):
    result = gc.render_halftone(load_recipe(recipe_file), "dots", cell=2, min_feature=0.8,
                                psf="gaussian 1 um", cache=False)
    # One level of the linear calibration: 5 / 255 µm.
    assert result.prediction.one_level == round(5 / 255, 6)
    # 0.5 µm design pixels on a grid of a quarter of them: 4 x 4 openings a pixel.
    assert result.mask.shape == (40 * 4, 60 * 4) and result.pixel == 0.125
    ours = tmp_path / "py"
    ours.mkdir()
    side = result.write(ours / "h.tif", preview=ours / "h.png")
    theirs = cli_files(tmp_path, recipe_file, "h.tif", "--halftone", "dots", "--cell", "2um",
                       "--min-feature", "0.8um", "--psf", "gaussian 1 um", "--preview",
                       str(tmp_path / "cli" / "h.png"))
    assert sorted(theirs) == ["h.json", "h.png", "h.tif"] and files_of(ours) == theirs
    assert side["prediction"]["one_level_um"] == result.prediction.one_level
    assert side.prediction is None  # not a gray mask's: the halftone's own is typed apart


MACHINE = """\
name: small-dmd
frame: {value: [64, 48], source: "test frame"}
objectives: {x20: {value: 0.5, source: "test objective"}}
bits: {value: 8, source: "test"}
formats: {value: [tiff], source: "test"}
"""


def test_render_fields_gives_the_command_lines_files(tmp_path):
    (tmp_path / "small-dmd.yaml").write_text(MACHINE)
    recipe = tmp_path / "f.yaml"
    recipe.write_text("canvas: {size: [70, 50], pixel: 0.5}\nmax_depth: 10\n"
                      "machine: small-dmd.yaml\nmirror: y\nfields: {overlap: 4}\nshapes:\n"
                      "  - {type: ramp, at: [30, 25], size: [50, 30], height: 10}\n")
    result = gc.render_fields(load_recipe(recipe), cache=False)
    # 140 x 100 px in frames of 64 x 48 px overlapping by 8 px: 3 x 3 fields.
    assert result.grid is not None and result.grid.counts == (3, 3)
    assert result.machine is not None and result.machine.name == "small-dmd"
    ours = tmp_path / "py"
    ours.mkdir()
    side = result.write(ours / "f.tif")
    theirs = cli_files(tmp_path, recipe, "f.tif")
    assert files_of(ours) == theirs
    fields = side["fields"]
    assert (fields["rows"], fields["cols"]) == (3, 3)
    assert len(fields["files"]) + len(fields["skipped_black"]) == 9
    assert "f.fields.csv" in theirs and "f.json" in theirs
    with pytest.raises(UsageError, match="predicted= and preview_region= work on one mask"):
        result.write(ours / "g.tif", predicted=ours / "g-pred.tif")


def wafer_files(tmp_path: Path) -> Path:
    (tmp_path / "die.yaml").write_text("canvas: {size: [60, 40], pixel: 1}\nmax_depth: 3\n"
                                       "shapes:\n  - {type: cube, at: [5, 5], size: [4, 4, 3]}\n")
    wafer = tmp_path / "w.yaml"
    wafer.write_text("wafer:\n  diameter: 2 mm\n  die: die.yaml\n  pitch: [100, 80]\n"
                     "  exclusion: 0.2 mm\n  offset: [10, 0]\n")
    return wafer


def expected_site_count() -> int:
    """Sites whose whole 60 x 40 µm die lies within 800 µm of the centre, pitch 100 x 80 µm,
    site (0, 0) at (10, 0)."""
    count = 0
    for i in range(-20, 21):
        for j in range(-20, 21):
            x, y = 10 + 100 * i, 80 * j
            corners = [(x + dx, y + dy) for dx in (-30, 30) for dy in (-20, 20)]
            count += all(math.hypot(*p) <= 800 for p in corners)
    return count


@pytest.mark.parametrize("name, preview", [("w.gds", False),
                                           pytest.param("die.tif", True, marks=pytest.mark.slow)])
def test_render_wafer_gives_the_command_lines_files(tmp_path, name, preview):
    wafer = wafer_files(tmp_path)
    ours = tmp_path / "py"
    ours.mkdir()
    side = gc.render_wafer(wafer, cache=False).write(
        ours / name, preview=ours / "map.png" if preview else None)
    theirs = cli_files(tmp_path, wafer, name,
                       *(["--preview", str(tmp_path / "cli" / "map.png")] if preview else []))
    assert files_of(ours) == theirs
    count = side["sites"]["count"] if name.endswith(".gds") else side["wafer"]["sites"]
    assert count == expected_site_count()
