"""Lengths in micrometres.

Inside the package every length is a float in µm. This module is the one place where a length
given by a user (a bare number, or a string with a unit) becomes such a float.

>>> parse_length("250 nm")
0.25
>>> parse_length("0.25 mm")
250.0
>>> parse_length(12.5)
12.5
"""

from __future__ import annotations

import math
import re

from .errors import UnitError, shorten

#: Micrometres per unit, for every unit a length string may carry.
UNITS: dict[str, float] = {
    "nm": 1e-3,
    "um": 1.0,
    "µm": 1.0,  # micro sign U+00B5
    "μm": 1.0,  # Greek mu U+03BC
    "mm": 1e3,
}

#: ASCII digits only: Python's ``float`` would take Arabic-Indic or full-width digits too.
_NUMBER_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([^\s\d.+-]*)\s*$",
                          re.ASCII)


def parse_length(value: object) -> float:
    """Return a length in µm from a number (µm) or a string such as ``"12.5 um"``.

    Parameters
    ----------
    value : float, int or str
        A bare number is µm; a string may carry one of the units nm, um, µm, mm.

    Raises
    ------
    UnitError
        For a boolean, a non-finite number, a malformed string or an unknown unit.
    """
    if isinstance(value, bool):
        raise UnitError(f"{shorten(repr(value))} is not a length")
    if isinstance(value, (int, float)):
        try:
            number = float(value)
        except OverflowError:
            raise UnitError(f"{shorten(repr(value))} is not a finite length") from None
    elif isinstance(value, str):
        match = _NUMBER_UNIT.match(value)
        if match is None:
            raise UnitError(f"{shorten(repr(value))} is not a length "
                            "(write e.g. 12.5, '12.5 um' or '250 nm')")
        digits, unit = match.groups()
        if unit and unit not in UNITS:
            known = ", ".join(sorted(set(UNITS) - {"μm"}))
            raise UnitError(f"{shorten(repr(value))} has unknown unit {shorten(repr(unit))} "
                            f"(known: {known})")
        number = float(digits) * UNITS[unit or "um"]
    else:
        raise UnitError(f"{shorten(repr(value))} is not a length")
    if not math.isfinite(number):
        raise UnitError(f"{shorten(repr(value))} is not a finite length")
    return number


#: Micrometres per unit for measured data (profilometer exports also write Å and A).
SCAN_UNITS: dict[str, float] = {
    **UNITS,
    "Å": 1e-4,  # Angstrom sign U+00C5
    "\u212b": 1e-4,  # Angstrom sign U+212B
    "A": 1e-4,
    "angstrom": 1e-4,
    "nanometer": 1e-3,
    "micron": 1.0,
    "microns": 1.0,
    "millimeter": 1e3,
}


def unit_scale(unit: str, *, table: dict[str, float] = SCAN_UNITS) -> float:
    """Micrometres per ``unit`` (e.g. ``"nm"`` -> 0.001), for columns of measured data.

    >>> unit_scale("Å")
    0.0001
    >>> unit_scale("mm")
    1000.0

    Raises
    ------
    UnitError
        For a unit the table does not know.
    """
    key = unit.strip()
    if key not in table and key.lower() in table:
        key = key.lower()
    if key not in table:
        known = ", ".join(k for k in ("nm", "um", "µm", "mm", "Å", "A") if k in table)
        raise UnitError(f"unknown unit {unit!r} (known: {known})")
    return table[key]
