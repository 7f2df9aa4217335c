"""A PNG of an optics report, in the report plots' style (:mod:`.plotstyle`): the focal-plane
intensity of each relief that focuses (µm on both axes, a colour bar), the axial profile (peak
intensity against z) and the diffraction orders when the report has any. Panels with nothing to
show are left out, not drawn empty; a relief without a focus is said so in the axial panel."""

from __future__ import annotations

import numpy as np

from . import plotstyle as style

COLOURS = {"design": style.DESIGN, "predicted": style.PREDICTED}


def render_optics_plot(results: dict, *, title: str = ""):
    """``results`` maps "design" (and "predicted") to objects with ``report``, ``axial_z``,
    ``axial_peak``, ``focal_plane`` and ``focal_extent``; returns a matplotlib Figure."""
    names = list(results)
    focused = [n for n in names if results[n].focal_plane is not None]
    orders = {n: {int(k): v for k, v in (results[n].report.get("orders") or {}).items()
                  if v is not None} for n in names}
    with_orders = any(orders.values())
    panels = len(focused) + 1 + int(with_orders)
    fig = style.figure(3.9 * panels + 0.6, 4.2, title=style.um(title))
    k = 1
    for name in focused:
        result = results[name]
        ax = style.axes(fig, 1, panels, k)
        k += 1
        plane = result.focal_plane / max(float(result.focal_plane.max()), 1e-300)
        x0, x1, y0, y1 = result.focal_extent
        image = ax.imshow(plane, extent=(x0, x1, y0, y1), origin="upper", cmap="magma",
                          vmin=0.0, vmax=1.0, interpolation="nearest")
        ax.set_xlabel("x (µm)")
        ax.set_ylabel("y (µm)")
        ax.set_title(f"{name}: focal-plane intensity")
        ax.grid(False)
        style.colour_bar(fig, image, ax, "intensity / peak")
    ax = style.axes(fig, 1, panels, k)
    k += 1
    for name in names:
        result = results[name]
        label = name if result.focal_plane is not None else f"{name} (no focus in the z range)"
        ax.plot(result.axial_z, result.axial_peak, color=COLOURS.get(name, "#333333"), lw=1.4,
                label=label)
        focus = result.report.get("focal_length_um")
        if focus is not None:
            ax.axvline(focus, color=COLOURS.get(name, "#333333"), lw=0.8, ls=":")
    ax.set_xlabel("z (µm)")
    ax.set_ylabel("peak intensity (relative)")
    ax.set_title("axial profile")
    ax.legend(loc="best")
    if with_orders:
        ax = style.axes(fig, 1, panels, k)
        width = 0.8 / len(names)
        for j, name in enumerate(names):
            keys = sorted(orders[name])
            if not keys:
                continue
            offset = (j - (len(names) - 1) / 2) * width
            ax.bar(np.array(keys) + offset, [orders[name][m] for m in keys], width=width,
                   color=COLOURS.get(name, "#333333"), label=name)
        ax.set_xticks(sorted({m for n in names for m in orders[n]}))
        ax.set_xlabel("diffraction order")
        ax.set_ylabel("power fraction")
        ax.set_ylim(0, 1.05)
        ax.set_title("diffraction orders")
        ax.legend(loc="upper right")
    return fig
