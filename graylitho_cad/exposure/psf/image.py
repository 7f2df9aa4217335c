"""A measured point spread: the kernel image a ``{kind: image, file, pixel}`` psf names."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import CalibrationError, GrayLithoError

#: Most pixels of a measured kernel image (4096 x 4096).
PSF_IMAGE_PIXELS = 1 << 24


def read_kernel_image(file) -> np.ndarray:
    """The image, float64, one channel of finite values >= 0 that are not all 0; refused in
    one sentence otherwise (too large, unreadable, several channels)."""
    import io

    from ...files import check_image_header, check_pixels, read_input

    path = Path(file)
    data = read_input(path, what="psf image")
    try:
        if path.suffix.lower() in (".tif", ".tiff"):
            import tifffile

            from ...io.tiff import check_page_bits

            with tifffile.TiffFile(io.BytesIO(data)) as tif:
                check_pixels(tif.pages[0].shape, what="psf image", path=path,
                             limit=PSF_IMAGE_PIXELS)
                check_page_bits(tif.pages[0], path=path, what="psf image")
                image = tif.pages[0].asarray()
        else:
            from PIL import Image

            check_image_header(data[:32], what="psf image", path=path, limit=PSF_IMAGE_PIXELS)
            with Image.open(io.BytesIO(data)) as im:
                check_pixels(im.size[::-1], what="psf image", path=path, limit=PSF_IMAGE_PIXELS)
                image = np.asarray(im.convert("F"))
    except GrayLithoError:
        raise
    except Exception as error:  # Pillow and tifffile raise many kinds for a malformed file
        raise CalibrationError(f"psf image {file}: cannot be read ({error})") from None
    image = np.asarray(image, dtype=np.float64)
    if image.ndim != 2 or not np.all(np.isfinite(image)) or np.min(image) < 0 \
            or not image.sum() > 0:
        raise CalibrationError(f"psf image {file}: must be one channel of finite values >= 0, "
                               f"not all 0")
    return image
