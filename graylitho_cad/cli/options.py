"""Options that several commands read the same way: ``--pixel``.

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
