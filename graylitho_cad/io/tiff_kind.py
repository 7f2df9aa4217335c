"""Which kind of image a TIFF is: a gray mask, or a map of heights or depths in µm.

Every command that reads a TIFF asks here first, so that a gray mask is never taken for heights
by accident (its gray levels read as micrometres) nor a height map for a mask. A TIFF is a
**mask** when its samples are 8-bit or 1-bit, or when a render's sidecar beside it
(:func:`~graylitho_cad.io.sidecar.sidecar_for`) names it as its ``image``; otherwise it is a
**map** (float heights or depths, µm). :func:`mask_sentence` and :func:`map_sentence` are the
refusals, each pointing to the way that works.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np


def mask_sidecar(path: str | os.PathLike) -> dict | None:
    """The render sidecar that describes ``path`` as its mask image, or None."""
    from .sidecar import sidecar_for

    path = Path(path)
    side = sidecar_for(path)
    try:
        data = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    image = data.get("image") if isinstance(data, dict) else None
    if isinstance(image, dict) and image.get("file") == path.name:
        return data
    return None


def is_mask(dtype, path: str | os.PathLike | None = None) -> bool:
    """Whether an image of ``dtype`` (read from ``path``) is a gray mask, not a map in µm.

    >>> is_mask(np.uint8), is_mask(np.float32), is_mask(bool)
    (True, False, True)
    """
    dtype = np.dtype(dtype)
    if dtype == np.uint8 or dtype == np.bool_:
        return True
    return dtype.kind in "ui" and path is not None and mask_sidecar(path) is not None


def mask_sentence(path: str | os.PathLike, *, how: str) -> str:
    """The refusal of a gray mask where heights or depths are expected, ending in ``how``."""
    side = mask_sidecar(path)
    made = f" (written by render from {side.get('recipe_file')})" if side and \
        side.get("recipe_file") else ""
    return (f"{Path(path).name} is a gray mask{made}, not a map of heights or depths in µm: "
            f"its gray levels are no lengths; {how}")


def map_sentence(path: str | os.PathLike, dtype, *, how: str) -> str:
    """The refusal of a map of floats where a mask of gray levels is expected."""
    return (f"{Path(path).name} holds {np.dtype(dtype)} values, a map of heights or depths "
            f"(µm), not a gray mask of integer levels; {how}")
