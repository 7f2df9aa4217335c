"""What a render produced: the levels, the maps kept, the prediction, and how to show them."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..design.recipe import Recipe
from ..exposure.calibration.calibrations import Calibration
from ..geometry.scene import Scene
from .results import CorrectionReport, Prediction

if TYPE_CHECKING:
    from ..io.gds import WriterRules
    from .results import Sidecar

#: A map of gray levels, rows x columns (uint8; uint16 past 255 levels).
Levels = np.ndarray[tuple[int, int], np.dtype[np.uint8 | np.uint16]]
#: A map of heights or depths, rows x columns, µm.
Map = np.ndarray[tuple[int, int], np.dtype[np.float64]]


@dataclass
class Rendering:
    """Everything a render produced.

    The maps are on the canvas grid, in design orientation: row 0 at the top (largest y),
    column 0 at the left, *before* the recipe's ``mirror``. :attr:`mask` is the image as
    written, mirror applied.

    Attributes
    ----------
    recipe : Recipe
    scene : Scene
    calibration : Calibration
        The calibration the levels were chosen with.
    heights : ndarray of float or None
        The rasterized height map, µm (None when not kept, see :func:`render`'s ``keep``).
    depth : ndarray of float or None
        The design depth to develop, µm (None when not kept).
    gray : ndarray of uint8 (uint16 past 255 levels)
        The gray levels on the canvas grid, before ``mirror``.
    warnings : list of str
        What the render found worth saying (also sent through :mod:`warnings`).
    timings : dict of str to float
        Seconds each stage took.
    prediction : Prediction or None
        What the forward model predicts of the written levels.
    predicted : ndarray of float or None
        The predicted depth map, µm (with blur when a PSF is known), when kept.
    correction : CorrectionReport or None
        How proximity correction changed the levels, when it ran.
    """

    recipe: Recipe
    scene: Scene
    calibration: Calibration
    heights: Map | None
    depth: Map | None
    gray: Levels
    warnings: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    prediction: Prediction | None = None
    predicted: Map | None = None
    correction: CorrectionReport | None = None

    @property
    def mask(self) -> Levels:
        """The mask as written: :attr:`gray` with the recipe's ``mirror`` applied (``x`` flips
        left-right, ``y`` top-bottom), the very array the mask file holds (uint8, uint16 past
        255 levels). A read-only view of :attr:`gray`."""
        from ..exposure.mask import mirrored

        view = mirrored(self.gray, self.recipe.mirror).view()
        view.flags.writeable = False
        return view

    def write(self, path: str | Path, *, depth: str | Path | None = None,
              preview: str | Path | None = None, predicted: str | Path | None = None,
              relief: str | Path | None = None, predicted_relief: str | Path | None = None,
              preview_region: tuple[float, float, float, float] | None = None,
              force: bool = False, rules: WriterRules | None = None) -> Sidecar:
        """Write the mask and its sidecar (``MASK.json``), and the files asked for, as one
        set: the same files and bytes as ``graylitho render RECIPE -o PATH`` (for a
        GDSII/OASIS mask, as ``--flat``: a rendering's polygons in one cell).

        Parameters
        ----------
        path : path
            The mask, its format by suffix: ``.tif`` (default), ``.png``, ``.bmp``, ``.gds``,
            ``.oas`` or ``.dxf``.
        depth, predicted : path, optional
            The design depth and the predicted depth, float32 TIFF, µm, before ``mirror``
            (the rendering must have kept them: ``render(keep=("depth", "predicted"))``).
        preview : path, optional
            A PNG preview of the design (or, after a correction with the predicted depth
            kept, of its prediction).
        relief, predicted_relief : path, optional
            The designed or predicted relief as a closed mesh (``.stl`` in µm, ``.glb``).
        preview_region : (x0, y0, x1, y1), optional
            Show only this rectangle of the design in the preview, µm.
        force : bool
            Overwrite existing outputs (an input of the command is never overwritten).
        rules : WriterRules, optional
            Bounds on the polygons of a GDSII or DXF mask (e.g. a machine profile's).

        Returns
        -------
        Sidecar
            The sidecar written.

        Raises
        ------
        OutputExistsError
            An output exists and ``force`` is False, or an output is an input.
        """
        from .outputs import write_outputs

        return write_outputs(self, path, depth=depth, preview=preview, predicted=predicted,
                             relief=relief, predicted_relief=predicted_relief,
                             preview_region=preview_region, force=force, rules=rules)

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
        prediction = self.prediction
        for stats, what in (() if prediction is None else (
                (prediction.without_blur, "predicted error as written"),
                (prediction.with_blur, "predicted error with psf"))):
            if stats:
                out.append((what, f"RMS {stats.rms:.3g} µm, max {stats.max_abs:.3g} µm"))
        if self.correction:
            out.append(("correction", f"RMS {self.correction.before.rms:.3g} -> "
                                      f"{self.correction.after.rms:.3g} µm"))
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
