"""PNGs of measurements, drawn with Pillow from plain arrays: a scan against its design (profiles
and residuals), and a sweep's or chip's response (measured against designed). Deterministic: the
same arrays give the same bytes. Text is drawn in the previews' TrueType font (DejaVu Sans),
whose spaces Pillow keeps; legends name only the curves drawn.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .calibration_plot import INK, _Axes, legend, plot_font

DESIGN = (120, 120, 120)
PREDICTED = (44, 160, 44)
MEASURED = (31, 119, 180)
RESIDUAL = (214, 39, 40)


def _limits(*arrays, pad: float = 0.05) -> tuple[float, float]:
    values = np.concatenate([np.asarray(a, dtype=np.float64).ravel() for a in arrays
                             if a is not None and np.size(a)])
    values = values[np.isfinite(values)]
    if values.size == 0:
        return (-1.0, 1.0)
    lo, hi = float(values.min()), float(values.max())
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    return lo - pad * span, hi + pad * span


def _thin(x, y, n: int = 4000):
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size > n:
        k = np.linspace(0, x.size - 1, n).round().astype(np.int64)
        x, y = x[k], y[k]
    return x, y


def render_profile_plot(u, design, measured_u, measured, residual, *, predicted=None,
                        title: str = "", size: tuple[int, int] = (1100, 700)):
    """Design (and predicted) surface, the levelled measured profile and its residuals against
    distance along the line (all µm) as a Pillow RGB image."""
    from PIL import Image, ImageDraw

    image = Image.new("RGB", size, "white")
    draw = ImageDraw.Draw(image)
    font, um = plot_font()
    draw.text((20, 10), title.replace(" um", f" {um}"), fill=INK, font=font)
    xlim = _limits(u, measured_u, pad=0.0)
    ax = _Axes(draw, (80, 60, size[0] - 30, 420), xlim, _limits(design, predicted, measured),
               xlabel=f"distance along the line, {um}", ylabel=f"height, {um}",
               title="profiles", font=font)
    ax.line(*_thin(u, design), DESIGN)
    drawn = [("design", DESIGN)]
    if predicted is not None:
        ax.line(*_thin(u, predicted), PREDICTED)
        drawn.append(("predicted", PREDICTED))
    ax.line(*_thin(measured_u, measured), MEASURED, width=1)
    drawn.append(("measured", MEASURED))
    legend(draw, (size[0] - 190, 68), drawn, font)
    r = max(float(np.nanmax(np.abs(residual))) if np.any(np.isfinite(residual)) else 0.0,
            1e-6) * 1.1
    ax_r = _Axes(draw, (80, 500, size[0] - 30, size[1] - 50), xlim, (-r, r),
                 xlabel=f"distance along the line, {um}", ylabel=um,
                 title="depth error (measured - expected; too deep is +)", font=font)
    ax_r.line([xlim[0], xlim[1]], [0, 0], INK, width=1)
    ax_r.line(*_thin(measured_u, residual), RESIDUAL, width=1)
    return image


def render_response_plot(designed, measured, *, xlabel: str, ylabel: str, title: str = "",
                         identity: bool = True, curve=None, size: tuple[int, int] = (800, 640)):
    """Measured values against designed ones (points), the line y = x and an optional curve
    ``(x, y)`` as a Pillow RGB image."""
    from PIL import Image, ImageDraw

    image = Image.new("RGB", size, "white")
    draw = ImageDraw.Draw(image)
    font, um = plot_font()
    draw.text((20, 10), title.replace(" um", f" {um}"), fill=INK, font=font)
    xlabel, ylabel = (label.replace("um", um) for label in (xlabel, ylabel))
    d = np.asarray(designed, dtype=np.float64)
    m = np.asarray(measured, dtype=np.float64)
    xlim = _limits(d, [0.0])
    ylim = _limits(m, d if identity else None, curve[1] if curve is not None else None, [0.0])
    ax = _Axes(draw, (80, 60, size[0] - 30, size[1] - 60), xlim, ylim, xlabel=xlabel,
               ylabel=ylabel, title="", font=font)
    drawn = []
    if identity:
        lo, hi = max(xlim[0], ylim[0]), min(xlim[1], ylim[1])
        if hi > lo:
            ax.line([lo, hi], [lo, hi], DESIGN, width=1)
            drawn.append(("designed = measured", DESIGN))
    if curve is not None:
        ax.line(*_thin(*curve), PREDICTED)
        drawn.append(("fit", PREDICTED))
    ok = np.isfinite(d) & np.isfinite(m)
    ax.points(d[ok], m[ok], MEASURED)
    if ok.any():
        drawn.append(("measured", MEASURED))
    legend(draw, (size[0] - 190, 68), drawn, font)
    return image


def write_png(image, path: str | os.PathLike, *, force: bool = False) -> Path:
    """Save a Pillow image as PNG, atomically."""
    from .atomic import atomic_path

    with atomic_path(path, force=force) as tmp:
        image.save(tmp, format="PNG", optimize=False)
    return Path(path)
