"""Errors of a recipe's calibration located in the recipe: ``recipe.yaml, line 4: calibration:``.

An unknown calibration, or a depth beyond what it reaches, is found while rendering, far from the
YAML; :func:`calibration_located` prefixes such errors with the file and line of the recipe's
``calibration`` key (or of its ``max_depth`` when no calibration is named).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from ..errors import CalibrationError, DepthError


def recipe_location(settings, key: str) -> str | None:
    """``file, line N`` of a top-level key of a recipe or sweep, or None when not known."""
    if settings.source is None:
        return None
    line = getattr(settings, "lines", {}).get(key)
    return f"{settings.source}, line {line}" if line else str(settings.source)


@contextlib.contextmanager
def calibration_located(settings) -> Iterator[None]:
    """Re-raise a :class:`CalibrationError` or :class:`DepthError` that does not already name
    the recipe with the recipe's file and the line of its ``calibration`` key."""
    try:
        yield
    except (CalibrationError, DepthError) as error:
        text = str(error)
        own = next((k for k in OWN_KEYS if text.startswith(f"{k}:") or text.startswith(f"{k} ")),
                   None)
        if own is not None:  # a point spread's or a dose's error names its own key
            where = recipe_location(settings, own) if own in getattr(settings, "lines", {}) \
                else None
            if where is None or text.startswith(str(settings.source)):
                raise
            raise type(error)(f"{where}: {text}") from None
        key = "calibration" if "calibration" in getattr(settings, "lines", {}) else "max_depth"
        where = recipe_location(settings, key)
        if where is None or text.startswith(str(settings.source)):
            raise
        raise type(error)(f"{where}: {key}: {text}") from None


#: Keys whose errors name themselves first (``psf: ...``, ``dose: ...``): never put under
#: ``calibration`` or ``max_depth``.
OWN_KEYS = ("psf", "dose")
