"""A PNG of a fitted contrast curve, in the report plots' style (:mod:`.plotstyle`).

Three panels: the points (with ±std error bars when given) and the fitted curve, with the
levels below the threshold (where only the dark loss, if any, is removed: the plateau) shaded
and the reach marked; the residuals; and the inverse curve (gray level against depth) that masks
are made with. A recalibration's plot also draws the old curve beside the new one, and names its
points for what they are: the scans' measured means, the base's kept points, or the old curve
rescaled by a dose scale. The same fit gives the same bytes.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import plotstyle as style


def point_kinds(fit) -> list[tuple[str, np.ndarray]]:
    """The fit's points split by where they come from: (legend name, mask of the points)."""
    gray = np.asarray(fit.points["gray"], dtype=np.float64)
    meta = fit.metadata or {}
    refitted = meta.get("refitted") or {}
    if "dose_scale" in refitted:
        k = refitted["dose_scale"]
        return [(f"old curve at k x gray (dose scale k = {k:.4g} from the scans)",
                 np.ones(gray.size, bool))]
    if "recalibrated_from" in meta and "gray" in refitted:
        lo, hi = refitted["gray"]
        scanned = (gray >= lo) & (gray <= hi)
        kinds = [("measured (mean of the scans at each level)", scanned)]
        if (~scanned).any():
            kinds.append(("kept from the base calibration", ~scanned))
        return kinds
    return [("measured points", np.ones(gray.size, bool))]


def render_plot(fit, calibration, *, old=None, size: tuple[float, float] = (11.0, 7.6)):
    """The plot of a :class:`~graylitho_cad.exposure.calibration.contrast.CurveFit` and its inverse
    (the
    :class:`~graylitho_cad.exposure.calibration.calibrations.FittedCalibration` of it) as a
    matplotlib
    Figure; ``old`` is an earlier curve ``(name, gray, depth)`` drawn beside the new one."""
    pts = fit.points
    gray = np.asarray(pts["gray"], dtype=np.float64)
    depth = np.asarray(pts["depth_um"], dtype=np.float64)
    resid = np.asarray(pts["residual_um"], dtype=np.float64)
    std = pts.get("std_um")
    std = None if std is None else np.asarray(std, dtype=np.float64)
    hi_gray = fit.measured_gray[1]
    curve_g = np.linspace(0, hi_gray, 400)
    curve_d = fit.evaluate(curve_g)
    cv = fit.cv.get("models", {}).get(fit.model) or {}
    title = (f"{fit.name or 'contrast curve'}: model {fit.model}, reach {fit.reach:.4g} µm at "
             f"gray {hi_gray}, residual RMS {fit.residual_rms:.3g} µm"
             + (f", CV RMS {cv['rms_um']:.3g} µm" if cv else "")
             + (" - ILLUSTRATIVE, NOT MEASURED" if fit.metadata.get("illustrative") else ""))
    fig = style.figure(*size, title=title)
    grid = fig.add_gridspec(2, 2, height_ratios=(2.6, 1), width_ratios=(1.9, 1))
    ax = style.axes(fig, grid[0, 0])
    threshold = calibration.threshold_gray
    loss = (fit.metadata or {}).get("dark_loss_um")
    if threshold and threshold > 0:
        ax.axvspan(0, threshold, color="#eeeeee", zorder=0,
                   label=f"below threshold (gray < {threshold}): plateau, no depth"
                   + (f" beyond the dark loss {loss:.3g} µm" if loss else ""))
    for (name, mask), marker in zip(point_kinds(fit), ("o", "s")):
        if std is not None and np.isfinite(std[mask]).any():
            ax.errorbar(gray[mask], depth[mask], yerr=np.nan_to_num(std[mask]), fmt=marker,
                        ms=4, mfc="none", color=style.MEASURED if marker == "o" else style.OLD,
                        capsize=2, lw=1, label=f"{name} ± std")
        else:
            ax.plot(gray[mask], depth[mask], marker, ms=4, mfc="none",
                    color=style.MEASURED if marker == "o" else style.OLD, label=name)
    ax.plot(curve_g, curve_d, color=style.FIT, lw=1.6, label=f"fit ({fit.model})")
    if old is not None:
        name, old_g, old_d = old
        ax.plot(old_g, old_d, color=style.OLD, lw=1.3, ls="--", label=f"old curve: {name}")
    ax.axhline(calibration.max_reach, color=style.REACH, lw=0.9, ls=":",
               label=f"reach {calibration.max_reach:.4g} µm (gray {calibration.reach_gray})")
    ax.set_xlim(0, hi_gray * 1.02)
    ax.set_xlabel("gray level")
    ax.set_ylabel("depth (µm)")
    ax.set_title("points and fit")
    ax.legend(loc="lower right")

    ax_r = style.axes(fig, grid[1, 0], sharex=ax)
    ax_r.axhline(0, color="#333333", lw=0.8)
    ax_r.plot(gray, resid, "o", ms=3.5, mfc="none", color=style.MEASURED,
              label="measured - fit")
    r = max(float(np.max(np.abs(resid))) if resid.size else 0.0, 1e-6) * 1.25
    ax_r.set_ylim(-r, r)
    ax_r.set_xlabel("gray level")
    ax_r.set_ylabel("residual (µm)")
    ax_r.legend(loc="upper right")

    ax_i = style.axes(fig, grid[0, 1])
    d = np.linspace(0.0, calibration.max_reach, 600)
    g = calibration.depth_to_gray(d).astype(np.float64)
    ax_i.plot(d, g, color=style.PREDICTED, lw=1.4, label="gray level a mask uses")
    ax_i.set_xlabel("depth (µm)")
    ax_i.set_ylabel("gray level")
    ax_i.set_title("inverse: gray for a depth")
    ax_i.legend(loc="upper left")

    ax_t = style.axes(fig, grid[1, 1])
    ax_t.axis("off")
    lines = [f"valid gray {calibration.threshold_gray}..{calibration.reach_gray}",
             f"depth 0..{calibration.max_reach:.4g} µm"]
    if loss:
        lines.append(f"dark loss {loss:.3g} µm (removed at gray 0; depths from that surface)")
    for model, score in sorted(fit.cv.get("models", {}).items()):
        lines.append(f"CV {model}: " + ("n/a" if not score else
                                        f"RMS {score['rms_um']:.3g}, max {score['max_um']:.3g} µm"))
    ax_t.text(0.0, 1.0, "\n".join(lines), va="top", ha="left", transform=ax_t.transAxes,
              fontsize=8.5)
    return fig


def write_plot(fit, calibration, path: str | os.PathLike, *, force: bool = False,
               old=None) -> Path:
    """Write the plot of ``fit`` and its ``calibration`` (and the ``old`` curve) as a PNG,
    atomically."""
    return style.write_figure(render_plot(fit, calibration, old=old), path, force=force)
