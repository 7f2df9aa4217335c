"""Previews: depth in false colour, µm in the text, determinism; profile plots along a line."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from graylitho_cad.cli import main
from graylitho_cad.io.preview import (
    COLOURS,
    false_colour,
    font_path,
    line_samples,
    micro,
    render_preview,
    render_profile_plot,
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
    image = np.asarray(Image.open(io.BytesIO(first)).convert("RGB"))
    assert image[20, 0].tolist() == COLOURS[0].tolist()  # depth 0: the map's first colour
    assert image[5, 99].tolist() == COLOURS[-1].tolist()  # depth 10 µm: its last
    # Without the depth map, the preview shows the depth each level develops: within half a
    # level (0.02 µm) of it here.
    from_levels = np.asarray(Image.open(io.BytesIO(render_preview(
        gray, **{**options, "depth": None}))).convert("RGB"))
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


def test_profile_plot_is_deterministic():
    depth = np.tile(np.linspace(0, 8, 80), (20, 1))
    options = dict(line=(0.0, 5.0, 40.0, 5.0), pixel=0.5, max_depth=10.0, predicted=depth * 0.9)
    assert render_profile_plot(depth, **options) == render_profile_plot(depth, **options)


def test_profile_plot_of_a_line_off_the_canvas():
    depth = np.ones((20, 40))
    png = render_profile_plot(depth, line=(-10.0, -10.0, -5.0, -5.0), pixel=0.5, max_depth=2.0)
    assert Image.open(io.BytesIO(png)).size == (900, 420)
