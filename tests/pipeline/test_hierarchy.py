"""Hierarchical GDSII and OASIS: arrays written as one cell per distinct sub-pixel phase placed by
AREF/SREF; KLayout flattens the file to exactly the flat mask; the file stays small; designs
that cannot be written so are refused with the reason."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest
import tifffile

from graylitho_cad.cli import main

db = pytest.importorskip("klayout.db")

RECIPE = """\
canvas: {size: [60, 40], pixel: 0.5}
max_depth: 4
polarity: POLARITY
mirror: MIRROR
shapes:
  - type: lens_array
    at: [30, 20]
    lens: {diameter: 7, sag: 2}
    pitch: [PX, 8]
    count: [5, 3]
    packing: PACKING
"""


def recipe(tmp_path, *, polarity="resist", mirror="none", px="8.3", packing="square",
           text=None):
    path = tmp_path / "r.yaml"
    path.write_text(text or RECIPE.replace("POLARITY", polarity).replace("MIRROR", mirror)
                    .replace("PX", px).replace("PACKING", packing))
    return str(path)


def flattened(path, rows, cols, pixel=0.5):
    """Gray level of each pixel as KLayout sees the file, every reference flattened."""
    layout = db.Layout()
    layout.read(str(path))
    top = layout.top_cell()
    step = round(pixel / layout.dbu)
    levels = np.zeros((rows, cols), np.int64)
    cover = np.zeros((rows, cols))
    for index in layout.layer_indexes():
        region = db.Region(top.begin_shapes_rec(index))
        area = np.array(region.rasterize(db.Point(0, 0), db.Vector(step, step), cols, rows))
        area = area[::-1] / step ** 2
        levels[area > 0.5] = layout.get_info(index).layer
        cover += area
    return layout, levels, cover


def phases(px: float, packing: str) -> int:
    """Distinct sub-pixel phases of the lens centres, from the recipe's lattice (written here)."""
    xs = 30 - 2 * px + px * np.arange(5)
    ys = 20 - 8 + 8 * np.arange(3)
    keys = set()
    for j, y in enumerate(ys):
        shift = px / 2 if packing == "hex" and j % 2 else 0.0
        for x in xs + shift:
            keys.add((round((x / 0.5) % 1, 6), round((y / 0.5) % 1, 6)))
    return len(keys)


@pytest.mark.parametrize("polarity, mirror, packing, suffix", [
    ("resist", "none", "square", ".gds"),
    ("resist", "x", "hex", ".gds"),
    ("mold", "y", "hex", ".oas"),
])
def test_cells_flatten_to_the_flat_mask_exactly(tmp_path, polarity, mirror, packing, suffix):
    r = recipe(tmp_path, polarity=polarity, mirror=mirror, packing=packing)
    assert main(["render", r, "-o", str(tmp_path / "flat.tif"), "-q"]) == 0
    out = tmp_path / f"cells{suffix}"
    assert main(["render", r, "-o", str(out), "--hierarchy", "-q"]) == 0
    gray = tifffile.imread(tmp_path / "flat.tif")
    layout, levels, cover = flattened(out, *gray.shape)
    assert np.array_equal(levels, gray)
    assert np.allclose(cover, (gray > 0).astype(float))  # every lit pixel once, no overlap
    top = layout.top_cell()
    children = [layout.cell(i) for i in top.each_child_cell()]
    assert len(children) == phases(8.3, packing)  # one cell per distinct sub-pixel phase
    insts = list(top.each_inst())
    assert sum(i.na * i.nb if i.is_regular_array() else 1 for i in insts) == 15
    side = json.loads((tmp_path / f"cells{suffix}.json").read_text())
    key = "oasis" if suffix == ".oas" else "gds"
    assert side[key]["hierarchy"]["instances"] == 15
    assert side[key]["hierarchy"]["background_level"] == (255 if polarity == "resist" else 0)


def test_a_whole_pixel_pitch_is_one_cell_in_one_aref_and_stays_small(tmp_path):
    big = RECIPE.replace("size: [60, 40]", "size: [400, 400]").replace("count: [5, 3]",
                                                                      "count: [40, 40]")
    big = big.replace("at: [30, 20]", "at: [200, 200]")
    r = recipe(tmp_path, px="9", text=big.replace("POLARITY", "resist").replace(
        "MIRROR", "none").replace("PX", "9").replace("PACKING", "square").replace(
        "pitch: [9, 8]", "pitch: [9, 9]"))
    assert main(["render", r, "-o", str(tmp_path / "a.gds"), "--hierarchy", "-q"]) == 0
    one = (tmp_path / "one.yaml")
    one.write_text("canvas: {size: [9, 9], pixel: 0.5}\nmax_depth: 4\n"
                   "shapes: [{type: lens, at: [4.5, 4.5], diameter: 7, sag: 2}]\n")
    assert main(["render", str(one), "-o", str(tmp_path / "one.gds"), "-q"]) == 0
    layout = db.Layout()
    layout.read(str(tmp_path / "a.gds"))
    insts = list(layout.top_cell().each_inst())
    assert len(insts) == 1 and insts[0].is_regular_array() and insts[0].na * insts[0].nb == 1600
    assert insts[0].a.x * layout.dbu == pytest.approx(9.0) or \
        insts[0].b.x * layout.dbu == pytest.approx(9.0)
    size, single = (tmp_path / "a.gds").stat().st_size, (tmp_path / "one.gds").stat().st_size
    print(f"\n40 x 40 array {size} bytes, one lens {single} bytes")
    assert size < 3 * single + 20_000  # the background polygon around 1600 holes is extra
    first = hashlib.sha256((tmp_path / "a.gds").read_bytes()).hexdigest()
    assert main(["render", r, "-o", str(tmp_path / "a.gds"), "--hierarchy", "-q",
                 "--force"]) == 0
    assert hashlib.sha256((tmp_path / "a.gds").read_bytes()).hexdigest() == first


@pytest.mark.parametrize("change, message", [
    (("pitch: [PX, 8]", "pitch: [6, 8]"), "two shapes' pixel patches overlap"),
    (("at: [30, 20]", "at: [8, 20]"), "a shape crosses the canvas edge"),
    (("max_depth: 4", "max_depth: 4\ndither: floyd-steinberg"),
     "dither makes each pixel's level depend on its neighbours"),
    (("max_depth: 4", "max_depth: 4\nantialias: 2"), "antialias averages sub-samples"),
])
def test_designs_that_are_not_cells_are_refused_with_the_reason(tmp_path, capsys, change,
                                                                message):
    text = RECIPE.replace(*change).replace("POLARITY", "resist").replace("MIRROR", "none") \
        .replace("PX", "8.3").replace("PACKING", "square")
    r = recipe(tmp_path, text=text)
    assert main(["render", r, "-o", str(tmp_path / "m.gds"), "--hierarchy"]) == 2
    err = capsys.readouterr().err
    assert f"m.gds: cannot be written as cells: {message}" in err
    assert "leave --hierarchy out to write it flat" in err and "Traceback" not in err
    assert not (tmp_path / "m.gds").exists()


def test_hierarchy_needs_a_vector_output(tmp_path, capsys):
    r = recipe(tmp_path)
    assert main(["render", r, "-o", str(tmp_path / "m.tif"), "--hierarchy"]) == 2
    assert "--hierarchy writes GDSII or OASIS" in capsys.readouterr().err


def test_flat_oasis_reads_back_like_the_gdsii(tmp_path):
    r = recipe(tmp_path)
    assert main(["render", r, "-o", str(tmp_path / "flat.tif"), "-q"]) == 0
    assert main(["render", r, "-o", str(tmp_path / "m.oas"), "-q"]) == 0
    gray = tifffile.imread(tmp_path / "flat.tif")
    _, levels, _ = flattened(tmp_path / "m.oas", *gray.shape)
    assert np.array_equal(levels, gray)
    assert json.loads((tmp_path / "m.oas.json").read_text())["oasis"]["max_vertices"] == 8190


def xor_per_layer(a, b) -> dict:
    """Layer -> area (dbu²) of the XOR of two files' every-reference-flattened polygons, read
    with KLayout (the reference: not the writer's own code path)."""
    regions = []
    for path in (a, b):
        layout = db.Layout()
        layout.read(str(path))
        top = layout.top_cell()
        regions.append({layout.get_info(i).layer: db.Region(top.begin_shapes_rec(i)).merged()
                        for i in layout.layer_indexes()
                        if not db.Region(top.begin_shapes_rec(i)).is_empty()})
    first, second = regions
    assert set(first) == set(second)
    return {layer: (first[layer] ^ second[layer]).area() for layer in first}


@pytest.mark.parametrize("suffix", [".gds", ".oas"])
def test_arrays_are_cells_by_default_and_flat_on_request(tmp_path, suffix):
    r = recipe(tmp_path, px="8.3")
    cells, flat = tmp_path / f"cells{suffix}", tmp_path / f"flat{suffix}"
    assert main(["render", r, "-o", str(cells), "-q"]) == 0
    assert main(["render", r, "-o", str(flat), "--flat", "-q"]) == 0
    key = "oasis" if suffix == ".oas" else "gds"
    assert "hierarchy" in json.loads((tmp_path / f"cells{suffix}.json").read_text())[key]
    assert "hierarchy" not in json.loads((tmp_path / f"flat{suffix}.json").read_text())[key]
    layout = db.Layout()
    layout.read(str(cells))
    assert layout.cells() > 1 and layout.top_cell().child_cells() >= 1
    layout = db.Layout()
    layout.read(str(flat))
    assert layout.cells() == 1
    areas = xor_per_layer(cells, flat)
    assert len(areas) > 3 and all(area == 0 for area in areas.values())


def test_a_design_that_is_not_cells_is_written_flat_by_default(tmp_path):
    text = RECIPE.replace("POLARITY", "resist").replace("MIRROR", "none").replace(
        "PX", "8.3").replace("PACKING", "square") + "dither: floyd-steinberg\n"
    r = recipe(tmp_path, text=text)
    assert main(["render", r, "-o", str(tmp_path / "m.gds"), "-q"]) == 0
    layout = db.Layout()
    layout.read(str(tmp_path / "m.gds"))
    assert layout.cells() == 1


def test_flat_needs_a_vector_mask(tmp_path, capsys):
    r = recipe(tmp_path)
    assert main(["render", r, "-o", str(tmp_path / "m.tif"), "--flat"]) == 2
    assert "--flat writes a GDSII or OASIS mask" in capsys.readouterr().err
    assert not (tmp_path / "m.tif").exists()


def test_a_40_by_40_array_is_at_most_5_times_one_lens(tmp_path):
    one = tmp_path / "one.yaml"
    one.write_text("canvas: {size: [10, 10], pixel: 0.5}\nmax_depth: 3\npolarity: resist\n"
                   "shapes:\n  - type: lens\n    at: [5, 5]\n    diameter: 8\n    sag: 3\n")
    many = tmp_path / "many.yaml"
    many.write_text("canvas: {size: [400, 400], pixel: 0.5}\nmax_depth: 3\npolarity: resist\n"
                    "shapes:\n  - type: lens_array\n    at: [200, 200]\n"
                    "    lens: {diameter: 8, sag: 3}\n    pitch: [10, 10]\n    count: [40, 40]\n")
    assert main(["render", str(one), "-o", str(tmp_path / "one.gds"), "-q"]) == 0
    assert main(["render", str(many), "-o", str(tmp_path / "many.gds"), "-q"]) == 0
    size_one = (tmp_path / "one.gds").stat().st_size
    assert (tmp_path / "many.gds").stat().st_size <= 5 * size_one
