"""The fitted calibration file: the YAML ``graylitho calibrate`` writes and recipes name.

:class:`CalibrationFile` is its schema, a frozen pydantic model that refuses unknown keys;
:func:`read_fit` and :func:`fit_from_dict` turn a file into a :class:`~.fitting.CurveFit`,
checked beyond the schema (the measured range within ``g_max``, a falling curve's depth
without light, a curve that is finite, within :data:`~.points.MAX_CURVE_DEPTH` and monotone);
:func:`dump_fit` and :func:`write_fit` write one, deterministically.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, StrictFloat, StrictInt, ValidationError

from ...design.yaml_numbers import load_yaml12
from ...errors import CalibrationError, locate, shorten
from ...files import read_input_text
from ...hints import key_hint
from .curves import Curve, get_model
from .fitting import FORMAT, CurveFit, plain
from .points import MAX_CURVE_DEPTH
from .yaml_lines import load_lines


class CalibrationFile(BaseModel):
    """The keys of a fitted calibration YAML; those marked "written, not read" are reported
    by ``graylitho calibrate`` for the reader of the file and recomputed when it is read.
    Its validator is built when the first file is read (a linear render reads none)."""

    model_config = ConfigDict(extra="forbid", frozen=True, defer_build=True)

    format: Literal["graylitho-calibration"]
    version: Literal[1] = 1
    name: str | StrictInt | StrictFloat | None = ""
    illustrative: bool | None = None  # written, not read: the metadata's
    model: str
    model_summary: str | None = None  # written, not read
    direction: Literal["rising", "falling"] = "rising"
    top_depth_um: StrictInt | StrictFloat = 0.0
    parameters: dict[str, Any]
    g_max: int
    measured_gray: tuple[int, int]
    valid_gray: list[int] | None = None  # written, not read
    depth_range_um: list[float] | None = None  # written, not read
    residuals: dict[str, Any] | None = None  # written, not read
    cv: dict[str, Any] | None = None
    points: dict[str, Any] | None = None
    source: dict[str, Any] | None = None
    metadata: dict[str, Any] | None = None


#: Keys a fitted calibration must have to be read, in the order they are asked for.
REQUIRED = ("model", "parameters", "g_max", "measured_gray")
#: Keys whose problems are reported first, in this order (then unknown keys, then the rest).
_FIRST = ("format", "version", "model", "g_max", "measured_gray", "parameters", "direction",
          "top_depth_um")


def _rank(error: Any) -> int:
    key = error["loc"][0] if error["loc"] else ""
    if error["type"] == "missing" and key in REQUIRED:
        return 2 + REQUIRED.index(key)
    if key in ("format", "version"):
        return _FIRST.index(key)
    if key in _FIRST:
        return 10 + _FIRST.index(key)
    return 30 if error["type"] == "extra_forbidden" else 40


def _at(data: Any, key: Any, where: str) -> str:
    """``where`` and the line of ``key`` in ``data`` (when it was read from a file)."""
    line = locate(data, (key,))[1]
    return f"{where}, line {line}" if line is not None else where


def _schema_problem(error: Any, data: dict, where: str) -> CalibrationError:
    """The message of the first problem pydantic found in a fitted file."""
    key = error["loc"][0] if error["loc"] else ""
    if key == "format":
        return CalibrationError(f"{where}: not a fitted calibration (format: {FORMAT} is "
                                f"missing)")
    if key == "version":
        return CalibrationError(f"{where}: version={data.get('version')!r} is not supported "
                                f"(known: 1)")
    if error["type"] == "missing":
        return CalibrationError(f"{where}: the field {key!r} is missing")
    if key == "model":
        get_model(str(data["model"]))  # raises its own sentence for a name it does not know
    if key in ("g_max", "measured_gray"):
        return CalibrationError(f"{where}: g_max and measured_gray must be integers")
    if key == "parameters":
        return CalibrationError(f"{where}: parameters must be a mapping")
    if key == "direction":
        return CalibrationError(f"{where}: direction={data['direction']!r} must be rising or "
                                f"falling")
    if key == "top_depth_um":
        return CalibrationError(f"{where}: a falling curve needs top_depth_um, a depth > 0")
    if error["type"] == "extra_forbidden":
        known = tuple(CalibrationFile.model_fields)
        return CalibrationError(f"{_at(data, key, where)}: unknown key {key!r}"
                                f"{key_hint(key, known)} (known: {', '.join(known)})")
    return CalibrationError(f"{_at(data, key, where)}: {key}={shorten(repr(data.get(key)))} "
                            f"must be {_expected(error)}")


def _expected(error: Any) -> str:
    """What the value must be, in words, for a pydantic error of the fitted file's model."""
    if len(error["loc"]) > 1 and isinstance(error["loc"][1], int):
        return "a list of numbers"
    return _EXPECTED.get(error["type"].split("_")[0], "valid")


#: What a key of each pydantic error type must be, in words.
_EXPECTED = {"bool": "true or false", "string": "text", "list": "a list of numbers",
             "int": "a whole number", "float": "a number", "dict": "a mapping"}


def parse_file(data: Any, *, where: str) -> CalibrationFile:
    """The schema of a fitted calibration mapping; the first problem as one sentence."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CalibrationError(f"{where}: not a fitted calibration (format: {FORMAT} is "
                               f"missing)")
    try:
        return CalibrationFile.model_validate(data)
    except ValidationError as problem:
        first = min(problem.errors(), key=_rank)
        raise _schema_problem(first, data, where) from None


def _curve(file: CalibrationFile, *, where: str) -> Curve:
    """The model's curve of a file, its range and direction checked first."""
    get_model(file.model)
    lo, hi = file.measured_gray
    if not (1 <= file.g_max <= 65535 and 0 <= lo <= hi <= file.g_max and hi > 0):
        raise CalibrationError(f"{where}: measured_gray={[lo, hi]} must lie in "
                               f"1..g_max={file.g_max}")
    top = file.top_depth_um
    if file.direction == "falling" and not (math.isfinite(top) and top > 0):
        raise CalibrationError(f"{where}: a falling curve needs top_depth_um, a depth > 0")
    try:
        return Curve.from_dict(file.model, file.parameters)
    except CalibrationError as error:
        raise CalibrationError(f"{where}: {error}") from None


def fit_from_dict(data: Any, *, where: str) -> CurveFit:
    """Rebuild a :class:`CurveFit` from the mapping :meth:`CurveFit.to_dict` wrote."""
    file = parse_file(data, where=where)
    curve = _curve(file, where=where)
    hi = file.measured_gray[1]
    fit = CurveFit(curve=curve, g_max=file.g_max, measured_gray=file.measured_gray,
                   points=plain(file.points or {}), cv=plain(file.cv or {}),
                   source=plain(file.source or {}), metadata=plain(file.metadata or {}),
                   name=str(file.name or ""),
                   direction=file.direction,
                   top_depth=float(file.top_depth_um) if file.direction == "falling" else 0.0)
    try:
        with np.errstate(all="ignore"):  # an overflow is refused below, not warned about
            table = fit.evaluate(np.arange(hi + 1))
            raw = curve(np.arange(1, hi + 1, dtype=np.float64))
    except (KeyError, TypeError, ValueError, IndexError, OverflowError, ZeroDivisionError,
            AttributeError) as error:
        raise CalibrationError(f"{where}: parameters of the {curve.name} model are malformed "
                               f"({shorten(repr(error))})") from None
    reach = max(float(np.max(np.abs(raw), initial=0.0)), fit.top_depth) \
        if np.all(np.isfinite(raw)) else math.inf
    if not reach <= MAX_CURVE_DEPTH:
        raise CalibrationError(f"{where}: the {curve.name} curve reaches {reach:.4g} µm, beyond "
                               f"{MAX_CURVE_DEPTH:g} µm (or is not a finite number); check its "
                               f"parameters")
    if not (np.all(np.isfinite(table)) and np.all(np.isfinite(raw))) \
            or np.any(np.diff(raw) < -1e-9):
        raise CalibrationError(f"{where}: the {curve.name} curve is not monotone non-decreasing")
    return fit


def read_fit(path: str | os.PathLike) -> CurveFit:
    """Read a fitted calibration YAML file."""
    path = Path(path)
    text = read_input_text(path, what="calibration")
    try:  # libyaml, without lines: a file that reads well needs none
        return fit_from_dict(load_yaml12(text), where=str(path))
    except (CalibrationError, yaml.YAMLError, RecursionError):
        pass  # read again, every key with its line, for the message
    return fit_from_dict(load_lines(text, source=str(path)), where=str(path))


def dump_fit(fit: CurveFit) -> str:
    """The fitted calibration as YAML text (deterministic)."""
    import yaml

    class _Dumper(yaml.SafeDumper):
        pass

    def _list(dumper, value):
        flow = all(not isinstance(v, (list, dict)) for v in value)
        return dumper.represent_sequence("tag:yaml.org,2002:seq", value, flow_style=flow)

    _Dumper.add_representer(list, _list)
    head = "# graylitho-cad fitted contrast curve. Written by `graylitho calibrate`.\n"
    if fit.metadata.get("illustrative"):
        head += "# ILLUSTRATIVE, NOT MEASURED: do not use it for real exposures.\n"
    return head + yaml.dump(fit.to_dict(), Dumper=_Dumper, sort_keys=False, allow_unicode=True,
                            width=100)


def write_fit(fit: CurveFit, path: str | os.PathLike, *, force: bool = False) -> Path:
    """Write a fitted calibration YAML atomically; refuse an existing file unless ``force``."""
    from ...io.atomic import write_bytes

    return write_bytes(path, dump_fit(fit).encode("utf-8"), force=force)
