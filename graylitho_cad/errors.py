"""The error hierarchy.

Every error the user can cause is a :class:`GrayLithoError`. Each also subclasses the builtin that
fits, so ``except ValueError`` keeps working in scripts. The CLI prints ``str(error)`` as one line
on stderr and exits with status 2.
"""

from __future__ import annotations


class GrayLithoError(Exception):
    """Base of every error graylitho-cad raises for bad input."""


class UnitError(GrayLithoError, ValueError):
    """A length string with an unknown unit or a malformed number."""


class ShapeError(GrayLithoError, ValueError):
    """Shape parameters that cannot describe a solid (``cone: radius=-3 must be > 0``)."""


class RecipeError(GrayLithoError, ValueError):
    """A recipe that is malformed or violates the schema; the message names file, line and field."""


class CanvasError(GrayLithoError, ValueError):
    """A canvas that is not a whole number of pixels, or a shape entirely outside it."""


class DepthError(GrayLithoError, ValueError):
    """A developed depth outside [0, max_depth], or beyond what a calibration reaches."""


class CalibrationError(GrayLithoError, ValueError):
    """A contrast curve that cannot be read, fitted or inverted."""


class OutputExistsError(GrayLithoError, FileExistsError):
    """An output file exists and ``force`` was not given."""


class InputFileError(GrayLithoError, OSError):
    """An input file that cannot be read."""


class UsageError(GrayLithoError, ValueError):
    """Command-line arguments that contradict each other."""


class SweepError(RecipeError):
    """A sweep recipe that cannot be expanded or laid out."""


class CacheWarning(UserWarning):
    """A damaged tessellation cache entry was discarded (and its mesh rebuilt)."""
