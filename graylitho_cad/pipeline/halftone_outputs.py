"""A rendering written as a halftone binary photomask, and the relief the aligner makes of it.

The rendered gray levels (as written, after ``mirror``) give each pixel's exposure e(g) through
the machine's gray response; :func:`~graylitho_cad.exposure.halftone.binary.halftone` turns it into
openings on the mask shop's address grid. The forward model then predicts the relief of the
*binary* mask: the open fraction of each design pixel, blurred by the aligner's point spread,
through the calibration curve, and reports its error against the design as a gray mask's is
reported, beside the relief the 8-bit mask itself predicts through the same blur.

A projection aligner (``reduction`` R in its profile) images the mask R times smaller: the
``cell``, ``min_feature`` and ``address`` are the mask shop's, on the mask, and the written file
is the wafer's pattern scaled by R.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..design.recipe import Recipe
from ..errors import RecipeError, UsageError
from ..exposure.forward.model import ForwardModel, depth_error
from ..exposure.halftone.binary import Halftone, HalftoneSpec, halftone
from ..exposure.mask import mirrored
from ..geometry.cache import DiskCache
from ..machines.profile import MachineProfile
from .rendering import Rendering
from .results import DepthError, Sidecar

if TYPE_CHECKING:
    from ..exposure.psf.spread import PSF
    from .render_recipe import DaskClient


#: Formats a halftone mask is written in.
HALFTONE_SUFFIXES = (".tif", ".tiff", ".gds", ".dxf")


def halftone_spec(method: str, *, cell=None, min_feature=None, address=None,
                  profile=None) -> tuple[HalftoneSpec, float]:
    """The halftone, in wafer µm, and the reduction: lengths as given (on the mask; the
    options first, then the profile's ``min_feature`` and ``address``) divided by the profile's
    ``reduction``."""
    reduction = profile.reduction if profile is not None else 1.0
    values = profile.values if profile is not None else {}
    min_feature = min_feature if min_feature is not None else values.get("min_feature")
    address = address if address is not None else values.get("address")
    if min_feature is None:
        raise UsageError("a halftone needs min_feature (the smallest opening and chrome line "
                         "the mask shop writes, e.g. 0.8um) or a machine profile stating it")
    scale = 1.0 / reduction
    return HalftoneSpec(method, min_feature * scale,
                        cell=None if cell is None else cell * scale,
                        address=None if address is None else address * scale), reduction


def check_halftone_output(mask) -> None:
    if Path(mask).suffix.lower() not in HALFTONE_SUFFIXES:
        raise RecipeError(f"{mask}: a halftone mask is written as .tif (1-bit), .gds or .dxf, "
                          f"not {Path(mask).suffix or '(no suffix)'}")


@dataclass(frozen=True)
class HalftonePrediction:
    """The relief a halftone photomask is predicted to develop, against the design and against
    the 8-bit mask's own prediction (with the model's blur; without one, the open fraction of
    each pixel).

    Attributes
    ----------
    halftone_vs_design : DepthError
        The halftone mask's predicted depth against the design depth, µm.
    gray_mask_vs_design : DepthError
        The 8-bit gray mask's predicted depth against the design depth, µm.
    halftone_vs_gray_mask : DepthError
        The halftone mask's predicted depth against the 8-bit mask's, µm.
    one_level : float
        One gray level: the largest depth step between neighbouring levels in the range used,
        µm.
    psf : mapping or None
        The point spread's description (None without one).
    """

    halftone_vs_design: DepthError
    gray_mask_vs_design: DepthError
    halftone_vs_gray_mask: DepthError
    one_level: float
    psf: Mapping[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """The sidecar's form (``prediction`` of a halftone mask)."""
        return {"psf": None if self.psf is None else dict(self.psf),
                "halftone_vs_design": self.halftone_vs_design.to_dict(),
                "gray_mask_vs_design": self.gray_mask_vs_design.to_dict(),
                "halftone_vs_gray_mask": self.halftone_vs_gray_mask.to_dict(),
                "one_level_um": self.one_level}


def predict_halftone(rendering, model, ht) -> tuple[HalftonePrediction, np.ndarray]:
    """The halftone mask's predicted relief against the design and against the 8-bit mask's
    prediction, µm (with the model's blur; without one, the open fraction of each pixel)."""
    recipe = rendering.recipe
    design = rendering.depth
    fill = mirrored(ht.fill(), recipe.mirror)  # back to design orientation
    predicted = model.develop(model.blur(fill))
    gray_predicted = model.predict(rendering.gray)
    # One gray level: the largest depth step between neighbouring levels in the range used.
    table = model.calibration.developed_table()[1]
    low, high = int(rendering.gray.min()), int(rendering.gray.max())
    steps = np.abs(np.diff(table[low:high + 1])) if high > low else np.zeros(1)

    def error(a: np.ndarray, b: np.ndarray) -> DepthError:
        return DepthError.from_dict(depth_error(a, b, max_depth=recipe.max_depth))

    out = HalftonePrediction(
        psf=model.psf.describe() if model.psf is not None else None,
        halftone_vs_design=error(predicted, design),
        gray_mask_vs_design=error(gray_predicted, design),
        halftone_vs_gray_mask=error(predicted, gray_predicted),
        one_level=round(float(steps.max()), 6))
    return out, predicted


def cell_fill(ht, spec: HalftoneSpec, pixel: float, shape: tuple[int, int]) -> np.ndarray:
    """The open fraction of the cell (dots) or element (diffusion) each design pixel lies in,
    as written (its fill factor); each pixel's own when a cell is smaller than a pixel."""
    from ..exposure.halftone.binary import block_mean

    _, per_pixel, per_cell, _ = spec.grid(pixel)
    if per_cell % per_pixel or per_cell <= per_pixel:
        return ht.fill()
    k = per_cell // per_pixel
    cells = block_mean(ht.binary, per_cell)
    return np.repeat(np.repeat(cells, k, axis=0), k, axis=1)[:shape[0], :shape[1]]


def halftone_preview(rendering, ht, spec: HalftoneSpec, predicted: np.ndarray) -> bytes:
    """PNG of a halftone mask in the previews' style, two maps one above the other (design
    orientation, µm): the fill factor of each cell (the open fraction its openings give it) and
    the relief the mask is predicted to develop."""
    import io

    from PIL import Image

    from ..io.preview import PNG_LEVEL, preview_page

    recipe, calibration = rendering.recipe, rendering.calibration
    name = recipe.source.name if recipe.source else "recipe"
    fill = mirrored(cell_fill(ht, spec, recipe.canvas.pixel, rendering.gray.shape),
                    recipe.mirror)
    common = dict(pixel=recipe.canvas.pixel, g_max=calibration.g_max,
                  level_table=calibration.level_table())
    top, _ = preview_page(rendering.gray, **common, depth=fill,
                          quantity="fill factor (open fraction of each cell)", unit="",
                          title=f"{name}: binary halftone, fill factor of its openings")
    bottom, _ = preview_page(rendering.gray, **common, depth=predicted,
                             calibration=calibration.describe(), reach=calibration.max_reach,
                             quantity="predicted depth of the halftone mask",
                             title=f"{name}: relief the halftone mask is predicted to develop")
    sheet = Image.new("RGB", (max(top.width, bottom.width), top.height + bottom.height),
                      (40, 40, 40))
    sheet.paste(top, (0, 0))
    sheet.paste(bottom, (0, top.height))
    buffer = io.BytesIO()
    sheet.save(buffer, format="PNG", compress_level=PNG_LEVEL)
    return buffer.getvalue()


@dataclass(frozen=True)
class HalftoneRendering:
    """A rendering halftoned into a binary photomask, and the relief it is predicted to
    develop (see :func:`render_halftone`).

    Attributes
    ----------
    rendering : Rendering
        The gray render the halftone was made from (design orientation, before ``mirror``).
    spec : HalftoneSpec
        The halftone, in wafer µm.
    reduction : float
        The aligner's reduction: the written mask is the wafer's pattern scaled by it.
    model : ForwardModel
        The forward model the relief was predicted with.
    machine : MachineProfile or None
        The machine profile it was made for.
    halftone : Halftone
        The binary openings (``halftone.binary``: 1 open, 0 chrome, as written, mirror
        applied) on the mask shop's address grid.
    prediction : HalftonePrediction
        The predicted relief's error.
    predicted : ndarray of float
        The relief the halftone mask is predicted to develop, µm, design orientation.
    """

    rendering: Rendering
    spec: HalftoneSpec
    reduction: float
    model: ForwardModel
    machine: MachineProfile | None
    halftone: Halftone
    prediction: HalftonePrediction
    predicted: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        """The photomask as written: 1 open (light passes), 0 chrome, mirror applied."""
        return self.halftone.binary

    @property
    def pixel(self) -> float:
        """The photomask's pixel (its writing grid), µm on the mask."""
        return self.halftone.address * self.reduction

    def write(self, path: str | Path, *, preview: str | Path | None = None,
              force: bool = False) -> Sidecar:
        """Write the binary mask (1-bit TIFF, GDSII or DXF by suffix, layer 1 the openings)
        and its sidecar, and the ``preview`` (fill factor and predicted relief) if asked, as
        one set: the same files and bytes as ``graylitho render --halftone``.

        Raises
        ------
        RecipeError
            ``path`` has a suffix a halftone mask is not written in.
        OutputExistsError
            An output exists and ``force`` is False, or an output is an input.
        """
        from ..io.commit import OutputSet
        from ..io.mask_file import describe_vector, write_mask
        from ..io.sidecar import write_sidecar
        from ..io.tiff import write_bilevel_tiff
        from .render_recipe import check_outputs, provenance, sidecar_path

        check_halftone_output(path)
        check_outputs(path, preview=preview, force=force)
        check_halftone_machine(self.machine, path)
        rendering, ht, spec, reduction = self.rendering, self.halftone, self.spec, self.reduction
        recipe = rendering.recipe
        pixel = recipe.canvas.pixel
        mask_pixel = self.pixel
        rules = self.machine.writer_rules() if self.machine is not None else None
        with OutputSet(path, sidecar=sidecar_path(path), others=(preview,),
                       force=force) as out:
            if preview:
                out.part(preview).write_bytes(halftone_preview(rendering, ht, spec,
                                                               self.predicted))
            if Path(path).suffix.lower() in (".tif", ".tiff"):
                write_bilevel_tiff(out.part(path), ht.binary, pixel=mask_pixel, force=True)
                vector, levels = {}, None
            else:
                levels = ht.binary.astype(np.uint8)
                vector = write_mask(out.part(path), levels, pixel=mask_pixel, force=True,
                                    name=Path(path).stem, rules=rules)
            rows, cols = ht.binary.shape
            payload = provenance(recipe, path, gray_range=(0, 1), warnings=rendering.warnings,
                                 hashed=out.part(path))
            payload["image"].update(rows=rows, cols=cols, bits=1, pixel_um=mask_pixel,
                                    layout="binary photomask: 1 open (light passes), 0 chrome")
            payload["calibration"] = rendering.calibration.describe()
            payload["polarity"] = recipe.polarity
            spec_info = spec.describe(pixel)
            payload["halftone"] = {
                **{k: (v * reduction if k.endswith("_um") else v) for k, v in spec_info.items()},
                "reduction": reduction,
                "on_wafer": {k: v for k, v in spec_info.items() if k.endswith("_um")},
                "source_levels": "the rendered mask's gray levels" + (
                    " (proximity-corrected for the point spread)" if rendering.correction
                    else "") + ", exposure e(g) through the machine's gray response",
                **ht.stats}
            payload["prediction"] = self.prediction.to_dict()
            payload["preview_file"] = Path(preview).name if preview else None
            payload.update(describe_vector(vector, levels) if levels is not None else {})
            if self.machine is not None:
                payload["machine"] = self.machine.describe()
            write_sidecar(out.part(sidecar_path(path)), payload, force=True)
        return Sidecar.of(sidecar_path(path), payload)


def check_halftone_machine(profile: MachineProfile | None, mask: str | Path) -> None:
    """Refuse a machine profile that is incomplete, or that does not take a binary mask in the
    format of ``mask``."""
    if profile is None:
        return
    from ..io.mask_file import mask_format
    from ..machines.preflight import check_limits

    profile.require_complete()
    check_limits(profile, what=Path(mask).name, rows=1, cols=1, pixel=profile.pixel or 1.0,
                 bits=1, file_format=mask_format(mask))


def render_halftone(recipe: Recipe, method: str = "dots", *, cell: float | None = None,
                    min_feature: float | None = None, address: float | None = None,
                    machine: MachineProfile | str | None = None,
                    psf: str | Mapping[str, object] | PSF | None = None,
                    correct: bool | None = None, workers: int = 1,
                    scheduler: str | DaskClient | None = None,
                    cache: bool | DiskCache = True) -> HalftoneRendering:
    """Render a recipe and halftone it into a binary photomask for a mask aligner, predicting
    the relief it develops; ``.write(path)`` writes it as ``graylitho render --halftone`` does.

    Each level's exposure e(g) becomes the open fraction of its cell (``"dots"``) or an
    error-diffused grid of openings (``"diffusion"``).

    Parameters
    ----------
    recipe : Recipe
    method : "dots" or "diffusion"
    cell : float, optional
        Dots: the side of each cell, µm on the mask.
    min_feature : float, optional
        The smallest opening and chrome line the mask shop writes, µm on the mask (else the
        machine profile's; one of them is needed).
    address : float, optional
        The mask's writing grid, µm on the mask (else the profile's; default a quarter of the
        design pixel times the reduction).
    machine : MachineProfile or str, optional
        The aligner's profile (a name or a path; overrides the recipe's ``machine``): its
        ``reduction``, ``min_feature``, ``address``, gray response and point spread.
    psf : str or mapping, optional
        Overrides the recipe's ``psf`` (the aligner's blur, which averages the openings).
    correct : bool, optional
        Proximity-correct the gray levels for the blur before they become fill factors.
    workers, scheduler, cache
        As for :func:`~graylitho_cad.pipeline.render_recipe.render`.

    Raises
    ------
    UsageError
        No ``min_feature`` known, or the recipe splits into exposure ``fields``.
    """
    from .located import calibration_located
    from .machine_outputs import machine_for
    from .render_recipe import forward_model_for, render

    with calibration_located(recipe):
        profile = machine if isinstance(machine, MachineProfile) else \
            machine_for(recipe, machine)
        if profile is not None:
            profile.require_complete()
        if recipe.fields:
            raise UsageError("fields: splits a gray mask into exposure frames; a halftone "
                             "photomask is one file (leave fields: out)")
        spec, reduction = halftone_spec(method, profile=profile, cell=cell,
                                        min_feature=min_feature, address=address)
        # correct: the levels are chosen for the blurred relief, then become fill factors.
        rendering = render(recipe, keep=("depth",), workers=workers, scheduler=scheduler,
                           cache=cache, psf=psf, machine=profile, correct=correct)
        model = forward_model_for(recipe, rendering.calibration, psf=psf, machine=profile)
    written = mirrored(rendering.gray, recipe.mirror)
    ht = halftone(model.exposure(written), pixel=recipe.canvas.pixel, spec=spec)
    prediction, predicted = predict_halftone(rendering, model, ht)
    return HalftoneRendering(rendering=rendering, spec=spec, reduction=reduction, model=model,
                             machine=profile, halftone=ht, prediction=prediction,
                             predicted=predicted)
