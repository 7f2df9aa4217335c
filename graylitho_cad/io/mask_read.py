"""Reading masks and depth maps back: the image and its pixel size, µm, from its own tags."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import InputFileError

#: Resolution units, in micrometres per unit.
_UNIT_UM = {"CENTIMETER": 1e4, "INCH": 25400.0, 3: 1e4, 2: 25400.0}


def read_image(path: str | os.PathLike) -> tuple[np.ndarray, float | None]:
    """A single-channel image (row 0 at the top) and its pixel size, µm, or None if untagged.

    TIFF (striped or tiled, 8/16-bit or float32) through tifffile, its X resolution and unit;
    PNG and BMP through Pillow, their pHYs / dpi.
    """
    from ..files import check_image_header, check_input, check_pixels
    from .tiff import check_page_bits

    path = check_input(Path(path), what="image", limit=1 << 40)
    hint = "give a smaller mask (or its fields)"
    try:
        if path.suffix.lower() in (".tif", ".tiff"):
            import tifffile

            with tifffile.TiffFile(path) as tif:
                page = tif.pages.first
                check_pixels(page.shape, what="image", path=path, hint=hint)
                check_page_bits(page, path=path, what="image")
                image = page.asarray()
                pixel = None
                tag = page.tags.get("XResolution")
                unit = page.tags.get("ResolutionUnit")
                if tag is not None:
                    num, den = tag.value
                    per_unit = num / den if den else 0.0
                    unit_name = getattr(unit.value, "name", unit.value) if unit else 2
                    if per_unit > 0 and unit_name in _UNIT_UM:
                        pixel = _UNIT_UM[unit_name] / per_unit
        else:
            from PIL import Image

            with open(path, "rb") as handle:
                check_image_header(handle.read(32), what="image", path=path, hint=hint)
            with Image.open(path) as im:
                check_pixels(im.size[::-1], what="image", path=path, hint=hint)
                dpi = im.info.get("dpi")
                image = np.asarray(im.convert("I;16") if im.mode.startswith("I") else
                                   im.convert("L"))
            pixel = 25400.0 / float(dpi[0]) if dpi and float(dpi[0]) > 0 else None
    except InputFileError:
        raise
    except Exception as error:  # Pillow and tifffile raise many kinds for a malformed file
        raise InputFileError(f"{path}: cannot be read as an image ({error})") from None
    image = np.asarray(image)
    if image.ndim != 2:
        raise InputFileError(f"{path}: a mask has one channel, this image has shape "
                             f"{image.shape}")
    if pixel is not None:
        pixel = float(round(pixel, 9))
    return image, pixel
