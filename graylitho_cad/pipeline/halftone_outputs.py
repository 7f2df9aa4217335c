"""A rendering written as a halftone binary photomask, and the relief the aligner makes of it.

The rendered gray levels (as written, after ``mirror``) give each pixel's exposure e(g) through
the machine's gray response; :func:`~graylitho_cad.exposure.halftone.halftone` turns it into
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
from ..exposure.forward import depth_error
from ..exposure.halftone import HalftoneSpec, halftone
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


def write_halftone(rendering, mask, spec: HalftoneSpec, *, model, reduction: float = 1.0,
                   rules=None, machine=None, force: bool = False, preview=None) -> dict:
    """Halftone the rendering, predict its relief and write the binary mask (1-bit TIFF, GDSII
    or DXF, layer 1 the openings) with its sidecar, and a ``preview`` PNG of the open fraction
    of each design pixel (its fill factor: the exposure the mask lets through before blur) when
    given. Returns the sidecar's content."""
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
    prediction, _ = predict_halftone(rendering, model, ht)
    mask_pixel = ht.address * reduction
    with OutputSet(mask, sidecar=sidecar_path(mask), others=(preview,), force=force) as out:
        if preview:
            _write_fill_preview(out.part(preview), mirrored(ht.fill(), recipe.mirror),
                                pixel=pixel, name=Path(mask).name)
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
        payload.update(describe_vector(vector, ht.binary.astype(np.uint8)) if vector else {})
        if machine is not None:
            payload["machine"] = machine.describe()
        if preview:
            payload["preview_file"] = Path(preview).name
        write_sidecar(out.part(sidecar_path(mask)), payload, force=True)
    return payload


def _write_fill_preview(path, fill: np.ndarray, *, pixel: float, name: str) -> None:
    """The preview of a halftone mask: the open fraction of each design pixel (design
    orientation), 0..1 in 1/255 steps, drawn by the gray masks' preview writer."""
    from ..io.preview import write_preview

    levels = np.rint(np.clip(fill, 0.0, 1.0) * 255).astype(np.uint8)
    g = np.arange(256)
    write_preview(path, levels, pixel=pixel, g_max=255, level_table=(g, g / 255),
                  quantity="open fraction", unit="", force=True,
                  title=f"{name}: halftone fill factor (open fraction of each design pixel)")
