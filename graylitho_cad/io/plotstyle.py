"""The one style of the report plots (calibration, recalibration, profiles, responses, optics),
drawn with matplotlib: lengths in µm on both axes, a legend for every drawn series, colour bars
titled with what they show, and nothing overlapping or cut (constrained layout, text kept inside
the figure).

matplotlib is imported here, inside the functions, with its Agg backend and no pyplot: a command
that draws no plot never pays for it, and nothing global is changed. PNGs carry no software tag
or date, so the same data give the same bytes.
"""

from __future__ import annotations

import io as _io
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

#: The style's colours: design, predicted, measured, fit, residual, old curve, reach.
DESIGN, PREDICTED, MEASURED = "#777777", "#2ca02c", "#1f77b4"
FIT, RESIDUAL, OLD, REACH = "#d62728", "#d62728", "#ff7f0e", "#9467bd"
#: Dots per inch of the PNGs.
DPI = 110

STYLE: dict[RcKeyType, Any] = {
    "font.family": "DejaVu Sans",
    "font.size": 9.5,
    "axes.titlesize": 10,
    "axes.labelsize": 9.5,
    "legend.fontsize": 8.5,
    "axes.grid": True,
    "grid.color": "#e4e4e4",
    "grid.linewidth": 0.7,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "figure.facecolor": "white",
    "savefig.facecolor": "white",
    "svg.hashsalt": "graylitho",
}


def figure(width: float, height: float, *, title: str = ""):
    """A new matplotlib Figure (inches; constrained layout, the style's fonts) on an Agg
    canvas, with ``title`` above its panels (wrapped to the width)."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    with matplotlib.rc_context(STYLE):
        fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)  # the Agg canvas, whatever matplotlib's default backend
    if title:
        fig.suptitle(wrap(title, width * 11), fontsize=10)
    return fig


def axes(fig, *args, **kwargs):
    """``fig.add_subplot`` in the style."""
    import matplotlib

    with matplotlib.rc_context(STYLE):
        return fig.add_subplot(*args, **kwargs)


def wrap(text: str, characters: float) -> str:
    """``text`` broken at spaces into lines of about ``characters`` characters."""
    import textwrap

    return "\n".join(textwrap.wrap(text, max(20, int(characters)))) if text else text


def um(text: str) -> str:
    """A label with its unit: "um" written as "µm"."""
    return text.replace(" um", " µm").replace("(um)", "(µm)").replace("um)", "µm)")


def colour_bar(fig, mappable, ax, label: str):
    """A colour bar beside ``ax`` titled ``label``."""
    bar = fig.colorbar(mappable, ax=ax, shrink=0.9)
    bar.set_label(label)
    return bar


def note(ax, text: str) -> None:
    """A remark in the panel (e.g. "no focus in the z range"), centred, in gray."""
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center",
            color="#555555", wrap=True)


def png_bytes(fig) -> bytes:
    """The figure as PNG bytes, without metadata that would change between runs."""
    import matplotlib

    buffer = _io.BytesIO()
    with matplotlib.rc_context(STYLE):
        fig.savefig(buffer, format="png", dpi=DPI, metadata={"Software": None})
    return buffer.getvalue()


def write_figure(fig, path: str | os.PathLike, *, force: bool = False) -> Path:
    """Save ``fig`` as a PNG at ``path``, atomically."""
    from .atomic import write_bytes

    return write_bytes(path, png_bytes(fig), force=force)
