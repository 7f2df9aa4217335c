"""Imported shapes: meshes, STEP files and height maps in recipes, placed, tiled and booleaned like
any other shape; paths relative to the recipe; content hashes; one clear error per bad file.

The closed-form accuracy of each import (STL hemisphere, STEP cone, height-map sinusoid) is in
``test_shapes_accuracy.py``; their volumes in ``test_meshes.py``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import tifffile
import trimesh
from PIL import Image

from graylitho_cad import Recipe, render
from graylitho_cad.cli import main
from graylitho_cad.design.recipe import load_recipe, parse_recipe
from graylitho_cad.errors import ShapeError
from graylitho_cad.library import Shape, imports, lookup
from graylitho_cad.library.imports import LoadedFiles
from graylitho_cad.pipeline import prepare, render_prepared

W, H, PIXEL, D = 60.0, 40.0, 0.5, 12.0


def box_stl(path, extents=(10, 6, 4)):
    trimesh.creation.box(extents=extents).export(path)
    return path


def render_shapes(*shapes, polarity="mold"):
    recipe = Recipe.create(size=(W, H), pixel=PIXEL, max_depth=D, shapes=list(shapes),
                           polarity=polarity)
    return render(recipe)


def test_relative_file_is_relative_to_the_recipe_not_the_working_folder(tmp_path, monkeypatch):
    (tmp_path / "designs" / "parts").mkdir(parents=True)
    box_stl(tmp_path / "designs" / "parts" / "box.stl")
    recipe = tmp_path / "designs" / "r.yaml"
    recipe.write_text("canvas: {size: [60, 40], pixel: 0.5}\nmax_depth: 12\npolarity: mold\n"
                      "shapes:\n  - {type: mesh, file: parts/box.stl, at: [30, 20]}\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    mask = elsewhere / "m.tif"
    assert main(["render", str(recipe), "-o", str(mask), "-q"]) == 0
    depth = render(load_recipe(recipe)).depth
    # A 10 x 6 x 4 box centred at (30, 20): 20 x 12 pixels at 4 µm, the rest 0.
    assert (depth == 4.0).sum() == 20 * 12 and set(np.unique(depth)) == {0.0, 4.0}
    sidecar = json.loads((elsewhere / "m.json").read_text())
    shape = sidecar["resolved"]["shapes"][0]
    assert shape["file"] == "parts/box.stl"  # as given: no absolute path in the sidecar
    digest = __import__("hashlib").sha256((tmp_path / "designs/parts/box.stl").read_bytes())
    assert shape["sha256"] == digest.hexdigest()


def test_missing_file_is_one_error_naming_the_recipe_line(tmp_path, capsys):
    recipe = tmp_path / "r.yaml"
    recipe.write_text("canvas: {size: [60, 40], pixel: 0.5}\nmax_depth: 12\nshapes:\n"
                      "  - {type: cone, at: [10, 10], radius: 5, height: 5}\n"
                      "  - type: heightmap\n    at: [30, 20]\n    file: afm/scan.tif\n"
                      "    pixel: 0.5\n    height: 3\n")
    assert main(["render", str(recipe), "-o", str(tmp_path / "m.tif")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{recipe}, line 7: shapes[1] (heightmap): file: afm/scan.tif does not exist " \
           f"(looked for {tmp_path / 'afm' / 'scan.tif'})" in err
    assert not (tmp_path / "m.tif").exists()


def test_open_mesh_is_refused_naming_the_file(tmp_path):
    box = trimesh.creation.box(extents=(4, 4, 4))
    trimesh.Trimesh(box.vertices, box.faces[:-1]).export(tmp_path / "open.stl")
    with pytest.raises(ShapeError, match=r"shapes\[0\] \(mesh\): the mesh open.stl is not "
                                         r"closed \(watertight\): 3 edges belong to one "
                                         r"triangle only"):
        parse_recipe("canvas: {size: [60, 40], pixel: 0.5}\nmax_depth: 12\nshapes:\n"
                     "  - {type: mesh, file: open.stl}\n",
                     source=str(tmp_path / "r.yaml"))


@pytest.mark.parametrize("name, text, message", [
    ("bad.stl", b"solid nothing\nendsolid nothing\n", r"bad.stl holds no triangles|cannot "
                                                      r"read the mesh bad.stl"),
    ("shape.dxf", b"0\nEOF\n", r"unknown mesh format '.dxf' \(use .stl, .obj, .ply or .3mf\)"),
])
def test_malformed_mesh_files(tmp_path, name, text, message):
    (tmp_path / name).write_bytes(text)
    with pytest.raises(ShapeError, match=message):
        Shape.of("mesh", file=str(tmp_path / name))


def test_height_map_errors(tmp_path):
    Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(tmp_path / "rgb.png")
    with pytest.raises(ShapeError, match=r"rgb.png is a RGB image; use a single-channel"):
        Shape.of("heightmap", file=str(tmp_path / "rgb.png"), pixel=1, height=2)
    tifffile.imwrite(tmp_path / "neg.tif", np.array([[-1.0, 2.0]], np.float32))
    with pytest.raises(ShapeError, match=r"neg.tif holds negative values \(min -1\)"):
        Shape.of("heightmap", file=str(tmp_path / "neg.tif"), pixel=1, height=2)
    (tmp_path / "junk.png").write_bytes(b"not an image")
    with pytest.raises(ShapeError, match=r"cannot read the height map .*junk.png"):
        Shape.of("heightmap", file=str(tmp_path / "junk.png"), pixel=1, height=2)


def test_pinned_sha256_must_match_the_file(tmp_path):
    path = box_stl(tmp_path / "box.stl")
    pinned = Shape.of("mesh", file=str(path)).params.sha256
    assert Shape.of("mesh", file=str(path), sha256=pinned).params.sha256 == pinned
    box_stl(path, extents=(10, 6, 5))
    with pytest.raises(ShapeError, match=r"sha256: [0-9a-f]{64} is not the sha256 of .*box.stl "
                                         r"\([0-9a-f]{64}\): the file has changed"):
        Shape.of("mesh", file=str(path), sha256=pinned)


@pytest.fixture
def mesh_parses(monkeypatch):
    """The paths of the mesh files parsed (by the real reader) while the test runs."""
    parsed = []
    read = imports._read_mesh

    def counted(file, digest):
        parsed.append(file.absolute)
        return read(file, digest)

    monkeypatch.setattr(imports, "_read_mesh", counted)
    return parsed


def two_boxes(path) -> str:
    return ("canvas: {size: [60, 40], pixel: 0.5}\nmax_depth: 12\npolarity: mold\nshapes:\n"
            f"  - {{type: mesh, file: '{path}', at: [15, 20]}}\n"
            f"  - {{type: mesh, file: '{path}', at: [45, 20]}}\n")


def test_files_are_parsed_once_per_content_and_edits_are_seen(tmp_path, mesh_parses):
    path = box_stl(tmp_path / "box.stl")
    files = LoadedFiles()
    recipe = parse_recipe(two_boxes(path), source=str(tmp_path / "r.yaml"), files=files)
    assert all(s.params.file.store is files for s in recipe.shapes)
    assert render(recipe).depth.max() == 4.0
    assert mesh_parses == [path]  # two shapes, validated and built: one parse
    digest = recipe.shapes[0].params.sha256
    assert files.entries() == [("mesh", str(path), digest)]  # parsed: its bytes are not kept
    box_stl(path, extents=(10, 6, 5))  # same name, new content: a new hash, a new mesh
    edited = parse_recipe(two_boxes(path), source=str(tmp_path / "r.yaml"), files=files)
    assert edited.shapes[0].params.sha256 != digest
    assert render(edited).depth.max() == 5.0  # not the kept 4 µm box
    assert mesh_parses == [path, path]


def test_a_store_keeps_its_most_recently_used_files(tmp_path, mesh_parses):
    files = LoadedFiles(kept=2)
    paths = [box_stl(tmp_path / f"box{i}.stl", extents=(4, 4, 1 + i)) for i in range(3)]
    for path in paths:
        Shape.from_dict({"type": "mesh", "file": str(path)}, files=files)
    assert mesh_parses == paths and len(files) == 2
    assert [key[1] for key in files.entries()] == [str(paths[1]), str(paths[2])]
    Shape.from_dict({"type": "mesh", "file": str(paths[2])}, files=files)  # kept
    Shape.from_dict({"type": "mesh", "file": str(paths[0])}, files=files)  # dropped: read again
    assert mesh_parses == [*paths, paths[0]]
    assert [key[1] for key in files.entries()] == [str(paths[2]), str(paths[0])]


def test_separate_loads_share_nothing_and_an_owner_store_is_reused(tmp_path, mesh_parses):
    path = box_stl(tmp_path / "box.stl")
    source = str(tmp_path / "r.yaml")
    first, second = (parse_recipe(two_boxes(path), source=source) for _ in range(2))
    assert first.shapes[0].params.file.store is first.shapes[1].params.file.store
    assert first.shapes[0].params.file.store is not second.shapes[0].params.file.store
    assert mesh_parses == [path, path]  # once per recipe, none through a module global
    owned = LoadedFiles()  # what graylitho watch or a batch render holds across its loads
    for _ in range(3):
        recipe = parse_recipe(two_boxes(path), source=source, files=owned)
        assert recipe.shapes[1].params.file.store is owned
    assert mesh_parses == [path, path, path]


def test_a_pickled_file_carries_no_cached_bytes(tmp_path):
    import pickle

    path = box_stl(tmp_path / "big.stl", extents=(10, 6, 4))
    trimesh.creation.icosphere(subdivisions=5).export(path)  # 20480 triangles, about 1 MB
    file = Shape.of("mesh", file=str(path)).params.file
    assert len(file.store) == 1
    copy = pickle.loads(pickle.dumps(file))
    assert len(pickle.dumps(file)) < 1000 < path.stat().st_size // 1000
    assert (copy, copy.absolute, copy.digest) == (file, file.absolute, file.digest)
    assert len(copy.store) == 0 and copy.store.kept == file.store.kept
    # The copy reads the file again when it needs it, checked against its hash.
    assert imports._file_bytes(copy, copy.digest) == path.read_bytes()


def test_watch_and_a_batch_parse_a_shared_file_once(tmp_path, mesh_parses):
    from graylitho_cad.cli.watch import render_once

    path = box_stl(tmp_path / "box.stl")
    recipe = tmp_path / "one.yaml"
    recipe.write_text(two_boxes(path))
    files = LoadedFiles()
    for _ in range(3):
        assert render_once(recipe, tmp_path / "one.tif", cache=False, files=files).ok
    assert mesh_parses == [path]
    (tmp_path / "two.yaml").write_text(two_boxes(path))
    (tmp_path / "out").mkdir()
    del mesh_parses[:]
    assert main(["render", str(recipe), str(tmp_path / "two.yaml"), "-o",
                 str(tmp_path / "out"), "--no-cache", "-q"]) == 0
    assert mesh_parses == [path]  # two recipes read to check them, then rendered: one parse
    assert tifffile.imread(tmp_path / "out" / "two.tif").shape == (80, 120)


def test_mesh_scale_and_placement(tmp_path):
    # A box drawn in mm, off the origin: scale 1000 makes µm; the footprint is re-centred on at.
    box = trimesh.creation.box(extents=(0.010, 0.006, 0.004))
    box.apply_translation([0.5, -0.2, 0.3])
    box.export(tmp_path / "mm.obj")
    depth = render_shapes({"type": "mesh", "file": str(tmp_path / "mm.obj"), "scale": 1000,
                           "at": [30, 20], "z": 2, "rotate": 90}).depth
    rows, cols = np.nonzero(depth)
    assert depth.max() == pytest.approx(6.0) and len(rows) == 12 * 20  # turned: 6 x 10 µm
    assert cols.min() == 54 and cols.max() == 65 and rows.min() == 30 and rows.max() == 49


@pytest.mark.parametrize("suffix", [".ply", ".3mf", ".stl", ".obj"])
def test_every_mesh_format_reads(tmp_path, suffix):
    path = box_stl(tmp_path / f"box{suffix}", extents=(4, 6, 2))
    assert render_shapes({"type": "mesh", "file": str(path), "at": [30, 20]}).depth.sum() == \
        pytest.approx(2.0 * 8 * 12)


def test_imports_tile_and_boolean_like_any_shape(tmp_path):
    path = str(box_stl(tmp_path / "box.stl", extents=(4, 4, 4)))
    tiled = render_shapes({"type": "array", "at": [30, 20], "pitch": [10, 10], "count": [3, 2],
                           "of": {"type": "mesh", "file": path}}).depth
    assert (tiled == 4.0).sum() == 6 * 8 * 8
    cut = render_shapes({"type": "difference",
                         "base": {"type": "cube", "at": [30, 20], "size": [20, 20, 6]},
                         "minus": [{"type": "mesh", "file": path, "at": [30, 20], "z": 3}]}).depth
    assert (cut == 3.0).sum() == 8 * 8 and (cut == 6.0).sum() == 40 * 40 - 8 * 8


def test_step_export_of_a_library_shape_renders_like_the_shape(tmp_path):
    from build123d import Unit, export_step

    export_step(lookup("cone").build(radius=12, height=9, top_radius=3), tmp_path / "cone.step",
                unit=Unit.MC)
    at = [28.3, 19.6]
    native = render_shapes({"type": "cone", "at": at, "radius": 12, "height": 9,
                            "top_radius": 3}, polarity="resist")
    imported = render_shapes({"type": "step", "at": at, "file": str(tmp_path / "cone.step")},
                             polarity="resist")
    assert np.array_equal(native.depth > 0, imported.depth > 0)
    # The library cone is exact; the STEP file's triangles are within the tolerance of it.
    assert np.abs(native.depth - imported.depth).max() <= 0.005
    assert np.abs(native.gray.astype(int) - imported.gray.astype(int)).max() <= 1
    # Tessellated the same way, the two give the same numbers.
    recipe = Recipe.create(size=(W, H), pixel=PIXEL, max_depth=D, polarity="resist",
                           shapes=[{"type": "cone", "at": at, "radius": 12, "height": 9,
                                    "top_radius": 3}])
    triangles = render_prepared(prepare(recipe, exact=False))
    assert np.abs(triangles.depth - imported.depth).max() <= 1e-6
    assert np.array_equal(triangles.gray, imported.gray)


def test_malformed_step_files(tmp_path):
    (tmp_path / "part.step").write_text("solid nothing\n")
    with pytest.raises(ShapeError, match=r"step: .*part.step is not a STEP file \(it does not "
                                         r"start with ISO-10303-21\)"):
        Shape.of("step", file=str(tmp_path / "part.step"))
    (tmp_path / "empty.step").write_text("ISO-10303-21;\nHEADER;\nENDSEC;\nDATA;\nENDSEC;\n"
                                         "END-ISO-10303-21;\n")
    with pytest.raises(ShapeError, match=r"the STEP file .*empty.step holds no solid"):
        render_shapes({"type": "step", "file": str(tmp_path / "empty.step"), "at": [30, 20]})


def test_step_units_are_honoured(tmp_path):
    from build123d import Align, Box, export_step

    # Drawn as 0.01 x 0.006 x 0.004 mm: comes in as 10 x 6 x 4 µm; scale multiplies it.
    export_step(Box(0.01, 0.006, 0.004, align=(Align.MIN, Align.MIN, Align.MIN)),
                tmp_path / "mm.step")
    depth = render_shapes({"type": "step", "file": str(tmp_path / "mm.step"), "at": [30, 20],
                           "scale": 2}).depth
    assert depth.max() == pytest.approx(8.0) and (depth > 0).sum() == 40 * 24


def pixel_at(x, y):
    """(row, col) of the canvas pixel centred on (x, y)."""
    row, col = (H - y) / PIXEL - 0.5, x / PIXEL - 0.5
    assert row == round(row) and col == round(col)
    return round(row), round(col)


def test_height_map_orientation_and_levels(tmp_path):
    # 8-bit, 4 x 3 px: row 0 (the top of the image) is the largest y; 255 is the largest value.
    image = np.array([[0, 51, 102, 153], [204, 255, 0, 0], [0, 0, 0, 255]], np.uint8)
    Image.fromarray(image).save(tmp_path / "map.png")
    depth = render_shapes({"type": "heightmap", "file": str(tmp_path / "map.png"),
                           "pixel": 5, "height": 10, "at": [30.25, 20.25]}).depth
    # The footprint is 20 x 15 µm centred on at; sample (r, c) is centred on
    # x = 22.75 + 5 c, y = 25.25 - 5 r, a canvas pixel centre.
    for r in range(3):
        for c in range(4):
            row, col = pixel_at(22.75 + 5 * c, 25.25 - 5 * r)
            assert depth[row, col] == pytest.approx(10 * float(image[r, c]) / 255, abs=1e-9), (r, c)
    # Between samples the surface is bilinear: a fifth of the way from 0 to 51 along x, and
    # the mean of four samples at the middle of their square.
    row, col = pixel_at(23.75, 25.25)
    assert depth[row, col] == pytest.approx(10 * 51 / 255 * 0.2, abs=1e-9)
    row, col = pixel_at(25.25, 22.75)
    expected = 10 / 255 * np.mean([0, 51, 204, 255])
    assert depth[row, col] == pytest.approx(expected, abs=0.005)  # within the mesh tolerance
    # The half-pixel border holds the edge samples: the footprint ends at x = 20.25, y = 27.75.
    row, col = pixel_at(20.75, 27.25)
    assert depth[row, col] == 0.0 and depth[row, col + 2] == 0.0
    row, col = pixel_at(40.25 - 0.5, 25.25)
    assert depth[row, col] == pytest.approx(10 * 153 / 255, abs=1e-9)
    assert depth[row, col + 2] == 0.0  # x = 40.75: outside


def test_16_bit_height_map(tmp_path):
    image = np.array([[0, 1000], [30000, 60000]], np.uint16)
    Image.fromarray(image).save(tmp_path / "map16.png")
    depth = render_shapes({"type": "heightmap", "file": str(tmp_path / "map16.png"),
                           "pixel": 10, "height": 6, "at": [30.25, 20.25]}).depth
    assert depth.max() == pytest.approx(6.0)
    assert depth[pixel_at(35.25, 15.25)] == pytest.approx(6.0)  # bottom right: 60000
    assert depth[pixel_at(25.25, 15.25)] == pytest.approx(3.0)  # bottom left: 30000
    assert depth[pixel_at(35.25, 25.25)] == pytest.approx(0.1)  # top right: 1000


def test_imports_are_listed_by_the_shapes_command(capsys):
    assert main(["shapes"]) == 0
    out = capsys.readouterr().out
    for name in ("mesh", "step", "heightmap"):
        assert name in out


def test_python_shapes_resolve_against_the_working_folder(tmp_path, monkeypatch):
    box_stl(tmp_path / "box.stl")
    monkeypatch.chdir(tmp_path)
    node = Shape.of("mesh", file="box.stl")
    assert node.params.file.absolute == tmp_path / "box.stl"
    os.remove(tmp_path / "box.stl")
    assert render_shapes(node.to_dict() | {"at": [30, 20]}).depth.max() == 4.0  # kept in memory


def test_sweep_base_file_is_relative_to_the_sweep_file(tmp_path, monkeypatch):
    (tmp_path / "maps").mkdir()
    Image.fromarray(np.full((8, 8), 200, np.uint8)).save(tmp_path / "maps" / "flat.png")
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text("canvas: {size: [100, 40], pixel: 0.5}\nmax_depth: 10\npolarity: mold\n"
                     "base: {type: heightmap, file: maps/flat.png, pixel: 2, height: 5}\n"
                     "sweep:\n  params:\n    height: [2, 6]\n"
                     "layout: {cell: 30, gap: 10, labels: false}\n")
    monkeypatch.chdir(tmp_path / "maps")
    assert main(["sweep", str(sweep), "-o", str(tmp_path / "chip.tif"), "-q"]) == 0
    chip = tifffile.imread(tmp_path / "chip.tif")
    assert set(np.unique(chip)) == {0, 51, 153}  # 2 and 6 µm of 10 µm, linear
    cells = json.loads((tmp_path / "chip.json").read_text())["cells"]
    assert [c["placed_shape"]["file"] for c in cells] == ["maps/flat.png"] * 2


def test_height_map_of_a_sampled_sinusoid_is_within_the_bilinear_bound(tmp_path):
    # Samples every q = 0.25 µm of the 40 x 30 µm sinusoid (periods 20 x 25, amplitude 2.5,
    # offset 4). Bilinear interpolation of f = A sin(2πu/px) sin(2πv/py) errs by at most
    # (|f_uu| + |f_vv|) q² / 8 <= A ((2π/px)² + (2π/py)²) q² / 8 = 0.0032 µm; each of the two
    # meshes (the height map's and the sinusoid's own) adds at most the 0.005 µm tolerance.
    q, amplitude, (px, py), (sx, sy) = 0.25, 2.5, (20.0, 25.0), (40.0, 30.0)
    u = (np.arange(round(sx / q)) + 0.5) * q
    v = (np.arange(round(sy / q))[::-1] + 0.5) * q  # row 0 at the top
    wave = (4 + amplitude * np.sin(2 * np.pi * u[None, :] / px)
            * np.sin(2 * np.pi * v[:, None] / py)).astype(np.float32)
    tifffile.imwrite(tmp_path / "wave.tif", wave)
    at = (30.1, 19.9)
    imported = render_shapes({"type": "heightmap", "file": str(tmp_path / "wave.tif"),
                              "pixel": q, "height": float(wave.max()), "at": at}).depth
    native = render_shapes({"type": "sinusoid", "size": [sx, sy], "period": [px, py],
                            "amplitude": amplitude, "offset": 4, "at": at}).depth
    x, y = np.meshgrid((np.arange(120) + 0.5) * PIXEL, H - (np.arange(80) + 0.5) * PIXEL)
    inside = (np.abs(x - at[0]) < sx / 2 - 1) & (np.abs(y - at[1]) < sy / 2 - 1)
    bound = amplitude * ((2 * np.pi / px) ** 2 + (2 * np.pi / py) ** 2) * q ** 2 / 8 + 2 * 0.005
    error = np.abs(imported - native)[inside]
    print(f"\nheight map vs sinusoid: max {error.max():.5f} µm, rms "
          f"{np.sqrt(np.mean(error ** 2)):.5f} µm, bound {bound:.5f} µm over {inside.sum()} px")
    assert inside.sum() == 76 * 56
    assert error.max() <= bound


def test_imports_build_as_build123d_solids(tmp_path):
    from graylitho_cad.library import build_part

    path = box_stl(tmp_path / "box.stl")
    part = build_part(Shape.of("mesh", file=str(path), at=(1, 2), z=3))
    assert part.volume == pytest.approx(240.0)
    box = part.bounding_box()
    assert pytest.approx((-4, -1, 3, 7)) == (box.min.X, box.min.Y, box.min.Z, box.max.Z)


def test_a_step_file_changed_after_hashing_is_imported_as_hashed(tmp_path, monkeypatch):
    """The solids come from the bytes whose sha256 the recipe records, never from a second read
    of the disk: B written over A after validation still renders A (under A's key)."""
    from build123d import Align, Box, Unit, export_step

    monkeypatch.setenv("GRAYLITHO_CACHE", "off")
    step = tmp_path / "part.step"
    export_step(Box(10, 6, 4, align=(Align.MIN,) * 3), step, unit=Unit.MC)
    digest_a = __import__("hashlib").sha256(step.read_bytes()).hexdigest()
    recipe = Recipe.create(size=(W, H), pixel=PIXEL, max_depth=D, polarity="mold",
                           shapes=[{"type": "step", "file": str(step), "at": [30, 20]}])
    export_step(Box(20, 16, 8, align=(Align.MIN,) * 3), step, unit=Unit.MC)  # B over A
    depth = render(recipe).depth
    assert depth.max() == pytest.approx(4.0) and (depth > 0).sum() == 20 * 12  # A: 10 x 6 x 4
    assert recipe.resolved()["shapes"][0]["sha256"] == digest_a


def test_a_step_solid_too_fine_for_the_kernel_is_refused_before_meshing(tmp_path):
    """A 20 mm STEP sphere at 0.005 µm would be ~10⁷ triangles: OCP crashed (SIGSEGV) on it.
    Its faces give the estimate before meshing: 4π R² / (0.8 R t) = 3.14e7 for R = 10⁴ µm."""
    import time

    from build123d import Sphere, export_step

    export_step(Sphere(10), tmp_path / "ball.step")  # mm: 10 mm radius
    start = time.perf_counter()
    with pytest.raises(ShapeError, match=r"step\): meshing it within tolerance=0.005 µm takes "
                                         r"about 3\.14e\+07 triangles, more than 2.5e\+05 the CAD "
                                         r"kernel meshes \(OCP\); use a coarser tolerance"):
        render_shapes({"type": "step", "file": str(tmp_path / "ball.step"), "at": [30, 20]})
    assert time.perf_counter() - start < 30


def _binary_box(tmp_path, name, damage):
    """A binary STL box with ``damage(bytearray)`` applied (vertex 0 of triangle i at 84 + 50 i
    + 12; the triangle count at 80)."""
    import struct

    box_stl(tmp_path / "box.stl")
    data = bytearray((tmp_path / "box.stl").read_bytes())
    damage(data, struct)
    (tmp_path / name).write_bytes(bytes(data))
    return tmp_path / name


@pytest.mark.parametrize("damage, message", [
    (lambda d, s: s.pack_into("<f", d, 84 + 12, float("nan")),
     r"the mesh .*bad.stl has vertices that are not finite numbers \(NaN or infinite "
     r"coordinates\)"),
    (lambda d, s: [s.pack_into("<f", d, 84 + 50 * i + 12, 1e30) for i in range(12)],
     r"the mesh .*bad.stl has a coordinate of 1e\+30 file units, beyond ±1e\+08"),
    (lambda d, s: s.pack_into("<I", d, 80, 1000),
     r"the binary STL .*bad.stl says it holds 1,000 triangles, which take 84 \+ 50 x 1,000 = "
     r"50,084 bytes, but it has 684 bytes: it is truncated or damaged"),
    (lambda d, s: s.pack_into("<I", d, 80, 10_000_000) or d.extend(bytes(50 * (10_000_000 - 12))),
     r"the mesh .*bad.stl holds 10,000,000 triangles, more than the 5,000,000 an imported mesh "
     r"may have; decimate it first"),
])
@pytest.mark.slow
def test_damaged_binary_stl_files_say_what_is_wrong(tmp_path, damage, message):
    path = _binary_box(tmp_path, "bad.stl", damage)
    with pytest.raises(ShapeError, match=message):
        Shape.of("mesh", file=str(path))


def test_the_mesh_scale_is_a_factor_not_a_length(tmp_path, capsys):
    box_stl(tmp_path / "box.stl")
    recipe = tmp_path / "r.yaml"
    recipe.write_text("canvas: {size: [60, 40], pixel: 0.5}\nmax_depth: 12\nshapes:\n"
                      "  - {type: mesh, file: box.stl, scale: 1e-12, at: [30, 20]}\n")
    assert main(["render", str(recipe), "-o", str(tmp_path / "m.tif")]) == 2
    err = capsys.readouterr().err
    assert "scale=1e-12 must be a factor between 1e-09 and 1e+09" in err and "µm" not in err, err
    recipe.write_text(recipe.read_text().replace("1e-12", "1e8"))
    assert main(["render", str(recipe), "-o", str(tmp_path / "m.tif")]) == 2
    assert "with scale=1e+08 the mesh box.stl reaches 5e+08 µm from its origin, beyond ±1e+08 " \
           "µm" in capsys.readouterr().err


def test_a_garbage_step_file_is_one_line_naming_the_recipe_line(tmp_path, capfd, monkeypatch):
    """OCCT prints its parse errors, in colour, on the process's own stdout: they are gathered
    into the one sentence, which names the recipe line."""
    monkeypatch.setenv("GRAYLITHO_CACHE", "off")
    (tmp_path / "g.step").write_text("ISO-10303-21;\nHEADER;\nENDSEC;\nDATA;\n"
                                     "#1=CARTESIAN_POINT(garbage;\n#2=((((;\nENDSEC;\n"
                                     "END-ISO-10303-21;\n")
    recipe = tmp_path / "r.yaml"
    recipe.write_text("canvas: {size: [60, 40], pixel: 0.5}\nmax_depth: 12\nshapes:\n"
                      "  - {type: step, file: g.step, at: [30, 20]}\n")
    capfd.readouterr()
    assert main(["render", str(recipe), "-o", str(tmp_path / "m.tif")]) == 2
    out, err = capfd.readouterr()
    assert out == "" and "\x1b[" not in err and err.count("\n") == 1, (out, err)
    assert err.startswith(f"graylitho: error: {recipe}, line 4: shapes[0] (step): the STEP "
                          f"file g.step holds no solid (the CAD kernel says: "), err
    assert "Incorrect syntax" in err


def test_the_cells_of_a_sweep_share_its_store(tmp_path, mesh_parses):
    from graylitho_cad.design.sweep import parse_sweep
    from graylitho_cad.pipeline.render_sweep import render_sweep

    path = box_stl(tmp_path / "box.stl", extents=(4, 4, 2))
    files = LoadedFiles()
    sweep = parse_sweep(f"canvas: {{size: [160, 60], pixel: 1}}\nmax_depth: 10\n"
                        f"base: {{type: mesh, file: '{path}'}}\n"
                        f"sweep: {{params: {{scale: [1, 1.5, 2]}}}}\nlayout: {{cell: [30, 30]}}\n",
                        source=str(tmp_path / "s.yaml"), files=files)
    rendering = render_sweep(sweep)
    assert len(rendering.cells) == 3 and mesh_parses == [path]  # three scales of one parse
    assert [key[0] for key in files.entries()] == ["mesh"]
    # resist polarity: 10 µm less each box's height, 2, 3 and 4 µm
    assert {6.0, 7.0, 8.0} <= set(np.unique(rendering.depth).tolist())


STEP_CRASH = Path(__file__).resolve().parents[1] / "data" / "step" / "segv-corrupted.step"


def _kernel_crashes(path) -> bool:
    """Whether build123d's import_step, run here in a process of its own, dies of a signal."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", "import sys; from build123d import "
                           "import_step; import_step(sys.argv[1])", str(path)],
                          capture_output=True, timeout=300)
    return done.returncode < 0


def _render_step(tmp_path, step, capfd):
    recipe = tmp_path / "r.yaml"
    recipe.write_text("canvas: {size: [60, 40], pixel: 0.5}\nmax_depth: 12\nshapes:\n"
                      f"  - {{type: step, file: '{step}', at: [30, 20]}}\n")
    capfd.readouterr()
    code = main(["render", str(recipe), "-o", str(tmp_path / "m.tif")])
    out, err = capfd.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"graylitho: error: {recipe}, line 4: shapes[0] (step): "), err
    assert not (tmp_path / "m.tif").exists()
    return err


@pytest.mark.slow
def test_a_step_file_that_crashes_the_kernel_is_one_sentence(tmp_path, capfd, monkeypatch):
    """A corrupted STEP file (5 bytes changed in an export of build123d) on which OCCT dies of
    SIGSEGV: read in a child process, it is one sentence and this process goes on."""
    monkeypatch.setenv("GRAYLITHO_CACHE", "off")
    err = _render_step(tmp_path, STEP_CRASH, capfd)
    if _kernel_crashes(STEP_CRASH):
        assert "the CAD kernel crashed (SIGSEGV) reading the STEP file" in err, err
        assert "malformed or truncated" in err
    else:  # a kernel that no longer crashes on it reads it as a malformed file
        assert "STEP file" in err


@pytest.mark.slow
def test_truncated_step_files_are_one_sentence_each(tmp_path, capfd, monkeypatch):
    from build123d import Box, Cylinder, export_step

    monkeypatch.setenv("GRAYLITHO_CACHE", "off")
    export_step(Box(0.01, 0.02, 0.005) + Cylinder(0.004, 0.008), tmp_path / "whole.step")
    data = (tmp_path / "whole.step").read_bytes()
    for k, cut in enumerate((0.3, 0.7, 0.97)):
        (tmp_path / f"t{k}.step").write_bytes(data[:int(len(data) * cut)])
        err = _render_step(tmp_path, tmp_path / f"t{k}.step", capfd)
        assert "STEP file" in err


def test_a_step_file_read_too_slowly_is_stopped(tmp_path, capfd, monkeypatch):
    from graylitho_cad.library import imports

    monkeypatch.setenv("GRAYLITHO_CACHE", "off")
    monkeypatch.setattr(imports, "STEP_SECONDS", 0.05)
    err = _render_step(tmp_path, STEP_CRASH, capfd)
    assert "the CAD kernel took more than 0.05 s to read the STEP file" in err, err
