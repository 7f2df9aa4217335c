"""The reference of the calibration files and the calibration chip, from the code that reads
and writes them.

- a measured contrast curve, CSV: the columns of
  :data:`~graylitho_cad.exposure.calibration.contrast.CSV_COLUMNS` (``gray`` and ``depth_um``
  required);
- its metadata, ``NAME.meta.yaml``: the keys of
  :data:`~graylitho_cad.exposure.calibration.contrast.META_KEYS`;
- a fitted calibration, YAML (``graylitho calibrate``): the keys of the model its reader
  validates with, :class:`~graylitho_cad.exposure.calibration.fit_file.CalibrationFile`;
- the calibration chip (``graylitho chip``): the options of
  :func:`~graylitho_cad.exposure.calibration.chip.make_chip` and its manifest's columns.

Meanings are written once here (:data:`DESCRIPTIONS`); :func:`undocumented` lists the columns and
keys the code takes that still lack one.
"""

from __future__ import annotations

import inspect
from typing import Any

from ...design.recipe_reference import (
    LENGTH,
    LENGTH_STRING,
    REQUIRED,
    SCHEMA_URL,
    Key,
    object_schema,
    outside_brackets,
    parameter_docs,
)
from .curves import MODELS
from .fit_file import CalibrationFile

DESCRIPTIONS: dict[str, dict[str, Any]] = {
    "csv": {
        "gray": ("integer", "", "gray or dose_mj_cm2", "0..g_max, each once",
                 "Gray level of the square."),
        "dose_mj_cm2": ("number", "mJ/cm²", "gray or dose_mj_cm2", "0..irradiance x time",
                        "Dose of the square, instead of gray (header dose_mJ_cm2); converted "
                        "to gray through the machine's irradiance, exposure time and gray "
                        "response (given to graylitho calibrate, or a machine profile)."),
        "depth_um": ("number", "µm", REQUIRED, ">= -1 (noise)",
                     "Developed depth measured down from the unexposed resist surface."),
        "std_um": ("number", "µm", "", "> 0",
                   "Standard deviation of repeated measurements; weights the fit."),
        "id": ("integer", "", "", "", "Square id of a chip manifest (ignored by the fit)."),
        "x_um": ("number", "µm", "", "", "Centre x of the square (chip manifest; ignored)."),
        "y_um": ("number", "µm", "", "", "Centre y of the square (chip manifest; ignored)."),
        "size_um": ("number", "µm", "", "", "Side of the square (chip manifest; ignored)."),
        "notes": ("text", "", "", "", "Free text (ignored)."),
    },
    "metadata": {
        "name": "Name of the calibration (default: the file's stem).",
        "illustrative": "true marks a curve that was not measured (never for real exposures).",
        "resist": "Resist and its batch.",
        "thickness": "Resist thickness, a length (µm, or with a unit).",
        "machine": "Exposure machine.",
        "objective": "Objective (sets the pixel size).",
        "exposure_time": "Exposure time.",
        "led_power": "Light source power.",
        "developer": "Developer.",
        "development_time": "Development time.",
        "date": "Date of the exposure (a date or text).",
        "notes": "Free text.",
    },
    "fitted": {
        "format": "Always graylitho-calibration: what the file is.",
        "version": "Format version, 1.",
        "name": "Name of the calibration.",
        "illustrative": "true for a curve that was not measured.",
        "model": "The fitted model: pchip, hd, sigmoid or poly.",
        "model_summary": "One line on the model (written, not read).",
        "direction": "rising (a positive resist) or falling (a negative resist: the depth "
                     "falls with exposure), read from the points.",
        "top_depth_um": "Depth developed without light, µm, of a falling curve (its model fits "
                        "the depth kept, top_depth_um − d).",
        "parameters": "The model's fitted parameters.",
        "g_max": "Largest gray level of the measured machine.",
        "measured_gray": "[lowest, highest] gray level measured; the curve is not extrapolated.",
        "valid_gray": "[first level that removes material, level of the deepest depth] "
                      "(written, not read).",
        "depth_range_um": "[0, deepest reachable depth], µm (written, not read).",
        "residuals": "RMS and largest residual of the fit, µm (written, not read).",
        "cv": "Leave-one-out cross-validation of each model and the one chosen.",
        "points": "The measured points with the fit and residual at each (µm).",
        "source": "The measured CSV's file name and sha256.",
        "metadata": "The metadata of the measured curve (see the metadata keys).",
    },
    "manifest": {
        "id": "Square id, 1..N in reading order (left to right, top to bottom).",
        "gray": "Gray level of the square.",
        "x_um": "Centre x of the square, µm (design coordinates, origin lower-left).",
        "y_um": "Centre y of the square, µm.",
        "size_um": "Side of the square, µm.",
        "depth_um": "Empty: fill in the measured depth, µm, then run graylitho calibrate.",
    },
}

#: Keys a fitted calibration must have to be read.
FITTED_REQUIRED = tuple(name for name, field in CalibrationFile.model_fields.items()
                        if field.is_required())


def csv_keys() -> list[Key]:
    """The columns of a measured contrast-curve CSV, in the order the reader lists them."""
    from .contrast import CSV_COLUMNS

    out = []
    for name in CSV_COLUMNS:
        kind, unit, default, bounds, text = DESCRIPTIONS["csv"].get(name, ("?", "", "", "", ""))
        out.append(Key(name, kind, unit, REQUIRED if default == REQUIRED else None, bounds,
                       text))
    return out


def metadata_keys() -> list[Key]:
    """The keys of a contrast curve's metadata YAML."""
    from .contrast import META_KEYS

    kinds: dict[str, tuple[str, dict[str, Any], str]] = {
        "illustrative": ("boolean", {"type": "boolean"}, ""),
        "thickness": ("length", LENGTH, "µm")}
    out = []
    for name in META_KEYS:
        kind, schema, unit = kinds.get(name, ("text or number",
                                              {"type": ["string", "number"]}, ""))
        out.append(Key(name, kind, unit, None, "", DESCRIPTIONS["metadata"].get(name, ""),
                       schema))
    return out


def fitted_keys() -> list[Key]:
    """The keys of a fitted calibration YAML, from the model the reader validates with
    (:class:`~graylitho_cad.exposure.calibration.fit_file.CalibrationFile`)."""
    properties = CalibrationFile.model_json_schema()["properties"]
    words = {"object": "mapping", "array": "list", "string": "text"}
    out = []
    for name, field in CalibrationFile.model_fields.items():
        schema = {"enum": list(MODELS)} if name == "model" else _json_type(properties[name])
        kinds = schema.get("type", "text" if "enum" in schema else "constant")
        kind = " or ".join(words.get(k, k) for k in ([kinds] if isinstance(kinds, str) else kinds))
        out.append(Key(name, kind, "", REQUIRED if field.is_required() else field.default, "",
                       DESCRIPTIONS["fitted"].get(name, ""), schema))
    return out


def _json_type(schema: dict[str, Any]) -> dict[str, Any]:
    """A property of pydantic's JSON Schema without its title, default and null branch (an
    integer is a number)."""
    branches = [b for b in schema.get("anyOf", [schema]) if b.get("type") != "null"]
    if len(branches) > 1:
        kinds = [b["type"] for b in branches if b["type"] != "integer" or
                 {"type": "number"} not in branches]
        return {"type": kinds[0] if len(kinds) == 1 else kinds}
    out = {k: v for k, v in branches[0].items()
           if k not in ("title", "default", "additionalProperties")}
    if "const" in out:
        out.pop("type", None)
    return out


def chip_keys() -> list[Key]:
    """The options of a calibration chip (:func:`make_chip`; ``graylitho chip --NAME``)."""
    from .chip import make_chip

    documented = parameter_docs(make_chip)
    out = []
    for name, parameter in inspect.signature(make_chip).parameters.items():
        spec, text = documented.get(name, ("", ""))
        comma = outside_brackets(spec).find(",")
        kind, bounds = (spec[:comma], spec[comma + 1:]) if comma >= 0 else (spec, "")
        bounds = ", ".join(b.strip() for b in bounds.split(",") if b.strip() != "optional")
        unit = "µm" if "µm" in text else ""
        kind = "length" if unit and kind.strip() == "float" else kind
        default = REQUIRED if parameter.default is inspect.Parameter.empty else parameter.default
        out.append(Key(name, kind.strip(), unit, default, bounds.strip(), text))
    return out


def manifest_keys() -> list[Key]:
    """The columns of a calibration chip's manifest CSV."""
    from .chip import MANIFEST_COLUMNS

    return [Key(name, "", "µm" if name.endswith("_um") else "", None, "",
                DESCRIPTIONS["manifest"].get(name, "")) for name in MANIFEST_COLUMNS]


def calibration_schema() -> dict:
    """JSON Schema of a fitted calibration YAML."""
    body = object_schema(fitted_keys())
    return {"$schema": SCHEMA_URL, "title": "graylitho-cad fitted calibration", **body,
            "$defs": {"length_string": LENGTH_STRING}}


def metadata_schema() -> dict:
    """JSON Schema of a contrast curve's metadata YAML (``NAME.meta.yaml``)."""
    return {"$schema": SCHEMA_URL, "title": "graylitho-cad contrast-curve metadata",
            **object_schema(metadata_keys()), "$defs": {"length_string": LENGTH_STRING}}


def undocumented() -> list[str]:
    """Every column and key the calibration code takes that has no meaning here."""
    groups = {"calibration CSV": csv_keys(), "calibration metadata": metadata_keys(),
              "fitted calibration": fitted_keys(), "chip": chip_keys(),
              "chip manifest": manifest_keys()}
    return [f"{group}: {k.path}" for group, keys in groups.items() for k in keys
            if not k.description or k.type == "?"]
