"""PNGs of measurements, in the report plots' style (:mod:`.plotstyle`): a scan against its
design (profiles and residuals), and a sweep's or chip's response (measured against designed).
Legends name only the series drawn; lengths are in µm on both axes. The same arrays give the
same bytes.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import plotstyle as style
from .plotstyle import DESIGN, MEASURED, PREDICTED, RESIDUAL

__all__ = ["DESIGN", "MEASURED", "PREDICTED", "RESIDUAL", "render_profile_plot",
           "render_response_plot", "write_png"]


def _thin(x, y, n: int = 4000):
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size > n:
        k = np.linspace(0, x.size - 1, n).round().astype(np.int64)
        x, y = x[k], y[k]
    return x, y


def render_profile_plot(u, design, measured_u, measured, residual, *, predicted=None,
                        title: str = "", size: tuple[float, float] = (10.0, 6.4)):
    """Design (and predicted) surface, the levelled measured profile and its residuals against
    distance along the line (all µm) as a matplotlib Figure."""
    fig = style.figure(*size, title=style.um(title))
    ax, ax_r = (style.axes(fig, 2, 1, k) for k in (1, 2))
    ax.plot(*_thin(u, design), color=DESIGN, lw=1.6, label="design")
    if predicted is not None:
        ax.plot(*_thin(u, predicted), color=PREDICTED, lw=1.4, label="predicted")
    ax.plot(*_thin(measured_u, measured), color=MEASURED, lw=0.9, label="measured (levelled)")
    ax.set_xlabel("distance along the line (µm)")
    ax.set_ylabel("height (µm)")
    ax.set_title("profiles")
    ax.legend(loc="best")
    ax_r.axhline(0, color="#333333", lw=0.8)
    ax_r.plot(*_thin(measured_u, residual), color=RESIDUAL, lw=0.9,
              label="measured − expected depth (too deep is +)")
    finite = np.asarray(residual, dtype=np.float64)
    finite = finite[np.isfinite(finite)]
    r = max(float(np.max(np.abs(finite))) if finite.size else 0.0, 1e-6) * 1.15
    ax_r.set_ylim(-r, r)
    ax_r.set_xlim(ax.get_xlim())
    ax_r.set_xlabel("distance along the line (µm)")
    ax_r.set_ylabel("depth error (µm)")
    ax_r.legend(loc="upper right")
    return fig


def render_response_plot(designed, measured, *, xlabel: str, ylabel: str, title: str = "",
                         identity: bool = True, curve=None, curve_label: str = "fit",
                         size: tuple[float, float] = (7.4, 6.0)):
    """Measured values against designed ones (points), the line y = x and an optional curve
    ``(x, y)`` as a matplotlib Figure."""
    fig = style.figure(*size, title=style.um(title))
    ax = style.axes(fig, 1, 1, 1)
    d = np.asarray(designed, dtype=np.float64)
    m = np.asarray(measured, dtype=np.float64)
    ok = np.isfinite(d) & np.isfinite(m)
    if identity and ok.any():
        lo = min(0.0, float(d[ok].min()), float(m[ok].min()))
        hi = max(float(d[ok].max()), float(m[ok].max()))
        ax.plot([lo, hi], [lo, hi], color=DESIGN, lw=1, label="designed = measured")
    if curve is not None:
        ax.plot(*_thin(*curve), color=PREDICTED, lw=1.4, label=curve_label)
    if ok.any():
        ax.plot(d[ok], m[ok], "o", ms=4.5, mfc="none", color=MEASURED, label="measured")
    else:
        style.note(ax, "no measured value")
    ax.set_xlabel(style.um(_unit_in_brackets(xlabel)))
    ax.set_ylabel(style.um(_unit_in_brackets(ylabel)))
    ax.legend(loc="upper left")
    return fig


def _unit_in_brackets(label: str) -> str:
    """"depth, um" as "depth (um)"."""
    if ", " in label:
        name, unit = label.rsplit(", ", 1)
        return f"{name} ({unit})"
    return label


def write_png(fig, path: str | os.PathLike, *, force: bool = False) -> Path:
    """Save a figure of this module (or of :mod:`.optics_plot`) as a PNG, atomically."""
    return style.write_figure(fig, path, force=force)
