"""Options that several commands read the same way: ``--pixel``, ``--machine``, and a mask
image with its ``--pixel``.

Each function takes the option's text as given and returns its value, or raises a
:class:`~graylitho_cad.errors.UsageError` whose one sentence names the option and its rule.
"""

from __future__ import annotations


def parse_pixel(text: str, option: str = "--pixel") -> float:
    """The pixel size of ``option``, µm: a finite length in the bounds of
    :func:`~graylitho_cad.design.budget.check_pixel`.

    >>> parse_pixel("500 nm")
    0.5
    >>> parse_pixel("1e999")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    graylitho_cad.errors.UsageError: --pixel: '1e999' is not a finite length; a pixel must lie...
    """
    from ..design.budget import MAX_PIXEL, MIN_PIXEL, check_pixel
    from ..errors import UsageError
    from ..units import parse_length

    try:
        value = parse_length(text)
    except ValueError as error:
        raise UsageError(f"{option}: {error}; a pixel must lie in {MIN_PIXEL:g}..{MAX_PIXEL:g} "
                         f"µm") from None
    return check_pixel(value, option)


def load_machine_option(spec: str):
    """The machine profile of ``--machine``: a bundled name, or a profile file (a relative path
    is relative to the working folder); errors name ``--machine``."""
    from pathlib import Path

    from ..machines.profile import load_machine

    return load_machine(spec, base_dir=Path.cwd(), where="--machine")


def read_mask_image(path, pixel: str | None):
    """A mask image's levels (as :func:`~graylitho_cad.io.mask_read.read_image` reads them) and
    its pixel size, µm: ``--pixel`` when given (read before the file), else the file's
    resolution tags."""
    from ..design.budget import check_pixel
    from ..errors import UsageError
    from ..io.mask_read import read_image

    given = parse_pixel(pixel) if pixel is not None else None
    gray, tagged = read_image(path)
    if given is not None:
        return gray, given
    if tagged is None:
        raise UsageError(f"{path} carries no pixel size in its tags; give --pixel")
    return gray, check_pixel(tagged, f"{path}'s resolution tags (give --pixel)")
