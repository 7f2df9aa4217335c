"""Write one picture of every kind graylitho draws into a folder, for the docs' gallery.

    python docs/pictures.py [FOLDER]          # default docs/_static/pictures/

Each picture comes from the command a user runs (render previews of the figure recipes, a
halftone mask's preview, a calibration chip with response cells, a wafer map, a calibration
plot, a cross-section) or, where the command needs a measurement or a long optics run, from the
plotting function on small made-up data of the same shape (compare, response, optics). The
folder is not committed: the pictures are a few MB, and this script makes them again.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from graylitho_cad.cli import main  # noqa: E402

WAFER = """\
wafer:
  diameter: 3 mm
  die: die.yaml
  pitch: [400, 300]
  exclusion: 0.2 mm
"""
DIE = """\
canvas: {size: [380, 280], pixel: 1}
max_depth: 4
shapes:
  - {type: lens_array, at: [190, 140], lens: {diameter: 30, sag: 3}, pitch: [40, 40],
     count: [8, 6]}
"""


def run(*argv) -> None:
    code = main([str(a) for a in argv])
    if code:
        raise SystemExit(f"graylitho {' '.join(map(str, argv))}: exit status {code}")


def commands(out: Path, work: Path) -> None:
    shapes = ROOT / "shapes"
    for recipe in ("fig5-lens-array", "fig3-stairs", "optics-blazed-grating-8-level",
                   "fig6-geometric-mold"):
        run("render", shapes / f"{recipe}.yaml", "-o", work / f"{recipe}.tif", "--preview",
            out / f"preview-{recipe}.png", "--force", "-q")
    run("render", shapes / "fig5-lens-array.yaml", "-o", work / "region.tif", "--preview",
        out / "preview-region.png", "--preview-region", "440,230,520,310", "--force", "-q")
    run("render", shapes / "fig5-lens-array.yaml", "-o", work / "p.tif", "--profile",
        "400,270,560,270", out / "profile-render.png", "--psf", "gaussian 1.5 um", "--force",
        "-q")
    run("render", shapes / "fig3-stairs.yaml", "-o", work / "ht.tif", "--halftone", "dots",
        "--cell", "2um", "--min-feature", "0.25um", "--psf", "gaussian 1 um", "--preview",
        out / "preview-halftone.png", "--force", "-q")
    run("chip", "--machine", "smartprint-uv-x10", "-o", work / "chip.tif", "--count", 12,
        "--size", 60, "--gap", 15, "--response", "64:255", "--preview",
        out / "preview-chip.png", "--force")
    (work / "die.yaml").write_text(DIE)
    (work / "w.yaml").write_text(WAFER)
    run("render", work / "w.yaml", "-o", work / "w.gds", "--preview", out / "wafer-map.png",
        "--force", "-q")
    run("calibrate", ROOT / "graylitho_cad" / "calibrations" / "illustrative-thick-positive.csv",
        "-o", work / "cal.yaml", "--plot", out / "calibration.png", "--force")


def made_up(out: Path) -> None:
    from graylitho_cad.io.optics_plot import render_optics_plot
    from graylitho_cad.io.profile_plot import render_profile_plot, render_response_plot, write_png

    u = np.linspace(0, 100, 401)
    design = np.where((u > 30) & (u < 70), -5.0, 0.0)
    measured = design + 0.08 * np.sin(u / 3)
    write_png(render_profile_plot(u, design, u, measured, measured - design,
                                  predicted=design * 0.95,
                                  title="scan.csv vs mask.tif: shift 0.4 um, RMS 0.057 um"),
              out / "compare.png", force=True)
    d = np.linspace(1, 10, 12)
    write_png(render_response_plot(d, d * 0.93 + 0.1, xlabel="designed height, um",
                                   ylabel="measured height, um", title="sweep response"),
              out / "response.png", force=True)
    z = np.linspace(10, 80, 60)

    def result(shift):
        return SimpleNamespace(
            report={"focal_length_um": 42.0 + shift, "orders": {"-1": 0.05, "0": 0.1,
                                                                "1": 0.8 - shift / 50}},
            axial_z=z, axial_peak=np.exp(-((z - 42 - shift) / 6) ** 2),
            focal_plane=np.outer(np.hanning(16), np.hanning(16)),
            focal_extent=(-4.0, 4.0, -4.0, 4.0))

    write_png(render_optics_plot({"design": result(0.0), "predicted": result(2.0)},
                                 title="lens.yaml: wavelength 0.633 um, n 1.5"),
              out / "optics.png", force=True)


def view_screenshot(out: Path, work: Path) -> bool:
    """A screenshot of the HTML view of the lens-array figure (``graylitho view``) in Debian's
    headless chromium, as the browser tests open it; False (and nothing written) where
    chromium or Playwright is missing."""
    import os
    import shutil

    chromium = os.environ.get("CHROMIUM", "/usr/bin/chromium")
    if not (os.path.isfile(chromium) or shutil.which(chromium)):
        return False
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return False
    page_file = work / "view.html"
    run("view", ROOT / "shapes" / "fig5-lens-array.yaml", "-o", page_file, "--force", "-q")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=chromium, args=["--use-angle=swiftshader",
                                            "--enable-unsafe-swiftshader", "--no-sandbox",
                                            "--disable-gpu", "--disable-background-networking"])
        page = browser.new_page(viewport={"width": 1400, "height": 1100})
        page.goto(page_file.as_uri())
        page.wait_for_function("() => window.graylitho && window.graylitho.ready",
                               timeout=120_000)
        page.screenshot(path=str(out / "view.png"), full_page=True)
        browser.close()
    return True


def main_script() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "_static" / "pictures"
    out.mkdir(parents=True, exist_ok=True)
    (out / "view.png").unlink(missing_ok=True)
    with tempfile.TemporaryDirectory() as work:
        commands(out, Path(work))
        view_screenshot(out, Path(work))
    made_up(out)
    for path in sorted(out.glob("*.png")):
        print(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path)


if __name__ == "__main__":
    main_script()
