"""The HTML view in a real browser: Debian's headless chromium, driven by Playwright, opens the
page from a file with no console error; the readout under the cursor reads the depth of the
closed-form design at that pixel; a profile drawn with the mouse follows the design; the 3-D
canvas is drawn. Skipped (with the reason) where chromium is missing, except under CI=true.

``CHROMIUM=/path/to/chromium`` picks another binary; .ci/install-chromium installs Debian's.
"""

from __future__ import annotations

import io
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from graylitho_cad.cli import main

pytestmark = pytest.mark.slow

CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
#: Software WebGL (SwiftShader) and nothing that reaches the network.
ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox",
        "--disable-gpu", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--no-first-run"]
SHAPES = Path(__file__).resolve().parents[2] / "shapes"

#: A sinusoid, 4 ± 4 µm over 40 x 30 µm, periods 20 and 15 µm, on a 60 x 40 µm mold canvas.
RECIPE = """\
canvas: {size: [60, 40], pixel: 0.5}
max_depth: 10
polarity: mold
calibration: linear
shapes:
  - {type: sinusoid, at: [30, 20], size: [40, 30], period: [20, 15], amplitude: 4}
"""


def design(x, y):
    """The recipe's depth at (x, y), µm (closed form)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    u, v = x - 10, y - 5
    inside = (u > 0) & (u < 40) & (v > 0) & (v < 30)
    return np.where(inside, 4 + 4 * np.sin(2 * np.pi * u / 20) * np.sin(2 * np.pi * v / 15), 0.0)


def pixel_centre(x, y, pixel=0.5, height=40):
    """The centre of the pixel under (x, y)."""
    c, r = np.floor(np.asarray(x) / pixel), np.floor((height - np.asarray(y)) / pixel)
    return (c + 0.5) * pixel, height - (r + 0.5) * pixel


@pytest.fixture(scope="module")
def browser():
    missing = None
    if not (os.path.isfile(CHROMIUM) or shutil.which(CHROMIUM)):
        missing = f"{CHROMIUM} is missing (run .ci/install-chromium)"
    else:
        try:
            from playwright.sync_api import sync_playwright
        except ImportError:
            missing = "playwright is not installed (pip install '.[test]')"
    if missing:
        if os.environ.get("CI") == "true":
            pytest.fail(f"browser tests must run under CI: {missing}")
        pytest.skip(missing)
    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield chromium
        chromium.close()


def open_page(browser, path: Path):
    """The page loaded and ready, and the console errors seen so far (a live list)."""
    page = browser.new_page(viewport={"width": 1400, "height": 1100})
    errors = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: errors.append(f"request {r.url}")
            if not r.url.startswith(("file:", "data:", "blob:")) else None)
    page.goto(path.as_uri())
    page.wait_for_function("() => window.graylitho && window.graylitho.ready", timeout=60_000)
    return page, errors


@pytest.fixture(scope="module")
def sinusoid_page(tmp_path_factory):
    folder = tmp_path_factory.mktemp("view")
    (folder / "r.yaml").write_text(RECIPE)
    assert main(["view", str(folder / "r.yaml"), "-o", str(folder / "v.html"), "-q"]) == 0
    return folder / "v.html"


def test_readout_under_the_cursor_is_the_design_depth(browser, sinusoid_page):
    page, errors = open_page(browser, sinusoid_page)
    for x, y in [(17.25, 11.75), (22.75, 8.25), (30.25, 20.25), (5.25, 5.25), (44.75, 27.25)]:
        # Centred on the point, 20 screen pixels a µm: a design pixel is 10 x 10 of them.
        page.evaluate(f"() => graylitho.setView({x + 3}, {y - 2}, 20)")
        sx, sy = page.evaluate(f"() => graylitho.screenOf({x}, {y})")
        page.mouse.move(sx, sy)
        text = {k: page.inner_text(f"#ro-{k}") for k in ("x", "y", "design", "gray",
                                                          "predicted", "error")}
        assert (float(text["x"]), float(text["y"])) == (x, y)
        depth = float(design(x, y))
        assert float(text["design"]) == pytest.approx(depth, abs=0.01)
        # Linear calibration, no psf: the level is round(255 d / 10) and develops its depth.
        gray = int(text["gray"])
        assert abs(gray - 255 * depth / 10) <= 0.5 + 0.01 * 25.5
        assert float(text["predicted"]) == pytest.approx(gray * 10 / 255, abs=2e-4)
        assert float(text["error"]) == pytest.approx(float(text["predicted"]) - depth,
                                                     abs=0.011)
    assert errors == []


def test_a_profile_drawn_with_the_mouse_follows_the_design(browser, sinusoid_page):
    page, errors = open_page(browser, sinusoid_page)
    page.check("#tool-profile")
    start, end = (12.0, 8.0), (47.0, 31.0)
    points = [page.evaluate(f"() => graylitho.screenOf({x}, {y})") for x, y in (start, end)]
    page.mouse.move(*points[0])
    page.mouse.down()
    page.mouse.move(*points[1], steps=8)
    page.mouse.up()
    profile = page.evaluate("() => graylitho.profile")
    x0, y0, x1, y1 = profile["line"]
    screen_um = 1 / page.evaluate("() => graylitho.screenOf(1, 0)[0] - graylitho.screenOf(0, 0)[0]")
    assert math.dist((x0, y0), start) < 1.5 * screen_um
    assert math.dist((x1, y1), end) < 1.5 * screen_um
    x, y = np.array(profile["x"]), np.array(profile["y"])
    assert len(x) > 2 * math.dist(start, end) / 0.5  # every half pixel
    cx, cy = pixel_centre(x, y)
    np.testing.assert_allclose(profile["design"], design(cx, cy), atol=0.01)
    np.testing.assert_allclose(profile["u"], np.hypot(x - x0, y - y0), atol=1e-9)
    assert errors == []


def canvas_png(page, selector: str):
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.locator(selector).screenshot())).convert("RGB"))


def test_the_3d_relief_is_drawn_and_follows_the_exaggeration(browser, sinusoid_page):
    page, errors = open_page(browser, sinusoid_page)
    image = canvas_png(page, "#relief")
    background = np.all(image == (32, 32, 32), axis=2)
    assert background.mean() < 0.8  # the slab and the surface cover a good part of the view
    colours = {tuple(c) for c in image[~background][::7]}
    assert len(colours) > 50  # shaded and coloured by height, not one flat fill
    assert "vertical exaggeration 1×" in page.inner_text("#relief-note")
    page.fill("#exaggeration", "5")
    page.dispatch_event("#exaggeration", "input")
    steep = canvas_png(page, "#relief")
    assert np.abs(steep.astype(int) - image).mean() > 1  # the surface moved
    note = page.inner_text("#relief-note")
    assert "60 × 40 µm" in note and "vertical exaggeration 5×" in note
    assert errors == []


@pytest.mark.parametrize("name", sorted(p.name for p in SHAPES.glob("fig*.yaml")))
def test_every_figure_opens_without_console_errors(browser, tmp_path, name):
    out = tmp_path / "v.html"
    assert main(["view", str(SHAPES / name), "-o", str(out), "-q"]) == 0
    page, errors = open_page(browser, out)
    for which in ("gray", "predicted", "error", "design"):
        page.evaluate(f"() => graylitho.show('{which}')")
    page.evaluate("() => graylitho.drawLine(100, 270, 860, 270)")
    assert errors == []
    page.close()


def test_watch_view_follows_an_edit_in_place(browser, tmp_path):
    import subprocess
    import sys
    import time

    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    root = Path(__file__).resolve().parents[2]
    watch = subprocess.Popen(
        [sys.executable, "-m", "graylitho_cad.cli", "watch", str(recipe), "-o",
         str(tmp_path / "m.tif"), "--view", "--interval", "0.02"],
        cwd=root, env={**os.environ, "PYTHONPATH": str(root)}, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    try:
        first = watch.stdout.readline()
        assert first.startswith("view at http://127.0.0.1:"), first
        url = first.split()[2]
        assert "wrote" in watch.stdout.readline()  # the first render is published
        page, errors = open_page_url(browser, url)
        x, y = 17.25, 11.75
        page.evaluate(f"() => graylitho.setView({x + 2}, {y + 1}, 20)")
        relief = page.locator("#relief").bounding_box()  # orbit the camera a little
        page.mouse.move(relief["x"] + 200, relief["y"] + 200)
        page.mouse.down()
        page.mouse.move(relief["x"] + 260, relief["y"] + 230, steps=4)
        page.mouse.up()
        state = page.evaluate("() => graylitho.viewState()")

        def readout() -> float:
            sx, sy = page.evaluate(f"() => graylitho.screenOf({x}, {y})")
            page.mouse.move(sx, sy)
            return float(page.inner_text("#ro-design"))

        assert readout() == pytest.approx(float(design(x, y)), abs=0.01)
        recipe.write_text(RECIPE.replace("amplitude: 4", "amplitude: 3"))
        saved = time.perf_counter()
        page.wait_for_function("() => graylitho.version >= 2", timeout=30_000)
        print(f"watch --view: new relief in the page {time.perf_counter() - saved:.2f} s "
              f"after the save")
        # 3 + 3 sin sin now: the closed form at 3/4 of the old amplitude and offset.
        assert readout() == pytest.approx(0.75 * float(design(x, y)), abs=0.01)
        assert page.evaluate("() => graylitho.viewState()") == state
        assert errors == []
        page.close()
    finally:
        watch.terminate()
        watch.wait(timeout=30)


def open_page_url(browser, url: str):
    """A served page loaded and ready, and its console errors (a live list)."""
    page = browser.new_page(viewport={"width": 1400, "height": 1100})
    errors = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_function("() => window.graylitho && window.graylitho.ready", timeout=60_000)
    return page, errors


def test_a_scan_is_drawn_aligned_along_its_line(browser, tmp_path):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    # A profilometer's heights along y = 21 µm from x = 2 to 58 (untouched resist at both ends,
    # where compare levels the scan): the design's surface (top at 0, down by the depth), 0.8 µm
    # higher overall and sampled every 0.1 µm.
    u = np.arange(0, 56.0001, 0.1)
    z = -design(2 + u, 21.0) + 0.8
    scan = tmp_path / "scan.txt"
    scan.write_text("".join(f"{a:.4f} {b:.6f}\n" for a, b in zip(u, z)))
    out = tmp_path / "v.html"
    assert main(["view", str(recipe), "-o", str(out), "--scan", str(scan), "--line",
                 "2,21,58,21", "--x-unit", "um", "--z-unit", "um", "-q"]) == 0
    page, errors = open_page(browser, out)
    profile = page.evaluate("() => graylitho.profile")
    assert profile["line"] == [2, 21, 58, 21]
    measured, at = np.array(profile["measured"]), np.array(profile["scan_u"])
    assert len(measured) > 300
    # Aligned (the offset taken out), the measured depth is the design's at each point.
    np.testing.assert_allclose(measured, design(2 + at, 21.0), atol=0.05)
    facts = dict(page.evaluate("() => graylitho.data.facts"))
    assert facts["scan"].startswith("scan.txt along 2,21,58,21 µm")
    assert errors == []
    assert main(["view", str(recipe), "-o", str(tmp_path / "w.html"), "--scan",
                 str(scan)]) == 2


def test_a_scan_beyond_the_line_and_the_design_stays_inside_the_profile_axes(browser, tmp_path):
    """A scan 6 µm longer than the line, with a spike 3 µm deeper than the design's deepest:
    the profile's axes widen to hold every point (none is lost), and nothing of the scan (its
    green) is drawn outside the axes' box (x 64..748, y 24..224 of the 760 x 260 canvas)."""
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    u = np.arange(0, 62.0001, 0.1)
    z = -design(2 + u, 21.0) + 0.8
    z[(u > 30) & (u < 31)] -= 11.0  # 3 µm below the 8 µm deepest point of the design
    scan = tmp_path / "scan.txt"
    scan.write_text("".join(f"{a:.4f} {b:.6f}\n" for a, b in zip(u, z)))
    out = tmp_path / "v.html"
    assert main(["view", str(recipe), "-o", str(out), "--scan", str(scan), "--line",
                 "2,21,58,21", "--x-unit", "um", "--z-unit", "um", "-q"]) == 0
    page, errors = open_page(browser, out)
    pixels = np.array(page.evaluate("""() => {
        const c = document.getElementById("profile");
        return Array.from(c.getContext("2d").getImageData(0, 0, c.width, c.height).data);
    }"""), dtype=np.int32).reshape(260, 760, 4)
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    green = (g > 120) & (r < 90) & (b < 110)
    inside = np.zeros_like(green)
    inside[24:225, 64:749] = True
    legend = np.zeros_like(green)
    legend[:24] = True  # the legend's line sample
    assert green[inside].sum() > 300
    assert not (green & ~inside & ~legend).any()
    # The spike is drawn, near the bottom of the widened depth axis.
    assert green[200:225, 64:749].any()
    assert errors == []


def slope_percentile(surface, step: float, q: float = 0.99) -> float:
    """The ``q`` quantile of the slope magnitude of a sampled surface (central differences)."""
    gy, gx = np.gradient(surface, step)
    return float(np.quantile(np.hypot(gx, gy), q))


def test_the_3d_relief_has_axes_a_scale_bar_and_says_it_is_the_cast_of_a_mold(browser,
                                                                               sinusoid_page):
    page, errors = open_page(browser, sinusoid_page)
    axes = page.evaluate("() => graylitho.reliefAxes")
    for label in ("x (µm)", "y (µm)", "0", "20", "40", "10 µm"):
        assert label in axes["labels"], label
    labels = axes["labels"]
    assert "height (µm)" in labels or any(t.startswith("height 0..") for t in labels)
    assert axes["scale_bar_um"] == 10  # the 1-2-5 length at most a quarter of the 60 µm width
    overlay = canvas_png(page, "#relief-axes")
    assert (overlay.max(axis=2) > 200).sum() > 200  # the ticks and labels are drawn
    note = page.inner_text("#relief-note")
    assert "cast of the mold" in note and "resist" not in note
    assert errors == []


def test_the_exaggeration_makes_the_steepest_slope_read(browser, tmp_path):
    """A shallow lens (0.3 µm sag over 30 µm) is exaggerated so that its steepest slopes (the
    closed form's 99th percentile) show near 45°; hemispheres stay at true scale."""
    (tmp_path / "s.yaml").write_text("canvas: {size: [60, 40], pixel: 0.5}\nmax_depth: 1\n"
                                     "polarity: resist\ncalibration: linear\nshapes:\n"
                                     "  - {type: lens, at: [30, 20], diameter: 30, sag: 0.3}\n")
    assert main(["view", str(tmp_path / "s.yaml"), "-o", str(tmp_path / "s.html"), "-q"]) == 0
    page, errors = open_page(browser, tmp_path / "s.html")
    axes = page.evaluate("() => graylitho.reliefAxes")
    x, y = np.meshgrid(np.arange(0.25, 60, 0.5), np.arange(0.25, 40, 0.5))
    radius = (15 ** 2 + 0.3 ** 2) / (2 * 0.3)  # of the spherical cap
    rho2 = (x - 30) ** 2 + (y - 20) ** 2
    cap = np.where(rho2 < 15 ** 2, np.sqrt(np.maximum(radius ** 2 - rho2, 0)) - (radius - 0.3),
                   0.0)
    expected = slope_percentile(cap, 0.5)
    assert abs(axes["slope"] - expected) < 0.2 * expected
    assert 35 <= math.degrees(math.atan(axes["slope"] * axes["ex"])) <= 55
    note = page.inner_text("#relief-note")
    assert f"vertical exaggeration {axes['ex']}×" in note and "chosen so the steepest" in note
    assert "resist" in note and "cast" not in note
    page.close()
    out = tmp_path / "lens.html"
    assert main(["view", str(SHAPES / "fig5-lens-array.yaml"), "-o", str(out), "-q"]) == 0
    page, more = open_page(browser, out)
    assert page.evaluate("() => graylitho.reliefAxes.ex") == 1  # hemispheres: true scale
    assert errors == [] and more == []


def test_the_mask_map_spans_the_masks_own_levels(browser, tmp_path):
    recipe = RECIPE.replace("amplitude: 4", "amplitude: 1")  # depth 3..5 µm of 10: gray 0..128
    (tmp_path / "r.yaml").write_text(recipe)
    assert main(["render", str(tmp_path / "r.yaml"), "-o", str(tmp_path / "m.tif"), "-q"]) == 0
    import tifffile

    gray = tifffile.imread(tmp_path / "m.tif")
    assert main(["view", str(tmp_path / "r.yaml"), "-o", str(tmp_path / "v.html"), "-q"]) == 0
    page, errors = open_page(browser, tmp_path / "v.html")
    assert page.evaluate("() => graylitho.data.gray_range") == [int(gray.min()), int(gray.max())]
    page.evaluate("() => graylitho.show('gray')")
    r, c = np.unravel_index(np.argmax(gray), gray.shape)
    x, y = (c + 0.5) * 0.5, 40 - (r + 0.5) * 0.5
    page.evaluate(f"() => graylitho.setView({x}, {y}, 40)")
    sx, sy = page.evaluate(f"() => graylitho.screenOf({x}, {y})")
    shot = np.asarray(__import__("PIL.Image", fromlist=["Image"]).open(
        io.BytesIO(page.screenshot(clip={"x": sx - 2, "y": sy - 2, "width": 5, "height": 5})))
        .convert("RGB"))
    assert shot[2, 2].min() >= 250  # the mask's highest level is white, not a dim gray
    assert errors == []
