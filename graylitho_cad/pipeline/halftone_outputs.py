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

from pathlib import Path

import numpy as np

from ..errors import RecipeError, UsageError
from ..exposure.forward.model import depth_error
from ..exposure.halftone.binary import HalftoneSpec, halftone
from ..exposure.mask import mirrored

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


def predict_halftone(rendering, model, ht) -> tuple[dict, np.ndarray]:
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
    out = {"psf": model.psf.describe() if model.psf is not None else None,
           "halftone_vs_design": depth_error(predicted, design, max_depth=recipe.max_depth),
           "gray_mask_vs_design": depth_error(gray_predicted, design,
                                              max_depth=recipe.max_depth),
           "halftone_vs_gray_mask": depth_error(predicted, gray_predicted,
                                                max_depth=recipe.max_depth),
           "one_level_um": round(float(steps.max()), 6)}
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


def write_halftone(rendering, mask, spec: HalftoneSpec, *, model, reduction: float = 1.0,
                   rules=None, machine=None, force: bool = False, preview=None) -> dict:
    """Halftone the rendering, predict its relief and write the binary mask (1-bit TIFF, GDSII
    or DXF, layer 1 the openings) with its sidecar (and the ``preview``: fill factor and
    predicted relief, see :func:`halftone_preview`). Returns the sidecar's content."""
    from ..io.commit import OutputSet
    from ..io.mask_file import describe_vector, write_mask
    from ..io.sidecar import write_sidecar
    from ..io.tiff import write_bilevel_tiff
    from .render_recipe import provenance, sidecar_path

    check_halftone_output(mask)
    recipe = rendering.recipe
    pixel = recipe.canvas.pixel
    written = mirrored(rendering.gray, recipe.mirror)
    ht = halftone(model.exposure(written), pixel=pixel, spec=spec)
    prediction, predicted = predict_halftone(rendering, model, ht)
    mask_pixel = ht.address * reduction
    with OutputSet(mask, sidecar=sidecar_path(mask), others=(preview,), force=force) as out:
        if preview:
            out.part(preview).write_bytes(halftone_preview(rendering, ht, spec, predicted))
        if Path(mask).suffix.lower() in (".tif", ".tiff"):
            write_bilevel_tiff(out.part(mask), ht.binary, pixel=mask_pixel, force=True)
            vector = {}
        else:
            vector = write_mask(out.part(mask), ht.binary.astype(np.uint8), pixel=mask_pixel,
                                force=True, name=Path(mask).stem, rules=rules)
        rows, cols = ht.binary.shape
        payload = provenance(recipe, mask, gray_range=(0, 1), warnings=rendering.warnings,
                             hashed=out.part(mask))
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
                " (proximity-corrected for the point spread)" if rendering.correction else "")
                + ", exposure e(g) through the machine's gray response",
            **ht.stats}
        payload["prediction"] = prediction
        payload["preview_file"] = Path(preview).name if preview else None
        payload.update(describe_vector(vector, ht.binary.astype(np.uint8)) if vector else {})
        if machine is not None:
            payload["machine"] = machine.describe()
        write_sidecar(out.part(sidecar_path(mask)), payload, force=True)
    return payload

