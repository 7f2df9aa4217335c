"""Page size, load time and screenshots of ``graylitho view`` in headless chromium.

    python benchmarks/bench_view.py [RECIPE.yaml ...] [-o FOLDER] [--repeat 3] [--psf PSF]

For each recipe (default shapes/fig3-sinusoid.yaml): writes FOLDER/STEM.html, opens it from the
file --repeat times in Debian's chromium (Playwright, software WebGL) and prints the page size
and the median seconds from navigation to the page being drawn (and its stages: decoding the
maps, setting up, drawing the 2-D map and the 3-D relief); then writes a screenshot of each
view: STEM-design.png, -mask.png, -predicted.png, -error.png (the 2-D maps), -relief.png (3-D),
-profile.png (a line across the middle) and -page.png (the whole page).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox",
        "--disable-gpu", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--no-first-run"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recipes", nargs="*", default=[str(ROOT / "shapes/fig3-sinusoid.yaml")])
    parser.add_argument("-o", "--output", default="view-screenshots", help="folder")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--psf", default="gaussian 1.5 um")
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    print(f"{'page':32s} {'MB':>6s} {'write s':>8s} {'load s':>7s}")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=args.chromium, args=ARGS)
        for recipe in args.recipes:
            stem = Path(recipe).stem
            page_path = out / f"{stem}.html"
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "graylitho_cad.cli", "view", recipe, "-o",
                            str(page_path), "--psf", args.psf, "--force", "-q"], check=True)
            written = time.perf_counter() - start
            loads, stages = [], []
            for _ in range(args.repeat):
                page = browser.new_page(viewport={"width": 1400, "height": 1200})
                start = time.perf_counter()
                page.goto(page_path.as_uri())
                page.wait_for_function("() => window.graylitho && window.graylitho.ready",
                                       timeout=120_000)
                loads.append(time.perf_counter() - start)
                stages.append(page.evaluate("() => graylitho.timings"))
                page.close()
            size = page_path.stat().st_size / 1e6
            parts = "  ".join(f"{k[:-3]} {statistics.median(s[k] for s in stages) / 1e3:.2f}"
                              for k in stages[0])
            print(f"{page_path.name:32s} {size:6.2f} {written:8.2f} "
                  f"{statistics.median(loads):7.2f}   ({parts} s)")
            page = browser.new_page(viewport={"width": 1400, "height": 1200})
            page.goto(page_path.as_uri())
            page.wait_for_function("() => window.graylitho && window.graylitho.ready")
            for name, shown in (("design", "design"), ("mask", "gray"),
                                ("predicted", "predicted"), ("error", "error")):
                page.evaluate(f"() => graylitho.show('{shown}')")
                page.locator("#panel-map").screenshot(path=str(out / f"{stem}-{name}.png"))
            page.evaluate("() => graylitho.show('design')")
            page.locator("#panel-relief").screenshot(path=str(out / f"{stem}-relief.png"))
            page.evaluate("() => { const d = graylitho.data; "
                          "graylitho.drawLine(0.1 * d.width, d.height / 2, 0.9 * d.width, "
                          "d.height / 2); }")
            page.locator("#panel-profile").screenshot(path=str(out / f"{stem}-profile.png"))
            page.screenshot(path=str(out / f"{stem}-page.png"), full_page=True)
            page.close()
        browser.close()
    print(f"screenshots in {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
