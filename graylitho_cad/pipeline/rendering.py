"""What a render produced: the levels, the maps kept, the prediction, and how to show them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..design.recipe import Recipe
from ..exposure.calibration.calibrations import Calibration
from ..geometry.scene import Scene


@dataclass
class Rendering:
    """Everything a render produced, on the canvas grid (row 0 at the top, before ``mirror``)."""

    recipe: Recipe
    scene: Scene
    calibration: Calibration
    heights: np.ndarray | None  # None when not kept (see render's ``keep``)
    depth: np.ndarray | None
    gray: np.ndarray
    warnings: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    #: What the forward model predicts of the written levels (see :func:`predict`).
    prediction: dict = field(default_factory=dict)
    #: The predicted depth map, µm (with blur when a PSF is known), when kept.
    predicted: np.ndarray | None = None
    #: How proximity correction changed the mask, when asked for.
    correction: dict | None = None

    def preview_png(self) -> bytes:
        """The PNG preview of the written mask: the design depth (or, after a correction, its
        predicted depth) from 0 to ``max_depth``, µm axes, the calibration's name."""
        from ..io.preview import render_preview

        recipe, calibration = self.recipe, self.calibration
        corrected = self.correction is not None and self.predicted is not None
        return render_preview(
            self.gray, pixel=recipe.canvas.pixel, g_max=calibration.g_max,
            level_table=calibration.level_table(),
            depth=self.predicted if corrected else self.depth,
            calibration=calibration.describe(), max_depth=recipe.max_depth,
            reach=calibration.max_reach,
            quantity="predicted depth of the corrected mask" if corrected else "developed depth")

    def facts(self) -> list[tuple[str, str]]:
        """What a person wants to know of this rendering, as (name, value) lines."""
        recipe, calibration = self.recipe, self.calibration
        describe = calibration.describe()
        kind = "not measured" if describe.get("kind") == "linear" else (
            "ILLUSTRATIVE, not measured" if describe.get("illustrative") else "measured")
        rows, cols = self.gray.shape
        out = [("recipe", recipe.source.name if recipe.source else "(in memory)"),
               ("canvas", f"{recipe.canvas.width:g} x {recipe.canvas.height:g} µm, {cols} x "
                          f"{rows} px at {recipe.canvas.pixel:g} µm"),
               ("polarity", recipe.polarity), ("max_depth", f"{recipe.max_depth:g} µm"),
               ("calibration", f"{describe.get('name', describe.get('kind'))} ({kind})"),
               ("levels used", f"{len(np.unique(self.gray))} (gray {int(self.gray.min())}.."
                               f"{int(self.gray.max())})")]
        for key, what in (("without_blur", "predicted error as written"),
                          ("with_blur", "predicted error with psf")):
            stats = (self.prediction or {}).get(key)
            if stats:
                out.append((what, f"RMS {stats['rms_um']:.3g} µm, max "
                                  f"{stats['max_abs_um']:.3g} µm"))
        if self.correction:
            out.append(("correction", f"RMS {self.correction['before']['rms_um']:.3g} -> "
                                      f"{self.correction['after']['rms_um']:.3g} µm"))
        out += [("warning", w) for w in self.warnings]
        return out

    def _repr_png_(self) -> bytes:
        return self.preview_png()

    def _repr_html_(self) -> str:
        import base64
        import html

        rows = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
                       f"<td style='text-align:left'>{html.escape(v)}</td></tr>"
                       for k, v in self.facts())
        image = base64.b64encode(self.preview_png()).decode("ascii")
        return (f"<div><table>{rows}</table><img style='max-width:100%' "
                f"src='data:image/png;base64,{image}' alt='preview'></div>")

    def __repr__(self) -> str:
        rows, cols = self.gray.shape
        name = self.recipe.source.name if self.recipe.source else "recipe"
        return (f"<Rendering of {name}: {cols} x {rows} px at {self.recipe.canvas.pixel:g} µm, "
                f"{self.recipe.polarity}, gray {int(self.gray.min())}..{int(self.gray.max())}>")
