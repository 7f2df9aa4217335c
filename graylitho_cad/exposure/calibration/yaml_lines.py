"""YAML of calibration files: every mapping a :class:`~graylitho_cad.design.yaml_lines.LineDict`
that remembers its lines (keys as ``yaml.safe_load`` takes them), so
:func:`graylitho_cad.errors.locate` and :func:`~graylitho_cad.errors.at_line` find the line of
any key for a message.
"""

from __future__ import annotations

import io
from typing import Any

import yaml

from ...design.yaml_lines import LenientLineLoader
from ...errors import CalibrationError


def load_lines(text: str, *, source: str) -> Any:
    """The YAML ``text`` of the file ``source``; a clear error naming the line if malformed."""
    loader = None
    try:
        loader = LenientLineLoader(io.StringIO(text))
        loader.source = source
        return loader.get_single_data()
    except RecursionError:
        raise CalibrationError(f"{source}: the YAML is nested too deeply") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        line = f" line {mark.line + 1}" if mark is not None else ""
        raise CalibrationError(f"{source}{line}: not valid YAML") from None
    finally:
        if loader is not None:
            loader.dispose()
