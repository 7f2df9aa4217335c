"""A PNG preview of a mask for people: the image, a scale bar in µm and a gray bar in depth."""

from __future__ import annotations

import io as _io
import math
import os
from pathlib import Path

import numpy as np

from .atomic import write_bytes

MAX_WIDTH = 1920


def nice_length(target: float) -> float:
    """The 1-2-5 number nearest below ``target``: 100, 200, 500, ..."""
    exponent = math.floor(math.log10(target))
    for mantissa in (5, 2, 1):
        if mantissa * 10 ** exponent <= target:
            return mantissa * 10 ** exponent
    return 10 ** exponent


def render_preview(gray: np.ndarray, *, pixel: float, g_max: int,
                   level_table: tuple[np.ndarray, np.ndarray], title: str = "") -> bytes:
    """PNG bytes: the mask (8-bit view), a scale bar and a bar from gray 0 to g_max labelled in
    developed depth (µm), both below the image.

    ``level_table`` is the calibration's achievable (gray, depth) pairs; the bar is labelled at
    gray 0, at the level nearest half the reach and at the deepest level.
    """
    from PIL import Image, ImageDraw, ImageFont

    view = gray.astype(np.float64) * (255.0 / g_max) if g_max != 255 else gray
    image = Image.fromarray(np.asarray(np.rint(view), np.uint8), mode="L")
    scale = 1.0
    if image.width > MAX_WIDTH:
        scale = MAX_WIDTH / image.width
        image = image.resize((MAX_WIDTH, max(1, round(image.height * scale))),
                             Image.Resampling.BOX)
    font = ImageFont.load_default()
    band = 64
    width = max(image.width, 480)
    canvas = Image.new("L", (width, image.height + band), 40)
    canvas.paste(image, (0, 0))
    draw = ImageDraw.Draw(canvas)
    y = image.height + 10
    # Scale bar: about a fifth of the image width, rounded to 1-2-5 µm.
    um_per_px = pixel / scale
    bar_um = nice_length(image.width * um_per_px / 5)
    bar_px = round(bar_um / um_per_px)
    draw.rectangle([10, y, 10 + bar_px, y + 6], fill=255)
    draw.text((10, y + 12), f"{bar_um:g} um", fill=255, font=font)
    # Gray bar with depth labels.
    x0, bar_w = width - 266, 256
    ramp = np.tile(np.linspace(0, 255, bar_w).astype(np.uint8), (12, 1))
    canvas.paste(Image.fromarray(ramp, mode="L"), (x0, y))
    levels, depths = (np.asarray(a) for a in level_table)
    middle = int(np.argmin(np.abs(depths - depths[-1] / 2)))
    for level, depth in ((levels[0], depths[0]), (levels[middle], depths[middle]),
                         (levels[-1], depths[-1])):
        x = x0 + round(int(level) / g_max * (bar_w - 1))
        draw.line([x, y + 12, x, y + 16], fill=255)
        draw.text((max(0, min(x - 15, width - 60)), y + 18), f"{depth:.3g} um", fill=255,
                  font=font)
    draw.text((x0 - 150, y), "depth by gray:", fill=255, font=font)
    if title:
        draw.text((10, y + 30), title, fill=200, font=font)
    buffer = _io.BytesIO()
    canvas.save(buffer, format="PNG", optimize=False)
    return buffer.getvalue()


def write_preview(path: str | os.PathLike, gray: np.ndarray, *, force: bool = False,
                  **options) -> Path:
    """Write :func:`render_preview` to ``path`` atomically."""
    return write_bytes(path, render_preview(gray, **options), force=force)
