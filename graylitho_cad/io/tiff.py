"""TIFF output: the mask (8 or 16-bit, uncompressed, min-is-black) and the float32 depth map."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .atomic import atomic_path


def _resolution(pixel: float) -> dict:
    # Pixels per centimetre: TIFF has no micrometre unit. ImageJ reads "unit=um" in an ImageJ
    # description as "the resolution is per cm, show it in µm" (it multiplies by 10^4).
    from .._version import __version__

    per_cm = 1e4 / pixel
    return {"resolution": (per_cm, per_cm), "resolutionunit": "CENTIMETER",
            "description": IMAGEJ_DESCRIPTION, "software": f"graylitho-cad {__version__}"}


#: The ImageJ description every TIFF carries: ImageJ shows the pixel size in µm.
IMAGEJ_DESCRIPTION = "ImageJ=1.11a\nunit=um\n"


def write_tiff(path: str | os.PathLike, image: np.ndarray, *, pixel: float,
               force: bool = False) -> Path:
    """Write a single-channel image as an uncompressed, min-is-black TIFF.

    Parameters
    ----------
    path : path
        Output file; written atomically.
    image : (rows, cols) ndarray of uint8, uint16 or float32
        Row 0 is the top of the image.
    pixel : float, > 0
        Pixel size, µm; stored as X/Y resolution in pixels per centimetre.
    force : bool
        Overwrite an existing file.

    The file carries a Software tag (``graylitho-cad VERSION``) and an ImageJ description
    (``unit=um``, so ImageJ shows the pixel size in µm), but no timestamp, so that the same image
    gives the same bytes.
    """
    image = np.ascontiguousarray(image)
    if image.ndim != 2 or image.dtype not in (np.uint8, np.uint16, np.float32):
        raise TypeError(f"write_tiff takes a 2-D uint8, uint16 or float32 array, not "
                        f"{image.ndim}-D {image.dtype}")
    return _write_strip(path, image, pixel=pixel, force=force)


def _write_strip(path: str | os.PathLike, image: np.ndarray, *, pixel: float,
                 force: bool) -> Path:
    """One uncompressed, min-is-black TIFF of ``image`` with the pixel size, atomically."""
    import tifffile

    with atomic_path(path, force=force) as tmp:
        tifffile.imwrite(tmp, image, photometric="minisblack", compression=None,
                         metadata=None, **_resolution(pixel))
    return Path(path)


def write_bilevel_tiff(path: str | os.PathLike, binary: np.ndarray, *, pixel: float,
                      force: bool = False) -> Path:
    """Write a binary mask as a 1-bit TIFF (BitsPerSample 1, min-is-black: 1 is white, open),
    uncompressed, with the pixel size in its resolution tags, atomically."""
    binary = np.ascontiguousarray(binary)
    if binary.ndim != 2 or binary.dtype != bool:
        raise TypeError(f"write_bilevel_tiff takes a 2-D bool array, not {binary.ndim}-D "
                        f"{binary.dtype}")
    return _write_strip(path, binary, pixel=pixel, force=force)


def write_tiled_tiff(path: str | os.PathLike, tiles, *, shape: tuple[int, int], dtype,
                     tile: int, pixel: float, force: bool = False) -> Path:
    """Write a tiled BigTIFF from an iterable of tiles in row-major order, atomically.

    Each tile is ``tile`` x ``tile`` pixels except at the right and bottom edges; only a few
    tiles are ever held in memory.
    """
    import tifffile

    def padded():
        for block in tiles:
            if block.shape != (tile, tile):
                full = np.zeros((tile, tile), dtype=block.dtype)
                full[:block.shape[0], :block.shape[1]] = block
                block = full
            yield np.ascontiguousarray(block)

    with atomic_path(path, force=force) as tmp:
        tifffile.imwrite(tmp, padded(), shape=shape, dtype=np.dtype(dtype), tile=(tile, tile),
                         bigtiff=True, photometric="minisblack", compression=None,
                         metadata=None, **_resolution(pixel))
    return Path(path)


#: Sample sizes a TIFF page may have to be read (tifffile unpacks others only with imagecodecs,
#: and then as integers of another range).
READ_BITS = (1, 8, 16, 32, 64)


def check_page_bits(page, *, path, what: str) -> None:
    """Refuse a TIFF page whose samples are not 1, 8, 16, 32 or 64 bits (a 7- or 12-bit scan):
    an :class:`~graylitho_cad.errors.InputFileError` naming the file and the way out."""
    from ..errors import InputFileError

    bits = getattr(page, "bitspersample", None)
    if bits not in READ_BITS:
        raise InputFileError(f"{path}: the {what} has {bits}-bit samples; save it with 8 or "
                             f"16 bits (or as 32-bit floats) and read it again")

