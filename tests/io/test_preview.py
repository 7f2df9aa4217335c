"""Previews: depth in false colour, µm in the text, determinism; profile plots along a line."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from graylitho_cad.cli import main
from graylitho_cad.io.preview import (
    COLOURS,
    IMAGE_ORIGIN,
    false_colour,
    font_path,
    line_samples,
    micro,
    render_preview,
    render_profile_plot,
    zoom_factor,
)

RECIPE = """\
canvas: {size: [60, 40], pixel: 0.5}
max_depth: 10
shapes:
  - {type: ramp, at: [30, 20], size: [40, 20], height: 10}
"""


def test_false_colour_ends_and_font():
    colours = false_colour(np.array([0.0, 5.0, 10.0, 20.0, -1.0]), 10.0)
    assert colours.tolist() == [COLOURS[0].tolist(), COLOURS[2].tolist(), COLOURS[-1].tolist(),
                                COLOURS[-1].tolist(), COLOURS[0].tolist()]
    assert micro() == ("µm" if font_path() else "um")


def test_preview_shows_depth_not_gray_and_is_deterministic():
    depth = np.tile(np.linspace(0, 10, 100), (40, 1))
    gray = np.rint(depth / 10 * 255).astype(np.uint8)
    table = (np.arange(256), np.arange(256) * 10 / 255)
    options = dict(pixel=0.5, g_max=255, level_table=table, depth=depth,
                   calibration={"kind": "fitted", "name": "demo", "illustrative": True},
                   title="demo")
    first = render_preview(gray, **options)
    assert render_preview(gray, **options) == first
    left, top = IMAGE_ORIGIN
    z = zoom_factor((100, 40))  # a small map is magnified by whole pixels
    image = np.asarray(Image.open(io.BytesIO(first)).convert("RGB"))[top::z, left::z]
    assert image[20, 0].tolist() == COLOURS[0].tolist()  # depth 0: the map's first colour
    assert image[5, 99].tolist() == COLOURS[-1].tolist()  # depth 10 µm: its last
    # Without the depth map, the preview shows the depth each level develops: within half a
    # level (0.02 µm) of it here.
    from_levels = np.asarray(Image.open(io.BytesIO(render_preview(
        gray, **{**options, "depth": None}))).convert("RGB"))[top::z, left::z]
    assert np.abs(from_levels[:40, :100].astype(int) - image[:40, :100]).max() <= 4


def test_line_samples_closed_form():
    depth = np.tile((np.arange(100) + 0.5) * 0.1, (40, 1))  # depth = x / 5 at pixel centres
    u, values = line_samples(depth, (0.25, 10.0, 49.75, 10.0), pixel=0.5)
    assert u[0] == 0 and u[-1] == pytest.approx(49.5)
    assert np.allclose(values, (np.floor((0.25 + u) / 0.5) + 0.5) * 0.1)
    _, off = line_samples(depth, (-5.0, 10.0, 5.0, 10.0), pixel=0.5)
    assert np.isnan(off[:10]).all() and np.isfinite(off[-5:]).all()


def test_render_profile_and_preview_cli(tmp_path):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    for folder in ("a", "b"):
        out = tmp_path / folder
        out.mkdir()
        assert main(["render", str(recipe), "-o", str(out / "m.tif"), "--preview",
                     str(out / "p.png"), "--profile", "0,20,60,20", str(out / "x.png"),
                     "-q"]) == 0
    for name in ("m.tif", "p.png", "x.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    plot = Image.open(tmp_path / "a" / "x.png")
    assert plot.size == (900, 420)
    assert main(["render", str(recipe), "-o", str(tmp_path / "c.tif"), "--profile", "1,2,3",
                 str(tmp_path / "y.png")]) == 2
    assert not (tmp_path / "c.tif").exists()


def test_a_profile_plot_is_part_of_the_render_set(tmp_path, capsys):
    """An existing plot refuses the whole render before anything is written, and with --force
    the mask and the plot are written together. (That a kill cannot part the files of one set
    is the output set's own property, tested in tests/cli/test_output_sets.py; this test does
    not tell the plot written in the set from one written just after it.)"""
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    mask, plot = tmp_path / "m.tif", tmp_path / "x.png"
    plot.write_bytes(b"not mine")
    args = ["render", str(recipe), "-o", str(mask), "--profile", "0,20,60,20", str(plot), "-q"]
    assert main(args) == 2
    assert "x.png" in capsys.readouterr().err
    assert not mask.exists() and plot.read_bytes() == b"not mine"
    assert main([*args, "--force"]) == 0
    assert mask.exists() and Image.open(plot).size == (900, 420)


def test_profile_plot_is_deterministic():
    depth = np.tile(np.linspace(0, 8, 80), (20, 1))
    options = dict(line=(0.0, 5.0, 40.0, 5.0), pixel=0.5, max_depth=10.0, predicted=depth * 0.9)
    assert render_profile_plot(depth, **options) == render_profile_plot(depth, **options)


def test_profile_plot_of_a_line_off_the_canvas():
    depth = np.ones((20, 40))
    png = render_profile_plot(depth, line=(-10.0, -10.0, -5.0, -5.0), pixel=0.5, max_depth=2.0)
    assert Image.open(io.BytesIO(png)).size == (900, 420)


def map_of(png: bytes, shape) -> np.ndarray:
    """The map of ``shape`` pixels in a preview, one sample per pixel of it."""
    left, top = IMAGE_ORIGIN
    z = zoom_factor(shape[::-1])
    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    return image[top:top + shape[0] * z:z, left:left + shape[1] * z:z]


def test_colours_span_what_is_shown_not_max_depth_nor_the_reach():
    """A 10 µm design in a 15 µm frame, through a curve reaching 25 µm, uses the whole colour
    map; the reach is stated beyond the bar, not used as its range."""
    depth = np.tile(np.linspace(0, 10, 100), (40, 1))
    gray = np.rint(depth / 25 * 255).astype(np.uint8)
    table = (np.arange(256), np.arange(256) * 25 / 255)
    for options in ({"max_depth": 15, "reach": 25}, {}):
        png = render_preview(gray, pixel=0.5, g_max=255, level_table=table, depth=depth,
                             **options)
        shown = map_of(png, depth.shape)
        assert shown[5, -1].tolist() == COLOURS[-1].tolist()
        np.testing.assert_array_equal(shown, false_colour(depth, 10.0))
    # A shallow relief (a 1.1 µm grating in a 15 µm frame) spans the colours too.
    shallow = depth * 0.11
    shown = map_of(render_preview(gray, pixel=0.5, g_max=255, level_table=table, depth=shallow,
                                  max_depth=15), depth.shape)
    assert shown[5, -1].tolist() == COLOURS[-1].tolist()


def test_preview_region_is_native_resolution():
    # depth = x / 10 µm at pixel centres of a 100 x 40 µm canvas at 0.5 µm.
    c = np.arange(200)
    depth = np.tile((c + 0.5) * 0.5 / 10, (80, 1))
    gray = np.zeros(depth.shape, np.uint8)
    table = (np.arange(256), np.arange(256) * 10 / 255)
    png = render_preview(gray, pixel=0.5, g_max=255, level_table=table, depth=depth,
                         max_depth=10, region=(20, 10, 30, 15))
    # Pixel centres in x 20..30 (columns 40..59), y 10..15 (rows 50..59), each drawn as an
    # 8 x 8 square (a small region is magnified by whole pixels).
    left, top = IMAGE_ORIGIN
    shown = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))[top:top + 80, left:left + 160]
    # The colours span the region's own depths (1.0125..1.4875 µm).
    expected = false_colour(depth[50:60, 40:60], depth[50:60, 40:60].max())
    np.testing.assert_array_equal(shown, np.repeat(np.repeat(expected, 8, 0), 8, 1))
    below = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))[top + 80, left:left + 160]
    assert not np.array_equal(below, shown[-1])  # the map ends after 10 rows
    with pytest.raises(ValueError, match="holds no pixel centre"):
        render_preview(gray, pixel=0.5, g_max=255, level_table=table, depth=depth,
                       region=(200, 10, 300, 15))


@pytest.mark.parametrize("with_prediction", [False, True])
def test_compare_plot_legend_names_only_the_curves_drawn(with_prediction):
    from graylitho_cad.io.profile_plot import render_profile_plot as compare_plot

    u = np.linspace(0, 100, 201)
    design = np.where((u > 30) & (u < 70), -5.0, 0.0)
    predicted = design * 0.9 if with_prediction else None
    fig = compare_plot(u, design, u, design + 0.1, np.full_like(u, 0.1), predicted=predicted,
                       title="RMS 0.121 um")
    profiles, residuals = fig.axes
    named = [t.get_text() for t in profiles.get_legend().get_texts()]
    assert named == ["design", *(["predicted"] if with_prediction else []),
                     "measured (levelled)"]
    assert len(profiles.get_lines()) == len(named)  # every drawn series is in the legend
    assert profiles.get_xlabel() == residuals.get_xlabel() == "distance along the line (µm)"
    assert profiles.get_ylabel() == "height (µm)" and residuals.get_ylabel() == "depth error (µm)"
    assert "0.121 µm" in fig.get_suptitle()


def test_colour_top_and_labels_read_on_any_square():
    """The chip's preview: colours up to its deepest square's level, each square labelled."""
    image = np.zeros((200, 400), np.uint8)
    image[50:150, 20:120], image[50:150, 150:250], image[50:150, 280:380] = 1, 40, 74
    image[0:10, 0:10] = 255  # the orientation mark, above the squares' range
    g = np.arange(256)
    options = dict(pixel=0.5, g_max=255, level_table=(g, g), quantity="gray level", unit="")
    plain = map_of(render_preview(image, colour_top=74, **options), image.shape)
    assert plain[100, 330].tolist() == COLOURS[-1].tolist()  # 74: the last colour
    assert plain[5, 5].tolist() == COLOURS[-1].tolist()  # above it: the last colour too
    squares = [(35.0, 50.0, "gray 1"), (100.0, 50.0, "gray 40"), (165.0, 50.0, "gray 74")]
    labelled = map_of(render_preview(image, colour_top=74, labels=squares, **options),
                      image.shape)
    for x, _, _ in squares:  # white text and its black outline in the middle of each square
        c = int(x / 0.5)
        middle = labelled[90:110, c - 30:c + 30].reshape(-1, 3)
        assert (middle == 255).all(axis=1).sum() > 10 and (middle == 0).all(axis=1).sum() > 10


def test_cli_preview_region_and_the_corrected_preview(tmp_path, capsys):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    out = [str(recipe), "-o", str(tmp_path / "m.tif"), "--force", "-q"]
    assert main(["render", *out, "--preview-region", "0,0,10,10"]) == 2
    assert "give --preview" in capsys.readouterr().err
    assert main(["render", *out, "--preview", str(tmp_path / "p.png"), "--preview-region",
                 "100,0,110,10"]) == 2
    assert "holds no pixel centre" in capsys.readouterr().err
    assert not (tmp_path / "m.tif").exists() and not (tmp_path / "p.png").exists()
    # The ramp rises 10 µm over x 10..50 (depth 10 - h, resist): x 20..30 is 20 px wide.
    assert main(["render", *out, "--preview", str(tmp_path / "p.png"), "--depth",
                 str(tmp_path / "d.tif"), "--preview-region", "20,15,30,25"]) == 0
    import tifffile

    depth = tifffile.imread(tmp_path / "d.tif").astype(float)
    shown = map_of((tmp_path / "p.png").read_bytes(), (20, 20))
    np.testing.assert_array_equal(shown, false_colour(depth[30:50, 40:60],
                                                      depth[30:50, 40:60].max()))
    # After --correct the preview shows the predicted depth of what is written.
    assert main(["render", *out, "--preview", str(tmp_path / "c.png"), "--predicted",
                 str(tmp_path / "pr.tif"), "--correct", "--psf", "gaussian 1 um"]) == 0
    predicted = tifffile.imread(tmp_path / "pr.tif").astype(float)
    top = predicted.max()
    shown = map_of((tmp_path / "c.png").read_bytes(), predicted.shape)
    assert np.abs(shown.astype(int) - false_colour(predicted, top)).max() <= 1


def test_field_outlines_are_drawn_on_the_map():
    depth = np.zeros((40, 80))
    g = np.arange(256)
    png = render_preview(np.zeros((40, 80), np.uint8), pixel=0.5, g_max=255,
                         level_table=(g, g * 10 / 255), depth=depth, max_depth=10,
                         fields=[(0.0, 0.0, 20.0, 20.0), (18.0, 0.0, 38.0, 20.0)])
    left, top = IMAGE_ORIGIN
    z = zoom_factor((80, 40))
    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    red = np.all(image == (255, 70, 70), axis=2)
    # The shared edges at x = 18 and 20 µm (preview columns left + 36 z and left + 40 z).
    for x_um in (18.0, 20.0):
        column = left + round(x_um / 0.5 * z)
        assert red[top + 5 * z:top + 35 * z, column - 1:column + 2].any(axis=1).all()
    assert not red[top + 5 * z:top + 35 * z, left + 10 * z:left + 30 * z].any()
