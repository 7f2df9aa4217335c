"""The HTML view without a browser: a self-contained page (no external address, every script
inline) whose embedded maps decode, by the page's rule written here in numpy, to the rendered
ones within their quantization; decimation of large maps; the command's refusals."""

from __future__ import annotations

import base64
import json
import re
import zlib

import numpy as np

from graylitho_cad.cli import main
from graylitho_cad.io.view import encode_map, map_stride, view_data, view_html

RECIPE = """\
canvas: {size: [60, 40], pixel: 0.5}
max_depth: 10
polarity: mold
calibration: linear
shapes:
  - {type: sinusoid, at: [30, 20], size: [40, 30], period: [20, 15], amplitude: 4}
"""


def decode(entry: dict) -> np.ndarray:
    """The page's decoding: inflate, add the deltas along each row mod 2^bits, scale."""
    raw = zlib.decompress(base64.b64decode(entry["data"]))
    dtype = "<u2" if entry["bits"] == 16 else "u1"
    q = np.frombuffer(raw, dtype).reshape(entry["rows"], entry["cols"])
    q = np.cumsum(q.astype(np.int64), axis=1) % (1 << entry["bits"])
    return q * entry["scale"] + entry["offset"]


def page_data(text: str) -> dict:
    match = re.search(r'<script id="graylitho-data" type="application/json">(.*?)</script>',
                      text, re.S)
    return json.loads(match.group(1))


def test_maps_round_trip_within_their_quantization():
    rng = np.random.default_rng(3)
    depth = rng.uniform(0, 15, (37, 53))
    entry = encode_map(depth)
    assert np.abs(decode(entry) - depth).max() <= 15 / 65535 / 2 + 1e-12
    gray = rng.integers(0, 256, (37, 53)).astype(np.uint8)
    np.testing.assert_array_equal(decode(encode_map(gray, levels=True)), gray)
    gray16 = rng.integers(0, 65536, (9, 11)).astype(np.uint16)
    np.testing.assert_array_equal(decode(encode_map(gray16, levels=True)), gray16)
    flat = encode_map(np.full((3, 4), 2.5))
    np.testing.assert_array_equal(decode(flat), 2.5)


def test_large_maps_keep_every_stride_th_pixel():
    assert map_stride((1080, 1920)) == 1 and map_stride((20000, 20000)) == 10
    values = np.arange(12 * 10, dtype=float).reshape(12, 10)
    entry = encode_map(values, stride=3)
    assert (entry["rows"], entry["cols"], entry["stride"]) == (4, 4, 3)
    np.testing.assert_allclose(decode(entry), values[::3, ::3], atol=1e-3)


def test_page_is_self_contained_and_deterministic():
    data = view_data(pixel=1.0, max_depth=5, polarity="resist", g_max=255,
                     design=np.zeros((4, 6)), facts=[("note", "</script><b>")], title="t & u")
    page = view_html(data).decode("utf-8")
    assert page == view_html(data).decode("utf-8")
    assert "src=" not in page and "href=" not in page
    assert not re.search(r"https?://", page)
    assert "<title>t &amp; u</title>" in page
    # The facts cannot close the data element early.
    assert page_data(page)["facts"] == [["note", "</script><b>"]]
    assert page.count("<script") == 2 and "DecompressionStream" in page


def test_cli_view_of_a_recipe(tmp_path):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    out = tmp_path / "v.html"
    assert main(["view", str(recipe), "-o", str(out), "-q"]) == 0
    data = page_data(out.read_text("utf-8"))
    assert (data["rows"], data["cols"], data["pixel"]) == (80, 120, 0.5)
    assert set(data["maps"]) == {"design", "gray", "predicted"}
    # The design at pixel centres, closed form: 4 + 4 sin(2πu/20) sin(2πv/15) on the footprint.
    c, r = np.meshgrid(np.arange(120), np.arange(80))
    x, y = (c + 0.5) * 0.5, 40 - (r + 0.5) * 0.5
    u, v = x - 10, y - 5
    inside = (u > 0) & (u < 40) & (v > 0) & (v < 30)
    expected = np.where(inside, 4 + 4 * np.sin(2 * np.pi * u / 20) * np.sin(2 * np.pi * v / 15),
                        0.0)
    design = decode(data["maps"]["design"])
    edge = (np.abs(u) < 1) | (np.abs(u - 40) < 1) | (np.abs(v) < 1) | (np.abs(v - 30) < 1)
    assert np.abs(design - expected)[~edge].max() < 0.01
    # Linear calibration: gray = round(255 d / 10); no psf: predicted = the level's depth.
    gray = decode(data["maps"]["gray"])
    # (within one level where the tessellation's 0.005 µm moves a depth across a rounding step)
    off = np.abs(gray - np.rint(255 * expected / 10))[~edge]
    assert off.max() <= 1 and np.mean(off == 0) > 0.95
    np.testing.assert_allclose(decode(data["maps"]["predicted"]), gray * 10 / 255, atol=1e-3)
    facts = dict(data["facts"])
    assert facts["calibration"] == "linear (not measured)"
    assert facts["levels used"].startswith(f"{len(np.unique(gray))} (gray 0..")
    assert main(["view", str(recipe), "-o", str(out)]) == 2  # exists


def test_cli_view_of_a_mask_and_its_refusals(tmp_path, capsys):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    assert main(["render", str(recipe), "-o", str(tmp_path / "m.tif"), "-q"]) == 0
    assert main(["view", str(tmp_path / "m.tif"), "-o", str(tmp_path / "v.html")]) == 2
    assert "give --calibration" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "m.tif"), "--calibration", "linear", "-o",
                 str(tmp_path / "v.html")]) == 2
    assert "needs --max-depth" in capsys.readouterr().err
    assert not (tmp_path / "v.html").exists()
    assert main(["view", str(tmp_path / "m.tif"), "--calibration", "linear", "--max-depth",
                 "10", "--psf", "gaussian 1 um", "-o", str(tmp_path / "v.html"), "-q"]) == 0
    data = page_data((tmp_path / "v.html").read_text("utf-8"))
    assert set(data["maps"]) == {"gray", "predicted"}
    assert dict(data["facts"])["psf"] == "gaussian 1 um"


def test_a_large_mask_is_predicted_tile_by_tile_and_sampled():
    from graylitho_cad.cli.view import sampled_prediction
    from graylitho_cad.exposure.calibration.calibrations import load_calibration
    from graylitho_cad.exposure.forward.model import ForwardModel
    from graylitho_cad.exposure.psf.spread import parse_psf

    rng = np.random.default_rng(5)
    gray = rng.integers(0, 256, (70, 53)).astype(np.uint8)
    calibration = load_calibration("linear", max_depth=10.0)
    model = ForwardModel(calibration, 0.5, psf=parse_psf("gaussian 1 um", where="psf"))
    whole = model.predict(gray)
    for stride in (1, 3, 4):
        np.testing.assert_allclose(sampled_prediction(gray, model, stride, tile=16),
                                   whole[::stride, ::stride], atol=1e-9)
    flat = ForwardModel(calibration, 0.5)
    np.testing.assert_allclose(sampled_prediction(gray, flat, 4),
                               gray[::4, ::4].astype(float) * 10 / 255, atol=1e-9)
    data = view_data(pixel=0.5, max_depth=10, polarity="resist", g_max=255,
                     gray=gray[::4, ::4], sampled=(4, (70, 53)))
    assert (data["rows"], data["cols"], data["width"]) == (70, 53, 26.5)
    assert data["maps"]["gray"]["stride"] == 4 and data["maps"]["gray"]["rows"] == 18
