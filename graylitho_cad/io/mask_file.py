"""Mask files by suffix: TIFF (default), PNG, BMP or GDSII, each carrying the pixel size."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import RecipeError
from .atomic import atomic_path
from .tiff import write_tiff

SUFFIXES = {".tif": "tiff", ".tiff": "tiff", ".png": "png", ".bmp": "bmp", ".gds": "gds"}


def mask_format(path: str | os.PathLike) -> str:
    """``tiff``, ``png``, ``bmp`` or ``gds`` from the file name; anything else is an error."""
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        raise RecipeError(f"{path}: unknown mask format {suffix or '(no suffix)'!r} "
                          f"(use .tif, .png, .bmp or .gds)")
    return SUFFIXES[suffix]


def write_mask(path: str | os.PathLike, gray: np.ndarray, *, pixel: float,
               force: bool = False, name: str | None = None) -> Path:
    """Write gray levels (uint8 or uint16) in the format the suffix names, atomically (GDSII:
    one layer per level, see :mod:`graylitho_cad.io.gds`)."""
    kind = mask_format(path)
    if kind == "tiff":
        return write_tiff(path, gray, pixel=pixel, force=force)
    if kind == "gds":
        from .gds import write_gds

        write_gds(path, gray, pixel=pixel, force=force, name=name)
        return Path(path)
    from PIL import Image

    if kind == "bmp" and gray.dtype != np.uint8:
        raise RecipeError(f"{path}: BMP holds 8-bit masks only; use .tif or .png for 16 bits")
    dpi = 25400.0 / pixel
    image = Image.fromarray(np.ascontiguousarray(gray))  # "L" for uint8, "I;16" for uint16
    with atomic_path(path, force=force) as tmp:
        image.save(tmp, format=kind.upper(), dpi=(dpi, dpi))
    return Path(path)
