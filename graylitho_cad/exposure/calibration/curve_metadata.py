"""The metadata of a measured contrast curve: the sidecar ``NAME.meta.yaml`` beside ``NAME.csv``.

Known keys: name, illustrative (bool), resist, thickness (a length, µm), machine, objective,
exposure_time, led_power, developer, development_time, date, notes. Unknown keys are errors.
"""

from __future__ import annotations

import datetime
import os
from pathlib import Path
from typing import Any

from ...errors import CalibrationError, UnitError, locate
from ...files import read_input_text
from ...hints import key_hint
from ...units import parse_length
from .yaml_lines import load_lines

#: Metadata keys of the sidecar YAML.
META_KEYS = ("name", "illustrative", "resist", "thickness", "machine", "objective",
             "exposure_time", "led_power", "developer", "development_time", "date", "notes")


def read_metadata(path: str | os.PathLike) -> dict:
    """Read and check a contrast-curve metadata YAML; return a plain dict.

    Known keys: name, illustrative (bool), resist, thickness (a length, µm), machine, objective,
    exposure_time, led_power, developer, development_time, date, notes. Unknown keys are errors.
    """
    path = Path(path)
    data = load_lines(read_input_text(path, what="metadata"), source=str(path))
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise CalibrationError(f"{path}: metadata must be a mapping of keys to values")
    lines = {key: line for key in data if (line := locate(data, key)[1]) is not None}
    return check_metadata(dict(data), where=str(path), lines=lines)


def check_metadata(data: dict, *, where: str, lines: dict | None = None) -> dict:
    """Validate a metadata mapping (see :func:`read_metadata`); return a normalized copy.

    ``lines`` gives the line of each key, for messages.
    """
    lines = lines or {}
    out: dict[str, Any] = {}
    for key, value in data.items():
        at = f"{where} line {lines[key]}" if key in lines else where
        if key not in META_KEYS:
            hint = key_hint(key, META_KEYS)[2:]
            raise CalibrationError(f"{at}: unknown metadata key {key!r} ("
                                   f"{hint + ' ' if hint else ''}known: {', '.join(META_KEYS)})")
        if value is not None:
            out[key] = _value(key, value, at)
    return out


def _value(key: str, value: Any, at: str) -> Any:
    if key == "illustrative":
        if not isinstance(value, bool):
            raise CalibrationError(f"{at}: illustrative={value!r} must be true or false")
    elif key == "thickness":
        try:
            value = parse_length(value)
        except UnitError as error:
            raise CalibrationError(f"{at}: thickness: {error}") from None
    elif isinstance(value, (datetime.date, datetime.datetime)):
        value = value.isoformat()
    elif isinstance(value, bool) or not isinstance(value, (str, int, float)):
        raise CalibrationError(f"{at}: {key}={value!r} must be a number or a string")
    return value
