"""A PNG of a fitted contrast curve, drawn with Pillow.

Three panels: the measured points (with ±std error bars when given) and the fitted curve; the
residuals; and the inverse curve (gray level against depth) that masks are made with. Text is in
the previews' TrueType font (µm when it has µ, else "um"). The drawing is deterministic: the same
fit gives the same bytes.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

INK = (20, 20, 20)
GRID = (225, 225, 225)
POINT = (31, 119, 180)
FIT = (214, 39, 40)
INVERSE = (44, 160, 44)
WARN = (200, 0, 0)


def _ticks(lo: float, hi: float, n: int = 6) -> list[float]:
    span = hi - lo if hi > lo else 1.0
    raw = span / n
    step = 10 ** math.floor(math.log10(raw))
    for m in (1, 2, 2.5, 5, 10):
        if m * step >= raw:
            step *= m
            break
    first = math.ceil(lo / step - 1e-9) * step
    return [first + k * step for k in range(int((hi - first) / step + 1e-9) + 1)]


def _label(v: float) -> str:
    return f"{v:.6g}" if abs(v) >= 1e-9 else "0"


class _Axes:
    def __init__(self, draw, box, xlim, ylim, *, xlabel, ylabel, title, font):
        self.draw, self.box, self.font = draw, box, font
        self.xlim, self.ylim = xlim, ylim
        x0, y0, x1, y1 = box
        for t in _ticks(*xlim):
            px = self.px(t, ylim[0])[0]
            draw.line([(px, y0), (px, y1)], fill=GRID)
            draw.text((px, y1 + 4), _label(t), fill=INK, font=font, anchor="ma")
        for t in _ticks(*ylim):
            py = self.px(xlim[0], t)[1]
            draw.line([(x0, py), (x1, py)], fill=GRID)
            draw.text((x0 - 4, py), _label(t), fill=INK, font=font, anchor="rm")
        draw.rectangle(box, outline=INK)
        draw.text(((x0 + x1) / 2, y1 + 18), xlabel, fill=INK, font=font, anchor="ma")
        draw.text((x0, y0 - 16), f"{title}   [{ylabel}]", fill=INK, font=font)

    def px(self, x, y):
        x0, y0, x1, y1 = self.box
        fx = (x - self.xlim[0]) / (self.xlim[1] - self.xlim[0])
        fy = (y - self.ylim[0]) / (self.ylim[1] - self.ylim[0])
        return (round(x0 + fx * (x1 - x0), 2), round(y1 - fy * (y1 - y0), 2))

    def line(self, xs, ys, color, width=2):
        pts = [self.px(float(x), float(y)) for x, y in zip(xs, ys)]
        self.draw.line(pts, fill=color, width=width)

    def points(self, xs, ys, color, r=3):
        for x, y in zip(xs, ys):
            cx, cy = self.px(float(x), float(y))
            self.draw.ellipse([cx - r, cy - r, cx + r, cy + r], outline=color, width=2)

    def errorbars(self, xs, ys, es, color):
        for x, y, e in zip(xs, ys, es):
            if e is None:
                continue
            (cx, top), (_, bottom) = self.px(x, y + e), self.px(x, y - e)
            self.draw.line([(cx, top), (cx, bottom)], fill=color)
            self.draw.line([(cx - 3, top), (cx + 3, top)], fill=color)
            self.draw.line([(cx - 3, bottom), (cx + 3, bottom)], fill=color)


def plot_font(size: int = 12):
    """The plots' font (the previews' TrueType one, whose spaces Pillow keeps) and its µm."""
    from .preview import _font, micro

    return _font(size), micro()


def legend(draw, at: tuple[int, int], entries, font) -> None:
    """A legend at ``at`` (top-left): a short line of each drawn colour and its name."""
    x, y = at
    if entries:
        draw.rectangle([x - 6, y - 4, x + 150, y + 16 * len(entries)], fill="white",
                       outline=(200, 200, 200))
    for k, (name, colour) in enumerate(entries):
        draw.line([(x, y + 16 * k + 7), (x + 24, y + 16 * k + 7)], fill=colour, width=3)
        draw.text((x + 30, y + 16 * k), name, fill=INK, font=font)


def render_plot(fit, calibration, *, size: tuple[int, int] = (1100, 760)):
    """The plot of a :class:`~graylitho_cad.exposure.contrast.CurveFit` and its inverse (the
    :class:`~graylitho_cad.exposure.calibration.FittedCalibration` of it) as a Pillow RGB image."""
    from PIL import Image, ImageDraw

    image = Image.new("RGB", size, "white")
    draw = ImageDraw.Draw(image)
    font, um = plot_font()
    pts = fit.points
    gray = np.asarray(pts["gray"], dtype=np.float64)
    depth = np.asarray(pts["depth_um"], dtype=np.float64)
    resid = np.asarray(pts["residual_um"], dtype=np.float64)
    std = pts.get("std_um")
    hi_gray = fit.measured_gray[1]
    curve_g = np.linspace(0, hi_gray, 400)
    curve_d = fit.evaluate(curve_g)
    top = max(float(np.max(depth + (np.nan_to_num(np.asarray(std, dtype=float)) if std else 0))),
              float(np.max(curve_d)), 1e-6) * 1.05
    bottom = min(0.0, float(np.min(depth)) * 1.05)

    cv = fit.cv.get("models", {}).get(fit.model) or {}
    title = (f"{fit.name or 'contrast curve'}: model {fit.model}, reach {fit.reach:.4g} um at "
             f"gray {hi_gray}, residual RMS {fit.residual_rms:.3g} um"
             + (f", CV RMS {cv['rms_um']:.3g} um" if cv else ""))
    draw.text((20, 10), title.replace(" um", f" {um}"), fill=INK, font=font)
    if fit.metadata.get("illustrative"):
        draw.text((20, 26), "ILLUSTRATIVE, NOT MEASURED", fill=WARN, font=font)

    xlim = (0.0, float(hi_gray) * 1.02)
    ax = _Axes(draw, (70, 70, 680, 480), xlim, (bottom, top), xlabel="gray level",
               ylabel=f"depth, {um}", title="measured points and fit", font=font)
    if std:
        ax.errorbars(gray.tolist(), depth.tolist(), std, POINT)
    ax.points(gray, depth, POINT)
    ax.line(curve_g, curve_d, FIT)

    r = max(float(np.max(np.abs(resid))), 1e-6) * 1.2
    ax_r = _Axes(draw, (70, 560, 680, 700), xlim, (-r, r), xlabel="gray level",
                 ylabel=um, title="residuals (measured - fit)", font=font)
    ax_r.line([0, xlim[1]], [0, 0], INK, width=1)
    ax_r.points(gray, resid, POINT)

    cal = calibration
    d = np.linspace(0.0, cal.max_reach, 600)
    g = cal.depth_to_gray(d).astype(np.float64)
    ax_i = _Axes(draw, (770, 70, 1070, 480), (0.0, cal.max_reach * 1.02), (0.0, xlim[1]),
                 xlabel=f"depth, {um}", ylabel="gray", title="inverse: gray for a depth", font=font)
    ax_i.line(d, g, INVERSE)
    text = [f"valid gray {cal.threshold_gray}..{cal.reach_gray}",
            f"depth 0..{cal.max_reach:.4g} {um}"]
    for name, score in sorted(fit.cv.get("models", {}).items()):
        text.append(f"CV {name}: " + ("n/a" if not score else
                                      f"RMS {score['rms_um']:.3g}, max {score['max_um']:.3g} {um}"))
    for i, line in enumerate(text):
        draw.text((770, 540 + 16 * i), line, fill=INK, font=font)
    return image


def write_plot(fit, calibration, path: str | os.PathLike, *, force: bool = False) -> Path:
    """Write the plot of ``fit`` and its ``calibration`` as a PNG, atomically."""
    from .atomic import atomic_path

    image = render_plot(fit, calibration)
    with atomic_path(path, force=force) as tmp:
        image.save(tmp, format="PNG", optimize=False)
    return Path(path)
