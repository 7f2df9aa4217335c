"""GDSII and DXF masks within a writer's rules: no polygon over max_vertices (the GDSII default
8190 or a machine profile's), fractured along pixel grid lines, none crossing itself, what was
split listed in the sidecar; DXF read back with ezdxf (closed simple polylines, µm header, one
layer per level named as the profile says) and rasterized back to the mask exactly.

The references are written here: a reader of raw GDSII records (vertex counts), KLayout (areas,
strange polygons, rasterization) and an even-odd scanline rasterizer of rectilinear polygons."""

from __future__ import annotations

import hashlib
import json
import struct
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from graylitho_cad.cli import main
from graylitho_cad.errors import MachineError, RecipeError
from graylitho_cad.io.gds import UNION_BATCH, WriterRules, alone, level_polygons, level_rectangles
from graylitho_cad.machines.profile import load_machine

db = pytest.importorskip("klayout.db")
ezdxf = pytest.importorskip("ezdxf")

REPO = Path(__file__).resolve().parents[2]
RECIPE = """\
canvas: {size: [60, 40], pixel: 0.5}
max_depth: 10
mirror: MIRROR
shapes:
  - {type: lens_array, at: [20, 20], lens: {diameter: 9, sag: 3}, pitch: [10, 10],
     count: [3, 3], packing: hex}
  - type: difference
    base: {type: stairs, at: [46, 20], size: [20, 30], steps: 4, height: 8}
    minus: [{type: cylinder, at: [46, 20], radius: 4, height: 9}]
"""
PROFILE = """\
name: writer-under-test
kind: laser-writer
formats: {value: [gds, dxf], source: "test"}
max_vertices: {value: MAXV, source: "test: a small limit, so that many polygons split"}
layer_names: {value: "GRAY_{level:03d}", source: "test"}
"""


# ----------------------------------------------------------------------------- references
def gds_boundary_points(path) -> list[int]:
    """Vertices of every BOUNDARY in a GDSII file, from its raw XY records (closing point not
    counted); a record length is read unsigned, as the format's readers do beyond 0x8000."""
    data = Path(path).read_bytes()
    counts, at, in_boundary = [], 0, False
    while at < len(data):
        length, kind = struct.unpack(">HB", data[at:at + 3])
        if kind == 0x08:  # BOUNDARY
            in_boundary = True
        elif kind == 0x10 and in_boundary:  # XY
            counts.append((length - 4) // 8 - 1)
        elif kind == 0x11:  # ENDEL
            in_boundary = False
        elif kind == 0x04:  # ENDLIB
            break
        at += length
    return counts


def coverage(polygons, rows: int, cols: int, pixel: float) -> np.ndarray:
    """How many of the rectilinear polygons (lists of (x, y) µm, origin lower-left) cover each
    pixel centre (row 0 at the top), by even-odd crossings of each polygon's vertical edges."""
    count = np.zeros((rows, cols), np.int64)
    for points in polygons:
        grid = np.asarray(points, float) / pixel
        ints = np.rint(grid).astype(np.int64)
        assert np.allclose(grid, ints, atol=1e-9), "a vertex off the pixel grid"
        toggle = np.zeros((rows, cols + 1), np.int64)
        for (x0, y0), (x1, y1) in zip(ints, np.roll(ints, -1, axis=0)):
            assert x0 == x1 or y0 == y1, "an edge neither horizontal nor vertical"
            if x0 == x1 and y0 != y1:
                lo, hi = sorted((y0, y1))  # rows whose centre rows - r - 0.5 is in (lo, hi)
                toggle[rows - hi:rows - lo, x0] ^= 1
        count += np.cumsum(toggle, axis=1)[:, :cols] % 2
    return count


def dxf_polygons(path):
    doc = ezdxf.readfile(str(path))
    auditor = doc.audit()
    assert not auditor.has_errors, [str(e) for e in auditor.errors]
    assert doc.header["$INSUNITS"] == 13  # micrometres
    by_layer: dict[str, list] = {}
    for entity in doc.modelspace():
        assert entity.dxftype() == "LWPOLYLINE" and entity.closed
        points = [(x, y) for x, y in entity.get_points("xy")]
        assert len(set(points)) == len(points), "a polyline touching itself"
        by_layer.setdefault(entity.dxf.layer, []).append(points)
    return doc, by_layer


def klayout_levels(path, rows, cols, pixel):
    layout = db.Layout()
    layout.read(str(path))
    top = layout.top_cell()
    step = round(pixel / layout.dbu)
    levels = np.zeros((rows, cols), np.int64)
    for index in layout.layer_indexes():
        region = db.Region(top.begin_shapes_rec(index))
        assert region.strange_polygon_check().is_empty()  # nothing self-overlapping
        area = np.array(region.rasterize(db.Point(0, 0), db.Vector(step, step), cols, rows))
        levels[area[::-1] > 0.5 * step ** 2] = layout.get_info(index).layer
    return levels


def render(tmp_path, out: str, *extra, mirror="none"):
    import tifffile

    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE.replace("MIRROR", mirror))
    if not (tmp_path / "t.tif").exists():
        assert main(["render", str(recipe), "-o", str(tmp_path / "t.tif"), "-q"]) == 0
    assert main(["render", str(recipe), "-o", str(tmp_path / out), *extra]) == 0
    return tifffile.imread(tmp_path / "t.tif")


def profile(tmp_path, max_vertices=8) -> str:
    path = tmp_path / "writer.yaml"
    path.write_text(PROFILE.replace("MAXV", str(max_vertices)))
    return str(path)


# ----------------------------------------------------------------------------- DXF
@pytest.mark.parametrize("mirror", ["none", "x"])
def test_dxf_read_by_ezdxf_rasterizes_to_the_mask(tmp_path, mirror, capsys):
    gray = render(tmp_path, "m.dxf", mirror=mirror)
    rows, cols = gray.shape
    doc, by_layer = dxf_polygons(tmp_path / "m.dxf")
    assert doc.header["$MEASUREMENT"] == 1
    assert sorted(by_layer) == sorted(str(v) for v in np.unique(gray) if v)
    total = np.zeros(gray.shape, np.int64)
    for name, polygons in by_layer.items():
        cover = coverage(polygons, rows, cols, 0.5)
        assert np.array_equal(cover, (gray == int(name)).astype(np.int64)), name
        total += cover
    assert total.max() == 1  # no two polylines overlap
    out = capsys.readouterr().out
    # The ring of the stairs' hole and the lens rims needed cutting: it says so.
    assert "along pixel grid lines" in out and "no holes" in out
    sidecar = json.loads((tmp_path / "m.dxf.json").read_text())
    assert sidecar["dxf"]["split"]["polygons"] >= 1
    assert sidecar["dxf"]["polygons"] == {k: len(v) for k, v in by_layer.items()}


def test_dxf_is_byte_identical_on_rerun_and_not_overwritten(tmp_path, capsys):
    render(tmp_path, "m.dxf", "-q")
    first = hashlib.sha256((tmp_path / "m.dxf").read_bytes()).hexdigest()
    assert main(["render", str(tmp_path / "r.yaml"), "-o", str(tmp_path / "m.dxf")]) == 2
    assert "m.dxf exists; pass --force to overwrite it" in capsys.readouterr().err
    assert main(["render", str(tmp_path / "r.yaml"), "-o", str(tmp_path / "m.dxf"), "-q",
                 "--force"]) == 0
    assert hashlib.sha256((tmp_path / "m.dxf").read_bytes()).hexdigest() == first


def test_dxf_layer_names_and_max_vertices_from_the_machine_profile(tmp_path):
    gray = render(tmp_path, "m.dxf", "-q", "--machine", profile(tmp_path, 8))
    rows, cols = gray.shape
    _, by_layer = dxf_polygons(tmp_path / "m.dxf")
    assert sorted(by_layer) == [f"GRAY_{v:03d}" for v in np.unique(gray) if v]
    for name, polygons in by_layer.items():
        assert max(len(p) for p in polygons) <= 8
        level = int(name.removeprefix("GRAY_"))
        assert np.array_equal(coverage(polygons, rows, cols, 0.5), gray == level)
    sidecar = json.loads((tmp_path / "m.dxf.json").read_text())
    split = sidecar["dxf"]["split"]
    assert sidecar["dxf"]["max_vertices"] == 8 and split["polygons"] == len(split["each"])
    assert all(s["pieces"] >= 2 for s in split["each"])
    assert sidecar["dxf"]["layers"] == {str(v): f"GRAY_{v:03d}" for v in np.unique(gray) if v}


# ----------------------------------------------------------------------------- GDSII
def test_gds_respects_the_machine_profiles_max_vertices_exactly(tmp_path):
    gray = render(tmp_path, "m.gds", "-q", "--machine", profile(tmp_path, 8))
    counts = gds_boundary_points(tmp_path / "m.gds")
    assert counts and max(counts) <= 8
    assert np.array_equal(klayout_levels(tmp_path / "m.gds", *gray.shape, 0.5), gray)
    sidecar = json.loads((tmp_path / "m.gds.json").read_text())
    assert sidecar["gds"]["max_vertices"] == 8
    assert sidecar["gds"]["split"]["polygons"] >= 1
    assert all(s["vertices"] > 8 and s["pieces"] >= 2 for s in sidecar["gds"]["split"]["each"])
    assert sum(sidecar["gds"]["polygons"].values()) == len(counts)


@pytest.mark.slow
@pytest.mark.parametrize("figure", ["fig3-sinusoid", "fig5-lens-array"])
def test_no_figure_polygon_exceeds_the_gdsii_limit(tmp_path, figure):
    import tifffile

    recipe = str(REPO / "shapes" / f"{figure}.yaml")
    assert main(["render", recipe, "-o", str(tmp_path / "f.gds"), "--flat", "-q"]) == 0
    assert main(["render", recipe, "-o", str(tmp_path / "f.tif"), "-q"]) == 0
    gray = tifffile.imread(tmp_path / "f.tif")
    counts = gds_boundary_points(tmp_path / "f.gds")
    assert max(counts) <= 8190
    layout = db.Layout()
    layout.read(str(tmp_path / "f.gds"))
    top = layout.top_cell()
    pixel_area = round(0.5 / layout.dbu) ** 2
    for index in layout.layer_indexes():
        level = layout.get_info(index).layer
        shapes = list(top.shapes(index).each())
        assert max(s.polygon.num_points() for s in shapes) <= 8190
        region = db.Region(top.begin_shapes_rec(index))
        assert region.strange_polygon_check().is_empty()
        # Merged and summed areas are the level's pixels: exact, without overlap.
        assert region.area() == sum(s.polygon.area() for s in shapes) == \
            int((gray == level).sum()) * pixel_area
    sidecar = json.loads((tmp_path / "f.gds.json").read_text())
    split = sidecar["gds"]["split"]
    assert sidecar["gds"]["max_vertices"] == 8190
    assert all(s["vertices"] > 8190 for s in split["each"])  # split only what had to be
    print(f"\n{figure}: {len(counts)} polygons, largest {max(counts)} vertices, "
          f"{split['polygons']} split into {split['pieces']}")


# ----------------------------------------------------------------------------- fracture
@pytest.mark.parametrize("limit, simple", [(None, True), (6, False), (12, True), (40, False)])
def test_fractured_pieces_tile_each_level_exactly(limit, simple):
    rng = np.random.default_rng(7)
    gray = (rng.random((41, 57)) < 0.55).astype(np.uint8) * 3
    gray[10:30, 5:50] = 5
    gray[15:25, 20:30] = 0  # a hole
    gray[18, 25] = 5  # an island inside it
    rows, cols = gray.shape
    levels, rects = level_rectangles(gray)
    for level in (3, 5):
        start, stop = np.searchsorted(levels, [level, level + 1])
        splits: list = []
        pieces = level_polygons(rects[start:stop], rows=rows, pixel=0.25, max_vertices=limit,
                                simple=simple, splits=splits)
        points = [p.points.tolist() for p in pieces]
        if limit:
            assert max(len(p) for p in points) <= limit
        if simple:
            assert all(len(set(map(tuple, p))) == len(p) for p in points)
        assert np.array_equal(coverage(points, rows, cols, 0.25), gray == level)
        assert sum(s["pieces"] for s in splits) - len(splits) == len(pieces) - len(
            level_polygons(rects[start:stop], rows=rows, pixel=0.25))


def test_rectangles_alone_are_those_whose_closed_boxes_meet_no_other():
    rng = np.random.default_rng(11)
    for trial in range(20):
        gray = rng.integers(0, 3, (23, 31)).astype(np.uint8)
        gray[rng.random(gray.shape) < 0.3 * (trial % 3)] = 1  # from scattered to crowded
        levels, rects = level_rectangles(gray)
        for level in np.unique(levels):
            r = rects[levels == level]
            c0, r0, c1, r1 = (r[:, k][:, None] for k in range(4))
            meet = (c0 <= c1.T) & (c1 >= c0.T) & (r0 <= r1.T) & (r1 >= r0.T)  # corners too
            np.fill_diagonal(meet, False)
            assert np.array_equal(alone(r), ~meet.any(axis=1))


def test_a_level_of_many_rectangles_is_united_in_bands_exactly():
    rng = np.random.default_rng(5)
    rows, cols = 90, 120
    gray = np.full((rows, cols), 4, np.uint8)  # a frame of level 4 round many holes
    for _ in range(60):
        r, c = rng.integers(2, rows - 6), rng.integers(2, cols - 6)
        gray[r:r + rng.integers(1, 5), c:c + rng.integers(1, 5)] = rng.integers(0, 4)
    gray[rng.random(gray.shape) < 0.05] = 2
    levels, rects = level_rectangles(gray)
    assert (~alone(rects[levels == 4])).sum() > 2 * UNION_BATCH  # three bands, at least
    for level in np.unique(gray):
        start, stop = np.searchsorted(levels, [level, level + 1])
        polygons = level_polygons(rects[start:stop], rows=rows, pixel=0.5)
        points = [p.points.tolist() for p in polygons]
        assert np.array_equal(coverage(points, rows, cols, 0.5), gray == level)
        assert len(polygons) == ndimage.label(gray == level)[1]  # one per 4-connected region
        pieces = level_polygons(rects[start:stop], rows=rows, pixel=0.5, simple=True)
        points = [p.points.tolist() for p in pieces]
        assert all(len(set(map(tuple, p))) == len(p) for p in points)
        assert np.array_equal(coverage(points, rows, cols, 0.5), gray == level)


def test_gdsii_never_takes_more_than_its_own_limit():
    assert WriterRules(max_vertices=128_000).limit("gds") == 8190
    assert WriterRules(max_vertices=128_000).limit("dxf") == 128_000
    assert WriterRules().limit("gds") == 8190 and WriterRules().limit("dxf") is None
    with pytest.raises(RecipeError, match=r"max_vertices=3 must be a whole number >= 4"):
        WriterRules(max_vertices=3)


@pytest.mark.parametrize("line, message", [
    ("max_vertices: {value: 3, source: s}", r"max_vertices: 3 must be a whole number of "
                                            r"vertices >= 4"),
    ("max_vertices: {value: 8.5, source: s}", r"max_vertices: 8.5 must be a whole number"),
    ("layer_names: {value: \"{gray}\", source: s}", r"layer_names: layer_names '\{gray\}': a "
                                                    r"DXF layer name pattern may use \{level\} "
                                                    r"and \{layer\} only"),
    ("layer_names: {value: \"L/{level}\", source: s}", r"layer_names: .*gives 'L/1' for gray "
                                                       r"level 1, not a valid DXF layer name"),
    ("layer_names: {value: \"SAME\", source: s}", r"layer_names: .*gives two gray levels the "
                                                  r"same DXF layer"),
])
def test_bad_writer_rules_in_a_profile_are_refused(tmp_path, line, message):
    path = tmp_path / "bad.yaml"
    path.write_text(f"name: bad\n{line}\n")
    with pytest.raises(MachineError, match=r"bad.yaml, line 2: " + message):
        load_machine(str(path))


def test_dxf_bytes_do_not_depend_on_the_string_hash_seed(tmp_path):
    """ezdxf lists the CLASS definitions of the object types in use in the order of a set of
    strings; two processes with other hash seeds must still write the same file."""
    import os
    import subprocess
    import sys

    recipe = tmp_path / "r.yaml"
    recipe.write_text("canvas: {size: [20, 10], pixel: 1}\nmax_depth: 2\nshapes:\n"
                      "  - {type: cube, at: [10, 5], size: [8, 4, 1]}\n", encoding="utf-8")
    digests = set()
    for seed in ("0", "5", "9"):
        out = tmp_path / f"m{seed}.dxf"
        env = {**os.environ, "PYTHONHASHSEED": seed}
        subprocess.run([sys.executable, "-m", "graylitho_cad.cli", "render", str(recipe), "-o",
                        str(out), "-q"], env=env, check=True, cwd=tmp_path)
        digests.add(hashlib.sha256(out.read_bytes()).hexdigest())
    assert len(digests) == 1
