"""A PNG of an optics report, drawn with Pillow from plain arrays: the focal-plane intensity,
the axial profile (intensity on the line through the focus against z) and the diffraction
orders, for the design and, when given, the predicted relief. Deterministic; labels say "um"
(Pillow's default font has no µ)."""

from __future__ import annotations

import numpy as np

from .calibration_plot import INK, _Axes
from .profile_plot import DESIGN, PREDICTED, _limits

PANEL = 340


def render_optics_plot(results: dict, *, title: str = ""):
    """``results`` maps "design" (and "predicted") to objects with ``report``, ``axial_z``,
    ``axial_peak``, ``focal_plane`` and ``focal_extent``; returns a Pillow RGB image."""
    from PIL import Image, ImageDraw, ImageFont

    names = list(results)
    width = 60 + PANEL * (len(names) + 2) + 40 * (len(names) + 2)
    image = Image.new("RGB", (width, PANEL + 120), "white")
    draw = ImageDraw.Draw(image)
    font = ImageFont.load_default()
    draw.text((20, 10), title, fill=INK, font=font)
    x = 60
    for name in names:
        result = results[name]
        draw.text((x, 40), f"{name}: focal-plane intensity", fill=INK, font=font)
        if result.focal_plane is not None:
            plane = result.focal_plane / max(float(result.focal_plane.max()), 1e-300)
            gray = (255 * np.sqrt(plane)).clip(0, 255).astype(np.uint8)
            tile = Image.fromarray(gray, "L").resize((PANEL, PANEL), Image.NEAREST)
            image.paste(tile.convert("RGB"), (x, 60))
            x0, x1, y0, y1 = result.focal_extent
            draw.text((x, 65 + PANEL), f"x {x0:.4g}..{x1:.4g} um, y {y0:.4g}..{y1:.4g} um",
                      fill=INK, font=font)
        else:
            draw.text((x, 80), "no focus in the z range", fill=INK, font=font)
        x += PANEL + 40
    colours = {"design": DESIGN, "predicted": PREDICTED}
    zs = [results[n].axial_z for n in names]
    ax = _Axes(draw, (x + 40, 60, x + PANEL, PANEL + 40), _limits(*zs, pad=0.0),
               _limits(*[results[n].axial_peak for n in names], 0.0),
               xlabel="z, um", ylabel="axial intensity", title="axial: design (gray), "
               "predicted (green)", font=font)
    for n in names:
        ax.line(results[n].axial_z, results[n].axial_peak, colours.get(n, INK))
    x += PANEL + 40
    ax = _Axes(draw, (x + 40, 60, x + PANEL, PANEL + 40), (-2.6, 2.6), (0.0, 1.05),
               xlabel="order", ylabel="power fraction", title="diffraction orders", font=font)
    for k, n in enumerate(names):
        orders = results[n].report.get("orders") or {}
        for key, value in orders.items():
            if value is None:
                continue
            m = int(key) + (k - (len(names) - 1) / 2) * 0.3
            ax.line([m, m], [0.0, value], colours.get(n, INK), width=6)
    return image
